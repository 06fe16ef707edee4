"""Seeded random catch-and-throw instances across the workspace, for tests and benchmarks.

An instance starts with the arm at rest at its rest configuration (where every recovery ends),
catches at a point drawn uniformly from the reachable polygon on the catch plane after a lead
time drawn from ``lead``, and throws to the configured target moved by up to ``target_spread``
on the ground plane (the partner's hand is never in quite the same place).
"""

from __future__ import annotations

import numpy as np

from juggle.config.schema import Config
from juggle.planning.problem import CatchThrowProblem
from juggle.tracking.selection import Workspace


def sample_point(workspace: Workspace, rng: np.random.Generator) -> np.ndarray:
    """A point (2,) [m] uniformly distributed in the polygon (rejection from its box)."""
    lo, hi = workspace.polygon.min(axis=0), workspace.polygon.max(axis=0)
    while True:
        p = rng.uniform(lo, hi)
        if workspace.contains(float(p[0]), float(p[1])):
            return p


def random_instances(cfg: Config, count: int, seed: int = 0,
                     lead: tuple[float, float] = (0.5, 0.8),
                     target_spread: float = 0.1) -> list[CatchThrowProblem]:
    """``count`` instances from the generator seeded with ``seed`` (same seed, same list)."""
    rng = np.random.default_rng(seed)
    ws = Workspace(np.array(cfg.partner.targets))  # where the partners' balls come down
    rest = np.array(cfg.robot.rest_q)
    target = np.array(cfg.throw.target)
    out = []
    for _ in range(count):
        xy = sample_point(ws, rng)
        t_catch = float(rng.uniform(*lead))
        tgt = target + np.append(rng.uniform(-target_spread, target_spread, 2), 0.0)
        out.append(CatchThrowProblem(0.0, rest.copy(), np.zeros(4), np.zeros(4), t_catch,
                                     np.array([xy[0], xy[1], cfg.catch.plane_z]), tgt))
    return out

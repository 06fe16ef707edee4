"""How much of the partners' throws the robot could catch at all: the study's success ceiling.

The paper counts "any drop, including cases where the human throw missed the robot's reachable
workspace" as a failure, so a cycle success above the share of throws that come down inside
the region the arm can catch in is impossible whatever the planner does. Two measurements:

- :func:`population_touchdowns`: touchdown points (N, 2) [m] of the human-like population
  (``partner.human``, fitted to Table II): many participants' preferred points and their
  throw-to-throw scatter, as :class:`~juggle.sim.human.HumanPartner` draws them;
- :func:`reach_scan`: for a grid of catch points on the catch plane, whether the planner finds
  a catch-and-throw plan from rest (``lead`` s ahead, the ball coming in as a partner throw of
  Table II's height) - the region the arm can catch in at all, larger than ``catch.workspace``
  at the rear and the sides, not at the front.

:func:`~juggle.tracking.selection.share_inside` of the first in a polygon is the ceiling for
that polygon.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from juggle.config.schema import Config
from juggle.sim.human import condition_index, draw_participant
from juggle.tracking.ballistics import GRAVITY
from juggle.tracking.synthetic import aim, flight_time_for_apex


def population_touchdowns(cfg: Config, balls: int, participants: int = 500,
                          throws: int = 40, seed: int = 0) -> np.ndarray:
    """(participants x throws, 2) touchdown points [m] of participants 1..``participants`` in
    the ``balls`` condition (each a preferred point plus their own scatter)."""
    rng = np.random.default_rng(seed)
    out = []
    for pid in range(1, participants + 1):
        p = draw_participant(cfg, pid, balls)
        out.append(p.td_centre + rng.normal(size=(throws, 2)) * p.td_sigma)
    return np.concatenate(out) if out else np.zeros((0, 2))


@dataclass(frozen=True)
class ReachScan:
    """Catch points on the plane and whether a plan from rest exists: ``xs`` (X,), ``ys``
    (Y,) [m], ``ok`` (X, Y) bool, ``messages`` of the failures by point."""

    xs: np.ndarray
    ys: np.ndarray
    ok: np.ndarray
    messages: dict[tuple[float, float], str]

    @property
    def points(self) -> np.ndarray:
        """(K, 2) the feasible catch points [m]."""
        i, j = np.nonzero(self.ok)
        return np.stack([self.xs[i], self.ys[j]], axis=1)

    def hull(self) -> np.ndarray:
        """(V, 2) the feasible points' convex hull, counter-clockwise [m]."""
        from scipy.spatial import ConvexHull

        pts = self.points
        return pts[ConvexHull(pts).vertices]

    def area(self) -> float:
        """Area of the feasible grid cells [m^2]."""
        dx = float(self.xs[1] - self.xs[0]) if self.xs.size > 1 else 0.0
        dy = float(self.ys[1] - self.ys[0]) if self.ys.size > 1 else 0.0
        return float(self.ok.sum()) * dx * dy


def reach_scan(planner, cfg: Config, xs: np.ndarray, ys: np.ndarray, lead: float = 0.65,
               progress=None) -> ReachScan:  # planner: juggle.planning.planner.Planner
    """Plan a catch at every (x, y) of the grid ``xs`` x ``ys`` [m] on the catch plane from rest,
    ``lead`` [s] ahead, the ball arriving as a 3-ball partner throw of the population's mean
    height from ``throw.target`` (cold start: the plan library does not bias it).
    ``progress(done, total)`` is called after each point."""
    from juggle.planning.problem import CatchThrowProblem

    rest = np.array(cfg.robot.rest_q, dtype=float)
    origin = np.array(cfg.throw.target, dtype=float)
    apex = cfg.partner.human.apex[condition_index(3)]
    flight = flight_time_for_apex(float(origin[2]), apex, cfg.catch.plane_z)
    ok = np.zeros((xs.size, ys.size), dtype=bool)
    messages: dict[tuple[float, float], str] = {}
    total, done = xs.size * ys.size, 0
    for i, x in enumerate(xs):
        for j, y in enumerate(ys):
            c = np.array([x, y, cfg.catch.plane_z])
            v0 = aim(origin, c, flight, cfg.balls.drag_k)
            incoming = v0 + GRAVITY * flight
            problem = CatchThrowProblem(0.0, rest, np.zeros(4), np.zeros(4), lead, c, origin,
                                        incoming=incoming)
            plan = planner.plan(problem, cold=True)
            ok[i, j] = plan.ok
            if not plan.ok:
                messages[(round(float(x), 4), round(float(y), 4))] = plan.stats.message
            done += 1
            if progress is not None:
                progress(done, total)
    return ReachScan(np.asarray(xs, dtype=float), np.asarray(ys, dtype=float), ok, messages)

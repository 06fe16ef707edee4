"""Warm-up solves: the planner's first calls, made before a live run starts.

The first solve of a process pays for first-call costs (allocations, the OSQP workspaces, the
generated kernels' first calls), and a live plan's start offset is estimated from the solves
before it (:class:`juggle.runtime.policies.StartOffsets`): without a warm-up the first new
catch of a run starts at ``planner.latency`` and is always late. :func:`warm_up` solves
``count`` seeded new catches (as the live planner does: the plan library's start when one is
attached) and two replans of each, one whose prediction moved by a millimetre and one by 3
cm, and returns their solve times by kind. (With one instance, 2 of 478 plans of a 60 s run
were late in its first seconds, with offsets from the warm-up alone.)
"""

from __future__ import annotations

import numpy as np

from juggle.config.schema import Config
from juggle.planning.instances import random_instances
from juggle.planning.planner import Planner
from juggle.planning.problem import CatchThrowProblem

REPLAN_AFTER = 0.05  # [s] from the new catch's start to the replans' (the paper's 20 Hz)
MOVES = {"small replan": 0.001, "large replan": 0.03}  # [m] of the catch point, along x


def warm_up(planner: Planner, cfg: Config, count: int = 4,
            seed: int = 0) -> dict[str, list[float]]:
    """Solve times [s] by kind ("new catch", "small replan", "large replan") of the warm-up
    solves on ``planner``. Failed solves are left out (they take no effect live either)."""
    times: dict[str, list[float]] = {"new catch": [], **{k: [] for k in MOVES}}
    for problem in random_instances(cfg, count, seed):
        first = planner.plan(problem)
        if not first.ok or first.trajectory is None:
            continue
        times["new catch"].append(first.stats.total_time)
        t0 = problem.t0 + REPLAN_AFTER + cfg.planner.latency
        q, qd, qdd = first.trajectory.sample(t0)
        for kind, move in MOVES.items():
            catch = np.asarray(problem.catch, dtype=float) + np.array([move, 0.0, 0.0])
            nxt = CatchThrowProblem(t0, q, qd, qdd, problem.t_catch, catch, problem.target)
            plan = planner.plan(nxt, warm=first)
            if plan.ok:
                times[kind].append(plan.stats.total_time)
    return times

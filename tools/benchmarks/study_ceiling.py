"""The user study's success ceiling (issue 16): how many of the partners' throws come down
where the arm can catch them at all.

The human-like population (``partner.human``, fitted to the paper's Table II; 500 participants
x 40 throws per condition) against ``catch.workspace`` (``in_workspace_N``: the highest cycle
success with N balls, since a throw outside is a drop) and against the region where the planner
finds a catch-and-throw plan from rest at all (``juggle.study.ceiling.reach_scan`` on a
``JUGGLE_BENCH_REACH_STEP`` grid, default 0.05 m; its convex hull: ``in_reach_N``).
"""

from __future__ import annotations

import os
import sys

import numpy as np

STEP = float(os.environ.get("JUGGLE_BENCH_REACH_STEP", "0.05"))

DESCRIPTION = {
    **{f"in_workspace_{n}": f"share of {n}-ball partner throws landing in catch.workspace "
       "(the cycle success ceiling)" for n in (1, 2, 3)},
    **{f"in_reach_{n}": f"share of {n}-ball partner throws landing in the hull of the "
       "planner-feasible catch points" for n in (1, 2, 3)},
    "workspace_area_m2": "area of catch.workspace [m^2]",
    "reach_area_m2": "area of the planner-feasible grid cells [m^2]",
    "reach_points": "planner-feasible grid points",
    "reach_x_min": "rearmost feasible catch point [m]",
    "reach_x_max": "frontmost feasible catch point [m]",
    "reach_y_min": "rightmost feasible catch point [m]",
    "reach_y_max": "leftmost feasible catch point [m]",
}


def _area(poly: np.ndarray) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return float(0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def run() -> dict[str, float]:
    from juggle.config import load_config
    from juggle.model.robot import load_robot
    from juggle.planning.planner import Planner
    from juggle.planning.problem import PlannerSettings
    from juggle.study.ceiling import population_touchdowns, reach_scan
    from juggle.tracking.selection import share_inside

    cfg = load_config(overrides=("partner.model=human",))
    ws = np.array(cfg.catch.workspace, dtype=float)
    planner = Planner(load_robot(cfg.robot.model or None), PlannerSettings.from_config(cfg))
    xs = np.arange(0.05, 0.95 + 1e-9, STEP)
    ys = np.arange(-0.75, 0.75 + 1e-9, STEP)

    def progress(done: int, total: int) -> None:
        if done % 50 == 0 or done == total:
            print(f"study_ceiling: {done}/{total} catch points", file=sys.stderr, flush=True)

    scan = reach_scan(planner, cfg, xs, ys, progress=progress)
    hull = scan.hull()
    pts = scan.points
    out: dict[str, float] = {}
    for n in (1, 2, 3):
        td = population_touchdowns(cfg, n)
        out[f"in_workspace_{n}"] = share_inside(td, ws)
        out[f"in_reach_{n}"] = share_inside(td, hull)
    out.update(workspace_area_m2=_area(ws), reach_area_m2=scan.area(),
               reach_points=float(len(pts)), reach_x_min=float(pts[:, 0].min()),
               reach_x_max=float(pts[:, 0].max()), reach_y_min=float(pts[:, 1].min()),
               reach_y_max=float(pts[:, 1].max()))
    print("study_ceiling: feasible hull " + ", ".join(f"({x:.2f}, {y:.2f})" for x, y in hull),
          file=sys.stderr)
    return out

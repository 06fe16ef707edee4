"""Speed of the lockstep simulation against real time, and where its time goes.

Runs seeded sessions (the default configuration) of ``JUGGLE_BENCH_SIM_THROWS`` partner throws
(default 40): 3 balls at the 3-ball frequency and 1 ball at the 1-ball frequency, collisions on,
planning latency modelled (not measured), and reports simulated time / wall time. The share of
the planner is its measured solve time over the wall time. Success rates over 500 throws are
measured with ``juggle sim --throws 500`` (BENCHMARKS.md), not here.
"""

from __future__ import annotations

import os
import time

from juggle.config import load_config
from juggle.model.robot import load_robot
from juggle.sim.session import Session, SessionSettings

THROWS = int(os.environ.get("JUGGLE_BENCH_SIM_THROWS", "40"))

DESCRIPTION = {
    "speed_factor_3ball": "3-ball session: simulated / wall time (target >= 10)",
    "speed_factor_1ball": "1-ball session: simulated / wall time",
    "planner_share_3ball": "3-ball session: planner solve time / wall time",
    "plans_per_sim_second_3ball": "3-ball session: solves (new catches and replans) per "
                                  "simulated second",
    "success_3ball": f"3-ball session: robot-side success over its {THROWS} throws (a smoke "
                     "figure; the measurement is 500 throws)",
    "throws": "partner throws per session",
}


def _session(balls: int) -> dict[str, float]:
    cfg = load_config()
    robot = load_robot()
    settings = SessionSettings.from_config(cfg, balls=balls, throws=THROWS, seed=0)
    session = Session(cfg, robot, settings)
    start = time.perf_counter()
    result = session.run()
    wall = time.perf_counter() - start
    s = result.summary()
    solves = session.online.stats.solve_times
    return {"speed": result.sim_time / wall, "planner": sum(solves) / wall,
            "plans": len(solves) / result.sim_time,
            "success": s["robot_success_rate"] or 0.0}


def run() -> dict[str, float]:
    three = _session(3)
    one = _session(1)
    return {
        "speed_factor_3ball": three["speed"],
        "speed_factor_1ball": one["speed"],
        "planner_share_3ball": three["planner"],
        "plans_per_sim_second_3ball": three["plans"],
        "success_3ball": three["success"],
        "throws": float(THROWS),
    }

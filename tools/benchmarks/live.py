"""The live system for a minute: `juggle run --headless --duration 60` on the default config.

Runs the real command in a temporary log directory (the processes at their configured CPUs and
priorities; SCHED_FIFO where permitted) and reads its summary: the control loop's period error
and overruns, the latency from a mocap frame's exposure to the planner's call that uses it, the
frame and plan channel latencies, and the trial result. ``JUGGLE_BENCH_LIVE_SECONDS`` changes
the duration (default 60), ``JUGGLE_BENCH_LIVE_CONFIG`` the configuration file (default
``config/sim.yaml``; ``config/sil.yaml``: software in the loop over NatNet and CAN).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

SECONDS = float(os.environ.get("JUGGLE_BENCH_LIVE_SECONDS", "60"))
REPO = Path(__file__).resolve().parents[2]
CONFIG = os.environ.get("JUGGLE_BENCH_LIVE_CONFIG", "config/sim.yaml")

DESCRIPTION = {
    "control_period_err_us_p99": "control loop: p99 of the wake-up error per tick [us]",
    "control_period_err_us_max": "control loop: the largest wake-up error [us]",
    "control_overruns_60s": "control loop: ticks missed (skipped, never burst) over the run",
    "mocap_to_plan_ms_p50": "frame exposure to the planner call that uses it, p50 [ms]",
    "frame_to_tracking_us_p50": "frames ring: publish to the tracker's read, p50 [us]",
    "frame_to_tracking_us_p99": "frames ring: publish to the tracker's read, p99 [us]",
    "plan_to_control_us_p50": "plan slot: publish to the controller's first tick on it, p50 [us]",
    "solve_ms_p50": "live planner solve time, p50 [ms]",
    "solve_ms_p99": "live planner solve time, p99 [ms]",
    "throws": "partner throws decided during the run",
    "success_rate": "throws the robot caught and returned to the partner (ground truth)",
    "exit_code": "juggle run's exit status (0: the requested stop)",
}


def run() -> dict[str, float]:
    with tempfile.TemporaryDirectory() as tmp:
        proc = subprocess.run(
            [sys.executable, "-m", "juggle.cli.main", "run", str(REPO / CONFIG),
             "--headless", "--duration", str(SECONDS), "--set", f"logging.dir={tmp}"],
            capture_output=True, text=True, cwd=REPO, timeout=SECONDS + 600)
        ends = [ln for ln in (proc.stdout + proc.stderr).splitlines()
                if ln.startswith("juggle run: ") and not ln.startswith("juggle run: log ")]
        if ends:
            print(ends[-1], file=sys.stderr)  # how the run ended (stdout is for --json)
        runs = sorted(Path(tmp).iterdir())
        if not runs or not (runs[-1] / "summary.json").is_file():
            raise RuntimeError(f"juggle run left no summary: {proc.stderr[-2000:]}")
        s = json.loads((runs[-1] / "summary.json").read_text())
    c, p, ch = s["control"], s["planner"], s["channels"]
    nan = float("nan")
    return {
        "control_period_err_us_p99": c.get("period_err_us_p99") or nan,
        "control_period_err_us_max": c.get("period_err_us_max") or nan,
        "control_overruns_60s": float(c.get("overruns", c.get("missed_ticks", nan)) or 0),
        "mocap_to_plan_ms_p50": p.get("mocap_to_plan_ms_p50") or nan,
        "frame_to_tracking_us_p50": ch["frames"].get("to_tracking_us_p50") or nan,
        "frame_to_tracking_us_p99": ch["frames"].get("to_tracking_us_p99") or nan,
        "plan_to_control_us_p50": ch.get("plans", {}).get("to_control_us_p50") or nan,
        "solve_ms_p50": p.get("solve_ms_p50") or nan,
        "solve_ms_p99": p.get("solve_ms_p99") or nan,
        "throws": float(s["robot"]["throws"]),
        "success_rate": s["robot"]["success_rate"] if s["robot"]["success_rate"] is not None
        else nan,
        "exit_code": float(proc.returncode),
    }

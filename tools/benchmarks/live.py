"""The live system against the lockstep simulation on the same settings.

For each configuration (default ``config/sim.yaml`` and ``config/sil.yaml``, software in the
loop over NatNet and CAN) this runs the real command ``juggle run CONFIG --headless --duration
60`` five times in a temporary log directory (the processes at their configured CPUs and
priorities; SCHED_FIFO where permitted), reads each run's summary, and then plays the same
partner script in lockstep (``juggle sim CONFIG --throws N``, N the median number of throws the
live runs decided). Figures are prefixed by the configuration's name (``sim_``, ``sil_``):
rates pooled over the runs (returned / decided throws, late / solved plans), latencies as the
median over the runs, their worst run where the name says so.

Environment: ``JUGGLE_BENCH_LIVE_SECONDS`` (default 60), ``JUGGLE_BENCH_LIVE_RUNS`` (default
5), ``JUGGLE_BENCH_LIVE_CONFIG`` (comma-separated configuration files), ``JUGGLE_BENCH_LIVE_SET``
(space-separated ``a.b=value`` overrides for every live and lockstep session). The end line of
every session goes to stderr (stdout is for --json).
"""

from __future__ import annotations

import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

SECONDS = float(os.environ.get("JUGGLE_BENCH_LIVE_SECONDS", "60"))
RUNS = int(os.environ.get("JUGGLE_BENCH_LIVE_RUNS", "5"))
REPO = Path(__file__).resolve().parents[2]
SETS = [a for s in os.environ.get("JUGGLE_BENCH_LIVE_SET", "").split() for a in ("--set", s)]
CONFIGS = [c.strip() for c in os.environ.get(
    "JUGGLE_BENCH_LIVE_CONFIG", "config/sim.yaml,config/sil.yaml").split(",") if c.strip()]

_PER_CONFIG = {
    "success_rate": "throws returned to the partner over the live runs, pooled (ground truth)",
    "success_rate_min": "the worst live run's returned fraction",
    "lockstep_success_rate": "the lockstep `juggle sim` session on the same settings and "
                             "throws",
    "gap_points": "lockstep minus live returned fraction [percentage points] (target <= 5)",
    "late_plan_fraction": "solved plans ready after their start time, pooled (target <= 0.01)",
    "withdrawn_late": "plans withdrawn as too late, summed over the runs",
    "stale_stops": "runs that ended on a stale state (target 0)",
    "unrequested_stops": "runs that ended on anything but the requested --duration",
    "throws": "partner throws decided per run, median",
    "solve_ms_p50": "live planner solve time p50 [ms], median over the runs",
    "solve_ms_p99": "live planner solve time p99 [ms], the worst run",
    "mocap_to_plan_ms_p50": "frame exposure to the planner call that uses it, p50 [ms], median",
    "control_period_err_us_p99": "control loop: p99 of the wake-up error per tick [us], median",
    "control_overruns_60s": "control loop: ticks missed (skipped, never burst), median per run",
    "frame_to_tracking_us_p99": "frames ring: publish to the tracker's read, p99 [us], median",
    "plan_to_control_us_p50": "plan slot: publish to the controller's first tick on it, p50 "
                              "[us], median",
}


def _name(config: str) -> str:
    return Path(config).stem


DESCRIPTION = {f"{_name(c)}_{k}": v for c in CONFIGS for k, v in _PER_CONFIG.items()}

_NAN = float("nan")


def _live(config: str) -> dict[str, Any]:
    """One ``juggle run`` of ``config``: its summary.json plus the exit code."""
    with tempfile.TemporaryDirectory() as tmp:
        proc = subprocess.run(
            [sys.executable, "-m", "juggle.cli.main", "run", str(REPO / config),
             "--headless", "--duration", str(SECONDS), "--set", f"logging.dir={tmp}", *SETS],
            capture_output=True, text=True, cwd=REPO, timeout=SECONDS + 600)
        ends = [ln for ln in (proc.stdout + proc.stderr).splitlines()
                if ln.startswith(("juggle run: stopped", "juggle run: fault", "juggle: error"))]
        if ends:
            print(f"{config}: {ends[-1]}", file=sys.stderr, flush=True)
        runs = sorted(Path(tmp).iterdir())
        if not runs or not (runs[-1] / "summary.json").is_file():
            raise RuntimeError(f"juggle run left no summary: {proc.stderr[-2000:]}")
        summary = json.loads((runs[-1] / "summary.json").read_text())
    summary["exit_code"] = proc.returncode
    return summary


def _lockstep(config: str, throws: int) -> float:
    """Returned fraction of the lockstep session on ``config`` with ``throws`` throws."""
    proc = subprocess.run(
        [sys.executable, "-m", "juggle.cli.main", "sim", str(REPO / config), "--throws",
         str(throws), "--json", "--no-log", *SETS],
        capture_output=True, text=True, cwd=REPO, timeout=3600, check=True)
    s = json.loads(proc.stdout)
    print(f"{config}: lockstep {throws} throws, {s['robot_success_rate']:.3f} returned, "
          f"{s['speed_factor']:.1f}x real time", file=sys.stderr, flush=True)
    rate = s["robot_success_rate"]
    return _NAN if rate is None else float(rate)


def _median(values: list[Any]) -> float:
    v = [float(x) for x in values if x is not None and math.isfinite(float(x))]
    return statistics.median(v) if v else _NAN


def _figures(config: str) -> dict[str, float]:
    runs = [_live(config) for _ in range(RUNS)]
    robots = [s["robot"] for s in runs]
    planners = [s["planner"] for s in runs]
    controls = [s["control"] for s in runs]
    channels = [s["channels"] for s in runs]
    decided = sum(r["throws"] for r in robots)
    returned = sum(r["successes"] for r in robots)
    late = sum(p.get("late_plans", 0) for p in planners)
    made = sum(p.get("plans", 0) + p.get("withdrawn_late", 0) for p in planners)
    reasons = [str((s.get("exit") or {}).get("reason") or "") for s in runs]
    requested = [bool((s.get("exit") or {}).get("requested")) and s["exit_code"] == 0
                 for s in runs]
    throws = int(_median([r["throws"] for r in robots]))
    rate = returned / decided if decided else _NAN
    lockstep = _lockstep(config, throws) if throws > 0 else _NAN
    rates = [r["success_rate"] for r in robots if r["success_rate"] is not None]
    out = {
        "success_rate": rate,
        "success_rate_min": min(rates) if rates else _NAN,
        "lockstep_success_rate": lockstep,
        "gap_points": 100.0 * (lockstep - rate),
        "late_plan_fraction": late / made if made else _NAN,
        "withdrawn_late": float(sum(p.get("withdrawn_late", 0) for p in planners)),
        "stale_stops": float(sum("stale" in r for r in reasons)),
        "unrequested_stops": float(sum(not ok for ok in requested)),
        "throws": float(throws),
        "solve_ms_p50": _median([p.get("solve_ms_p50") for p in planners]),
        "solve_ms_p99": max((float(p["solve_ms_p99"]) for p in planners
                             if p.get("solve_ms_p99") is not None), default=_NAN),
        "mocap_to_plan_ms_p50": _median([p.get("mocap_to_plan_ms_p50") for p in planners]),
        "control_period_err_us_p99": _median([c.get("period_err_us_p99") for c in controls]),
        "control_overruns_60s": _median([c.get("overruns", c.get("missed_ticks"))
                                         for c in controls]),
        "frame_to_tracking_us_p99": _median([ch["frames"].get("to_tracking_us_p99")
                                             for ch in channels]),
        "plan_to_control_us_p50": _median([ch.get("plans", {}).get("to_control_us_p50")
                                           for ch in channels]),
    }
    return {f"{_name(config)}_{k}": v for k, v in out.items()}


def run() -> dict[str, float]:
    figures: dict[str, float] = {}
    for config in CONFIGS:
        figures.update(_figures(config))
    return figures

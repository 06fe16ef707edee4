"""The live system beside other work: `juggle run` alone and beside busy processes.

For each configuration (default ``config/sim.yaml`` and ``config/sil.yaml``), each scheduling
privilege (``granted``: SCHED_FIFO as the machine allows it; ``refused``: the run started under
``setpriv --bounding-set=-sys_nice --inh-caps=-sys_nice``, which takes CAP_SYS_NICE away as a
user without an rtprio limit has it) and each load (0, 1, 2 busy loops at normal priority:
``python -c 'while 1: pass'``, what a compile, a test run or a browser tab is), this runs the
real command ``juggle run CONFIG --headless --duration 60`` in a temporary log directory and
reads its summary. Every run prints one line to stderr: the exit, the fault, throws returned,
the control loop's period error p99 and overruns, and the longest silence each watchdog saw
against its limit.

Figures, per cell ``<config>_<granted|refused>_busy<N>_``: ``runs``, ``clean_runs`` (exit 0
on the requested --duration), ``returned_pct`` (pooled over the runs), ``returned_pct_min``,
``points_vs_alone`` (this cell's pooled rate minus the same config and privilege alone),
``period_err_us_p99`` (median over the runs), ``overruns`` (median per run) and
``watchdog_worst`` (the longest silence of any process over its watchdog limit, worst run;
1 or more is a stall).

Environment: ``JUGGLE_BENCH_LIVE_LOAD_SECONDS`` (60), ``JUGGLE_BENCH_LIVE_LOAD_RUNS`` (runs per
cell, 1), ``JUGGLE_BENCH_LIVE_LOAD_CONFIG`` (comma-separated files), ``JUGGLE_BENCH_LIVE_LOAD_BUSY``
(comma-separated loads, ``0,1,2``), ``JUGGLE_BENCH_LIVE_LOAD_FIFO`` (``granted,refused``),
``JUGGLE_BENCH_LIVE_LOAD_SET`` (space-separated ``a.b=value`` overrides for every run).
A privilege this machine cannot give (FIFO granted to a user without it; ``refused`` without
setpriv) leaves its cells NaN, with a line saying so.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[2]
SECONDS = float(os.environ.get("JUGGLE_BENCH_LIVE_LOAD_SECONDS", "60"))
RUNS = int(os.environ.get("JUGGLE_BENCH_LIVE_LOAD_RUNS", "1"))
CONFIGS = [c.strip() for c in os.environ.get(
    "JUGGLE_BENCH_LIVE_LOAD_CONFIG", "config/sim.yaml,config/sil.yaml").split(",") if c.strip()]
LOADS = [int(b) for b in os.environ.get("JUGGLE_BENCH_LIVE_LOAD_BUSY", "0,1,2").split(",")
         if b.strip()]
PRIVILEGES = [p.strip() for p in os.environ.get(
    "JUGGLE_BENCH_LIVE_LOAD_FIFO", "granted,refused").split(",") if p.strip()]
SETS = [a for s in os.environ.get("JUGGLE_BENCH_LIVE_LOAD_SET", "").split() for a in ("--set", s)]
REFUSE = ("setpriv", "--bounding-set=-sys_nice", "--inh-caps=-sys_nice")

_PER_CELL = {
    "runs": "runs of this cell",
    "clean_runs": "runs that ended with exit 0 on the requested --duration",
    "returned_pct": "throws returned to the partner, pooled over the runs [%] (ground truth)",
    "returned_pct_min": "the worst run's returned share [%]",
    "points_vs_alone": "returned_pct minus the same config and privilege with no busy loop "
                       "[percentage points]",
    "period_err_us_p99": "control loop wake-up error p99 [us], median over the runs",
    "overruns": "control loop ticks missed per run, median",
    "watchdog_worst": "the longest heartbeat silence of any process over its watchdog limit, "
                      "the worst run (>= 1: a stall)",
}


def _cells() -> list[tuple[str, str, int]]:
    return [(c, p, b) for c in CONFIGS for p in PRIVILEGES for b in LOADS]


def _key(config: str, privilege: str, busy: int) -> str:
    return f"{Path(config).stem}_{privilege}_busy{busy}"


DESCRIPTION = {f"{_key(*cell)}_{k}": v for cell in _cells() for k, v in _PER_CELL.items()}
_NAN = float("nan")


def _fifo_granted() -> bool:
    sys.path.insert(0, str(REPO))
    from juggle.runtime.realtime import grant

    return grant(80).fifo_max > 0


def _busy(n: int) -> list[subprocess.Popen]:
    # at normal priority whatever this process has: niceness 0, the normal scheduler
    return [subprocess.Popen([sys.executable, "-c", "while 1: pass"],
                             preexec_fn=lambda: os.setpriority(os.PRIO_PROCESS, 0, 0))
            for _ in range(n)]


def _run(config: str, refuse: bool, busy: int) -> dict[str, Any]:
    """One ``juggle run`` beside ``busy`` busy loops (``refuse``: without CAP_SYS_NICE): the
    summary, the exit code and the end line."""
    prefix = REFUSE if refuse else ()
    loops = _busy(busy)
    time.sleep(0.5)  # the loops are running before the run starts
    try:
        with tempfile.TemporaryDirectory() as tmp:
            proc = subprocess.run(
                [*prefix, sys.executable, "-m", "juggle.cli.main", "run", str(REPO / config),
                 "--headless", "--duration", str(SECONDS), "--set", f"logging.dir={tmp}",
                 *SETS], capture_output=True, text=True, cwd=REPO, timeout=SECONDS + 900)
            runs = sorted(Path(tmp).iterdir())
            if not runs or not (runs[-1] / "summary.json").is_file():
                raise RuntimeError(f"juggle run left no summary: {proc.stderr[-2000:]}")
            summary = json.loads((runs[-1] / "summary.json").read_text())
    finally:
        for p in loops:
            p.kill()
            p.wait()
    ends = [ln for ln in (proc.stdout + proc.stderr).splitlines()
            if ln.startswith(("juggle run: stopped", "juggle run: fault"))]
    summary["exit_code"] = proc.returncode
    summary["end_line"] = ends[-1] if ends else proc.stderr[-300:]
    return summary


def _watchdog_worst(summary: dict[str, Any]) -> tuple[float, str]:
    dogs = summary.get("watchdog") or {}
    worst, who = 0.0, ""
    for name, d in dogs.items():
        ratio = d["longest_silence_s"] / d["limit_s"] if d["limit_s"] > 0 else 0.0
        if ratio > worst:
            worst, who = ratio, name
    return worst, who


def _line(cell: str, k: int, s: dict[str, Any]) -> str:
    robot, control = s.get("robot") or {}, s.get("control") or {}
    worst, who = _watchdog_worst(s)
    exit_ = s.get("exit") or {}
    fault = ("" if exit_.get("requested")
             else f" fault {exit_.get('process')}: {exit_.get('reason')}")
    return (f"{cell} run {k + 1}: exit {s['exit_code']}{fault}; returned "
            f"{robot.get('successes', 0)}/{robot.get('throws', 0)}; control p99 "
            f"{control.get('period_err_us_p99', _NAN):.0f} us, overruns "
            f"{control.get('overruns', _NAN)}; longest silence {worst:.2f} of the limit"
            + (f" ({who})" if who else ""))


def _cell_figures(runs: list[dict[str, Any]]) -> dict[str, float]:
    robots = [s.get("robot") or {} for s in runs]
    decided = sum(r.get("throws", 0) for r in robots)
    rates = [100.0 * r["successes"] / r["throws"] for r in robots if r.get("throws")]
    clean = [s["exit_code"] == 0 and (s.get("exit") or {}).get("requested") for s in runs]

    def median(key: str) -> float:
        v = [float(s["control"][key]) for s in runs if s.get("control", {}).get(key) is not None
             and math.isfinite(float(s["control"][key]))]
        return statistics.median(v) if v else _NAN

    return {
        "runs": float(len(runs)),
        "clean_runs": float(sum(bool(c) for c in clean)),
        "returned_pct": 100.0 * sum(r.get("successes", 0) for r in robots) / decided
        if decided else 0.0,
        "returned_pct_min": min(rates) if rates else 0.0,
        "period_err_us_p99": median("period_err_us_p99"),
        "overruns": median("overruns"),
        "watchdog_worst": max(_watchdog_worst(s)[0] for s in runs),
    }


def run() -> dict[str, float]:
    granted = _fifo_granted()
    refusable = shutil.which("setpriv") is not None
    figures: dict[str, float] = {}
    for config, privilege, busy in _cells():
        key = _key(config, privilege, busy)
        refuse = privilege == "refused" and granted  # without the privilege: as it is
        if (privilege == "granted" and not granted) or (refuse and not refusable):
            why = "SCHED_FIFO is refused here" if privilege == "granted" else "no setpriv"
            print(f"{key}: this machine cannot run it ({why})", file=sys.stderr, flush=True)
            figures.update({f"{key}_{k}": _NAN for k in _PER_CELL})
            continue
        runs = []
        for k in range(RUNS):
            s = _run(config, refuse, busy)
            print(_line(key, k, s), file=sys.stderr, flush=True)
            runs.append(s)
        cell = _cell_figures(runs)
        alone = figures.get(f"{_key(config, privilege, 0)}_returned_pct", _NAN)
        cell["points_vs_alone"] = cell["returned_pct"] - alone
        figures.update({f"{key}_{k}": cell[k] for k in _PER_CELL})
    return figures

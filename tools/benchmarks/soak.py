"""A 10-minute soak: the live system juggling for ``JUGGLE_BENCH_SOAK_SECONDS`` (default 600),
and what it leaks or loses.

Runs the real command ``juggle run config/sim.yaml --headless --duration SECONDS`` (a
temporary log directory; ``JUGGLE_BENCH_SOAK_CONFIG`` for another configuration) and samples
every process of the run (the supervisor and its children, from /proc) every 5 s: resident
memory (VmRSS). A process's start figure is its first sample at least ``START_S`` (30 s) after
the launch (after the planner's warm-up and the plan library's load, which are not leaks), its
end figure the last sample before the run ended. The processes are named from their status
records in the run's log (pid -> process). Records lost between a writer and the logger: in
every logged ring (frames, tracks, events, plans, decisions, control, throws, notes), the
sequence numbers missing from the log (from 1 to the last one logged). The run's end line
goes to stderr.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SECONDS = float(os.environ.get("JUGGLE_BENCH_SOAK_SECONDS", "600"))
CONFIG = os.environ.get("JUGGLE_BENCH_SOAK_CONFIG", "config/sim.yaml")
REPO = Path(__file__).resolve().parents[2]
SAMPLE_S, START_S = 5.0, 30.0

DESCRIPTION = {
    "rss_growth_mb_max": "the largest growth of one process's resident memory from its start "
                         "figure to its end figure [MB] (target <= 5)",
    "rss_growth_process": "which process that was (index into PROCESS_ORDER, see the table)",
    "records_lost": "records of the logged rings missing from the log (target 0)",
    "logger_dropped": "records the logger's readers report overwritten before they were read",
    "exit_status": "the run's exit status (0: stopped on --duration)",
    "duration_s": "the run's length in its summary [s]",
    "throws": "partner throws decided in the run",
    "success_rate": "throws returned (ground truth)",
    "samples": "memory samples taken",
}
PROCESS_ORDER = ("supervisor", "sim", "mocap", "tracking", "planning", "control", "logger")
for _p in PROCESS_ORDER:
    DESCRIPTION[f"rss_start_mb_{_p}"] = f"the {_p} process's resident memory at the start [MB]"
    DESCRIPTION[f"rss_end_mb_{_p}"] = f"the {_p} process's resident memory at the end [MB]"


def _children(root: int) -> list[int]:
    """``root`` and its descendants (from /proc/*/stat)."""
    parent: dict[int, int] = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                fields = (d / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            parent[int(d.name)] = int(fields[1])
    out, todo = [], [root]
    while todo:
        p = todo.pop()
        out.append(p)
        todo += [c for c, pp in parent.items() if pp == p]
    return out


def _rss_mb(pid: int) -> float | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        return None
    return None


def _names(run_dir: Path, root: int) -> dict[int, str]:
    """pid -> process name from the log's status records; the root is the supervisor."""
    from juggle.runtime.logfiles import load_run

    run = load_run(run_dir)
    names = {root: "supervisor"}
    for ch, recs in run.channels.items():
        if ch.startswith("status.") and len(recs):
            names[int(recs["pid"][-1])] = ch.split(".", 1)[1]
    return names


def _helper_name(pid: int) -> str:
    try:
        cmd = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        cmd = ""
    return "resource_tracker" if "resource_tracker" in cmd else f"pid{pid}"


def _records_lost(run_dir: Path) -> tuple[int, int]:
    """(sequence numbers missing from the logged rings, the logger's last 'dropped')."""
    from juggle.runtime.logfiles import load_run
    from juggle.runtime.records import LOGGED, STATS

    run = load_run(run_dir)
    lost = 0
    for name in LOGGED:
        recs = run.channels.get(name)
        if recs is not None and len(recs):
            lost += int(recs["seq"][-1]) - len(recs)
    st = run.channels.get("status.logger")
    dropped = 0
    if st is not None and len(st):
        dropped = int(st["stats"][-1][STATS["logger"].index("dropped")])
    return lost, dropped


def run() -> dict[str, float]:
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "juggle.cli.main", "run", str(REPO / CONFIG),
               "--headless", "--duration", str(SECONDS), "--set", f"logging.dir={tmp}"]
        t0 = time.monotonic()
        proc = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                text=True)
        first: dict[int, float] = {}
        last: dict[int, float] = {}
        helpers: dict[int, str] = {}
        samples = 0
        while proc.poll() is None:
            time.sleep(SAMPLE_S)
            now = time.monotonic() - t0
            for pid in _children(proc.pid):
                mb = _rss_mb(pid)
                if mb is None:
                    continue
                if now >= START_S and pid not in first:
                    first[pid] = mb
                    helpers[pid] = _helper_name(pid)
                last[pid] = mb
            samples += 1
        out = proc.stdout.read() if proc.stdout is not None else ""
        ends = [ln for ln in out.splitlines()
                if ln.startswith(("juggle run: stopped", "juggle run: fault", "juggle: error"))]
        print(f"soak: {ends[-1] if ends else out[-300:]}", file=sys.stderr, flush=True)
        run_dir = sorted(Path(tmp).iterdir())[-1]
        summary = json.loads((run_dir / "summary.json").read_text())
        names = _names(run_dir, proc.pid)
        figures: dict[str, float] = {}
        growth: dict[str, float] = {}
        for pid in first:  # helpers (multiprocessing's resource tracker) by their command
            name = names.get(pid) or helpers[pid]
            growth[name] = last[pid] - first[pid]
            figures[f"rss_start_mb_{name}"] = first[pid]
            figures[f"rss_end_mb_{name}"] = last[pid]
            print(f"soak: {name} {first[pid]:.1f} -> {last[pid]:.1f} MB", file=sys.stderr)
        worst = max(growth, key=lambda k: growth[k])
        robot = summary.get("robot", {})
        lost, dropped = _records_lost(run_dir)
        return figures | {
            "rss_growth_mb_max": growth[worst],
            "rss_growth_process": float(PROCESS_ORDER.index(worst)) if worst in PROCESS_ORDER
            else -1.0,
            "records_lost": float(lost),
            "logger_dropped": float(dropped),
            "exit_status": float(proc.returncode),
            "duration_s": float(summary.get("duration") or 0.0),
            "throws": float(robot.get("throws", 0)),
            "success_rate": float(robot.get("success_rate") or 0.0),
            "samples": float(samples),
        }

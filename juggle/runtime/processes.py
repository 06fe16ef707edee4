"""The processes of a live run: which run, in which order they start and stop, their
nominal cycles, the run directory and how a run ended (:mod:`juggle.runtime.supervisor` runs
them)."""

from __future__ import annotations

from dataclasses import dataclass, replace
from datetime import datetime
from pathlib import Path
from typing import Any

from juggle.config import Config
from juggle.runtime.priority import Grant, SchedulePlan, plan

START_ORDER = ("logger", "sim", "control", "mocap", "tracking", "planning", "foxglove")
SHUTDOWN_ORDER = ("foxglove", "mocap", "tracking", "planning", "control", "sim")  # logger last
# processes off the control path: their death, fault or stall during the run is noted and the
# run goes on without them (a fault before the start still stops the start)
VIEWERS = ("foxglove",)
LOCKED = ("control", "sim")  # the processes whose memory runtime.lock_memory locks


@dataclass(frozen=True)
class Outcome:
    """How a run ended: ``code`` (0 requested, 1 fault), the one-line ``message``, the
    process at fault (or None) and the run directory."""

    code: int
    message: str
    process: str | None
    run_dir: Path


def process_names(cfg: Config) -> tuple[str, ...]:
    """The processes of a run, in their start order: all of :data:`START_ORDER` in the
    simulated world; in the lab (``runtime.world: lab``) no sim process (the real WAM and
    Motive are the robot and the cameras); the foxglove process only with
    ``foxglove.enabled`` (``juggle run --foxglove``)."""
    return tuple(n for n in START_ORDER if (n != "sim" or cfg.runtime.world == "sim")
                 and (n != "foxglove" or cfg.foxglove.enabled))


def periods(cfg: Config) -> dict[str, float]:
    """Each process's nominal cycle [s] (the unit of ``runtime.watchdog_periods``), for the
    processes of :func:`process_names`."""
    every = {"sim": cfg.sim.timestep, "control": 1.0 / cfg.control.rate_hz,
             "mocap": 1.0 / cfg.mocap.rate_hz, "tracking": 1.0 / cfg.mocap.rate_hz,
             # planning beats per poll and per SQP iteration, but one iteration (an OSQP
             # solve) has taken over 1 s on this VM: its period counts as 50 ms
             "planning": 0.05, "logger": 0.02, "foxglove": 0.02}
    return {n: every[n] for n in process_names(cfg)}


def schedule(cfg: Config, names: tuple[str, ...], grant: Grant) -> SchedulePlan:
    """The scheduling plan of the processes ``names`` and the supervisor from the
    ``runtime.<process>_cpu / _priority / _nice`` settings and what the machine allows
    (:mod:`juggle.runtime.priority`)."""
    rt = cfg.runtime
    everyone = (*names, "supervisor")
    cpus = {p: (None if getattr(rt, f"{p}_cpu", -1) < 0 else getattr(rt, f"{p}_cpu"))
            for p in everyone}
    sched = plan(names, cpus, {p: getattr(rt, f"{p}_priority") for p in everyone},
                 {p: getattr(rt, f"{p}_nice") for p in everyone}, grant,
                 rt.pinned_without_fifo)
    if rt.robot == "can" and sched.placements["control"].fifo is None:
        warning = ("runtime.robot can without SCHED_FIFO for control: the WAM driver's 500 Hz "
                   "CAN round trips wait for the kernel's next tick whenever a busy process "
                   "shares their CPU; in SIL beside one busy loop 3 of 5 runs stopped safely "
                   "(BENCHMARKS.md, live_load); give the user an rtprio limit before driving "
                   "the real WAM")
        sched = replace(sched, warnings=(*sched.warnings, warning))
    return sched


def process_table(pids: dict[str, int], placements: Any,
                  lock_memory: bool) -> list[dict[str, Any]]:
    """The rows of ``processes.json`` as asked (``realtime``: what each got, filled in once
    they are ready): one per process of ``pids`` in its order (the supervisor's last)."""
    return [{"name": n, "pid": pid, "cpu": placements[n].cpu,
             "fifo_priority": placements[n].fifo, "nice": placements[n].nice,
             "lock_memory": lock_memory and n in LOCKED, "realtime": None}
            for n, pid in pids.items()]


def result_tail(summary: dict[str, Any], world: str) -> str:
    """The end of the final line: the ground truth's returned throws (simulated world), or
    the tracker's catches (the lab, which has no ground truth)."""
    if world == "sim":
        r = summary.get("robot", {})
        return f"; {r.get('successes', 0)}/{r.get('throws', 0)} throws returned"
    t = summary.get("tracked", {})
    return f"; {t.get('robot_catches', 0)}/{t.get('throws_to_robot', 0)} catches tracked"


def new_run_dir(base: str | Path) -> Path:
    """A fresh ``<base>/<YYYYmmdd-HHMMSS>`` (with a suffix if that exists)."""
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    root = Path(base)
    root.mkdir(parents=True, exist_ok=True)
    for k in range(100):
        d = root / (stamp if k == 0 else f"{stamp}-{k}")
        try:
            d.mkdir()
            return d
        except FileExistsError:
            continue
    raise FileExistsError(f"{root}: no free run directory for {stamp}")

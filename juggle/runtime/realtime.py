"""Real-time settings of a process: CPU pinning, SCHED_FIFO, niceness and locked memory, where
allowed.

Each is tried and, when the system refuses (no privileges, no such CPU, not Linux), reported as
a warning string instead: the run goes on without it (the log's ``processes.json`` says what
each process got).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os

MCL_CURRENT, MCL_FUTURE = 1, 2


def apply(cpu: int | None, priority: int | None, lock_memory: bool,
          nice: int | None = None) -> tuple[dict, list[str]]:
    """Pin to ``cpu``, switch to SCHED_FIFO at ``priority`` (None: keep the normal scheduler),
    set the niceness to ``nice`` (-20..19, None: keep it) and lock the memory. Returns what
    took effect (``nice``: the niceness afterwards, None if not asked) and the warnings."""
    got: dict = {"cpu": None, "fifo": None, "nice": None, "mlock": False}
    warnings: list[str] = []
    if cpu is not None:
        try:
            os.sched_setaffinity(0, {cpu})
            got["cpu"] = cpu
        except (OSError, AttributeError, ValueError, OverflowError) as exc:  # huge: Overflow
            warnings.append(f"cannot pin to CPU {cpu}: {exc}")
    if priority is not None:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
            got["fifo"] = priority
        except (OSError, AttributeError, ValueError, OverflowError) as exc:
            warnings.append(f"cannot use SCHED_FIFO {priority}: {exc}")
    if nice is not None:
        try:
            os.setpriority(os.PRIO_PROCESS, 0, nice)
            got["nice"] = os.getpriority(os.PRIO_PROCESS, 0)
        except (OSError, AttributeError, ValueError, OverflowError) as exc:
            warnings.append(f"cannot set niceness {nice}: {exc}")
    if lock_memory:
        try:
            libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
            if libc.mlockall(MCL_CURRENT | MCL_FUTURE) != 0:
                raise OSError(ctypes.get_errno(), os.strerror(ctypes.get_errno()))
            got["mlock"] = True
        except (OSError, AttributeError) as exc:
            warnings.append(f"cannot lock memory: {exc}")
    return got, warnings

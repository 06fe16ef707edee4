"""Real-time settings of a process: CPU pinning, SCHED_FIFO, niceness and locked memory, where
allowed, and what the machine allows (:func:`grant`).

Each is tried and, when the system refuses (no privileges, no such CPU, not Linux), reported as
a warning string instead: the run goes on without it (the log's ``processes.json`` says what
each process got). Which process asks for what is :mod:`juggle.runtime.priority`'s plan.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import os
import resource
from pathlib import Path

from juggle.runtime.priority import Grant

MCL_CURRENT, MCL_FUTURE = 1, 2
CAP_SYS_NICE = 23  # linux/capability.h


def grant(want_fifo: int = 99) -> Grant:
    """What this process may do: SCHED_FIFO up to which priority (tried at ``want_fifo``, then
    at ``RLIMIT_RTPRIO``, and undone), niceness down to which value, on which CPUs."""
    try:
        cpus = frozenset(os.sched_getaffinity(0))
    except (OSError, AttributeError):
        cpus = frozenset()
    fifo_max, why = 0, ""
    if want_fifo > 0 and _try_fifo(want_fifo):
        fifo_max = want_fifo
    else:
        rtprio = _soft_limit("RLIMIT_RTPRIO")
        if 0 < rtprio < want_fifo and _try_fifo(rtprio):
            fifo_max, why = rtprio, f"RLIMIT_RTPRIO {rtprio}"
        else:
            why = (f"no CAP_SYS_NICE and RLIMIT_RTPRIO {rtprio}" if not _has_sys_nice()
                   else "sched_setscheduler failed")
    nice_min = -20 if _has_sys_nice() else min(20 - _soft_limit("RLIMIT_NICE"),
                                               _current_nice())
    return Grant(fifo_max, max(-20, nice_min), cpus, why)


def leave_fifo() -> None:
    """Back to the normal scheduler (always permitted; a no-op where it already is)."""
    with contextlib.suppress(OSError, AttributeError):
        if os.sched_getscheduler(0) == os.SCHED_FIFO:
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))


def _try_fifo(priority: int) -> bool:
    try:
        policy, param = os.sched_getscheduler(0), os.sched_getparam(0)
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        os.sched_setscheduler(0, policy, param)
        return True
    except (OSError, AttributeError, ValueError, OverflowError):
        return False


def _soft_limit(name: str) -> int:
    try:
        soft = resource.getrlimit(getattr(resource, name))[0]
    except (OSError, AttributeError, ValueError):
        return 0
    return 99 if soft == resource.RLIM_INFINITY else int(soft)


def _has_sys_nice() -> bool:
    try:
        status = Path("/proc/self/status").read_text().splitlines()
        caps = next(ln for ln in status if ln.startswith("CapEff:"))
        return bool(int(caps.split()[1], 16) >> CAP_SYS_NICE & 1)
    except (OSError, StopIteration, ValueError, IndexError):
        return os.geteuid() == 0 if hasattr(os, "geteuid") else False


def _current_nice() -> int:
    try:
        return os.getpriority(os.PRIO_PROCESS, 0)
    except (OSError, AttributeError):
        return 0


def apply(cpu: int | None, priority: int | None, lock_memory: bool,
          nice: int | None = None) -> tuple[dict, list[str]]:
    """Pin to ``cpu``, switch to SCHED_FIFO at ``priority`` (None: keep the normal scheduler),
    set the niceness to ``nice`` (-20..19, None: keep it) if the process is under the normal
    scheduler (none asked, or SCHED_FIFO refused) and lock the memory. Returns what took
    effect (``nice``: the niceness afterwards, None if not set) and the warnings."""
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
    if nice is not None and got["fifo"] is None:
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

"""CPU pinning and SCHED_FIFO for the benchmark processes (best effort, never raising)."""

from __future__ import annotations

import os


def pin(cpu: int | None) -> bool:
    """Pin this process to ``cpu``; False if it is None or refused."""
    if cpu is None:
        return False
    try:
        os.sched_setaffinity(0, {cpu})
    except (OSError, AttributeError, ValueError):
        return False
    return True


def cpus() -> tuple[int | None, int | None]:
    """Two different CPUs of this process's affinity, or (None, None)."""
    try:
        cpus = sorted(os.sched_getaffinity(0))
    except AttributeError:
        return None, None
    return (cpus[0], cpus[1]) if len(cpus) >= 2 else (None, None)


def fifo(priority: int) -> int:
    """SCHED_FIFO at ``priority`` (0: none); the priority got, 0 if refused."""
    if priority <= 0:
        return 0
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (OSError, AttributeError):
        return 0
    return priority

"""Who gets the CPU first: the scheduling plan of a live run's processes.

The pipeline from the cameras to the arm is one real-time path: a starved tracker or planner
stops the arm as surely as a starved control loop (the supervisor's watchdogs see to that). So
every process of that path ranks above ordinary work on the machine, and within the path the
arm's loops rank first. Where SCHED_FIFO is permitted (root, CAP_SYS_NICE or an
``RLIMIT_RTPRIO`` from limits.conf), the tiers are SCHED_FIFO priorities
(``runtime.<process>_priority``, defaults, highest first):

=========== ==== ===============================================================
control       80 the 500 Hz loop of the arm (the WAM driver over CAN in SIL / lab)
sim           70 the simulated WAM and world, the SIL emulators (WAM on CAN, NatNet)
mocap         60 frames from the cameras (NatNet or the simulated cameras)
tracking      55 the tracker, per frame
supervisor    50 the watchdogs and the dashboard (this process, `juggle run`)
planning      40 the SQP solves (CPU-bound for tens of ms: below the short loops)
logger        20 drains the rings to disk (8 s of buffer behind it)
foxglove       0 the viewer: normal scheduler, off the control path
=========== ==== ===============================================================

Nothing at normal priority, however busy, delays any of them; a FIFO process still sleeps
between its cycles, so the machine keeps what the pipeline leaves. Where ``RLIMIT_RTPRIO``
allows less than the tiers ask, they are squeezed into what it allows, in the same order.

Where SCHED_FIFO is refused, every process runs under the normal scheduler at its
``runtime.<process>_nice``; niceness below 0 needs the same privilege (or ``RLIMIT_NICE``), so
the values are shifted up together until the lowest is allowed. Only the processes of
``runtime.pinned_without_fifo`` (the arm's loops) keep their CPU then: the kernel moves the
others to whichever CPU has time, where pinned beside a busy process a niced one starves. The
pipeline competes with other work as an equal, which the plan says at the start of the run
(:attr:`SchedulePlan.messages`). Measured on the 2-core VM: BENCHMARKS.md, live_load.

:func:`plan` is pure: what the machine allows comes in as a :class:`Grant`
(:func:`juggle.runtime.realtime.grant` reads it off the running process).
"""

from __future__ import annotations

from collections.abc import Collection, Iterable, Mapping
from dataclasses import dataclass

# every process that can get a placement, in rank order (the supervisor is `juggle run`)
RANKED = ("control", "sim", "mocap", "tracking", "supervisor", "planning", "logger",
          "foxglove")


@dataclass(frozen=True)
class Grant:
    """What the machine lets this user do: the highest SCHED_FIFO priority (0: none), the
    lowest niceness (-20 with the privilege, else ``20 - RLIMIT_NICE`` or the current one) and
    the CPUs the process may run on."""

    fifo_max: int
    nice_min: int
    cpus: frozenset[int]
    why: str = ""  # why FIFO is refused or capped, for the message


@dataclass(frozen=True)
class Placement:
    """Where one process runs: its CPU (None: any), its SCHED_FIFO priority (None: the normal
    scheduler) and its niceness under the normal scheduler (None: unchanged)."""

    cpu: int | None
    fifo: int | None
    nice: int | None


@dataclass(frozen=True)
class SchedulePlan:
    """The placement of every process of a run, and what to tell the user about it."""

    placements: Mapping[str, Placement]
    fifo: bool  # every process that asked for SCHED_FIFO has it (possibly squeezed)
    line: str  # the plan in one line ("scheduling: control FIFO 80 cpu 1, ...")
    warnings: tuple[str, ...]

    @property
    def messages(self) -> tuple[str, ...]:
        """The start-of-run lines: the plan, then each warning."""
        return (self.line, *(f"warning: {w}" for w in self.warnings))


def squeeze(asked: Mapping[str, int], fifo_max: int) -> dict[str, int]:
    """The FIFO priorities ``asked`` (> 0) fitted into ``1..fifo_max`` in the same order:
    unchanged when they fit, else the distinct levels counted down from ``fifo_max`` (equal
    levels stay equal; below 1 they share 1)."""
    if not asked or max(asked.values()) <= fifo_max:
        return dict(asked)
    levels = sorted(set(asked.values()), reverse=True)
    mapped = {lv: max(1, fifo_max - i) for i, lv in enumerate(levels)}
    return {p: mapped[v] for p, v in asked.items()}


def shift_nice(asked: Mapping[str, int], nice_min: int) -> tuple[dict[str, int], int]:
    """Niceness values ``asked`` shifted up together until the lowest is ``>= nice_min``
    (their differences kept, capped at 19), and the shift."""
    if not asked:
        return {}, 0
    up = max(0, nice_min - min(asked.values()))
    return {p: min(19, v + up) for p, v in asked.items()}, up


def plan(names: Iterable[str], cpus: Mapping[str, int | None],
         priorities: Mapping[str, int], nices: Mapping[str, int], grant: Grant,
         pinned_normal: Collection[str] = ("control", "sim")) -> SchedulePlan:
    """The placement of the processes ``names`` (and the supervisor) from their configured
    CPU (None: any), SCHED_FIFO priority (0: normal scheduler) and niceness, given what the
    machine allows (``grant``). Under the normal scheduler only the processes of
    ``pinned_normal`` keep their CPU: a niced process pinned beside a busy one gets almost
    none of it, unpinned the kernel moves it to a CPU with time to spare."""
    names = [n for n in RANKED if n in set(names) | {"supervisor"}]
    warnings: list[str] = []
    asked = {n: priorities.get(n, 0) for n in names if priorities.get(n, 0) > 0}
    fifo = squeeze(asked, grant.fifo_max) if grant.fifo_max > 0 else {}
    if asked and grant.fifo_max <= 0:
        warnings.append(_refused(grant))
    elif fifo != asked:
        warnings.append(f"SCHED_FIFO is limited to priority {grant.fifo_max} "
                        f"({grant.why or 'RLIMIT_RTPRIO'}): the tiers are squeezed into "
                        f"1..{grant.fifo_max} in the same order")
    # every process carries its niceness: a FIFO one falls back to it if refused at its start
    normal = {n: nices.get(n, 0) for n in names if n not in fifo}
    _, up = shift_nice(normal, grant.nice_min)
    if up:
        warnings.append(f"niceness below {grant.nice_min} is not permitted: the processes "
                        f"under the normal scheduler run {up} nicer than configured")
    placements = {}
    for n in names:
        cpu = cpus.get(n) if n in fifo or n in pinned_normal else None
        if cpu is not None and grant.cpus and cpu not in grant.cpus:
            warnings.append(f"{n}: CPU {cpu} is not available (this process may use "
                            f"{_cpu_list(grant.cpus)}): it runs on any")
            cpu = None
        placements[n] = Placement(cpu, fifo.get(n), min(19, nices.get(n, 0) + up))
    line = "scheduling: " + ", ".join(_describe(n, placements[n]) for n in names)
    return SchedulePlan(placements, bool(asked) and set(fifo) == set(asked), line,
                        tuple(warnings))


def _refused(grant: Grant) -> str:
    return (f"SCHED_FIFO is refused ({grant.why or 'no privilege'}): the whole pipeline runs "
            "under the normal scheduler, as an equal of any other busy process on this "
            "machine. Beside one such process a run holds; beside more, the tracker, the "
            "planner or the arm's loops can be starved and the watchdogs stop the arm. Grant "
            "SCHED_FIFO for a run that holds under load: run as root, or give the user an "
            "rtprio limit (limits.conf: '@realtime - rtprio 95', 'memlock unlimited')")


def _describe(name: str, p: Placement) -> str:
    how = f"FIFO {p.fifo}" if p.fifo is not None else f"nice {p.nice if p.nice is not None else 0}"
    return f"{name} {how}" + (f" cpu {p.cpu}" if p.cpu is not None else "")


def _cpu_list(cpus: Iterable[int]) -> str:
    return ",".join(str(c) for c in sorted(cpus))

"""Clocks of a live run: the shared run clock and the fixed-schedule loop clock.

All processes of a run share one time base: ``time.monotonic()`` (CLOCK_MONOTONIC, the same in
every process of the machine) minus the run's epoch ``t0``, which the supervisor publishes when
it starts the run. Every timestamp in the channels and logs is on this clock [s].
"""

from __future__ import annotations

import time

SPIN = 0.0003  # [s] sleep until this long before the deadline, then spin (measured here:
# the period error p99 falls from 0.1 ms with plain sleep to a few us)


class RunClock:
    """Seconds since the run's epoch ``t0`` (a ``time.monotonic()`` value)."""

    def __init__(self, t0: float) -> None:
        self.t0 = t0

    def now(self) -> float:
        return time.monotonic() - self.t0


class LoopClock:
    """A fixed schedule ``t_k = start + k period``: :meth:`wait` sleeps, then spins, until the
    next tick and returns its period error (how late it woke) [s].

    A tick that is already past when :meth:`wait` is called is an **overrun**: it is counted
    and skipped (the schedule moves to the next future tick), so the loop never bursts to catch
    up. ``spin`` [s] is the busy-wait before each deadline (0: sleep only).
    """

    def __init__(self, clock: RunClock, period: float, spin: float = SPIN) -> None:
        self.clock = clock
        self.period = period
        self.spin = spin
        self.next = clock.now() + period
        self.ticks = 0
        self.overruns = 0

    def wait(self) -> float:
        """Wait for the next tick; returns how late this call woke after it [s] (>= 0)."""
        now = self.clock.now()
        if now > self.next:  # missed: never burst, skip to the next future tick
            missed = int((now - self.next) // self.period) + 1
            self.overruns += missed
            self.next += missed * self.period
        deadline = self.next
        rest = deadline - now - self.spin
        if rest > 0:
            time.sleep(rest)
        while True:
            now = self.clock.now()
            if now >= deadline:
                break
        self.next = deadline + self.period
        self.ticks += 1
        return now - deadline

"""The run clock and the fixed-schedule loop clock, on a fake time base (no real sleeping).

The fake clock's time only moves when the loop clock sleeps (``time.sleep`` is replaced) or
reads it (each read costs ``READ`` seconds, as a spinning loop would), so every figure is exact
and the tests do not depend on the machine's load.
"""

import itertools

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from juggle.runtime import clock as clock_mod
from juggle.runtime.clock import SPIN, LoopClock, RunClock

READ = 1e-6  # [s] the cost of one clock read
PERIOD = 0.002  # [s] a 500 Hz loop


class FakeClock(RunClock):
    """A run clock whose time the test controls."""

    def __init__(self, t: float = 0.0) -> None:
        super().__init__(0.0)
        self.t = t
        self.reads = 0
        self.slept: list[float] = []

    def now(self) -> float:
        self.reads += 1
        self.t += READ
        return self.t

    def sleep(self, seconds: float) -> None:
        assert seconds > 0  # the loop clock never asks for a zero or negative sleep
        self.slept.append(seconds)
        self.t += seconds


@pytest.fixture
def fake(monkeypatch):
    c = FakeClock(100.0)
    monkeypatch.setattr(clock_mod.time, "sleep", c.sleep)
    return c


def test_run_clock_counts_from_the_epoch(monkeypatch):
    monkeypatch.setattr(clock_mod.time, "monotonic", lambda: 1234.5)
    assert RunClock(1000.0).now() == 1234.5 - 1000.0
    assert RunClock(1234.5).now() == 0.0


def test_run_clock_on_the_real_monotonic_clock_moves_forward():
    c = RunClock(clock_mod.time.monotonic())
    a = c.now()
    b = c.now()
    assert 0.0 <= a <= b


def test_the_first_tick_is_one_period_after_construction(fake):
    lc = LoopClock(fake, PERIOD, spin=0.0)
    assert lc.next == pytest.approx(100.0 + PERIOD, abs=1e-5)
    assert lc.ticks == lc.overruns == 0


def test_a_loop_on_time_follows_the_fixed_schedule(fake):
    lc = LoopClock(fake, PERIOD, spin=0.0)
    first = lc.next
    for k in range(50):
        fake.t += 0.0003  # the loop body's work, well within the period
        err = lc.wait()
        assert 0.0 <= err < 1e-5
        assert fake.t == pytest.approx(first + k * PERIOD, abs=1e-5)  # woke at its tick
    assert lc.ticks == 50 and lc.overruns == 0
    assert lc.next == pytest.approx(first + 50 * PERIOD)  # no drift from the wake-up errors


def test_spin_sleeps_until_shortly_before_the_deadline_then_reads_the_clock(fake):
    lc = LoopClock(fake, PERIOD, spin=SPIN)
    deadline = lc.next
    reads = fake.reads
    err = lc.wait()
    assert fake.slept == [pytest.approx(PERIOD - SPIN, abs=1e-5)]
    assert fake.reads - reads > 10  # spun on the clock for the last SPIN seconds
    assert fake.t >= deadline and 0.0 <= err <= 2 * READ


def test_within_the_spin_window_it_does_not_sleep(fake):
    lc = LoopClock(fake, PERIOD, spin=SPIN)
    fake.t = lc.next - SPIN / 2
    lc.wait()
    assert fake.slept == []
    assert lc.overruns == 0


def test_a_late_wake_up_is_the_period_error_and_does_not_move_the_schedule(fake, monkeypatch):
    lc = LoopClock(fake, PERIOD, spin=0.0)
    deadline = lc.next

    def oversleep(seconds):
        fake.t += seconds + 0.0005  # the OS wakes us 0.5 ms late

    monkeypatch.setattr(clock_mod.time, "sleep", oversleep)
    err = lc.wait()
    assert err == pytest.approx(0.0005, abs=1e-5)
    assert lc.next == pytest.approx(deadline + PERIOD)  # the schedule, not the wake-up
    assert lc.overruns == 0


def test_a_stall_of_five_periods_is_counted_and_skipped_never_burst(fake):
    lc = LoopClock(fake, PERIOD, spin=0.0)
    for _ in range(10):
        lc.wait()
    assert lc.overruns == 0
    before = lc.overruns
    fake.t += 5.5 * PERIOD  # the loop body stalls for five and a half periods
    lc.wait()
    assert lc.overruns - before == 5  # the five ticks that went by are counted ...
    assert lc.next > fake.t  # ... and skipped: the next deadline is in the future
    # no burst: each following wait takes a whole period again
    wakes = []
    for _ in range(5):
        lc.wait()
        wakes.append(fake.t)
    gaps = [b - a for a, b in itertools.pairwise(wakes)]
    assert all(g == pytest.approx(PERIOD, abs=1e-5) for g in gaps)
    assert lc.overruns - before == 5
    assert lc.ticks == 16  # skipped ticks are not ticks


def test_a_wait_called_just_after_its_tick_waits_for_the_next(fake):
    lc = LoopClock(fake, PERIOD, spin=0.0)
    tick = lc.next
    fake.t = tick + 0.1 * PERIOD
    lc.wait()
    assert lc.overruns == 1
    assert fake.t == pytest.approx(tick + PERIOD, abs=1e-5)
    assert lc.next == pytest.approx(tick + 2 * PERIOD)


@settings(max_examples=40, deadline=None)
@given(st.floats(0.0, 40.0), st.sampled_from([0.0, SPIN]))
def test_any_stall_skips_exactly_the_ticks_in_the_past(stall_periods, spin):
    c = FakeClock(10.0)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(clock_mod.time, "sleep", c.sleep)
        lc = LoopClock(c, PERIOD, spin=spin)
        lc.wait()
        schedule = lc.next
        c.t += stall_periods * PERIOD
        now = c.t + READ  # what the next read of the clock will see
        past = 0 if now <= schedule else int((now - schedule) // PERIOD) + 1
        err = lc.wait()
        assert lc.overruns == past
        assert lc.ticks == 2
        assert c.t >= schedule + past * PERIOD - 1e-9  # woke at the first future tick ...
        assert err >= 0.0 and err < PERIOD  # ... and on time for it
        assert lc.next > c.t  # the next deadline is ahead: never a burst

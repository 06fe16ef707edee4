"""The safe-stop state machine: damp until still (or timeout), hold, idle until reset."""

import numpy as np

from juggle.control.stop import Stage, StopSequence

DT = 0.002


def _seq():
    return StopSequence(still_speed=0.05, still_time=0.1, stop_timeout=2.0, hold_time=0.5)


def _run(seq, t0, t1, speed):
    """Update every tick over [t0, t1); the stages seen, in order, with their first times."""
    seen = []
    for t in np.arange(t0, t1, DT):
        stage = seq.update(float(t), speed)
        if not seen or seen[-1][0] != stage:
            seen.append((stage, float(t)))
    return seen


def test_running_sequence_does_nothing_until_started():
    seq = _seq()
    assert seq.update(0.0, 0.0) is Stage.RUN and not seq.stopping
    assert seq.start("why") and seq.stopping and seq.reason == "why"
    assert not seq.start("again") and seq.reason == "why"  # the first reason stands


def test_still_arm_damps_for_still_time_then_holds_then_idles():
    seq = _seq()
    seq.start("test")
    seen = _run(seq, 1.0, 3.0, 0.01)
    assert [s for s, _ in seen] == [Stage.DAMP, Stage.HOLD, Stage.IDLE]
    assert abs(seen[1][1] - 1.1) < 1.5 * DT  # still for 0.1 s from the first tick
    assert abs(seen[2][1] - 1.6) < 1.5 * DT  # then 0.5 s of hold
    assert not seq.timed_out


def test_moving_or_unknown_speed_never_counts_as_still():
    seq = _seq()
    seq.start("test")
    for k in range(200):  # 0.4 s, alternating still and not, or no fresh state
        speed = (0.01, 0.2, None)[k % 3]
        assert seq.update(k * DT, speed) is Stage.DAMP


def test_timeout_ends_the_damping():
    seq = _seq()
    seq.start("test")
    seen = _run(seq, 0.0, 2.7, 1.0)
    assert [s for s, _ in seen] == [Stage.DAMP, Stage.HOLD, Stage.IDLE]
    assert abs(seen[1][1] - 2.0) < 1.5 * DT and seq.timed_out


def test_idle_until_reset():
    seq = _seq()
    seq.start("test")
    _run(seq, 0.0, 1.0, 0.0)
    assert seq.stage is Stage.IDLE
    assert seq.update(100.0, 0.0) is Stage.IDLE and not seq.start("another")
    seq.reset()
    assert seq.stage is Stage.RUN and seq.reason == "" and not seq.stopping


def test_zero_times_pass_straight_through():
    seq = StopSequence(still_speed=0.05, still_time=0.0, stop_timeout=2.0, hold_time=0.0)
    seq.start("test")
    assert seq.update(0.0, 0.0) is Stage.IDLE


def test_abort_goes_to_idle():
    seq = _seq()
    seq.start("first")
    seq.abort("broken")
    assert seq.stage is Stage.IDLE and seq.reason == "first"
    seq.reset()
    seq.abort("broken")
    assert seq.stage is Stage.IDLE and seq.reason == "broken"

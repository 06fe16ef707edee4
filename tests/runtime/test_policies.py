"""The decision rules of the live processes: windows, stall detection, planner silence,
invalid mocap runs and the live plan's start offset."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from juggle.runtime.policies import (
    LARGE_REPLAN_KIND,
    NEW_CATCH,
    RETHROW_KIND,
    SMALL_REPLAN_KIND,
    Heartbeats,
    InvalidRun,
    LatencyEstimate,
    PlannerSilence,
    Stall,
    StartOffsets,
    Window,
)

# -- Window ----------------------------------------------------------------------------------


def test_window_empty_is_nan():
    w = Window(10)
    assert math.isnan(w.percentile(50)) and math.isnan(w.max())
    assert w.count == 0


def test_window_percentiles_of_its_values():
    w = Window(100)
    for v in range(1, 101):
        w.add(float(v))
    assert w.percentile(0) == 1.0 and w.percentile(100) == 100.0
    assert w.percentile(50) == pytest.approx(50.5)
    assert w.max() == 100.0
    assert w.count == 100


def test_window_keeps_the_last_size_values_and_counts_all():
    w = Window(3)
    for v in (100.0, 1.0, 2.0, 3.0):
        w.add(v)
    assert w.max() == 3.0  # the 100 has left the window
    assert w.percentile(0) == 1.0
    assert w.count == 4  # every value ever added


@settings(max_examples=30, deadline=None)
@given(st.lists(st.floats(-1e6, 1e6), min_size=1, max_size=50), st.integers(1, 20))
def test_window_matches_numpy_on_its_tail(values, size):
    w = Window(size)
    for v in values:
        w.add(v)
    tail = np.array(values[-size:])
    assert w.percentile(90) == pytest.approx(float(np.percentile(tail, 90)))
    assert w.max() == tail.max()


# -- Heartbeats ------------------------------------------------------------------------------


def test_heartbeat_limits_are_periods_with_a_floor():
    hb = Heartbeats({"control": 0.002, "planning": 0.05}, count=10, floor=0.1)
    assert hb.limits == {"control": pytest.approx(0.1), "planning": pytest.approx(0.5)}


def test_a_changing_heartbeat_never_stalls():
    hb = Heartbeats({"sim": 0.01}, count=5, floor=0.0)
    for k in range(100):
        assert hb.observe("sim", k, k * 1.0) is None  # 1 s apart, but a new seq every time


def test_an_unchanged_heartbeat_stalls_after_its_limit():
    hb = Heartbeats({"sim": 0.125}, count=4, floor=0.0)  # limit 0.5 s (exact in binary)
    assert hb.observe("sim", 7, 10.0) is None  # first sight
    assert hb.observe("sim", 7, 10.25) is None  # silent, within the limit
    assert hb.observe("sim", 7, 10.5) is None  # exactly the limit is not yet a stall
    stall = hb.observe("sim", 7, 10.75)
    assert stall == Stall("sim", 0.75, 0.5)
    assert hb.silence("sim", 11.0) == 1.0
    assert hb.observe("sim", 8, 11.25) is None  # beats again: the silence restarts
    assert hb.silence("sim", 11.25) == 0.0
    assert hb.observe("sim", 8, 11.5) is None


def test_silence_of_an_unseen_process_is_zero():
    hb = Heartbeats({"sim": 0.01}, count=5, floor=1.0)
    assert hb.silence("sim", 123.0) == 0.0


def test_processes_are_watched_separately():
    hb = Heartbeats({"a": 0.1, "b": 0.1}, count=2, floor=0.0)
    hb.observe("a", 1, 0.0)
    hb.observe("b", 1, 0.0)
    assert hb.observe("b", 2, 1.0) is None
    stall = hb.observe("a", 1, 1.0)
    assert stall is not None and stall.process == "a"


# -- PlannerSilence --------------------------------------------------------------------------


def test_planner_silence_runs_holds_then_stops():
    ps = PlannerSilence(hold_after=0.2, stop_after=1.0)
    assert ps.update(0, 0.0) == ps.RUN
    assert ps.update(1, 0.1) == ps.RUN
    assert ps.update(1, 0.25) == ps.RUN  # silent 0.15 s
    assert ps.update(1, 0.35) == ps.HOLD  # silent 0.25 s
    assert ps.silent_for(0.35) == pytest.approx(0.25)
    assert ps.update(1, 1.2) == ps.STOP  # silent 1.1 s
    assert ps.stopped


def test_a_beat_ends_a_hold():
    ps = PlannerSilence(hold_after=0.2, stop_after=1.0)
    ps.update(0, 0.0)
    assert ps.update(0, 0.5) == ps.HOLD
    assert ps.update(1, 0.6) == ps.RUN
    assert ps.silent_for(0.6) == 0.0


def test_a_stop_is_final_even_if_the_planner_beats_again():
    ps = PlannerSilence(hold_after=0.1, stop_after=0.3)
    ps.update(0, 0.0)
    assert ps.update(0, 0.5) == ps.STOP
    for k in range(1, 5):
        assert ps.update(k, 0.5 + 0.01 * k) == ps.STOP


def test_stop_after_is_at_least_hold_after():
    ps = PlannerSilence(hold_after=0.5, stop_after=0.1)
    assert ps.stop_after == 0.5
    ps.update(0, 0.0)
    assert ps.update(0, 0.3) == ps.RUN  # not stopped before even holding
    assert ps.update(0, 0.6) == ps.STOP


def test_planner_silence_before_any_update():
    ps = PlannerSilence(0.1, 0.2)
    assert ps.silent_for(5.0) == 0.0
    assert ps.update(-1, 5.0) == ps.RUN  # the first beat seen starts the clock, whatever it is
    assert ps.update(-1, 5.15) == ps.HOLD


# -- InvalidRun ------------------------------------------------------------------------------

GOOD = np.zeros((3, 3))
BAD = np.array([[0.0, 0.0, 0.0], [np.nan, 0.0, 0.0]])


def test_invalid_run_faults_at_the_limit_in_a_row():
    r = InvalidRun(3)
    assert not r.update(BAD)
    assert not r.update(BAD)
    assert r.update(BAD)
    assert r.run == 3 and r.total == 3
    assert r.update(BAD)  # stays a fault while it goes on


def test_a_good_frame_resets_the_run_not_the_total():
    r = InvalidRun(3)
    r.update(BAD)
    r.update(BAD)
    assert not r.update(GOOD)
    assert r.run == 0 and r.total == 2
    assert not r.update(BAD) and not r.update(BAD)


def test_infinite_markers_are_invalid_and_an_empty_frame_is_not():
    r = InvalidRun(1)
    assert r.update(np.array([[np.inf, 0.0, 0.0]]))
    assert not r.update(np.zeros((0, 3)))  # no markers seen: nothing invalid
    assert r.run == 0


# -- LatencyEstimate -------------------------------------------------------------------------


def test_latency_is_the_floor_before_any_solve():
    est = LatencyEstimate(floor=0.01, ceiling=0.1)
    assert est.value == 0.01


def test_latency_is_the_quantile_times_the_margin():
    est = LatencyEstimate(floor=0.0, ceiling=1.0, size=10, quantile=90.0, margin=1.2)
    for s in np.linspace(0.01, 0.1, 10):
        est.add(float(s))
    expected = float(np.percentile(np.linspace(0.01, 0.1, 10), 90)) * 1.2
    assert est.value == pytest.approx(expected)


def test_latency_is_clamped():
    est = LatencyEstimate(floor=0.02, ceiling=0.05)
    est.add(0.001)
    assert est.value == 0.02
    est = LatencyEstimate(floor=0.02, ceiling=0.05)
    est.add(1.0)
    assert est.value == 0.05
    est = LatencyEstimate(floor=0.02, ceiling=0.01)  # a ceiling below the floor is the floor
    est.add(1.0)
    assert est.value == 0.02


def test_latency_ignores_bad_solve_times():
    est = LatencyEstimate(floor=0.01, ceiling=1.0, margin=1.0)
    for bad in (math.nan, math.inf, -0.5):
        est.add(bad)
    assert est.value == 0.01  # still no solve
    est.add(0.3)
    assert est.value == pytest.approx(0.3)


def test_latency_forgets_old_solves():
    est = LatencyEstimate(floor=0.0, ceiling=10.0, size=3, margin=1.0)
    est.add(5.0)
    for _ in range(3):
        est.add(0.1)
    assert est.value == pytest.approx(0.1)


# -- StartOffsets ----------------------------------------------------------------------------


def test_calls_are_sorted_into_new_catches_small_and_large_replans():
    catch = np.array([0.5, 0.0, 1.0])
    assert StartOffsets.kind(False) == NEW_CATCH
    assert StartOffsets.kind(True, catch + [0.002, 0, 0], 1.002, catch, 1.0) == \
        SMALL_REPLAN_KIND
    assert StartOffsets.kind(True, catch + [0.02, 0, 0], 1.0, catch, 1.0) == LARGE_REPLAN_KIND
    assert StartOffsets.kind(True, catch, 1.01, catch, 1.0) == LARGE_REPLAN_KIND  # 10 ms later
    assert StartOffsets.kind(True) == LARGE_REPLAN_KIND  # nothing to compare with
    assert StartOffsets.kind(False, rethrow=True) == RETHROW_KIND  # a call in the carry


def test_each_kind_has_its_own_offset():
    off = StartOffsets(floor=0.01, ceiling=1.0, size=5, quantile=100.0, margin=1.5)
    assert off.value(NEW_CATCH) == 0.01  # the floor before any solve
    off.add(NEW_CATCH, 0.1)
    off.add(SMALL_REPLAN_KIND, 0.008)
    off.add(SMALL_REPLAN_KIND, 0.012)
    assert off.value(NEW_CATCH) == pytest.approx(0.15)
    assert off.value(SMALL_REPLAN_KIND) == pytest.approx(0.018)  # the slowest, times 1.5
    # a large replan before its first solve: a new catch's offset; then its own, never less
    # than a small replan's
    assert off.value(LARGE_REPLAN_KIND) == pytest.approx(0.15)
    off.add(LARGE_REPLAN_KIND, 0.004)
    assert off.value(LARGE_REPLAN_KIND) == pytest.approx(0.018)
    off.add(LARGE_REPLAN_KIND, 0.03)
    assert off.value(LARGE_REPLAN_KIND) == pytest.approx(0.045)
    # a re-throw before its first solve: a large replan's; then its own
    assert off.value(RETHROW_KIND) == pytest.approx(0.045)
    off.add(RETHROW_KIND, 0.02)
    assert off.value(RETHROW_KIND) == pytest.approx(0.03)


def test_the_report_keeps_the_longest_silence_below_and_above_the_limit():
    hb = Heartbeats({"sim": 0.125, "logger": 0.02}, count=4, floor=0.1)  # 0.5 s and 0.1 s
    hb.observe("sim", 1, 0.0)
    hb.observe("sim", 1, 0.25)  # silent 0.25 s
    hb.observe("sim", 2, 0.3)  # beats: the longest stays
    hb.observe("sim", 2, 0.4)  # silent 0.1 s
    assert hb.report() == {"sim": {"longest_silence_s": 0.25, "limit_s": 0.5},
                           "logger": {"longest_silence_s": 0.0, "limit_s": 0.1}}
    assert hb.observe("sim", 2, 1.0) is not None  # a stall is the longest silence too
    assert hb.report()["sim"]["longest_silence_s"] == 0.7

"""The replay's comparisons of one record each: deviations, a planner call's input and its
collision avoidance."""

import math

import numpy as np

from juggle.planning.online import Decision, Prediction
from juggle.runtime.records import DECISION
from juggle.runtime.replay_compare import compare_input, compare_slack, deviation


def test_deviation_treats_unused_fields_as_equal_and_a_missing_value_as_far():
    assert deviation([1.0, 2.0], [1.0, 2.5]) == 0.5
    assert deviation([np.nan, 1.0], [np.nan, 1.0]) == 0.0  # both unused
    assert deviation([np.nan], [0.0]) == math.inf
    assert deviation([1.0], [1.0, 2.0]) == math.inf  # another shape
    assert deviation([np.inf], [np.inf]) == 0.0
    assert deviation([], []) == 0.0


def _decision_record(slack=math.nan, moved=False, ball=1, t=0.7, point=(0.5, 0.1, 1.0),
                     funnel=math.nan):
    rec = np.zeros(1, dtype=DECISION)[0]
    rec["slack"], rec["moved"], rec["funnel_slack"] = slack, moved, funnel
    rec["ball"], rec["pred_t"], rec["pred_point"] = ball, t, point
    return rec


def test_the_avoidance_of_a_call_is_compared_with_nan_as_none():
    same = Decision(None, "idle", "x", slack=0.012, moved=True)
    assert compare_slack(_decision_record(0.012, True), same, 1e-9) == ""
    assert compare_slack(_decision_record(), Decision(None, "idle", "x"), 1e-9) == ""
    moved = compare_slack(_decision_record(0.012, False), same, 1e-9)
    assert moved.startswith("avoidance: recorded slack 0.012 m, moved False")
    off = compare_slack(_decision_record(0.012, True), Decision(None, "idle", "x"), 1e-9)
    assert "replayed nan m" in off
    # a log of before collision avoidance: nothing to compare
    old = np.zeros(1, dtype=[("ball", np.int32)])[0]
    assert compare_slack(old, same, 1e-9) == ""
    # the funnel's clearance, where the log has it
    funnel = Decision(None, "idle", "x", slack=0.012, moved=True, funnel_slack=-0.05)
    assert compare_slack(_decision_record(0.012, True, funnel=-0.05), funnel, 1e-9) == ""
    assert compare_slack(_decision_record(0.012, True, funnel=0.3), funnel, 1e-9) == (
        "avoidance: recorded funnel slack 0.3 m; replayed -0.05 m")
    before = np.zeros(1, dtype=[("slack", np.float64), ("moved", np.bool_)])[0]
    before["slack"], before["moved"] = 0.012, True
    assert compare_slack(before, funnel, 1e-9) == ""  # a log of before the funnel's


def test_a_calls_input_is_the_same_ball_and_touchdown():
    rec = _decision_record()
    p = Prediction(1, 0.7, np.array([0.5, 0.1, 1.0]))
    assert compare_input(rec, p, 1e-9) == ""
    assert "replayed ball 2" in compare_input(rec, Prediction(2, 0.7, p.point), 1e-9)
    assert "moved by" in compare_input(rec, Prediction(1, 0.71, p.point), 1e-9)
    assert compare_input(_decision_record(ball=-1), None, 1e-9) == ""
    assert "replayed none" in compare_input(rec, None, 1e-9)

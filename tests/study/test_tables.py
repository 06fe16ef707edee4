"""Tables I and II from throws: success with the participants' range, streaks, periods within
attempts, touchdown variability, heights averaged over participants and pooled."""

import math

import numpy as np
import pytest

from juggle.study.tables import Throw, session_throws, table1, table2


def throws(ts, ok, td=None, apex=None):
    td = td if td is not None else [(0.4, 0.0)] * len(ts)
    apex = apex if apex is not None else [2.0] * len(ts)
    return [Throw(t, t + 0.5 if not good else t + 2.0, good, d, a)
            for t, good, d, a in zip(ts, ok, td, apex, strict=True)]


def test_table1_pools_success_and_gives_the_participants_range():
    a = session_throws(1, 1, throws([0, 5, 10, 15], [True, True, True, False]), discard=1)
    b = session_throws(2, 1, throws([0, 5, 10], [False, True, True]), discard=0)
    t = table1([a, b])[1]
    assert t["throws"] == 3 + 3 and t["attempts"] == 6  # one ball: one throw per attempt
    assert t["success"] == pytest.approx(100 * 4 / 6)
    assert (t["success_min"], t["success_max"]) == pytest.approx((100 * 2 / 3, 100 * 2 / 3))
    assert (t["max_streak"], t["max_streak_min"], t["max_streak_max"]) == (2, 2, 2)
    assert t["participants"] == 2


def test_table2_periods_are_within_attempts_and_rows_average_or_pool():
    # participant 1: throws every 1.2 s, a drop at t=2.4 ends the attempt; the next begins at 10
    p1 = throws([0, 1.2, 2.4, 10, 11.2], [True, True, False, True, True],
                td=[(0.3, 0.0), (0.5, 0.0), (0.4, 0.1), (0.4, -0.1), (0.4, 0.0)],
                apex=[2.0, 2.2, 2.1, 1.9, 2.0])
    p2 = throws([0, 1.0, 2.0], [True, True, True], apex=[2.5, 2.5, 2.5])
    s1, s2 = session_throws(1, 3, p1, 0), session_throws(2, 3, p2, 0)
    assert len(s1.attempts) == 2  # the drop ended the first
    t = table2([s1, s2])[3]
    av, po = t["averaged"], t["pooled"]
    assert av["period_mean"] == pytest.approx((1.2 + 1.0) / 2)  # 2.4 -> 10 is not a period
    assert av["period_std"] == pytest.approx(np.std([1.2, 1.0], ddof=1))
    assert po["period_mean"] == pytest.approx(np.mean([1.2, 1.2, 1.2, 1.0, 1.0]))
    assert av["apex_mean"] == pytest.approx((2.04 + 2.5) / 2)
    assert po["apex_mean"] == pytest.approx(np.mean([2.0, 2.2, 2.1, 1.9, 2.0, 2.5, 2.5, 2.5]))
    pts = np.array([(0.3, 0.0), (0.5, 0.0), (0.4, 0.1), (0.4, -0.1), (0.4, 0.0)])
    rms1 = np.sqrt(((pts - pts.mean(axis=0)) ** 2).sum(axis=1).mean())
    assert av["td_variability"] == pytest.approx((rms1 + 0.0) / 2)  # participant 2: one spot


def test_one_ball_has_no_period_and_unknown_touchdowns_are_left_out():
    s = session_throws(1, 1, throws([0, 4, 8], [True, True, True],
                                    td=[(0.3, 0.0), (math.nan, math.nan), (0.5, 0.0)]), 0)
    row = table2([s])[1]["pooled"]
    assert math.isnan(row["period_mean"])
    assert row["td_variability"] == pytest.approx(0.1)


def test_in_workspace_is_the_share_of_touchdowns_in_the_polygon():
    square = np.array([[0.0, -0.5], [1.0, -0.5], [1.0, 0.5], [0.0, 0.5]])
    td = [(0.5, 0.0), (1.5, 0.0), (0.2, 0.4), (math.nan, math.nan)]  # the unknown left out
    s = session_throws(1, 1, throws([0, 5, 10, 15], [True, False, True, False], td), discard=0)
    assert table1([s], square)[1]["in_workspace"] == pytest.approx(100 * 2 / 3)
    assert math.isnan(table1([s])[1]["in_workspace"])  # no workspace given

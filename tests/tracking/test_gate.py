"""The plausibility gate before the tracker: the volume, the reach between frames, new markers
one frame late, non-finite rows passed on."""

import numpy as np
import pytest

from juggle.config import load_config
from juggle.tracking.gate import MarkerGate

DT = 0.01  # [s] 100 Hz


def gate(**kw):
    return MarkerGate((-5, -5, -1), (5, 5, 5), max_speed=kw.pop("max_speed", 15.0), **kw)


def test_coordinates_outside_the_volume_never_pass():
    g = gate()
    crazy = np.array([[1e30, 0, 1], [-4.6e7, 0, 1], [0, 0, -2.9e38], [0.5, 0.2, 1.0]])
    np.testing.assert_array_equal(g.filter(0.0, crazy), [[0.5, 0.2, 1.0]])
    c = g.counts
    assert (c.outside, c.jump, c.markers, c.implausible) == (3, 0, 4, 3)


def test_a_jump_no_ball_makes_is_held_back_once():
    g = gate()
    ball = np.array([0.0, 0.0, 1.0])
    g.filter(0.0, ball[None])
    # 5 m/s: 5 cm a frame passes; a marker 2 m away (200 m/s) does not, until it persists
    got = g.filter(DT, np.array([ball + [0.05, 0, 0], [2.0, 0, 1.0]]))
    np.testing.assert_allclose(got, [ball + [0.05, 0, 0]])
    got = g.filter(2 * DT, np.array([ball + [0.10, 0, 0], [2.0, 0.01, 1.0]]))
    assert len(got) == 2  # its second frame: reachable from its first
    assert g.counts.jump == 1


def test_a_one_frame_ghost_never_passes_and_a_lost_ball_comes_back():
    g = gate()
    ball = np.array([[0.0, 0.0, 1.0]])
    for k in range(5):
        g.filter(k * DT, ball)
    assert len(g.filter(5 * DT, np.vstack([ball, [[3.0, 3.0, 3.0]]]))) == 1  # the ghost
    assert len(g.filter(6 * DT, np.zeros((0, 3)))) == 0  # everything occluded
    assert len(g.filter(7 * DT, ball + [0.2, 0, 0])) == 1  # 20 cm in 20 ms: reachable
    assert g.counts.jump == 1


def test_after_an_outage_every_marker_in_the_volume_passes():
    g = gate()
    g.filter(0.0, np.array([[0.0, 0.0, 1.0]]))
    got = g.filter(1.0, np.array([[3.0, 3.0, 3.0]]))  # a second later: nothing to compare
    assert len(got) == 1 and g.counts.jump == 0


def test_non_finite_rows_are_passed_on_in_order_and_bad_times_only_checked_for_volume():
    g = gate()
    m = np.array([[np.nan, 0, 0], [0.0, 0.0, 1.0], [1e30, 0, 0], [np.inf, 1, 1]])
    got = g.filter(0.0, m)
    assert got.shape == (3, 3) and np.isnan(got[0, 0]) and np.isinf(got[2, 0])
    got = g.filter(np.nan, np.array([[4.0, 4.0, 4.0]]))  # no time: no reach test
    assert len(got) == 1
    assert g.filter(-1.0, np.array([[4.0, 4.0, 4.0]])).shape == (1, 3)  # back in time
    c = g.counts
    assert (c.nonfinite, c.outside, c.bad_frames, c.jump) == (2, 1, 2, 0)


@pytest.mark.parametrize("speed, passes", [(4.0, True), (6.0, False)])
def test_the_reach_is_max_speed_times_dt_plus_margin(speed, passes):
    g = gate(max_speed=5.0, margin=0.0)
    g.filter(0.0, np.array([[0.0, 0.0, 1.0]]))
    got = g.filter(DT, np.array([[speed * DT, 0.0, 1.0]]))
    assert (len(got) == 1) == passes


def test_from_config():
    cfg = load_config(overrides=("tracking.max_speed=7", "tracking.gate_margin=0"))
    g = MarkerGate.from_config(cfg)
    assert (g.max_speed, g.margin) == (7.0, 0.0)

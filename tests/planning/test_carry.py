"""Adaptive carry: the next ball's touchdown from the tracker's states, and the carry it leaves."""

import math

import numpy as np
import pytest

from juggle.planning.carry import CARRY_STEP, beat_cycle, choose_carry, next_touchdown
from juggle.tracking.selection import Workspace

SQUARE = Workspace(np.array([[0.0, -1.0], [1.0, -1.0], [1.0, 1.0], [0.0, 1.0]]))


def _crossing(p, v):
    """The time from now until one ball at ``p`` moving at ``v`` comes down through z = 1 m
    inside the square, or None."""
    t = next_touchdown([(7, np.array(p, float), np.array(v, float))], None, 0.0, 1.0, SQUARE)
    return t


def test_plane_crossing_is_the_falling_root():
    # from 1.5 m rising at 2 m/s to the plane at 1.0 m: z(t) = 0.5 + 2 t - 4.905 t^2 = 0
    t = _crossing([0.5, 0.0, 1.5], [0.0, 0.0, 2.0])
    assert t == pytest.approx((2.0 + math.sqrt(4.0 + 2 * 9.81 * 0.5)) / 9.81)
    assert _crossing([0.5, 0.0, 0.5], [0.0, 0.0, 1.0]) is None
    assert _crossing([0.5, 0.0, 0.9], [0.0, 0.0, 0.0]) is None
    assert _crossing([0.5, 0.0, np.nan], [0.0, 0.0, 0.0]) is None


def test_next_touchdown_skips_the_selected_ball_and_those_landing_outside():
    drop = np.array([0.5, 0.0, 1.0 + 0.5 * 9.81 * 0.3**2])  # falls for 0.3 s from rest
    balls = [(1, drop, np.zeros(3)),  # the selected one
             (2, drop + [0, 0, 1.0], np.zeros(3)),  # later
             (3, drop, np.array([5.0, 0.0, 0.0]))]  # lands at x = 2: outside
    t = next_touchdown(balls, 1, 10.0, 1.0, SQUARE)
    assert t == pytest.approx(10.0 + math.sqrt(2 * (drop[2] + 1.0 - 1.0) / 9.81))
    assert next_touchdown(balls[:1], 1, 10.0, 1.0, SQUARE) is None
    assert next_touchdown([], None, 0.0, 1.0, SQUARE) is None


def test_choose_carry_leaves_the_next_ball_its_approach():
    full, lo, ft, ap = 0.4, 0.2, 0.25, 0.35
    assert choose_carry(5.0, None, full, lo, ft, ap) == full  # no next ball seen
    assert choose_carry(5.0, 7.0, full, lo, ft, ap) == full  # far behind
    assert choose_carry(5.0, 5.9, full, None, ft, ap) == full  # adaptive carry off
    # room 5.92 - 5.0 - 0.25 - 0.35 = 0.32 -> 0.30 (down to the step)
    c = choose_carry(5.0, 5.92, full, lo, ft, ap)
    assert c == pytest.approx(0.30) and c / CARRY_STEP == pytest.approx(round(c / CARRY_STEP))
    assert choose_carry(5.0, 5.5, full, lo, ft, ap) == lo  # never below carry_min
    assert choose_carry(5.0, 6.0, full, lo, ft, ap) == full  # room exactly the full carry


def test_the_beat_cycle_shrinks_carry_and_follow_through_to_fit_the_period():
    full, ft, ap, floor, cone = 0.4, 0.25, 0.35, 0.2, 0.1
    assert beat_cycle(None, full, ft, ap, floor, cone) == (full, ft)  # no beat known
    assert beat_cycle(1.22, full, ft, ap, floor, cone) == (full, ft)  # 3 balls: it fits
    assert beat_cycle(1.0, full, ft, ap, floor, cone) == (full, ft)  # exactly
    # the 5-ball rate, 0.732 s: (0.732 - 0.35) / 0.65 of each, down to 10 ms
    carry, follow = beat_cycle(0.732, full, ft, ap, floor, cone)
    assert (carry, follow) == (pytest.approx(0.23), pytest.approx(0.14))
    assert carry + follow + ap <= 0.732
    # never below the floors: beat_carry_min, and the clean-release window + 20 ms
    assert beat_cycle(0.4, full, ft, ap, floor, cone) == (pytest.approx(floor),
                                                         pytest.approx(cone + 0.02))

"""The clearance of balls in flight against hand computations and a sampled check."""

import math

import numpy as np
import pytest

from juggle.planning.clearance import (
    BallPath,
    clearance,
    closest_approach,
    moving_approaches,
    required_clearance,
)


def test_two_crossing_flights_by_hand():
    """From x = 0 and x = 2 toward each other at 1 m/s, 0.1 m apart sideways, thrown at the
    same time and height: gravity moves both alike, so they pass at t = 1 s, 0.1 m apart."""
    a = BallPath(0.0, np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 4.0]), 2.0)
    b = BallPath(0.0, np.array([2.0, 0.1, 1.0]), np.array([-1.0, 0.0, 4.0]), 2.0)
    d, t = closest_approach(a, b)
    assert d == pytest.approx(0.1) and t == pytest.approx(1.0)


def test_thrown_at_different_times_gravity_still_cancels_to_a_line():
    """b thrown 0.2 s after a from the same point with the same velocity (1, 0, 4) m/s: the
    relative position is 0.2 v + g (0.2 t - 0.02), so x stays 0.2 m apart and z closes at
    g 0.2 s: level at t = (0.8 + 0.1962) / 1.962 s, where they are 0.2 m apart."""
    v = np.array([1.0, 0.0, 4.0])
    a = BallPath(0.0, np.zeros(3), v, 1.5)
    b = BallPath(0.2, np.zeros(3), v, 1.5)
    d, t = closest_approach(a, b)
    assert d == pytest.approx(0.2) and t == pytest.approx((0.8 + 0.1962) / 1.962)
    ts = np.linspace(0.2, 1.5, 2001)  # a sampled check of the closed form
    sampled = min(np.linalg.norm(a.position(s) - b.position(s)) for s in ts)
    assert d == pytest.approx(sampled, abs=1e-6)


def test_no_overlap_no_approach_and_the_closest_of_several():
    a = BallPath(0.0, np.zeros(3), np.array([1.0, 0.0, 3.0]), 1.0)
    later = BallPath(1.5, np.zeros(3), np.zeros(3), 2.0)
    d, t = closest_approach(a, later)
    assert d == math.inf and math.isnan(t)
    near = BallPath(0.0, np.array([0.5, 0.05, 0.0]), np.array([0.0, 0.0, 3.0]), 1.0)
    far = BallPath(0.0, np.array([0.5, 1.0, 0.0]), np.array([0.0, 0.0, 3.0]), 1.0)
    d, t = clearance(a, [far, later, near])
    assert d == pytest.approx(0.05) and t == pytest.approx(0.5)
    d, t = clearance(a, [])
    assert d == math.inf and math.isnan(t)


def test_required_clearance_adds_radius_uncertainty_and_margin():
    assert required_clearance(0.034, 0.03, 0.04, 0.02) == pytest.approx(0.068 + 0.1 + 0.02)
    assert required_clearance(0.034, 0.0, 0.0, 0.0) == pytest.approx(0.068)


def test_a_moving_point_against_a_falling_ball_by_hand():
    """A ball dropped from rest at (0.3, 0, 1) at t = 0 and a point resting at (0, 0, 1):
    the distance is sqrt(0.3^2 + (g t^2 / 2)^2), least at the first sample in the flight."""
    ball = BallPath(0.0, np.array([0.3, 0.0, 1.0]), np.zeros(3), 1.0)
    far = BallPath(5.0, np.zeros(3), np.zeros(3), 6.0)  # flies after every sample
    times = np.linspace(0.5, 1.5, 11)
    points = np.tile([0.0, 0.0, 1.0], (11, 1))
    d = moving_approaches(times, points, [ball, far])
    assert d[0] == pytest.approx(math.hypot(0.3, 9.81 * 0.25 / 2))
    assert d[1] == math.inf
    # a point that moves along with the ball stays 0.3 away
    along = np.array([ball.position(t) - [0.3, 0.0, 0.0] for t in times])
    assert moving_approaches(times, along, [ball])[0] == pytest.approx(0.3)
    assert moving_approaches(times, points, []).shape == (0,)

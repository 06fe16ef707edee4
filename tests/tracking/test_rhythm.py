"""The partner's rhythm: launches recovered from a tracker's view of ballistic throws, the beat,
and the next launches."""

import math

import numpy as np
import pytest

from juggle.tracking.ballistics import GRAVITY
from juggle.tracking.phases import Phase
from juggle.tracking.rhythm import PartnerRhythm

P0 = np.array([1.3, 0.7, 1.0])
V0 = np.array([-1.0, -0.5, 4.4])


def _state(t0, t):
    dt = t - t0
    return P0 + V0 * dt + 0.5 * GRAVITY * dt * dt, V0 + GRAVITY * dt


def _play(rhythm, launches, until, rate=100.0, phase=Phase.FLIGHT_TO_ROBOT):
    """Feed ``rhythm`` the frames at ``rate`` [Hz] of balls launched at ``launches`` [s]."""
    for k in range(int(until * rate)):
        t = k / rate
        balls = []
        for t0 in launches:
            if t0 <= t < t0 + 0.9:
                p, v = _state(t0, t)
                balls.append((phase, t0, p, v))
        rhythm.observe(t, balls)


def test_launches_are_recovered_from_the_flights():
    r = PartnerRhythm()
    launches = [1.0, 2.0, 3.05, 3.95]
    _play(r, launches, 5.0)
    assert [x.t for x in r.launches] == launches
    for x in r.launches:
        np.testing.assert_allclose(x.p0, P0, atol=1e-9)
        np.testing.assert_allclose(x.v0, V0, atol=1e-9)


def test_the_beat_is_the_median_interval_and_the_next_launches_follow_it():
    r = PartnerRhythm(sigma_floor=0.01)
    launches = [1.0, 2.0, 3.05, 3.95]
    _play(r, launches, 5.0)
    period, sigma = r.beat()
    assert period == pytest.approx(1.0)
    assert sigma == pytest.approx(np.std([1.0, 1.05, 0.9]))
    assert r.next_launches(4.5, 7.0) == pytest.approx([4.95, 5.95, 6.95])
    # a beat overdue by more than 2 sigma was skipped; the later ones stay
    assert r.next_launches(5.5, 7.0) == pytest.approx([5.95, 6.95])


def test_no_beat_before_an_interval_and_pauses_are_not_beats():
    r = PartnerRhythm()
    _play(r, [1.0], 2.0)
    assert r.beat() is None and r.next_launches(0.0, 10.0) == []
    _play(r, [1.0, 2.2], 3.0)  # one interval: a tenth of it as the uncertainty
    assert r.beat() == pytest.approx((1.2, 0.12))
    r = PartnerRhythm()
    _play(r, [1.0, 7.0], 8.0)  # 6 s: a pause between attempts
    assert r.beat() is None


def test_only_flights_to_the_robot_with_finite_states_count():
    r = PartnerRhythm()
    _play(r, [1.0, 2.0, 3.0], 4.0, phase=Phase.FLIGHT_TO_HUMAN)
    assert r.launches == []
    r.observe(1.1, [(Phase.FLIGHT_TO_ROBOT, 1.0, np.full(3, np.nan), V0),
                    (Phase.FLIGHT_TO_ROBOT, math.nan, P0, V0),
                    (Phase.FLIGHT_TO_ROBOT, 1.05, P0, V0)])  # 50 ms: not settled yet
    assert r.launches == []


def test_the_window_keeps_the_latest_launches():
    r = PartnerRhythm(window=3)
    _play(r, [1.0, 2.0, 3.0, 4.0, 5.0], 6.0)
    assert [x.t for x in r.launches] == [3.0, 4.0, 5.0]

"""The incremental flight fit equals the batch fit."""

import numpy as np

from juggle.tracking.ballistics import fit_ballistic
from juggle.tracking.flightfit import FlightFit
from juggle.tracking.synthetic import integrate_flight

SIGMA = np.array([0.002, 0.002, 0.004])


def _noisy_flight(rng, k, n=90):
    t = 3.0 + np.arange(n) * 0.008
    x, _ = integrate_flight(np.array([1.3, 0.7, 1.0]), np.array([-1.0, -0.8, 4.7]), k, t - 3.0)
    return t, x + rng.normal(size=x.shape) * SIGMA


def test_without_drag_equals_batch_at_every_step(rng):
    t, x = _noisy_flight(rng, 0.0)
    inc = FlightFit(SIGMA, 0.0, 1.0, window=500)
    for i in range(len(t)):
        inc.add(float(t[i]), x[i])
        if i >= 2:
            batch = fit_ballistic(t[: i + 1], x[: i + 1], SIGMA)
            got = inc.fit()
            np.testing.assert_allclose(got.p0, batch.p0, atol=1e-10)
            np.testing.assert_allclose(got.v0, batch.v0, atol=1e-9)
            np.testing.assert_allclose(got.cov, batch.cov, rtol=1e-9)
            a, b = inc.crossing(), batch.crossing(1.0)
            assert (a is None) == (b is None)
            if a is not None:
                np.testing.assert_allclose(a.position, b.position, atol=1e-9)
                np.testing.assert_allclose(a.std_xy, b.std_xy, rtol=1e-9)


def test_with_drag_matches_batch_far_below_the_noise(rng):
    k = 0.009
    t, x = _noisy_flight(rng, k)
    inc = FlightFit(SIGMA, k, 1.0, window=500)
    for i in range(len(t)):
        inc.add(float(t[i]), x[i])
    batch = fit_ballistic(t, x, SIGMA, k, plane_z=1.0, rounds=6)
    a, b = inc.crossing(), batch.crossing(1.0)
    assert np.abs(a.position - b.position).max() < 1e-4
    assert abs(a.t - b.t) < 1e-4


def test_window_keeps_the_newest_samples(rng):
    t, x = _noisy_flight(rng, 0.0)
    inc = FlightFit(SIGMA, 0.0, 1.0, window=30)
    for i in range(len(t)):
        inc.add(float(t[i]), x[i])
    assert len(inc) == 30
    ts, _xs = inc.samples()
    np.testing.assert_allclose(ts, t[-30:])
    batch = fit_ballistic(t[-30:], x[-30:], SIGMA)
    np.testing.assert_allclose(inc.fit().position(t[-1]), batch.position(t[-1]), atol=1e-9)


def test_too_few_samples_give_no_fit():
    inc = FlightFit(SIGMA, 0.0, 1.0, window=10)
    inc.add(0.0, np.zeros(3))
    inc.add(0.01, np.zeros(3))
    assert inc.fit() is None and inc.crossing() is None

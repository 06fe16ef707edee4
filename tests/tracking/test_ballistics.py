"""Gravity-informed least squares: exact on clean flights, unbiased with drag, honest errors."""

import numpy as np
import pytest

from juggle.tracking.ballistics import G, ballistic_run, fit_ballistic
from juggle.tracking.synthetic import integrate_flight

SIGMA = np.array([0.002, 0.002, 0.004])
P0 = np.array([1.3, 0.7, 1.05])
V0 = np.array([-1.1, -0.9, 4.6])


def _flight(k=0.0, rate=100.0, until=0.7):
    t = np.arange(0.0, until, 1.0 / rate)
    x, _ = integrate_flight(P0, V0, k, t)
    return t, x


def test_clean_flight_is_recovered_exactly():
    t, x = _flight()
    fit = fit_ballistic(t + 5.0, x, SIGMA)
    np.testing.assert_allclose(fit.p0, P0, atol=1e-12)
    np.testing.assert_allclose(fit.v0, V0, atol=1e-11)
    td = fit.crossing(1.0)
    tau = (V0[2] + np.sqrt(V0[2] ** 2 + 2 * G * (P0[2] - 1.0))) / G
    assert td.t == pytest.approx(5.0 + tau, abs=1e-12)
    np.testing.assert_allclose(td.position, [*(P0[:2] + V0[:2] * tau), 1.0], atol=1e-11)
    assert td.velocity[2] < 0
    t_apex, apex = fit.apex()
    assert apex[2] == pytest.approx(P0[2] + V0[2] ** 2 / (2 * G), abs=1e-12)
    assert t_apex == pytest.approx(5.0 + V0[2] / G, abs=1e-12)


def test_no_crossing_below_the_flight():
    t, x = _flight()
    assert fit_ballistic(t, x, SIGMA).crossing(5.0) is None  # the apex is lower


def test_drag_model_removes_the_drag_bias():
    k = 0.009
    t, x = _flight(k)
    t_true = np.linspace(0.0, 1.2, 120001)
    xs, _ = integrate_flight(P0, V0, k, t_true)
    i = np.flatnonzero((xs[:-1, 2] > 1.0) & (xs[1:, 2] <= 1.0))[-1]
    truth = xs[i]
    plain = fit_ballistic(t, x, SIGMA).crossing(1.0)
    aware = fit_ballistic(t, x, SIGMA, k, plane_z=1.0).crossing(1.0)
    err_plain = np.hypot(*(plain.position[:2] - truth[:2]))
    err_aware = np.hypot(*(aware.position[:2] - truth[:2]))
    assert err_plain > 2e-3  # ignoring drag misses by millimetres
    assert err_aware < 1e-4  # the drag model does not
    assert aware.t == pytest.approx(t_true[i], abs=2e-5)


def test_touchdown_uncertainty_matches_the_scatter(rng):
    t, x = _flight(until=0.6)
    errors, stds = [], []
    truth = fit_ballistic(t, x, SIGMA).crossing(1.0).position
    for _ in range(400):
        noisy = x + rng.normal(size=x.shape) * SIGMA
        td = fit_ballistic(t, noisy, SIGMA).crossing(1.0)
        errors.append(td.position[:2] - truth[:2])
        stds.append(td.std_xy)
    ratio = np.std(errors, axis=0) / np.mean(stds, axis=0)
    assert np.all((ratio > 0.85) & (ratio < 1.15))


def test_ballistic_run_stops_at_the_release():
    t = np.arange(20) * 0.01
    x = np.tile([1.3, 0.7, 1.0], (20, 1))
    fly = t >= 0.105  # released between two frames
    x[fly] += np.outer(t[fly] - 0.105, V0) + 0.5 * np.outer((t[fly] - 0.105) ** 2, [0, 0, -G])
    run = ballistic_run(t, x, SIGMA)
    assert run.n == int(fly.sum())
    np.testing.assert_allclose(run.velocity, V0 + np.array([0, 0, -G]) * (t[-1] - 0.105),
                               atol=1e-9)
    np.testing.assert_allclose(run.position, x[-1], atol=1e-12)
    # over 40 ms a ball at rest fits a free flight within the noise: the tracker's speed test,
    # not this one, tells them apart
    assert ballistic_run(t[:5], x[:5], SIGMA).n == 5
    assert ballistic_run(t[:2], x[:2], SIGMA).n == 0

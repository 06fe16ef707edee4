"""The time grid and the piecewise-constant-jerk trajectories."""

import numpy as np
import pytest

from juggle.planning.grid import GridShape, make_grid
from juggle.planning.trajectory import JointTrajectory, interval_cost, transition


def test_catch_and_release_fall_on_knots_and_retiming_keeps_the_shape():
    shape = GridShape(12, 8, 10, 3)
    g = make_grid(shape, 0.0, 0.63, 0.4, 0.6, 0.06)
    assert g.knots.size == shape.n_intervals + 1
    assert g.t_catch == pytest.approx(0.63) and g.knots[shape.k_catch] == 0.63
    assert g.t_release == pytest.approx(1.03)
    assert g.t_end == pytest.approx(1.63)
    # the release window's knots are graded, dense near the release: tau_i = 0.06 (i/3)^2
    window = g.knots[shape.k_release:shape.k_release + 4] - g.t_release
    np.testing.assert_allclose(window, 0.06 * (np.arange(4) / 3) ** 2, atol=1e-12)
    later = make_grid(shape, 0.1, 0.7, 0.4, 0.6, 0.06)  # the prediction moved: re-timed
    np.testing.assert_allclose(np.diff(later.knots[:shape.k_catch + 1]), 0.05)
    np.testing.assert_allclose(later.h[shape.k_catch:], g.h[shape.k_catch:])
    with pytest.raises(ValueError):
        make_grid(shape, 1.0, 0.9, 0.4, 0.6, 0.06)


def test_transition_integrates_constant_jerk_exactly(rng):
    h = 0.037
    a, b = transition(h)
    s, u = rng.normal(size=12), rng.normal(size=4)
    traj = JointTrajectory(np.array([0.0, h]), np.vstack([s, a @ s + b @ u]), u[None], 0.0, h)
    q, qd, qdd = traj.sample(h * (1 - 1e-12))
    np.testing.assert_allclose(np.concatenate([q, qd, qdd]), a @ s + b @ u, atol=1e-9)
    # derivatives of the sampled cubic are consistent
    t, dt = 0.4 * h, 1e-6
    qm, _, _ = traj.sample(t - dt)
    qp, _, _ = traj.sample(t + dt)
    _, qd_t, _ = traj.sample(t)
    np.testing.assert_allclose((qp - qm) / (2 * dt), qd_t, atol=1e-6)


def test_interval_cost_is_the_exact_integral(rng):
    h, lam = 0.05, 0.002
    qdd, u = rng.normal(size=4), rng.normal(size=4) * 30
    w = interval_cost(h, lam)
    exact = sum(w[0, 0] * a * a + 2 * w[0, 1] * a * b + w[1, 1] * b * b for a, b in zip(qdd, u,
                                                                                     strict=True))
    tau = np.linspace(0, h, 20001)
    acc = qdd[None] + u[None] * tau[:, None]
    numeric = np.trapezoid((acc**2).sum(axis=1) + lam * (u**2).sum(), tau)
    assert exact == pytest.approx(numeric, rel=1e-7)


def test_sampling_holds_before_and_after():
    s = np.arange(24, dtype=float).reshape(2, 12)
    traj = JointTrajectory(np.array([1.0, 2.0]), s, np.zeros((1, 4)), 1.0, 2.0)
    q, qd, qdd = traj.sample(0.0)
    np.testing.assert_allclose(q, s[0, :4])
    assert not qd.any() and not qdd.any()
    q, _, _ = traj.sample(5.0)
    np.testing.assert_allclose(q, s[1, :4])

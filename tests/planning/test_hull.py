"""Bernstein control points bound the joint polynomials between the knots."""

import numpy as np

from juggle.planning import hull
from juggle.planning.trajectory import JointTrajectory, transition


def _random_trajectory(rng, n=6):
    h = rng.uniform(0.02, 0.08, n)
    knots = np.concatenate([[0.0], np.cumsum(h)])
    states = np.empty((n + 1, 12))
    states[0] = rng.normal(size=12)
    jerks = rng.normal(scale=200.0, size=(n, 4))
    for k in range(n):
        a, b = transition(float(h[k]))
        states[k + 1] = a @ states[k] + b @ jerks[k]
    return JointTrajectory(knots, states, jerks, knots[1], knots[2]), h


def test_points_are_the_bernstein_coefficients(rng):
    traj, h = _random_trajectory(rng)
    pts = hull.points(traj.states, h).reshape(-1, 3, 4)
    for k in range(1, h.size):  # interval k: q+ and v; interval k - 1: q-
        t = np.linspace(traj.knots[k], traj.knots[k + 1], 7)[:-1]
        q, qd, _, _ = traj.sample_many(t)
        s = (t - traj.knots[k])[:, None] / h[k]
        q0, q1 = traj.states[k, :4], traj.states[k + 1, :4]
        qm = traj.states[k + 1, :4] - h[k] / 3 * traj.states[k + 1, 4:8]
        cubic = ((1 - s) ** 3 * q0 + 3 * (1 - s) ** 2 * s * pts[k - 1, 0]
                 + 3 * (1 - s) * s * s * qm + s**3 * q1)
        np.testing.assert_allclose(q, cubic, atol=1e-9)
        v0, v1 = traj.states[k, 4:8], traj.states[k + 1, 4:8]
        quad = (1 - s) ** 2 * v0 + 2 * (1 - s) * s * pts[k - 1, 2] + s * s * v1
        np.testing.assert_allclose(qd, quad, atol=1e-9)
        if k >= 2:  # q- at knot k is the third point of interval k - 1
            prev_third = traj.states[k, :4] - h[k - 1] / 3 * traj.states[k, 4:8]
            np.testing.assert_allclose(pts[k - 1, 1], prev_third, atol=1e-12)


def test_points_within_bounds_keep_the_interval_within_bounds(rng):
    traj, h = _random_trajectory(rng, n=8)
    pts = hull.points(traj.states, h).reshape(-1, 3, 4)
    for k in range(1, h.size - 1):
        t = np.linspace(traj.knots[k], traj.knots[k + 1], 50)
        q, qd, _, _ = traj.sample_many(t)
        q_hull = np.vstack([traj.states[k, :4], pts[k - 1, 0], pts[k, 1],
                            traj.states[k + 1, :4]])
        assert np.all(q <= q_hull.max(axis=0) + 1e-9) and np.all(q >= q_hull.min(axis=0) - 1e-9)
        v_hull = np.vstack([traj.states[k, 4:8], pts[k - 1, 2], traj.states[k + 1, 4:8]])
        assert np.all(qd <= v_hull.max(axis=0) + 1e-9)
        assert np.all(qd >= v_hull.min(axis=0) - 1e-9)

"""The per-axis switching Kalman filter equals the textbook 6-state filter."""

import numpy as np

from juggle.tracking.ballistics import GRAVITY
from juggle.tracking.filters import CARRY_VAR_V, BallFilter

R = np.array([0.002, 0.002, 0.004]) ** 2


def _reference_step(x, P, dt, z, flight, q):
    """Full 6x6 Kalman step (state [p, v]) with matrices, for comparison."""
    eye = np.eye(3)
    if flight:
        F = np.block([[eye, dt * eye], [0 * eye, eye]])
        u = np.concatenate([0.5 * GRAVITY * dt * dt, GRAVITY * dt])
        Q = q * np.block([[dt**3 / 3 * eye, dt**2 / 2 * eye], [dt**2 / 2 * eye, dt * eye]])
        x, P = F @ x + u, F @ P @ F.T + Q
    H = np.hstack([eye, 0 * eye])
    S = H @ P @ H.T + np.diag(R)
    K = P @ H.T @ np.linalg.inv(S)
    x = x + K @ (z - H @ x)
    P = (np.eye(6) - K @ H) @ P
    return x, P


def test_flight_model_equals_the_6_state_filter(rng):
    q = 0.25
    x = np.concatenate([[1.0, 0.5, 1.0], [-1.0, -0.5, 4.0]])
    P = np.diag([1e-4] * 3 + [0.5] * 3)
    P[0, 3] = P[3, 0] = 1e-5
    f = BallFilter(x[:3], x[3:], np.diag(P)[:3], np.diag(P)[3:], [P[0, 3], 0.0, 0.0], True)
    for _ in range(30):
        dt = rng.uniform(0.005, 0.02)
        z = x[:3] + rng.normal(size=3) * 0.01
        x, P = _reference_step(x, P, dt, z, True, q)
        f.predict(dt, 0.0, q)
        f.update(z, R)
        np.testing.assert_allclose(f.p, x[:3], atol=1e-12)
        np.testing.assert_allclose(f.v, x[3:], atol=1e-10)
        np.testing.assert_allclose(f.p00, np.diag(P)[:3], rtol=1e-9)
        np.testing.assert_allclose(f.p01, np.diag(P, 3), rtol=1e-9, atol=1e-15)
        np.testing.assert_allclose(f.p11, np.diag(P)[3:], rtol=1e-9)


def test_carry_model_is_a_random_walk_riding_on_its_carrier():
    f = BallFilter([0.0, 0.0, 1.0], [3.0, 0.0, 0.0], R, [1.0] * 3, [0.0] * 3, True)
    f.set_carry()
    assert f.v == [0.0, 0.0, 0.0] and f.p11 == [CARRY_VAR_V] * 3
    f.predict(0.01, carry_q=0.36, flight_q=0.25, shift=[0.05, 0.0, -0.02])
    np.testing.assert_allclose(f.p, [0.05, 0.0, 0.98])
    np.testing.assert_allclose(f.p00, R + 0.36 * 0.01)
    assert f.v == [0.0, 0.0, 0.0]


def test_mahalanobis_distance():
    f = BallFilter([0.0, 0.0, 0.0], [0.0] * 3, [0.0] * 3, [0.0] * 3, [0.0] * 3, False)
    assert f.distance2([0.002, 0.0, 0.0], R) == np.float64(1.0)
    assert f.distance2([0.0, 0.0, 0.008], R) == np.float64(4.0)


def test_settle_ends_a_landing_at_the_last_measured_estimate():
    f = BallFilter([1.3, 0.7, 1.0], [0.0, 0.0, -5.0], [1e-6] * 3, [1e-2] * 3, [0.0] * 3, True)
    f.set_landing()
    for _ in range(5):  # unseen: the flying hypothesis falls on through the hand
        f.predict(0.01, 0.0625, 0.25)
    assert f.p[2] < 0.75 and f.landing
    f.settle()
    assert not f.landing and not f.flight and f.v == [0.0, 0.0, 0.0]
    np.testing.assert_allclose(f.p, [1.3, 0.7, 1.0])  # the anchor: the last estimate
    f.settle()  # not landing: nothing to do
    np.testing.assert_allclose(f.p, [1.3, 0.7, 1.0])

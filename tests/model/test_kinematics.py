"""Funnel kinematics on Pinocchio: values and Jacobians against central finite differences."""

import numpy as np
import pytest

from juggle.model.kinematics import Kinematics
from tests.conftest import random_states

H = 1e-6


def _state_vector(kin, q, qd, qdd):
    s = kin.state(q, qd, qdd)
    return np.concatenate([s.x, s.xd, s.xdd, s.axis])


def _fd(f, x, h=H):
    cols = []
    for j in range(x.size):
        e = np.zeros_like(x)
        e[j] = h
        cols.append((f(x + e) - f(x - e)) / (2 * h))
    return np.stack(cols, axis=-1)


def assert_rel_close(analytic, numeric, rel=1e-6):
    scale = max(1.0, np.abs(analytic).max())
    assert np.abs(analytic - numeric).max() <= rel * scale


def test_state_is_consistent_with_pose_and_jacobian(robot, rng):
    kin = Kinematics(robot)
    q, qd, qdd = random_states(robot, rng, 20)
    for qi, qdi, qddi in zip(q, qd, qdd, strict=True):
        pos, rot, jac = kin.fk_jacobian(qi)
        s = kin.state(qi, qdi, qddi)
        np.testing.assert_allclose(s.x, pos, atol=1e-14)
        np.testing.assert_allclose(s.axis, rot[:, 2], atol=1e-14)
        np.testing.assert_allclose(s.xd, jac[:3] @ qdi, atol=1e-12)
        np.testing.assert_allclose(kin.pose(qi).position, pos, atol=1e-14)


@pytest.mark.parametrize("wrt", ["q", "qd", "qdd"])
def test_state_jacobians_match_finite_differences(robot, rng, wrt):
    kin = Kinematics(robot)
    q, qd, qdd = random_states(robot, rng, 25)
    for qi, qdi, qddi in zip(q, qd, qdd, strict=True):
        jac = kin.state_jacobians(qi, qdi, qddi)
        if wrt == "q":
            numeric = _fd(lambda x, a=qdi, b=qddi: _state_vector(kin, x, a, b), qi)
            analytic = np.concatenate([jac["x_q"], jac["xd_q"], jac["xdd_q"], jac["axis_q"]])
        elif wrt == "qd":
            numeric = _fd(lambda x, a=qi, b=qddi: _state_vector(kin, a, x, b), qdi)[3:9]
            analytic = np.concatenate([jac["xd_qd"], jac["xdd_qd"]])
        else:
            numeric = _fd(lambda x, a=qi, b=qdi: _state_vector(kin, a, b, x), qddi)[6:9]
            analytic = jac["xdd_qdd"]
        assert_rel_close(analytic, numeric)


def test_velocity_is_time_derivative_of_position(robot, rng):
    """xd and xdd are the time derivatives along a smooth joint path (q(t) = a + b t + c t^2)."""
    kin = Kinematics(robot)
    q0, b, c = rng.uniform(-0.5, 0.5, 4), rng.normal(size=4), rng.normal(size=4)

    def at(t):
        return q0 + b * t + c * t * t, b + 2 * c * t, 2 * c

    dt = 1e-5
    s = kin.state(*at(0.3))
    xm, xp = kin.state(*at(0.3 - dt)), kin.state(*at(0.3 + dt))
    assert_rel_close(s.xd, (xp.x - xm.x) / (2 * dt))
    assert_rel_close(s.xdd, (xp.xd - xm.xd) / (2 * dt))

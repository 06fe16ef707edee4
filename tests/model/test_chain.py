"""Batched chain kinematics: equal to Pinocchio, derivatives equal to finite differences."""

import numpy as np

from juggle.model.chain import ChainKinematics
from juggle.model.kinematics import Kinematics
from tests.conftest import random_states
from tests.model.test_kinematics import assert_rel_close


def test_batch_equals_pinocchio(robot, rng):
    chain, kin = ChainKinematics(robot), Kinematics(robot)
    q, qd, qdd = random_states(robot, rng, 60)
    m = chain.motion(q, qd, qdd)
    for i in range(len(q)):
        s = kin.state(q[i], qd[i], qdd[i])
        jac = kin.state_jacobians(q[i], qd[i], qdd[i])
        for name in ("x", "xd", "xdd", "axis"):
            assert np.abs(getattr(m, name)[i] - getattr(s, name)).max() < 1e-10
        for name, value in jac.items():
            assert np.abs(getattr(m, name)[i] - value).max() < 1e-9, name


def test_batch_derivatives_match_finite_differences(robot, rng):
    chain = ChainKinematics(robot)
    q, qd, qdd = random_states(robot, rng, 40)
    m = chain.motion(q, qd, qdd)

    def values(qq, qqd, qqdd):
        v = chain.motion(qq, qqd, qqdd, jacobians=False)
        return np.concatenate([v.x, v.xd, v.xdd, v.axis], axis=1)

    h = 1e-6
    for j in range(4):
        e = np.zeros(4)
        e[j] = h
        dq = (values(q + e, qd, qdd) - values(q - e, qd, qdd)) / (2 * h)
        dqd = (values(q, qd + e, qdd) - values(q, qd - e, qdd)) / (2 * h)
        dqdd = (values(q, qd, qdd + e) - values(q, qd, qdd - e)) / (2 * h)
        assert_rel_close(np.concatenate([m.x_q, m.xd_q, m.xdd_q, m.axis_q], 1)[:, :, j], dq)
        assert_rel_close(np.concatenate([m.xd_qd, m.xdd_qd], 1)[:, :, j], dqd[:, 3:9])
        assert_rel_close(m.xdd_qdd[:, :, j], dqdd[:, 6:9])


def test_without_jacobians_gives_same_values(robot, rng):
    chain = ChainKinematics(robot)
    q, qd, qdd = random_states(robot, rng, 10)
    a, b = chain.motion(q, qd, qdd), chain.motion(q, qd, qdd, jacobians=False)
    for name in ("x", "xd", "xdd", "axis"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), atol=1e-13)
    assert b.x_q is None


def test_curvature_matches_finite_differences_of_the_jacobians(robot, rng):
    chain = ChainKinematics(robot)
    q, qd, qdd = random_states(robot, rng, 30)
    cv = chain.curvature(q, qd, qdd)
    m = chain.motion(q, qd, qdd)
    for name in ("x", "xd", "xdd", "axis", "x_q", "xdd_q", "axis_q"):
        np.testing.assert_allclose(getattr(cv.motion, name), getattr(m, name), atol=1e-12)
    h = 1e-6
    for j in range(4):
        e = np.zeros(4)
        e[j] = h
        up, dn = chain.motion(q + e, qd, qdd), chain.motion(q - e, qd, qdd)
        for name, second in (("x_q", cv.x_qq), ("xd_q", cv.xd_qq), ("xdd_q", cv.xdd_qq),
                             ("axis_q", cv.axis_qq)):
            fd = (getattr(up, name) - getattr(dn, name)) / (2 * h)  # d/dq_j of d/dq_l
            assert_rel_close(second[:, :, :, j], fd)
        up, dn = chain.motion(q, qd + e, qdd), chain.motion(q, qd - e, qdd)
        assert_rel_close(cv.xdd_qqd[:, :, :, j], (up.xdd_q - dn.xdd_q) / (2 * h))
        assert_rel_close(cv.x_qq[:, :, j, :], (up.xd_q - dn.xd_q) / (2 * h))  # d2 xd/dq dqd = H


def test_lateral_axes_complete_the_funnel_frame(robot, rng):
    chain, kin = ChainKinematics(robot), Kinematics(robot)
    q, qd, qdd = random_states(robot, rng, 10)
    cv = chain.curvature(q, qd, qdd)
    m = cv.motion
    for i in range(len(q)):
        rot = kin.pose(q[i]).rotation
        np.testing.assert_allclose(m.lateral[i], rot[:, :2].T, atol=1e-12)
    h = 1e-6
    for j in range(4):
        e = np.zeros(4)
        e[j] = h
        up, dn = chain.motion(q + e, qd, qdd), chain.motion(q - e, qd, qdd)
        assert_rel_close(m.lateral_q[..., j], (up.lateral - dn.lateral) / (2 * h))
        assert_rel_close(cv.lateral_qq[..., j], (up.lateral_q - dn.lateral_q) / (2 * h))

"""Rotation helpers against MuJoCo's own conversions."""

import mujoco
import numpy as np

from juggle.model.transforms import dh_transform, quat_from_matrix, rot_x, rot_y, rot_z


def test_quaternion_round_trip(rng):
    for _ in range(200):
        r = rot_z(rng.uniform(-4, 4)) @ rot_y(rng.uniform(-4, 4)) @ rot_x(rng.uniform(-4, 4))
        q = quat_from_matrix(r)
        back = np.zeros(9)
        mujoco.mju_quat2Mat(back, q)
        np.testing.assert_allclose(back.reshape(3, 3), r, atol=1e-12)
        assert q[0] >= 0


def test_quaternion_of_half_turns():
    for r in (rot_x(np.pi), rot_y(np.pi), rot_z(np.pi)):
        back = np.zeros(9)
        mujoco.mju_quat2Mat(back, quat_from_matrix(r))
        np.testing.assert_allclose(back.reshape(3, 3), r, atol=1e-12)


def test_dh_transform_is_rz_tz_tx_rx():
    alpha, a, d, theta = 0.3, 0.2, -0.1, 1.1
    t = dh_transform(alpha, a, d, theta)
    rz = np.eye(4)
    rz[:3, :3] = rot_z(theta)
    tz, tx, rx = np.eye(4), np.eye(4), np.eye(4)
    tz[2, 3], tx[0, 3] = d, a
    rx[:3, :3] = rot_x(alpha)
    np.testing.assert_allclose(t, rz @ tz @ tx @ rx, atol=1e-15)

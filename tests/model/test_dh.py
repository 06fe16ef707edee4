"""The MJCF model is the real WAM's kinematics: it equals libbarrett's DH chain."""

import mujoco
import numpy as np
import pinocchio as pin

from juggle.model import dh, wam4
from tests.conftest import random_states


def test_mjcf_funnel_pose_equals_libbarrett_dh_chain(robot, mj_model, rng):
    data = mujoco.MjData(mj_model)
    site = mj_model.site("funnel").id
    q, _, _ = random_states(robot, rng, 1000)
    worst_pos = worst_rot = 0.0
    for qi in q:
        data.qpos[:] = qi
        mujoco.mj_kinematics(mj_model, data)
        ref = dh.funnel_pose(qi)
        worst_pos = max(worst_pos, np.abs(data.site_xpos[site] - ref[:3, 3]).max())
        worst_rot = max(worst_rot, np.abs(data.site_xmat[site].reshape(3, 3) - ref[:3, :3]).max())
    assert worst_pos < 1e-9
    assert worst_rot < 1e-9


def test_pinocchio_frames_equal_dh_link_frames(robot, rng):
    """Each DH frame i sits on body i+1 at the constant transform of its link."""
    model, data = robot.pin_model, robot.pin_model.createData()
    q, _, _ = random_states(robot, rng, 200)
    for qi in q:
        pin.framesForwardKinematics(model, data, qi)
        frames = dh.link_frames(qi)
        # joint i's frame = DH frame i-1 turned by q_i about its z axis
        for i in range(1, 5):
            joint = data.oMi[i].homogeneous
            ref = frames[i - 1] @ np.block([[pin.rpy.rpyToMatrix(0, 0, qi[i - 1]),
                                             np.zeros((3, 1))], [np.zeros((1, 3)), 1.0]])
            assert np.abs(joint - ref).max() < 1e-9


def test_rest_configuration_is_anthropomorphic():
    """Upper arm hanging, forearm forward, funnel opening up at the rest configuration."""
    frames = dh.link_frames(np.array(wam4.REST_Q))
    shoulder, elbow = frames[0][:3, 3], frames[3][:3, 3]
    upper_arm = elbow - shoulder
    assert upper_arm[2] < -0.54 and abs(upper_arm[1]) < 1e-12
    funnel = dh.funnel_pose(np.array(wam4.REST_Q))
    assert funnel[0, 3] > 0.3  # in front of the shoulder
    np.testing.assert_allclose(funnel[:3, 2], [0.0, 0.0, 1.0], atol=1e-12)

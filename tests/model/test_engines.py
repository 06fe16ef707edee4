"""Pinocchio and MuJoCo read the same MJCF file into the same robot."""

import mujoco
import numpy as np
import pinocchio as pin

from juggle.model.dynamics import Dynamics
from tests.conftest import random_states


def test_funnel_site_pose_and_jacobians_agree(robot, mj_model, rng):
    data = mujoco.MjData(mj_model)
    site = mj_model.site("funnel").id
    model, pdata = robot.pin_model, robot.pin_model.createData()
    jp, jr = np.zeros((3, 4)), np.zeros((3, 4))
    q, _, _ = random_states(robot, rng, 300)
    for qi in q:
        data.qpos[:] = qi
        mujoco.mj_kinematics(mj_model, data)
        mujoco.mj_comPos(mj_model, data)
        mujoco.mj_jacSite(mj_model, data, jp, jr, site)
        jac = pin.computeFrameJacobian(model, pdata, qi, robot.funnel_frame,
                                       pin.LOCAL_WORLD_ALIGNED)
        pose = pdata.oMf[robot.funnel_frame]
        assert np.abs(pose.translation - data.site_xpos[site]).max() < 1e-9
        assert np.abs(pose.rotation - data.site_xmat[site].reshape(3, 3)).max() < 1e-9
        assert np.abs(jac[:3] - jp).max() < 1e-9
        assert np.abs(jac[3:] - jr).max() < 1e-9


def test_inverse_dynamics_equals_mj_inverse_with_armature(robot, mj_model, rng):
    """RNEA (+ armature, + viscous damping) against mj_inverse; friction loss is a constraint
    force in MuJoCo and is switched off for the comparison."""
    assert np.all(mj_model.dof_armature > 0.02)  # the rotor inertia really is in the file
    model = mujoco.MjModel.from_xml_path(str(robot.path))
    model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_FRICTIONLOSS
    data = mujoco.MjData(model)
    dyn = Dynamics(robot)
    q, qd, qdd = random_states(robot, rng, 300)
    for args in zip(q, qd, qdd, strict=True):
        data.qpos[:], data.qvel[:], data.qacc[:] = args
        mujoco.mj_inverse(model, data)
        assert np.abs(dyn.inverse(*args) - data.qfrc_inverse).max() < 1e-8


def test_mass_matrix_includes_armature(robot, mj_model, rng):
    data = mujoco.MjData(mj_model)
    dyn = Dynamics(robot)
    full = np.zeros((4, 4))
    q, _, _ = random_states(robot, rng, 50)
    for qi in q:
        data.qpos[:] = qi
        mujoco.mj_forward(mj_model, data)
        mujoco.mj_fullM(mj_model, data, full)
        assert np.abs(dyn.mass_matrix(qi) - full).max() < 1e-9

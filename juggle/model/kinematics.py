"""Funnel-frame kinematics on Pinocchio: pose, velocity, acceleration and Jacobians, per call.

All quantities are in the world frame (Pinocchio's LOCAL_WORLD_ALIGNED): ``x`` is the funnel
frame origin [m], ``e_h`` its z axis (the cone axis), ``xdot = J qdot`` [m/s] and
``xddot = J qddot + Jdot qdot`` [m/s^2] (the classical acceleration of the origin).
Each :class:`Kinematics` owns its Pinocchio ``Data``: one instance per thread or process.
For many configurations at once (the planner's knots) see :mod:`juggle.model.chain`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from juggle.model.robot import RobotModel

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass(frozen=True)
class FunnelPose:
    """Pose of the funnel frame: origin ``position`` (3,) [m], ``rotation`` (3, 3) world<-funnel."""

    position: np.ndarray
    rotation: np.ndarray

    @property
    def axis(self) -> np.ndarray:
        """The cone axis e_h (3,), unit."""
        return self.rotation[:, 2]


@dataclass(frozen=True)
class FunnelState:
    """Funnel origin position (3,) [m], velocity (3,) [m/s], acceleration (3,) [m/s^2], e_h."""

    x: np.ndarray
    xd: np.ndarray
    xdd: np.ndarray
    axis: np.ndarray


class Kinematics:
    """Forward kinematics of the funnel frame of one :class:`RobotModel`."""

    def __init__(self, robot: RobotModel) -> None:
        self.robot = robot
        self._model = robot.pin_model
        self._data = self._model.createData()  # type: ignore[attr-defined]
        self._fid = robot.funnel_frame
        # Live views of the funnel placement inside Data (eigenpy maps the C++ memory): reading
        # them after a Pinocchio call costs no lookup in the frame vector.
        self._placement = self._data.oMf[self._fid]
        self._pos = self._placement.translation
        self._rot = self._placement.rotation

    def pose(self, q: np.ndarray) -> FunnelPose:
        """Funnel pose at joint angles ``q`` (4,) [rad]."""
        pin.forwardKinematics(self._model, self._data, q)
        pin.updateFramePlacement(self._model, self._data, self._fid)
        return FunnelPose(self._pos.copy(), self._rot.copy())

    def fk_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position (3,) [m], rotation (3, 3) and frame Jacobian (6, 4) [linear; angular].

        The Jacobian maps ``qdot`` to the world-aligned linear velocity of the funnel origin
        [m/s] (rows 0-2) and the angular velocity [rad/s] (rows 3-5).
        """
        jac = pin.computeFrameJacobian(self._model, self._data, q, self._fid, _LWA)
        return self._pos.copy(), self._rot.copy(), jac

    def state(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> FunnelState:
        """Funnel position, velocity and classical acceleration for a joint state (each (4,))."""
        m, d = self._model, self._data
        pin.forwardKinematics(m, d, q, qd, qdd)
        pin.updateFramePlacement(m, d, self._fid)
        v = pin.getFrameVelocity(m, d, self._fid, _LWA)
        a = pin.getFrameClassicalAcceleration(m, d, self._fid, _LWA)
        return FunnelState(self._pos.copy(), v.linear.copy(), a.linear.copy(),
                           self._rot[:, 2].copy())

    def state_jacobians(
        self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray
    ) -> dict[str, np.ndarray]:
        """Jacobians of the funnel state with respect to the joint state, each (3, 4).

        Keys: ``x_q``; ``xd_q``, ``xd_qd``; ``xdd_q``, ``xdd_qd``, ``xdd_qdd``; ``axis_q``.
        From Pinocchio's kinematics derivatives. Pinocchio differentiates LOCAL_WORLD_ALIGNED
        quantities at a point held fixed in space; the moving origin adds ``[w]x J`` to the
        velocity and ``[alpha]x J`` to the spatial acceleration, and the classical acceleration
        ``a_lin + w x xd`` follows by the product rule.
        """
        m, d = self._model, self._data
        pin.computeForwardKinematicsDerivatives(m, d, q, qd, qdd)
        pin.updateFramePlacement(m, d, self._fid)
        v_dq, v_dv = pin.getFrameVelocityDerivatives(m, d, self._fid, _LWA)
        _, a_dq, a_dv, a_da = pin.getFrameAccelerationDerivatives(m, d, self._fid, _LWA)
        vel = pin.getFrameVelocity(m, d, self._fid, _LWA)
        acc = pin.getFrameAcceleration(m, d, self._fid, _LWA)
        jac = pin.getFrameJacobian(m, d, self._fid, _LWA)
        jv = jac[:3]
        wx, alx, xdx = pin.skew(vel.angular), pin.skew(acc.angular), pin.skew(vel.linear)
        xd_q = v_dq[:3] + wx @ jv
        axis = self._rot[:, 2]
        return {
            "x_q": jv.copy(),
            "xd_q": xd_q,
            "xd_qd": v_dv[:3].copy(),
            "xdd_q": a_dq[:3] + alx @ jv - xdx @ v_dq[3:] + wx @ xd_q,
            "xdd_qd": a_dv[:3] - xdx @ v_dv[3:] + wx @ v_dv[:3],
            "xdd_qdd": a_da[:3].copy(),
            "axis_q": -pin.skew(axis) @ jac[3:],
        }

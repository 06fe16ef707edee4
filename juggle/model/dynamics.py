"""Joint-space dynamics on Pinocchio: inverse dynamics (RNEA), gravity, mass matrix.

Pinocchio (from 3.x) includes the MJCF ``armature`` (reflected rotor inertia) in RNEA and CRBA,
exactly as MuJoCo does. Viscous joint damping is added on request, so that
``inverse(q, qd, qdd)`` equals MuJoCo's ``mj_inverse`` of the same file with friction loss
disabled. Torques [N m], angles [rad]; every array has shape (4,) unless stated.
Each :class:`Dynamics` owns its Pinocchio ``Data``: one instance per thread or process.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from juggle.model.robot import RobotModel


class Dynamics:
    """Inverse dynamics and gravity of one :class:`RobotModel`."""

    def __init__(self, robot: RobotModel, viscous: bool = True) -> None:
        """``viscous``: add the model's joint damping ``b * qd`` to inverse dynamics."""
        self.robot = robot
        self._model = robot.pin_model
        self._data = self._model.createData()  # type: ignore[attr-defined]
        self._damping = robot.damping if viscous else np.zeros(4)

    def inverse(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """Joint torques that produce ``qdd`` at ``(q, qd)`` [N m]: RNEA (+ armature, damping)."""
        tau = pin.rnea(self._model, self._data, q, qd, qdd)
        return tau + self._damping * qd

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """Gravity torques g(q) [N m]: what holds the arm still at ``q``."""
        return pin.computeGeneralizedGravity(self._model, self._data, q).copy()

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Joint-space inertia matrix including armature [kg m^2], shape (4, 4), symmetric."""
        m = pin.crba(self._model, self._data, q)
        return np.triu(m) + np.triu(m, 1).T

    def inverse_derivatives(
        self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Torque and its Jacobians: ``(tau, dtau/dq, dtau/dqd, dtau/dqdd)``, Jacobians (4, 4)."""
        m, d = self._model, self._data
        dq, dv, da = pin.computeRNEADerivatives(m, d, q, qd, qdd)
        tau = d.tau + self._damping * qd
        da = np.triu(da) + np.triu(da, 1).T
        return tau, dq.copy(), dv + np.diag(self._damping), da

    def inverse_batch(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """Inverse dynamics of N joint states, each argument (N, 4); returns (N, 4) [N m]."""
        out = np.empty_like(np.asarray(q, dtype=float))
        for i in range(out.shape[0]):
            out[i] = pin.rnea(self._model, self._data, q[i], qd[i], qdd[i])
        return out + self._damping * qd

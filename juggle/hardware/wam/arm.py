"""What the emulated pucks drive: the :class:`ArmBackend` interface and a rigid test arm.

The emulator hands the backend joint torques and advances it in time; it reads joint angles
and velocities back to answer position requests. The sim process will plug in the MuJoCo arm
through the same three methods; :class:`RigidArm` is the small built-in backend for tests:
four decoupled joints with constant inertia and viscous damping, no gravity.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from juggle.model import wam4


@runtime_checkable
class ArmBackend(Protocol):
    """The arm behind the emulated pucks."""

    def apply(self, tau: np.ndarray) -> None:
        """Hold joint torques ``tau`` (4,) [N m] from now until the next call."""
        ...

    def step(self, dt: float) -> None:
        """Advance the arm by ``dt`` [s] under the held torques."""
        ...

    def joint_state(self) -> tuple[np.ndarray, np.ndarray]:
        """``(q, qd)``: joint angles (4,) [rad] and velocities (4,) [rad/s]."""
        ...


# Default inertia [kg m^2]: the reflected rotor inertia (juggle.model.wam4) plus a rough link
# share; only the tests use this arm, so round numbers serve.
_DEFAULT_INERTIA = (1.0, 0.8, 0.2, 0.1)


class RigidArm:
    """Four independent joints: ``I qdd = tau - D qd``, semi-implicit Euler.

    Args:
        q0, qd0: the initial state (4,) [rad], [rad/s] (default: libbarrett's home pose, at
        rest); inertia: (4,) [kg m^2]; damping: (4,) [N m s/rad] (default: the juggling
        group's identified joint damping, :data:`juggle.model.wam4.JOINT_DAMPING`);
        max_substep: the integrator's largest step [s].
    """

    def __init__(self, q0=wam4.HOME_Q, qd0=(0.0,) * 4, inertia=_DEFAULT_INERTIA,
                 damping=wam4.JOINT_DAMPING, max_substep: float = 0.001) -> None:
        self.q = np.array(q0, dtype=float)
        self.qd = np.array(qd0, dtype=float)
        self.inertia = np.array(inertia, dtype=float)
        self.damping = np.array(damping, dtype=float)
        self.tau = np.zeros(4)
        self.max_substep = max_substep

    def apply(self, tau: np.ndarray) -> None:
        self.tau = np.array(tau, dtype=float)

    def step(self, dt: float) -> None:
        n = max(1, int(np.ceil(dt / self.max_substep)))
        h = dt / n
        for _ in range(n):
            self.qd = self.qd + h * (self.tau - self.damping * self.qd) / self.inertia
            self.q = self.q + h * self.qd

    def joint_state(self) -> tuple[np.ndarray, np.ndarray]:
        return self.q.copy(), self.qd.copy()

    def set_state(self, q: np.ndarray, qd: np.ndarray | None = None) -> None:
        """Put the arm at ``q`` (4,) [rad] with velocity ``qd`` (default at rest)."""
        self.q = np.array(q, dtype=float)
        self.qd = np.zeros(4) if qd is None else np.array(qd, dtype=float)


__all__ = ["ArmBackend", "RigidArm"]

"""The 4-DoF WAM's transmission: joint <-> motor <-> puck units for positions and torques.

Sources: libbarrett ``config/wam4.conf`` (``j2mp``, also :data:`juggle.model.wam4.J2MP`) and
``low_level_wam-inl.h`` (the conversions), as collected in ``shared/reference/wam-can.md``::

    motor angle    = j2mp @ q                                [rad]
    q              = inv(j2mp) @ diag(2 pi / CTS) @ counts   (CTS: counts per motor revolution)
    motor torque   = inv(j2mp)^T @ tau                       [N m] (power: tau.qd = tau_m.qd_m)
    torque counts  = diag(IPNM) @ inv(j2mp)^T @ tau          (IPNM: counts per N m at the motor)

The same linear maps take joint velocities to motor velocities. J2 and J3 are coupled through
a differential, so a torque at J2 alone loads motors 2 and 3. CTS and IPNM are read from each
puck; the defaults are the reference's typical 4096 and libbarrett's ``Puck::DEFAULT_IPNM``
2700. Puck values are rounded to the nearest integer (libbarrett floors; rounding halves the
quantisation error) and torques saturate at ±8191 counts per motor, about 127/171/102/55 N m
at a single joint with IPNM 2700.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from juggle.hardware.wam.protocol import MAX_TORQUE_COUNTS
from juggle.model import wam4

DEFAULT_CTS = 4096  # shared/reference/wam-can.md, "4096 typical"
DEFAULT_IPNM = 2700  # libbarrett Puck::DEFAULT_IPNM


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class Transmission:
    """Joint <-> puck conversions of one arm, all read-only arrays.

    Attributes:
        j2mp: (4, 4) motor angle per joint angle; cts: (4,) encoder counts per motor
        revolution; ipnm: (4,) torque counts per N m at each motor.
    """

    j2mp: np.ndarray
    cts: np.ndarray
    ipnm: np.ndarray
    m2jp: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        j2mp, cts, ipnm = _frozen(self.j2mp), _frozen(self.cts), _frozen(self.ipnm)
        if j2mp.shape != (4, 4) or cts.shape != (4,) or ipnm.shape != (4,):
            raise ValueError("j2mp is (4, 4), cts and ipnm are (4,)")
        if np.any(cts <= 0) or np.any(ipnm <= 0):
            raise ValueError(f"CTS and IPNM are positive, got {cts} and {ipnm}")
        if abs(np.linalg.det(j2mp)) < 1e-9:
            raise ValueError("j2mp is not invertible")
        object.__setattr__(self, "j2mp", j2mp)
        object.__setattr__(self, "cts", cts)
        object.__setattr__(self, "ipnm", ipnm)
        object.__setattr__(self, "m2jp", _frozen(np.linalg.inv(j2mp)))

    @classmethod
    def for_wam4(cls, cts=(DEFAULT_CTS,) * 4, ipnm=(DEFAULT_IPNM,) * 4) -> Transmission:
        """The 4-DoF WAM's j2mp with the given (or the default) CTS and IPNM."""
        return cls(wam4.J2MP, np.asarray(cts, dtype=float), np.asarray(ipnm, dtype=float))

    # --- positions and velocities -----------------------------------------------------------
    def joint_to_motor(self, q: np.ndarray) -> np.ndarray:
        """Motor angles (or velocities) (4,) of joint angles (velocities) ``q`` (4,)."""
        return self.j2mp @ np.asarray(q, dtype=float)

    def motor_to_joint(self, m: np.ndarray) -> np.ndarray:
        """Joint angles (or velocities) (4,) of motor angles (velocities) ``m`` (4,)."""
        return self.m2jp @ np.asarray(m, dtype=float)

    def joint_to_counts(self, q: np.ndarray) -> np.ndarray:
        """Puck positions (4,) int64 [counts] of joint angles ``q`` [rad], rounded."""
        return np.rint(self.cts / (2 * np.pi) * self.joint_to_motor(q)).astype(np.int64)

    def counts_to_joint(self, counts: np.ndarray) -> np.ndarray:
        """Joint angles (4,) [rad] of puck positions ``counts`` (4,)."""
        return self.motor_to_joint(2 * np.pi / self.cts * np.asarray(counts, dtype=float))

    def position_quantum(self) -> np.ndarray:
        """Bound (4,) [rad] on |q - counts_to_joint(joint_to_counts(q))|: half a count each."""
        return np.abs(self.m2jp) @ (np.pi / self.cts)

    # --- torques ---------------------------------------------------------------------------
    def joint_torque_to_motor(self, tau: np.ndarray) -> np.ndarray:
        """Motor torques (4,) [N m] of joint torques ``tau`` (4,) [N m]."""
        return self.m2jp.T @ np.asarray(tau, dtype=float)

    def motor_torque_to_joint(self, tau_m: np.ndarray) -> np.ndarray:
        """Joint torques (4,) [N m] of motor torques ``tau_m`` (4,) [N m]."""
        return self.j2mp.T @ np.asarray(tau_m, dtype=float)

    def joint_torque_to_counts(self, tau: np.ndarray,
                               limit: int = MAX_TORQUE_COUNTS) -> np.ndarray:
        """Puck torque counts (4,) int64 of joint torques [N m]: rounded, saturated at
        ±``limit`` per motor (at most the pucks' ±8191)."""
        lim = min(int(limit), MAX_TORQUE_COUNTS)
        counts = np.rint(self.ipnm * self.joint_torque_to_motor(tau))
        return np.clip(counts, -lim, lim).astype(np.int64)

    def motor_counts(self, tau: np.ndarray) -> np.ndarray:
        """The unsaturated puck torque counts (4,) [float] of joint torques [N m]."""
        return self.ipnm * self.joint_torque_to_motor(tau)

    def counts_to_joint_torque(self, counts: np.ndarray) -> np.ndarray:
        """Joint torques (4,) [N m] of puck torque counts (4,)."""
        return self.motor_torque_to_joint(np.asarray(counts, dtype=float) / self.ipnm)

    def torque_quantum(self) -> np.ndarray:
        """Bound (4,) [N m] on the joint-torque error of rounding the counts (half a count)."""
        return np.abs(self.j2mp.T) @ (0.5 / self.ipnm)

    def torque_saturation(self) -> np.ndarray:
        """The largest torque (4,) [N m] at each joint alone before a motor saturates."""
        per_nm = np.abs(self.ipnm[:, None] * self.m2jp.T)  # counts per N m at joint j
        return MAX_TORQUE_COUNTS / per_nm.max(axis=0)


__all__ = ["DEFAULT_CTS", "DEFAULT_IPNM", "Transmission"]

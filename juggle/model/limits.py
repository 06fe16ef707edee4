"""Joint-limit tables: the values every planner and controller check against."""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from juggle.config.schema import LimitsConfig


def frozen_array(values: tuple[float, ...] | np.ndarray) -> np.ndarray:
    """A read-only float array of ``values`` (settings are immutable values)."""
    a = np.array(values, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class JointLimits:
    """Per-joint limits, each a read-only array of shape (4,).

    Attributes:
        q_min, q_max: position [rad]; qd_max: speed [rad/s]; qdd_max: acceleration [rad/s^2];
        qddd_max: jerk [rad/s^3]; tau_max: torque [N m]. Speed, acceleration, jerk and torque are
        symmetric: |value| <= limit.
    """

    q_min: np.ndarray
    q_max: np.ndarray
    qd_max: np.ndarray
    qdd_max: np.ndarray
    qddd_max: np.ndarray
    tau_max: np.ndarray

    @classmethod
    def from_config(cls, cfg: LimitsConfig) -> JointLimits:
        """Build from the ``robot.limits`` section."""
        return cls(**{f.name: frozen_array(getattr(cfg, f.name)) for f in fields(cls)})

    def table(self) -> list[tuple[str, str, np.ndarray, np.ndarray]]:
        """Rows (quantity, unit, lower, upper) for printing."""
        sym = (
            ("speed", "rad/s", self.qd_max),
            ("acceleration", "rad/s^2", self.qdd_max),
            ("jerk", "rad/s^3", self.qddd_max),
            ("torque", "N m", self.tau_max),
        )
        rows = [("position", "rad", self.q_min, self.q_max)]
        rows += [(name, unit, -v, v) for name, unit, v in sym]
        return rows

    def contains(self, q: np.ndarray) -> bool:
        """True if the configuration ``q`` (4,) [rad] is within the position limits."""
        return bool(np.all(q >= self.q_min) and np.all(q <= self.q_max))

"""The joint controller's settings: gains, limits and the safe-stop parameters, in one value.

Build them from a configuration with :meth:`ControllerSettings.from_config` (``control`` and
``robot.limits``); tests change single fields with :func:`dataclasses.replace`. Arrays are
read-only, shape (4,), J1..J4.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from juggle.config.schema import Config
from juggle.errors import JuggleError
from juggle.model.limits import JointLimits, frozen_array

N_JOINTS = 4


class ControlError(JuggleError):
    """The controller's settings are inconsistent (raised at construction, never per tick)."""


@dataclass(frozen=True)
class ControllerSettings:
    """Everything :class:`juggle.control.Controller` needs.

    Attributes:
        rate_hz: control rate [Hz] (the paper: 500).
        kp: proportional gains [N m/rad]; kd: derivative gains [N m s/rad] (paper: 150, 10).
        limits: the joint limits (position, speed, torque clip).
        stale_after: a measured state older than this at the tick time is stale [s].
        velocity_margin: a measured speed above ``velocity_margin * limits.qd_max`` stops.
        stop_damping: damping of the safe stop's first stage [N m s/rad].
        still_speed: the arm is still when every |qd| is below this [rad/s] ...
        still_time: ... for this long [s]; then the safe stop holds.
        stop_timeout: the damping stage ends after this long in any case [s].
        hold_time: the safe stop holds the stopped pose this long, then idles [s].
        friction_speed: [rad/s] smoothing speed of the Coulomb friction feedforward
            ``f tanh(qd_d / friction_speed)`` (f: the model's joint friction), None for none.
        payload_mass: [kg] the ball the funnel carries between a trajectory's catch and release;
            the feedforward adds ``J^T m (xdd - g)`` then (0: none).
        max_rejected: consecutive rejected setpoints bridged by the last good one; one more
            starts a safe stop. :meth:`from_config` sets it to ``round(stale_after * rate_hz)``
            (at least 1): a setpoint stream may be bad for as long as a measured state may be
            old (3 ticks, 6 ms, by default).
    """

    rate_hz: float
    kp: np.ndarray
    kd: np.ndarray
    limits: JointLimits
    stale_after: float
    velocity_margin: float
    stop_damping: np.ndarray
    still_speed: float
    still_time: float
    stop_timeout: float
    hold_time: float
    max_rejected: int
    friction_speed: float | None = None
    payload_mass: float = 0.0

    def __post_init__(self) -> None:
        for name in ("kp", "kd", "stop_damping"):
            value = frozen_array(getattr(self, name))
            if value.shape != (N_JOINTS,):
                raise ControlError(f"controller {name}: expected {N_JOINTS} values, "
                                   f"got shape {value.shape}")
            object.__setattr__(self, name, value)
        if not self.rate_hz > 0:
            raise ControlError(f"controller rate_hz = {self.rate_hz}: must be > 0")
        if self.max_rejected < 0:
            raise ControlError(f"controller max_rejected = {self.max_rejected}: must be >= 0")

    @property
    def period(self) -> float:
        """One control period [s]."""
        return 1.0 / self.rate_hz

    @classmethod
    def from_config(cls, cfg: Config) -> ControllerSettings:
        """The controller settings of a configuration (``control`` and ``robot.limits``)."""
        c = cfg.control
        return cls(
            rate_hz=c.rate_hz, kp=frozen_array(c.kp), kd=frozen_array(c.kd),
            limits=JointLimits.from_config(cfg.robot.limits), stale_after=c.stale_after,
            velocity_margin=c.velocity_margin, stop_damping=frozen_array(c.stop_damping),
            still_speed=c.still_speed, still_time=c.still_time, stop_timeout=c.stop_timeout,
            hold_time=c.hold_time, max_rejected=max(1, round(c.stale_after * c.rate_hz)),
            friction_speed=c.friction_speed,
            payload_mass=cfg.balls.mass if c.payload_compensation else 0.0,
        )

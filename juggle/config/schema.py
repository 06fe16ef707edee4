"""The configuration schema: every setting of ``juggle`` with its one default, unit and range.

Units: lengths [m], times [s], angles [rad], rates [Hz], torques [N m]. Frames: the world
frame of :mod:`juggle.model.wam4` (floor origin below the shoulder, x forward, y left, z up).
``juggle config doc`` prints this reference as a table; ``docs/configuration.md`` is that output.
"""

from __future__ import annotations

from dataclasses import dataclass

from juggle.config.fields import ConfigError, section, setting
from juggle.model import wam4

_REST = tuple(round(v, 6) for v in wam4.REST_Q)


def _require_below(lo: tuple[float, ...], hi: tuple[float, ...], key_lo: str, key_hi: str) -> None:
    for i, (a, b) in enumerate(zip(lo, hi, strict=True)):
        if not a < b:
            raise ConfigError(f"{key_lo}[{i}] = {a:g} must be below {key_hi}[{i}] = {b:g}")


def _join(prefix: str, name: str) -> str:
    return f"{prefix}.{name}" if prefix else name


@dataclass(frozen=True)
class LimitsConfig:
    """Joint limits of the 4-DoF WAM, J1..J4 (sources in juggle/model/wam4.py)."""

    q_min: tuple[float, ...] = setting(wam4.Q_MIN, "Lower joint position limits [rad].", length=4)
    q_max: tuple[float, ...] = setting(wam4.Q_MAX, "Upper joint position limits [rad].", length=4)
    qd_max: tuple[float, ...] = setting(
        wam4.QD_MAX, "Joint speed limits [rad/s].", length=4, gt=0
    )
    qdd_max: tuple[float, ...] = setting(
        wam4.QDD_MAX, "Joint acceleration limits [rad/s^2].", length=4, gt=0
    )
    qddd_max: tuple[float, ...] = setting(
        (1500.0, 1500.0, 1500.0, 1500.0), "Joint jerk limits [rad/s^3].", length=4, gt=0
    )
    tau_max: tuple[float, ...] = setting(
        wam4.TAU_MAX, "Joint torque limits [N m] (the controller's clip).", length=4, gt=0
    )

    def validate(self, prefix: str) -> None:
        _require_below(self.q_min, self.q_max, _join(prefix, "q_min"), _join(prefix, "q_max"))


@dataclass(frozen=True)
class RobotConfig:
    """The arm: model file, rest configuration and limits."""

    model: str = setting(
        "", "MJCF file of the arm; empty means the packaged juggle/model/assets/wam4_funnel.xml. "
        "A relative path is relative to the configuration file."
    )
    rest_q: tuple[float, ...] = setting(
        _REST, "Rest configuration [rad]: upper arm down, forearm forward.", length=4
    )
    limits: LimitsConfig = section(LimitsConfig, "Joint limits.")

    def validate(self, prefix: str) -> None:
        for i, (q, lo, hi) in enumerate(
            zip(self.rest_q, self.limits.q_min, self.limits.q_max, strict=True)
        ):
            if not lo <= q <= hi:
                raise ConfigError(
                    f"{_join(prefix, 'rest_q')}[{i}] = {q:g}: must lie within the joint limits "
                    f"[{lo:g}, {hi:g}]"
                )


@dataclass(frozen=True)
class BallsConfig:
    """The juggling balls (Russian-style: soft shell, filled, hardly bounce)."""

    count: int = setting(3, "Number of balls in play.", ge=1, le=8)
    radius: float = setting(0.034, "Ball radius [m] (68 mm balls).", gt=0, le=0.06)
    mass: float = setting(0.115, "Ball mass [kg].", gt=0)


@dataclass(frozen=True)
class CatchConfig:
    """Where the robot catches: a horizontal plane and its reachable region on it."""

    plane_z: float = setting(1.0, "Height of the horizontal catch plane [m].", gt=0)
    workspace: tuple[tuple[float, ...], ...] = setting(
        ((0.20, -0.40), (0.50, -0.45), (0.68, -0.25), (0.68, 0.25), (0.50, 0.42), (0.20, 0.38)),
        "Reachable catch region on the plane: a convex polygon of (x, y) vertices [m], "
        "counter-clockwise.",
        min_length=3,
    )

    def validate(self, prefix: str) -> None:
        key = _join(prefix, "workspace")
        for i, v in enumerate(self.workspace):
            if len(v) != 2:
                raise ConfigError(f"{key}[{i}] = {list(v)}: expected an (x, y) pair")
        area = 0.0
        n = len(self.workspace)
        for i in range(n):
            (x0, y0), (x1, y1) = self.workspace[i], self.workspace[(i + 1) % n]
            area += x0 * y1 - x1 * y0
        if area <= 0.0:
            raise ConfigError(
                f"{key}: the polygon must be counter-clockwise with a positive area "
                f"(signed area {0.5 * area:g} m^2)"
            )


@dataclass(frozen=True)
class ThrowConfig:
    """The robot's throw toward the partner."""

    target: tuple[float, ...] = setting(
        (1.30, 0.70, 1.00), "Ballistic target b* of the robot's throws: the partner's hand [m].",
        length=3,
    )
    flight_time: float = setting(
        0.9, "Flight time of every throw, robot's and partner's [s] (0.9 s: apex about 1 m "
        "above the hands).", gt=0.2, le=2.0
    )


@dataclass(frozen=True)
class PartnerConfig:
    """The (scripted) human partner."""

    frequency: float | None = setting(
        None, "Throws toward the robot per second [Hz]; null: balls.count / cycle_time.", gt=0
    )
    cycle_time: float = setting(
        2.6, "Time one ball takes for a full cycle (two flights and two dwells) [s]; sets the "
        "default frequency.", gt=0
    )
    timing_sigma: float = setting(
        0.05, "Standard deviation of the interval between throws [s] (clipped at 3 sigma).", ge=0
    )
    region_min: tuple[float, ...] = setting(
        (1.00, 0.40, 0.60), "Partner's bounding region, lower corner [m].", length=3
    )
    region_max: tuple[float, ...] = setting(
        (1.80, 1.10, 1.60), "Partner's bounding region, upper corner [m].", length=3
    )

    def validate(self, prefix: str) -> None:
        _require_below(
            self.region_min, self.region_max, _join(prefix, "region_min"),
            _join(prefix, "region_max")
        )


@dataclass(frozen=True)
class ControlConfig:
    """The joint-space controller: PD plus inverse-dynamics feedforward."""

    rate_hz: float = setting(500.0, "Control loop rate [Hz].", gt=0, le=4000)
    kp: tuple[float, ...] = setting(
        (150.0, 150.0, 150.0, 150.0), "Proportional gains [N m/rad] (paper: uniform 150).",
        length=4, ge=0,
    )
    kd: tuple[float, ...] = setting(
        (10.0, 10.0, 10.0, 10.0), "Derivative gains [N m s/rad] (paper: uniform 10).",
        length=4, ge=0,
    )


@dataclass(frozen=True)
class MocapConfig:
    """Motion capture of the balls (unlabeled markers)."""

    rate_hz: float = setting(
        100.0, "Frame rate [Hz] (paper's simulation 100 Hz; the real OptiTrack 125 Hz).",
        gt=0, le=1000,
    )
    noise_std: tuple[float, ...] = setting(
        (0.002, 0.002, 0.004), "Standard deviation of the marker noise per axis [m] "
        "(paper: diag(0.002^2, 0.002^2, 0.004^2) m^2).", length=3, ge=0,
    )
    latency: float = setting(0.0, "Delay from exposure to delivery of a frame [s].", ge=0)
    dropout: float = setting(0.0, "Probability that a ball's marker is missing in a frame.",
                             ge=0, lt=1)


@dataclass(frozen=True)
class PlannerConfig:
    """Online trajectory planning."""

    rate_hz: float = setting(20.0, "Maximum replanning rate during the vacant phase [Hz] "
                             "(paper: up to about 20 Hz).", gt=0)


@dataclass(frozen=True)
class SimConfig:
    """The MuJoCo simulation."""

    timestep: float = setting(0.001, "Physics time step [s] (500 Hz or finer).", gt=0, le=0.002)
    seed: int = setting(0, "Seed of every random draw in a session.", ge=0)


@dataclass(frozen=True)
class Config:
    """The whole configuration."""

    robot: RobotConfig = section(RobotConfig, "The arm.")
    balls: BallsConfig = section(BallsConfig, "The balls.")
    catch: CatchConfig = section(CatchConfig, "The catch plane and workspace.")
    throw: ThrowConfig = section(ThrowConfig, "The robot's throws.")
    partner: PartnerConfig = section(PartnerConfig, "The partner.")
    control: ControlConfig = section(ControlConfig, "The controller.")
    mocap: MocapConfig = section(MocapConfig, "Motion capture.")
    planner: PlannerConfig = section(PlannerConfig, "The planner.")
    sim: SimConfig = section(SimConfig, "The simulation.")

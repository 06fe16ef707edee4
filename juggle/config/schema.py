"""The configuration schema: every setting of ``juggle`` with its one default, unit and range.

Units: lengths [m], times [s], angles [rad], rates [Hz], torques [N m]. Frames: the world
frame of :mod:`juggle.model.wam4` (floor origin below the shoulder, x forward, y left, z up).
``juggle config doc`` prints this reference as a table; ``docs/configuration.md`` is that output.
The sections of the lab hardware (:mod:`juggle.config.hardware`), the live system
(:mod:`juggle.config.runtime`), the partner and study (:mod:`juggle.config.partner`) and the
planner (:mod:`juggle.config.planner`) live in modules of their own; :class:`Config` assembles all.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from juggle.config.fields import (
    ConfigError,
    check_polygon,
    join_key,
    require_below,
    section,
    setting,
)
from juggle.config.hardware import CanConfig, NatNetConfig
from juggle.config.partner import PartnerConfig, StudyConfig
from juggle.config.planner import PlanConfig, PlannerConfig
from juggle.config.runtime import RuntimeConfig
from juggle.model import wam4

_REST = tuple(round(v, 6) for v in wam4.REST_Q)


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
        (5000.0, 5000.0, 5000.0, 5000.0), "Joint jerk limits [rad/s^3] (the public juggling "
        "code uses 1e5, effectively none).", length=4, gt=0
    )
    tau_max: tuple[float, ...] = setting(
        wam4.TAU_MAX, "Joint torque limits [N m] (the controller's clip).", length=4, gt=0
    )

    def validate(self, prefix: str) -> None:
        require_below(self.q_min, self.q_max, join_key(prefix, "q_min"), join_key(prefix, "q_max"))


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
                    f"{join_key(prefix, 'rest_q')}[{i}] = {q:g}: must lie within the joint limits "
                    f"[{lo:g}, {hi:g}]"
                )


@dataclass(frozen=True)
class BallsConfig:
    """The juggling balls (Russian-style: soft shell, filled, hardly bounce)."""

    count: int = setting(3, "Number of balls in play.", ge=1, le=8)
    radius: float = setting(0.034, "Ball radius [m] (68 mm balls).", gt=0, le=0.06)
    mass: float = setting(0.115, "Ball mass [kg].", gt=0)
    drag_coefficient: float = setting(
        0.47, "Aerodynamic drag coefficient C_d of a ball (sphere: 0.47; 0 switches drag off). "
        "Quadratic drag, a = -k |v| v with k = rho C_d pi r^2 / (2 m).", ge=0, le=2,
    )
    air_density: float = setting(1.2, "Air density rho [kg/m^3].", ge=0)

    @property
    def drag_k(self) -> float:
        """Quadratic drag constant k [1/m]: the deceleration is k |v|^2 along -v."""
        return self.air_density * self.drag_coefficient * math.pi * self.radius**2 / (
            2.0 * self.mass)


@dataclass(frozen=True)
class CatchConfig:
    """Where the robot catches: a horizontal plane and its reachable region on it."""

    plane_z: float = setting(1.0, "Height of the horizontal catch plane [m].", gt=0)
    workspace: tuple[tuple[float, ...], ...] = setting(
        ((0.10, -0.55), (0.35, -0.55), (0.50, -0.45), (0.68, -0.25), (0.68, 0.25),
         (0.50, 0.45), (0.35, 0.50), (0.10, 0.50)),
        "Where the robot catches: a convex polygon of (x, y) vertices [m] on the plane, "
        "counter-clockwise; a ball predicted to come down outside is not tried. The default "
        "lies 0.05-0.1 m inside the catch points the planner reaches from rest "
        "(juggle.study.ceiling.reach_scan, `python tools/bench.py study_ceiling`, 2026-12-21); "
        "until then it was partner.targets' polygon (0.37 m^2, now 0.54).",
        min_length=3,
    )

    def validate(self, prefix: str) -> None:
        check_polygon(join_key(prefix, "workspace"), self.workspace)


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
class TrackingConfig:
    """Ball tracking: association, the switching Kalman filter, phases and prediction."""

    gate: float = setting(
        16.27, "Association gate on the squared Mahalanobis distance (chi^2, 3 dof; 16.27 is "
        "99.9%).", gt=0,
    )
    birth_frames: int = setting(
        3, "Consecutive frames a new marker must persist before it becomes a ball track "
        "(single-frame ghosts never do).", ge=1, le=50,
    )
    coast_time: float = setting(
        0.25, "How long a ball in flight is predicted through missing frames before its "
        "track ends [s].", gt=0,
    )
    held_coast_time: float = setting(
        1.5, "The same for a held ball (hands occlude markers) [s].", gt=0,
    )
    carry_noise: float = setting(
        0.25, "Carry model: random-walk position noise density [m/sqrt(s)]; per 10 ms frame "
        "a standard deviation of 2.5 cm, high next to the flight model (as the paper says) yet "
        "below the spacing of two balls in one hand.", gt=0,
    )
    flight_noise: float = setting(
        0.5, "Flight model: white acceleration noise density [m/s^1.5] (covers drag and "
        "spin).", gt=0,
    )
    robot_radius: float = setting(
        0.15, "A ball closer than this to the funnel origin is carried by the robot [m].", gt=0,
    )
    robot_hysteresis: float = setting(
        0.05, "It counts as released only beyond robot_radius + this [m].", ge=0,
    )
    partner_margin: float = setting(
        0.10, "Hysteresis of the partner region: a held ball leaves it only this far outside "
        "[m].", ge=0,
    )
    floor_z: float = setting(0.10, "Below this height a ball has fallen to the ground [m].")
    min_speed: float = setting(
        0.5, "A new track starts in flight only above this speed [m/s].", ge=0,
    )
    release_speed: float = setting(
        2.0, "A held ball whose last release_samples measurements follow one free-flight "
        "parabola faster than this has been thrown, even inside the partner region [m/s].",
        gt=0,
    )
    min_return_time: float = setting(
        0.25, "A ball thrown toward the robot counts as back in the partner's hand uncaught "
        "only after this long in flight [s]; sooner, the release test fired in the throw's "
        "windup (the hand still carries the ball on) and the ball is still leaving.", ge=0,
    )
    release_samples: int = setting(
        5, "Measurements that must follow the parabola to detect a release.", ge=3, le=20,
    )
    fit_window: int = setting(
        200, "Most recent measurements of the current flight used by the touchdown fit.", ge=3,
    )
    min_fit_samples: int = setting(
        4, "Measurements a flight needs before it gets a touchdown prediction.", ge=3,
    )
    volume_min: tuple[float, ...] = setting(
        (-5.0, -5.0, -1.0), "Markers outside this box are rejected, lower corner [m].", length=3
    )
    volume_max: tuple[float, ...] = setting(
        (5.0, 5.0, 5.0), "Upper corner of that box [m].", length=3
    )
    max_speed: float = setting(
        15.0, "Plausibility gate before the tracker: a marker farther than max_speed x the "
        "time since a recent frame (+ gate_margin) from all of that frame's markers is a "
        "jump no thrown ball makes, held back (it passes from its second frame on) [m/s].",
        gt=0,
    )
    gate_margin: float = setting(
        0.03, "Slack added to the plausibility gate's reach (noise, jitter) [m].", ge=0,
    )

    def validate(self, prefix: str) -> None:
        require_below(self.volume_min, self.volume_max, join_key(prefix, "volume_min"),
                       join_key(prefix, "volume_max"))
        if self.min_fit_samples > self.fit_window:
            raise ConfigError(
                f"{join_key(prefix, 'min_fit_samples')} = {self.min_fit_samples}: must not exceed "
                f"{join_key(prefix, 'fit_window')} = {self.fit_window}"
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
    friction_speed: float | None = setting(
        0.05, "Coulomb friction compensation in the feedforward: f tanh(qd_d / this) with the "
        "model's joint friction f [rad/s]; null switches it off (the paper: inverse dynamics "
        "only).", gt=0,
    )
    payload_compensation: bool = setting(
        True, "During the carry (catch to release) the feedforward also accelerates the seated "
        "ball (balls.mass at the funnel origin, J^T m (xdd - g)); without it the ball's load "
        "leaves about 10 mrad of lag on J1 at the release.",
    )
    stale_after: float = setting(
        0.006, "A measured joint state older than this is stale: the controller stops safely "
        "[s] (3 periods at 500 Hz).", gt=0,
    )
    spin: float = setting(
        0.0003, "juggle run: the control loop sleeps until this long before each tick, then "
        "busy-waits [s] (a period error of a few us instead of about 0.1 ms); 0 sleeps only, "
        "which leaves that share of the CPU to the process beside it (the planner, on a "
        "2-core machine).", ge=0, le=0.002,
    )
    velocity_margin: float = setting(
        1.2, "A measured joint speed above this multiple of robot.limits.qd_max stops the arm "
        "safely.", ge=1,
    )
    stop_damping: tuple[float, ...] = setting(
        (10.0, 10.0, 10.0, 10.0), "Safe stop, first stage: joint damping [N m s/rad] on top of "
        "gravity compensation.", length=4, gt=0,
    )
    still_speed: float = setting(
        0.05, "Safe stop: the arm counts as still below this joint speed on every joint "
        "[rad/s] ...", gt=0,
    )
    still_time: float = setting(0.1, "... held for this long; then it holds [s].", ge=0)
    stop_timeout: float = setting(
        2.0, "Safe stop: damping ends after this long even if the arm is not still [s].", gt=0
    )
    hold_time: float = setting(
        0.5, "Safe stop: the arm holds its stopped pose this long before it idles [s].", ge=0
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
class SimConfig:
    """The MuJoCo simulation."""

    timestep: float = setting(0.001, "Physics time step [s] (500 Hz or finer).", gt=0, le=0.002)
    seed: int = setting(0, "Seed of every random draw in a session.", ge=0)
    throws: int = setting(60, "Partner throws toward the robot in a session.", ge=1)
    collisions: bool = setting(True, "Ball-ball collisions (the paper's ablation switches them "
                               "off).")
    measured_latency: bool = setting(
        False, "A new plan takes effect after its measured compute time (not deterministic: "
        "it depends on the machine) instead of planner.latency.",
    )
    settle_time: float = setting(
        2.0, "Simulated time after the last partner throw before a session ends [s].", ge=0
    )
    ball_solref: tuple[float, ...] = setting(
        (0.005, 1.0), "MuJoCo solref (time constant [s], damping ratio) of the contacts of "
        "balls and funnel: critically damped, so a ball settles instead of bouncing, like a "
        "Russian juggling ball (the time constant must stay above 2 sim.timestep).", length=2,
    )
    ball_friction: float = setting(
        0.3, "Sliding friction of balls on the funnel (MuJoCo takes the larger of the two "
        "geoms'; the funnel is set to this too). Above tan(27 deg) = 0.51 a ball can wedge in "
        "the funnel's cone and ride out with it at the release.", gt=0,
    )


@dataclass(frozen=True)
class SweepConfig:
    """The paper's simulation ablation (IV-B): throw frequency x ball-ball collisions x
    collision-aware throwing."""

    frequencies: tuple[float, ...] = setting(
        (0.27, 0.4, 0.5, 0.55, 0.65, 0.82, 0.95, 1.09, 1.23, 1.366), "Throw frequencies "
        "toward the robot [Hz]; the default spans the 1- to 5-ball regimes (n / "
        "partner.cycle_time: 0.27, 0.55, 0.82, 1.09, 1.366 Hz; the paper's stops at 4).",
        min_length=1, gt=0,
    )
    throws: int = setting(500, "Partner throws per point (the paper: 500).", ge=1)
    workers: int = setting(0, "Worker processes; 0: one per CPU.", ge=0)
    quick_frequencies: tuple[float, ...] = setting(
        (0.27, 0.82), "Frequencies of `juggle sweep --quick` [Hz].", min_length=1, gt=0
    )
    quick_throws: int = setting(6, "Throws per point of `juggle sweep --quick`.", ge=1)


@dataclass(frozen=True)
class FoxgloveConfig:
    """The live stream to the Foxglove app (`juggle run --foxglove`, the SDK's WebSocket
    server; `juggle export` writes the same topics to an MCAP file)."""

    enabled: bool = setting(
        False, "Stream the run live (`juggle run --foxglove` sets it): a `foxglove` process "
        "reads the channels as the logger does and serves them; it is off the control path, "
        "and its death or stall is noted without stopping the run."
    )
    host: str = setting(
        "127.0.0.1", "Address the WebSocket server binds to (loopback: this machine only; "
        "0.0.0.0: every interface, for a viewer on another machine of the lab network)."
    )
    port: int = setting(8765, "Port of the WebSocket server (`--foxglove-port`); 0: any free "
                        "one (`juggle run` prints the address it got).", ge=0, le=65535)
    control_hz: float = setting(
        50.0, "Control ticks streamed per second (the arm's frames, joint and torque plots; "
        "the log keeps every tick, and `juggle export` writes every tick).", gt=0, le=1000
    )
    backlog: int = setting(
        1024, "Messages the server queues per viewer; a viewer slower than the stream loses "
        "the oldest beyond these (the SDK's policy: the stream itself never waits).", ge=16
    )


@dataclass(frozen=True)
class LoggingConfig:
    """Where runs write their logs."""

    dir: str = setting(
        "logs", "Directory of the run logs; each run writes a subdirectory named by its start "
        "time. A relative path is relative to the working directory."
    )
    series: bool = setting(
        True, "The lockstep session (`juggle sim`, `juggle study`) also writes the live run's "
        "channels (frames, truth, tracks, events, decisions, plans, control, joints, throws: "
        "`juggle export` turns them into MCAP), about 0.4 MB a second of simulated time; false: "
        "events, throws and the summary only."
    )


@dataclass(frozen=True)
class Config:
    """The whole configuration."""

    robot: RobotConfig = section(RobotConfig, "The arm.")
    balls: BallsConfig = section(BallsConfig, "The balls.")
    catch: CatchConfig = section(CatchConfig, "The catch plane and workspace.")
    throw: ThrowConfig = section(ThrowConfig, "The robot's throws.")
    partner: PartnerConfig = section(PartnerConfig, "The partner.")
    study: StudyConfig = section(StudyConfig, "The trial protocol of the user study.")
    tracking: TrackingConfig = section(TrackingConfig, "Ball tracking.")
    control: ControlConfig = section(ControlConfig, "The controller.")
    mocap: MocapConfig = section(MocapConfig, "Motion capture.")
    planner: PlannerConfig = section(PlannerConfig, "The planner.")
    plan: PlanConfig = section(PlanConfig, "The instance of `juggle plan`.")
    sim: SimConfig = section(SimConfig, "The simulation.")
    sweep: SweepConfig = section(SweepConfig, "The ablation sweep of `juggle sweep`.")
    logging: LoggingConfig = section(LoggingConfig, "Run logs.")
    foxglove: FoxgloveConfig = section(FoxgloveConfig, "The live stream to Foxglove.")
    natnet: NatNetConfig = section(NatNetConfig, "OptiTrack NatNet.")
    runtime: RuntimeConfig = section(RuntimeConfig, "The live system (`juggle run`).")
    can: CanConfig = section(CanConfig, "The WAM over CAN (`runtime.robot: can`).")

    def validate(self, prefix: str) -> None:
        """Checks across sections (each section has checked itself)."""
        p = self.partner
        if p.model == "human":
            release = [t + o for t, o in zip(self.throw.target, p.human.release_offset,
                                             strict=True)]
            if not all(lo <= v <= hi for lo, v, hi in zip(p.region_min, release, p.region_max,
                                                          strict=True)):
                raise ConfigError(
                    f"{join_key(prefix, 'partner.human.release_offset')} = "
                    f"{list(p.human.release_offset)}: the release point throw.target + offset "
                    f"= {[round(v, 3) for v in release]} must lie in the partner region "
                    f"{list(p.region_min)} .. {list(p.region_max)}"
                )
        rt, c = self.runtime, self.can
        if rt.world == "sim" and rt.robot == "can" and c.interface != "juggle_shm":
            raise ConfigError(
                f"{join_key(prefix, 'can.interface')} = {c.interface!r}: with "
                f"{join_key(prefix, 'runtime.world')} = 'sim' and "
                f"{join_key(prefix, 'runtime.robot')} = 'can' the WAM is the sim process's "
                f"emulator, which answers only on juggle_shm; for the lab's adapter set "
                f"runtime.world: lab"
            )

"""The catch-and-throw planning problem (paper III-B, eqs. 1-5) as a value.

One joint trajectory of the 4-DoF arm from the current joint state, through the catch at the
predicted touchdown, the carry and the release, then follow-through and recovery to rest,
minimising ``int |qdd|^2 + lambda |qddd|^2 dt`` subject to:

- catch at t_TD: ``x = b_TD``, ``xd = 0``, ``xdd = 0`` (x: the funnel frame origin);
- carry, t in [t_TD, t_TO): ``(xdd - g) . e_h >= a_min`` (the ball stays seated);
- release at t_TO: ``xdd = g`` and ``x + xd T + g T^2 / 2 = b*`` (the ballistic target);
- clean release: for t in (t_TO, t_TO + epsilon] the ball's path stays within the cone of
  half-angle alpha around e_h from the funnel origin;
- joint position, velocity, acceleration and jerk limits; torque limits (inverse dynamics) over
  the carry, the release and the release window;
- recovery: at the end the arm rests at the rest configuration.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from juggle.config.schema import Config
from juggle.model.limits import JointLimits
from juggle.planning.grid import GridShape

# Margins of the knots inside the limits: the joint cubics between knots may bulge a little
# beyond their knot values; the dense check (verify.py) holds them to the full limits.
Q_MARGIN = 0.005  # [rad] inside the position limits
SPEED_MARGIN = 0.985  # fraction of the speed limit
TORQUE_MARGIN = 0.985  # fraction of the torque limit


@dataclass(frozen=True)
class PlannerSettings:
    """Everything about planning that does not change from one ball to the next."""

    shape: GridShape
    carry_time: float
    recovery_time: float
    cone_time: float
    cos_cone: float
    cone_facets: int
    cos_align: float
    release_separation: float
    a_min: float
    jerk_weight: float
    flight_time: float
    target: np.ndarray
    rest_q: np.ndarray
    limits: JointLimits
    tolerance: float
    optimality_tolerance: float
    max_iterations: int
    max_iterations_warm: int
    kernels: str = "auto"
    rti_tolerance: float = 0.0
    max_step: float = 0.0
    library_iterations: int = 10

    @property
    def cone_slope(self) -> float:
        """tan of the inscribed pyramid's face angle: tan(alpha) cos(pi / facets)."""
        alpha = float(np.arccos(self.cos_cone))
        return float(np.tan(alpha) * np.cos(np.pi / self.cone_facets))

    @property
    def facet_angles(self) -> np.ndarray:
        """(F,) directions of the pyramid's face normals around the funnel axis [rad]."""
        return 2.0 * np.pi * np.arange(self.cone_facets) / self.cone_facets

    @classmethod
    def from_config(cls, cfg: Config) -> PlannerSettings:
        p = cfg.planner
        return cls(
            shape=GridShape(p.n_approach, p.n_carry, p.n_recovery, p.n_cone),
            carry_time=p.carry_time, recovery_time=p.recovery_time, cone_time=p.cone_time,
            cos_cone=float(np.cos(np.deg2rad(p.cone_half_angle))), cone_facets=p.cone_facets,
            cos_align=float(np.cos(np.deg2rad(p.catch_alignment))),
            release_separation=p.release_separation,
            a_min=p.carry_acceleration,
            jerk_weight=p.jerk_weight, flight_time=cfg.throw.flight_time,
            target=np.array(cfg.throw.target), rest_q=np.array(cfg.robot.rest_q),
            limits=JointLimits.from_config(cfg.robot.limits), tolerance=p.tolerance,
            optimality_tolerance=p.optimality_tolerance,
            max_iterations=p.max_iterations, max_iterations_warm=p.max_iterations_warm,
            kernels=p.kernels, rti_tolerance=p.rti_tolerance, max_step=p.max_step,
            library_iterations=p.library_iterations,
        )


@dataclass(frozen=True)
class CatchThrowProblem:
    """One instance: start time and joint state, the catch (time and point), the throw target.

    Attributes:
        t0: start time [s]. q0, qd0, qdd0: (4,) joint state at t0.
        t_catch: predicted touchdown time [s]. catch: (3,) touchdown point [m].
        target: (3,) ballistic target of the throw [m] (default: the settings' target).
        incoming: (3,) the ball's velocity at the touchdown [m/s], or None; with it the funnel
        axis at the catch must lie within the settings' alignment angle of ``-incoming``.
        carry_time: catch to release [s], or None: the settings' (adaptive carry,
        :mod:`juggle.planning.carry`). flight_time: release to the target [s], or None: the
        settings' (collision avoidance, :mod:`juggle.planning.avoidance`).
        caught: the ball is already in the funnel (a throw replanned during the carry,
        :meth:`juggle.planning.online.OnlinePlanner.rethrow`): the catch rows are free, and
        the approach phase ``[t0, t_catch]`` is a short stretch of the carry (``t_catch`` a
        little after ``t0``; ``catch`` and ``incoming`` are not used).
    """

    t0: float
    q0: np.ndarray
    qd0: np.ndarray
    qdd0: np.ndarray
    t_catch: float
    catch: np.ndarray
    target: np.ndarray | None = None
    incoming: np.ndarray | None = None
    carry_time: float | None = None
    flight_time: float | None = None
    caught: bool = False

    def flight_time_in(self, settings: PlannerSettings) -> float:
        """The throw's flight time [s]: this problem's, or the settings'."""
        return settings.flight_time if self.flight_time is None else self.flight_time

    @property
    def start_state(self) -> np.ndarray:
        """(12,) q, qd, qdd at t0."""
        return np.concatenate([self.q0, self.qd0, self.qdd0])


# How far the start state may lie outside the joint limits: the controller tracks a plan to
# within a little; a start further out is a fault upstream, not something to plan from.
START_SLACK_Q = 0.02  # [rad]
START_SLACK_RATE = 1.05  # fraction of the speed and acceleration limits


def problem_error(problem: CatchThrowProblem, settings: PlannerSettings) -> str | None:
    """Why ``problem`` cannot be planned (one line naming the field and its value), or None.

    Checks shapes and finiteness of every field, and the start state against the joint limits
    (within START_SLACK_Q and START_SLACK_RATE)."""
    fields: dict[str, object] = {"t0": problem.t0, "t_catch": problem.t_catch,
                                 "q0": problem.q0, "qd0": problem.qd0, "qdd0": problem.qdd0,
                                 "catch": problem.catch}
    if problem.target is not None:
        fields["target"] = problem.target
    if problem.incoming is not None:
        fields["incoming"] = problem.incoming
    sizes = {"t0": 1, "t_catch": 1, "q0": 4, "qd0": 4, "qdd0": 4, "catch": 3, "target": 3,
             "incoming": 3}
    for name, value in fields.items():
        try:
            a = np.asarray(value, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            return f"{name} = {value!r}: not a number array"
        if a.size != sizes[name]:
            return f"{name} has {a.size} values, expected {sizes[name]}"
        if not np.all(np.isfinite(a)):
            return f"{name} = {np.array2string(a, precision=3)}: not finite"
    if problem.carry_time is not None and not (
            math.isfinite(problem.carry_time) and 0.05 < problem.carry_time <= 2.0):
        return f"carry_time = {problem.carry_time!r}: expected a time in (0.05, 2] s"
    if problem.flight_time is not None and not (
            math.isfinite(problem.flight_time) and 0.2 <= problem.flight_time <= 3.0):
        return f"flight_time = {problem.flight_time!r}: expected a time in [0.2, 3] s"
    if problem.incoming is not None and not np.linalg.norm(problem.incoming) > 1e-6:
        return "incoming = 0: the ball's velocity at the touchdown has no direction"
    lim = settings.limits
    q = np.asarray(problem.q0, dtype=float)
    out = (q < lim.q_min - START_SLACK_Q) | (q > lim.q_max + START_SLACK_Q)
    if out.any():
        j = int(np.flatnonzero(out)[0])
        return (f"start position of joint {j + 1} = {q[j]:.3f} rad is outside its limits "
                f"[{lim.q_min[j]:.3f}, {lim.q_max[j]:.3f}]")
    for name, value, cap in (("speed", problem.qd0, lim.qd_max),
                             ("acceleration", problem.qdd0, lim.qdd_max)):
        v = np.abs(np.asarray(value, dtype=float))
        over = v > START_SLACK_RATE * cap
        if over.any():
            j = int(np.flatnonzero(over)[0])
            return (f"start {name} of joint {j + 1} = {v[j]:.3f} is beyond its limit "
                    f"{cap[j]:.3f}")
    return None


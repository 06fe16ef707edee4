"""Dense checks of a planned trajectory: every constraint between the knots too.

The optimiser enforces its constraints at the knots; between them the joint cubics can bulge.
:func:`verify` reports the worst excess of each hard limit (joint position, speed,
acceleration, jerk, torque) and of each task constraint (catch, carry, release, cone, rest)
over the whole trajectory: the joint limits exactly (each interval's cubic position, quadratic
speed and linear acceleration at their extrema, :func:`joint_extremes`), the torques and the
task constraints sampled every ``step`` seconds (and at every knot) from the catch (a throw
replanned in the carry: its start) to the end of the release window, where they apply.
A plan with a hard-limit excess is not handed to the controller.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from juggle.model.chain import ChainKinematics
from juggle.model.dynamics import Dynamics
from juggle.model.kinematics import Kinematics
from juggle.model.knots import EZ, TAU, XD, XDD, KnotModel, X
from juggle.planning.constraints import incoming_direction
from juggle.planning.problem import CatchThrowProblem, PlannerSettings
from juggle.planning.trajectory import NJ, JointTrajectory
from juggle.tracking.ballistics import GRAVITY

HARD = ("position", "speed", "acceleration", "jerk", "torque")
# Relative slack on the hard limits in the dense check (the knots keep 1.5 % of margin).
_SLACK = 1e-3
# Tolerances of the task constraints in the dense check (their units, see Verification).
# The optimiser holds them at the knots to its tolerance (1e-6); between the knots (50 ms apart
# in the carry) the carry and cone rows may dip: the specific force along the funnel axis by up
# to 0.4 m/s^2 below a_min = 3 m/s^2 (seen on 1 of 30 replanned catches; the ball stays pressed
# into the funnel), the ball's direction by under a degree (random instances,
# tests/planning/test_planner.py).
TASK_TOLERANCE = {
    "catch_position": 1e-4, "catch_velocity": 1e-3, "catch_acceleration": 1e-2,
    "release_acceleration": 1e-2, "release_target": 1e-3, "carry": 0.5, "cone": 0.02,
    "separation": 1e-3, "catch_alignment": 1e-4, "rest": 1e-4,
}
# The unit of each task constraint's excess (Verification.excess), for printing.
TASK_UNITS = {
    "catch_position": "m", "catch_velocity": "m/s", "catch_acceleration": "m/s^2",
    "release_acceleration": "m/s^2", "release_target": "m", "carry": "m/s^2", "cone": "rad",
    "separation": "m", "catch_alignment": "cosine", "rest": "rad, rad/s",
}
_APART = 1e-9  # [m]: ball and funnel origin closer than this have no direction (round-off)


@dataclass(frozen=True)
class Verification:
    """Worst excess per constraint (<= 0: holds; units of the constraint), over dense samples.

    Hard limits are relative excesses (0.01 = 1 % over the limit); task constraints are in
    their own units: catch position [m], velocity [m/s], acceleration [m/s^2]; carry [m/s^2]
    below a_min; release acceleration [m/s^2] and landing miss [m]; cone [rad] beyond alpha;
    separation [m] short of a_sep tau^2 / 2; catch alignment (cosine) short of cos(beta);
    rest [rad or rad/s].
    """

    excess: dict[str, float]
    samples: int

    @property
    def ok(self) -> bool:
        """No hard limit is exceeded beyond the check's slack."""
        return all(self.excess[k] <= _SLACK for k in HARD)

    @property
    def task_ok(self) -> bool:
        """Every task constraint holds within :data:`TASK_TOLERANCE`."""
        return all(self.excess[k] <= tol for k, tol in TASK_TOLERANCE.items())

    def worst(self) -> str:
        """The worst hard-limit excess, as text."""
        k = max(HARD, key=lambda name: self.excess[name])
        return f"{k} limit exceeded by {100 * self.excess[k]:.2f} %"


def carry_requirement(t: np.ndarray, traj: JointTrajectory,
                      settings: PlannerSettings) -> np.ndarray:
    """The least specific force along the funnel axis [m/s^2] at carry times ``t``: a_min up
    to the last carry knot, then 0 (the force must fall to zero at the release, xdd = g)."""
    t_last = float(traj.knots[settings.shape.k_release - 1])
    return np.where(np.asarray(t) <= t_last + 1e-9, settings.a_min, 0.0)


def joint_extremes(traj: JointTrajectory) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                   np.ndarray]:
    """The exact extremes over the whole trajectory, per joint (4,) each: the lowest and
    highest position [rad] and the largest speed and acceleration magnitudes [rad/s],
    [rad/s^2]. On each interval the position is a cubic, the speed a quadratic and the
    acceleration linear in time: their extremes lie at the interval's ends or where the
    derivative vanishes inside it."""
    s, u = traj.states[:-1], traj.jerks
    h = np.diff(traj.knots)[:, None]
    q, qd, qdd = s[:, :NJ], s[:, NJ:2 * NJ], s[:, 2 * NJ:]
    end = traj.states
    q_lo = end[:, :NJ].min(axis=0)
    q_hi = end[:, :NJ].max(axis=0)
    v_abs = np.abs(end[:, NJ:2 * NJ]).max(axis=0)
    a_abs = np.abs(end[:, 2 * NJ:]).max(axis=0)
    # speed extremum inside an interval: qdd + u tau = 0
    with np.errstate(divide="ignore", invalid="ignore"):
        tau = np.where(u != 0.0, -qdd / u, -1.0)
    inside = (tau > 0.0) & (tau < h)
    tv = np.where(inside, tau, 0.0)
    v_in = np.where(inside, np.abs(qd + qdd * tv + 0.5 * u * tv * tv), 0.0)
    v_abs = np.maximum(v_abs, v_in.max(axis=0))
    # position extrema inside: qd + qdd tau + u tau^2 / 2 = 0
    a2, b, c = 0.5 * u, qdd, qd
    with np.errstate(divide="ignore", invalid="ignore"):
        disc = b * b - 4.0 * a2 * c
        root = np.sqrt(np.maximum(disc, 0.0))
        quad = np.abs(a2) > 1e-12 * (np.abs(b) + 1.0)
        r1 = np.where(quad, (-b - root) / (2.0 * a2), np.where(b != 0.0, -c / b, -1.0))
        r2 = np.where(quad, (-b + root) / (2.0 * a2), -1.0)
    for r in (r1, r2):
        ok = (disc >= 0.0) & (r > 0.0) & (r < h)
        tr = np.where(ok, r, 0.0)
        qr = q + tr * (qd + tr * (0.5 * qdd + tr / 6.0 * u))
        q_lo = np.minimum(q_lo, np.where(ok, qr, np.inf).min(axis=0))
        q_hi = np.maximum(q_hi, np.where(ok, qr, -np.inf).max(axis=0))
    return q_lo, q_hi, v_abs, a_abs


def verify(traj: JointTrajectory, problem: CatchThrowProblem, settings: PlannerSettings,
           kin: Kinematics, dyn: Dynamics, step: float = 0.002,
           chain: ChainKinematics | None = None, knots: KnotModel | None = None) -> Verification:
    """Check ``traj`` against ``problem`` and the limits (see the module docstring); task
    constraints and torques sampled every ``step`` [s] and at every knot. ``knots``: the
    kernels that evaluate the funnel and the torques at the samples (numpy ones on ``kin``'s
    model if not given; ``chain`` is not used and kept for callers of the older
    signature)."""
    if knots is None:
        knots = KnotModel(kin.robot, "numpy")
    lim = settings.limits
    ex: dict[str, float] = {}
    q_lo, q_hi, v_abs, a_abs = joint_extremes(traj)
    ex["position"] = float(np.max(np.maximum(q_hi - lim.q_max, lim.q_min - q_lo)
                                  / (lim.q_max - lim.q_min)))
    ex["speed"] = float(np.max(v_abs / lim.qd_max - 1.0))
    ex["acceleration"] = float(np.max(a_abs / lim.qdd_max - 1.0))
    ex["jerk"] = float(np.max(np.abs(traj.jerks) / lim.qddd_max - 1.0))
    t_to, t_td = traj.t_release, traj.t_catch
    # a throw replanned in the carry (problem.caught) is labelled as caught at its start
    # (Planner): its ball is checked seated from there
    # one evaluation of the funnel and the torques from the catch to the end of the release
    # window, every step and at the knots (with the exact catch and release instants first)
    t_end = t_to + settings.cone_time + 1e-9
    grid = np.arange(t_td, t_end, step)
    k = traj.knots
    tw = np.unique(np.concatenate([grid, k[(k >= t_td) & (k <= t_end)]]))
    tw = np.concatenate([[t_td, t_to], tw])
    qw, qdw, qddw, _ = traj.sample_many(tw)
    v = knots.values(np.hstack([qw, qdw, qddw]))
    catch, rel, v = v[0], v[1], v[2:]
    tw = tw[2:]
    ex["torque"] = (float(np.max(np.abs(v[:, TAU]) / lim.tau_max - 1.0)) if v.shape[0]
                    else -1.0)
    # task constraints
    if problem.caught:
        ex["catch_position"] = ex["catch_velocity"] = ex["catch_acceleration"] = -np.inf
    else:
        ex["catch_position"] = float(np.linalg.norm(catch[X] - problem.catch))
        ex["catch_velocity"] = float(np.linalg.norm(catch[XD]))
        ex["catch_acceleration"] = float(np.linalg.norm(catch[XDD]))
    ex["release_acceleration"] = float(np.linalg.norm(rel[XDD] - GRAVITY))
    target = settings.target if problem.target is None else problem.target
    big_t = problem.flight_time_in(settings)
    land = rel[X] + rel[XD] * big_t + 0.5 * GRAVITY * big_t**2
    ex["release_target"] = float(np.linalg.norm(land - target))
    # carry: at least carry_requirement (the ball seated)
    carry = (tw >= t_td) & (tw < t_to)
    cone = (tw > t_to + 1e-6) & (tw <= t_to + settings.cone_time + 1e-9)
    seat = ((v[carry][:, XDD] - GRAVITY) * v[carry][:, EZ]).sum(axis=1)
    need = carry_requirement(tw[carry], traj, settings)
    ex["carry"] = float(np.max(need - seat)) if seat.size else -np.inf
    tau = (tw[cone] - t_to)[:, None]
    ball = rel[X] + rel[XD] * tau + 0.5 * GRAVITY * tau * tau
    d = ball - v[cone][:, X]
    axis = v[cone][:, EZ]
    dist = np.linalg.norm(d, axis=1)
    apart = dist > _APART  # closer, the direction from the funnel to the ball is round-off
    cos = (d[apart] * axis[apart]).sum(axis=1) / dist[apart]
    angle = np.arccos(np.clip(cos, -1.0, 1.0))
    ex["cone"] = float(np.max(angle - np.arccos(settings.cos_cone))) if angle.size else -np.inf
    rise = (d * axis).sum(axis=1)  # how far the ball is above the funnel origin
    need_rise = 0.5 * settings.release_separation * tau[:, 0] ** 2
    ex["separation"] = float(np.max(need_rise - rise)) if rise.size else -np.inf
    if problem.incoming is None or problem.caught:
        ex["catch_alignment"] = -np.inf
    else:
        ex["catch_alignment"] = float(settings.cos_align - catch[EZ]
                                      @ incoming_direction(problem))
    end = traj.states[-1]
    ex["rest"] = float(max(np.abs(end[:NJ] - settings.rest_q).max(), np.abs(end[NJ:]).max()))
    return Verification(ex, int(tw.size))

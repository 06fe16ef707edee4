"""The planner: problem in, checked plan out.

:meth:`Planner.plan` transcribes a :class:`CatchThrowProblem` onto its time grid, builds an
initial guess (cold: joint-space quintics through an inverse-kinematics catch pose and a release
velocity that reaches the target; warm: the previous plan resampled on the re-timed grid), runs
the SQP and checks the result densely. A plan comes back as a :class:`Plan` whose ``status`` says
``converged``, ``real_time`` (a replan stopped by the real-time tolerance), ``iteration_cap``
(with the remaining violation) or ``failed``; only a plan that
passed the dense limit check has a ``trajectory`` (a failed one never reaches the controller).
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.optimize import least_squares

from juggle.model.chain import ChainKinematics
from juggle.model.dynamics import Dynamics
from juggle.model.kinematics import Kinematics
from juggle.model.knots import KnotModel
from juggle.model.robot import RobotModel
from juggle.planning.constraints import TaskRows
from juggle.planning.grid import TimeGrid, make_grid
from juggle.planning.library import PlanLibrary
from juggle.planning.problem import CatchThrowProblem, PlannerSettings, problem_error
from juggle.planning.spline import SplineMap
from juggle.planning.sqp import (
    CONVERGED,
    FAILED,
    ITERATION_CAP,
    REAL_TIME,
    SolveStats,
    SQPSolver,
)
from juggle.planning.trajectory import NJ, NS, JointTrajectory
from juggle.planning.transcription import Transcription
from juggle.planning.verify import Verification, verify
from juggle.tracking.ballistics import GRAVITY, velocity_to


@dataclass(frozen=True)
class Plan:
    """A planner result.

    Attributes:
        status: ``converged``, ``real_time``, ``iteration_cap`` or ``failed``. trajectory: the
        plan for the
        controller, or None when it failed (or failed the dense check). grid: knot times.
        stats: solve statistics. verification: the dense check. release: ball position and
        velocity at release [m, m/s], (3,) each. problem: what was solved. multipliers:
        (m,) of the task rows; qp_multipliers: of every row of the last QP (a replan's first
        active set). start: where the solve started: ``warm`` (the previous
        plan), ``library`` (the plan library's nearest plan), ``cold`` (the quintic guess)
        or ``cold after library`` (the library start gave no usable plan).
    """

    status: str
    trajectory: JointTrajectory | None
    grid: TimeGrid
    stats: SolveStats
    verification: Verification | None
    release: tuple[np.ndarray, np.ndarray] | None
    problem: CatchThrowProblem
    multipliers: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))
    start: str = ""
    qp_multipliers: np.ndarray | None = field(repr=False, default=None)

    @property
    def ok(self) -> bool:
        """True if the controller may run it."""
        return self.trajectory is not None

    def ball_path(self, t: np.ndarray) -> np.ndarray:
        """The thrown ball's predicted position (T, 3) at times ``t`` after the release."""
        if self.release is None:
            raise ValueError("no release in a failed plan")
        x, v = self.release
        tau = np.asarray(t, dtype=float)[:, None] - self.grid.t_release
        return x + v * tau + 0.5 * GRAVITY * tau * tau


WARM, LIBRARY, COLD, COLD_AFTER_LIBRARY = "warm", "library", "cold", "cold after library"
# SQP iteration cap of a throw replanned in the carry: from the current plan, a release 0.05-0.1 s
# later and a target 0.1 m away took 4-7 iterations on most random instances; those that took
# more mostly failed anyway, and the release is at most a few hundred ms away
RETHROW_ITERATIONS = 12
REACH_TOLERANCE = 0.01  # [m]: a catch point the upright funnel cannot get closer to is refused


class Planner:
    """Plans catch-and-throw trajectories for one robot and one set of settings."""

    def __init__(self, robot: RobotModel, settings: PlannerSettings) -> None:
        self.robot = robot
        self.settings = settings
        self.chain = ChainKinematics(robot)
        self.kin = Kinematics(robot)
        self.dyn = Dynamics(robot)
        self.knots = KnotModel(robot, settings.kernels)
        self.rows = TaskRows(settings.shape, settings, self.knots)
        self.tr = Transcription(settings.shape, settings, self.rows)
        self.solver = SQPSolver(self.rows, settings)
        self.library: PlanLibrary | None = None  # where new catches start (attach_library)

    def grid_for(self, problem: CatchThrowProblem) -> TimeGrid:
        s = self.settings
        carry = s.carry_time if problem.carry_time is None else problem.carry_time
        return make_grid(s.shape, problem.t0, problem.t_catch, carry, s.recovery_time,
                         s.cone_time)

    def plan(self, problem: CatchThrowProblem, warm: Plan | None = None,
             cold: bool = False) -> Plan:
        """Solve ``problem``; ``warm``: a previous plan to start from (a replan). Without
        one, a new catch starts from the nearest plan of :attr:`library` if there is one
        (falling back to the cold guess when that does not give a usable plan), or from the
        cold guess (``cold``: always).

        Never raises: a problem with non-finite or out-of-range values, an infeasible one, or
        a numerical failure inside the solve comes back as a ``failed`` plan whose message says
        why, and the planner stays usable for the next problem."""
        start = time.perf_counter()
        bad = problem_error(problem, self.settings)
        if bad is not None:
            return self._failed(problem, None, bad, start)
        try:
            return self._plan(problem, warm, start, cold)
        except (np.linalg.LinAlgError, ValueError, FloatingPointError, ZeroDivisionError,
                ArithmeticError) as exc:
            # a numerical failure (an SVD that does not converge on a wild guess, ...): the
            # solver's QP workspaces are reset so that the next plan starts clean
            self.solver.reset()
            return self._failed(problem, None, f"numerical failure: {exc}", start)

    def _plan(self, problem: CatchThrowProblem, warm: Plan | None, start: float,
              cold: bool) -> Plan:
        try:
            grid = self.grid_for(problem)
        except ValueError as exc:
            return self._failed(problem, None, str(exc), start)
        sm = SplineMap(grid, self.settings.jerk_weight)
        st = self.settings
        if problem.caught and (warm is None or warm.trajectory is None):
            return self._failed(problem, grid, "a throw replanned in the carry starts from "
                                "the plan that caught the ball: none given", start)
        if warm is not None and warm.trajectory is not None:
            c0 = self.continue_points(problem, sm, warm.trajectory)
            lam0 = warm.multipliers if warm.multipliers.size else None
            rti = st.rti_tolerance if st.rti_tolerance > 0 and not problem.caught else None
            cap = min(RETHROW_ITERATIONS, st.max_iterations) if problem.caught else \
                st.max_iterations_warm
            return self._solve(problem, grid, sm, c0, cap, lam0, True,
                               rti, start, WARM, qp_warm=warm.qp_multipliers)
        # a catch point near a library plan's is reachable (that plan converged): no
        # inverse kinematics to check it
        entry = None if cold or self.library is None else self.library.nearest(problem.catch)
        first: Plan | None = None
        if entry is not None:
            lib = self.library
            assert lib is not None
            c0 = self.library_points(problem, sm, entry)
            first = self._solve(problem, grid, sm, c0, st.library_iterations,
                                lib.multipliers[entry], False, None, start, LIBRARY,
                                qp_warm=lib.qp_multipliers[entry])
            # usable: converged, or stopped at the cap with every task row within the dense
            # check's tolerance (a start that needs more is solved from the cold guess)
            if first.ok and (first.status == CONVERGED or (
                    first.verification is not None and first.verification.task_ok)):
                return first
        q_catch = self.catch_pose(problem.catch, st.rest_q)
        miss = float(np.linalg.norm(self.kin.pose(q_catch).position - problem.catch))
        if miss > REACH_TOLERANCE:
            c = problem.catch
            return self._failed(problem, grid, f"catch point ({c[0]:.3f}, {c[1]:.3f}, "
                                f"{c[2]:.3f}) m is out of reach (the funnel gets within "
                                f"{miss:.3f} m of it)", start)
        c0 = sm.from_states(self.initial_states(problem, grid, q_catch))
        plan = self._solve(problem, grid, sm, c0, st.max_iterations, None, False, None, start,
                           COLD if first is None else COLD_AFTER_LIBRARY)
        if first is not None:
            plan = replace(plan, stats=_with(plan.stats, iterations=plan.stats.iterations
                                             + first.stats.iterations))
        return plan

    def _solve(self, problem: CatchThrowProblem, grid: TimeGrid, sm: SplineMap,
               c0: np.ndarray, cap: int, lam0: np.ndarray | None, warm: bool,
               rti: float | None, start: float, origin: str,
               qp_warm: np.ndarray | None = None) -> Plan:
        """The SQP from ``c0`` and the dense check of its result."""
        res = self.solver.solve(problem, grid, c0, cap, lam0=lam0, warm=warm,
                                stop_violation=rti, sm=sm, qp_warm=qp_warm)
        stats = res.stats
        if stats.status == FAILED or not np.all(np.isfinite(res.states)):
            return replace(self._failed(problem, grid, stats.message or "no finite solution",
                                        start, stats), start=origin)
        traj: JointTrajectory | None = JointTrajectory(
            grid.knots.copy(), res.states.copy(), res.jerks.copy(),
            problem.t0 if problem.caught else grid.t_catch, grid.t_release)
        assert traj is not None
        check = verify(traj, problem, self.settings, self.kin, self.dyn, knots=self.knots)
        rel = self.kin.state(*np.split(res.states[self.settings.shape.k_release], 3))
        release = (rel.x, rel.xd)
        status = stats.status
        if not check.ok:
            status = FAILED
            stats = _with(stats, status=FAILED, message=f"dense check: {check.worst()}")
            traj = None
        stats = _with(stats, total_time=time.perf_counter() - start)
        return Plan(status, traj, grid, stats, check, release, problem, res.lam, origin,
                    res.qp_lam)

    def _failed(self, problem: CatchThrowProblem, grid: TimeGrid | None, message: str,
                start: float, stats: SolveStats | None = None) -> Plan:
        s = stats or SolveStats(FAILED, 0, 0.0, 0.0, np.inf, np.nan, 0, message)
        s = _with(s, status=FAILED, message=message, total_time=time.perf_counter() - start)
        g = grid if grid is not None else TimeGrid(self.settings.shape, np.zeros(1), np.zeros(0))
        return Plan(FAILED, None, g, s, None, None, problem)

    def release_guess(self, catch: np.ndarray) -> np.ndarray:
        """Where a plan catching at ``catch`` (3,) [m] is expected to release the ball (3,)
        [m], before it is solved: the plan library's nearest plan's release point moved with
        the catch, or without a library the upright funnel 0.1 m above the catch (the cold
        guess's release pose)."""
        c = np.asarray(catch, dtype=float)
        lib = self.library
        entry = None if lib is None else lib.nearest(c)
        if lib is not None and entry is not None:
            shape = self.settings.shape
            q = lib.post[entry][shape.k_release - shape.k_catch][:NJ]
            return self.kin.pose(q).position + (c - lib.points[entry])
        return c + np.array([0.0, 0.0, 0.1])

    # ------------------------------------------------------------------ cold start
    def catch_pose(self, point: np.ndarray, q_guess: np.ndarray) -> np.ndarray:
        """Joint angles [rad] that put the funnel origin at ``point`` with the axis upright."""
        lim = self.settings.limits
        kin = self.kin

        def residual(q: np.ndarray) -> np.ndarray:
            pose = kin.pose(q)
            tilt = pose.axis - np.array([0.0, 0.0, 1.0])
            return np.concatenate([10.0 * (pose.position - point), tilt,
                                   0.05 * (q - self.settings.rest_q)])

        x0 = np.clip(q_guess, lim.q_min + 1e-3, lim.q_max - 1e-3)
        res = least_squares(residual, x0, bounds=(lim.q_min, lim.q_max), xtol=1e-10,
                            ftol=1e-10, max_nfev=200)
        return res.x

    def initial_states(self, problem: CatchThrowProblem, grid: TimeGrid,
                       q_catch: np.ndarray | None = None) -> np.ndarray:
        """Knot states (N + 1, 12) of joint-space quintics: start -> catch pose at rest ->
        release with a throwing speed -> rest configuration at rest. ``q_catch``: the catch
        pose, if already known."""
        s = self.settings
        if q_catch is None:
            q_catch = self.catch_pose(problem.catch, s.rest_q)
        q_release = self.catch_pose(problem.catch + np.array([0.0, 0.0, 0.1]), q_catch)
        _, _, jac = self.kin.fk_jacobian(q_release)
        x_rel = self.kin.pose(q_release).position
        target = s.target if problem.target is None else problem.target
        big_t = problem.flight_time_in(s)
        v_rel = velocity_to(x_rel, target, big_t)
        pinv = np.linalg.pinv(jac[:3])
        qd_rel = np.clip(pinv @ v_rel, -0.9 * s.limits.qd_max, 0.9 * s.limits.qd_max)
        # release acceleration: x'' = J q'' + J' q' = g
        bias = self.kin.state(q_release, qd_rel, np.zeros(NJ)).xdd
        qdd_rel = np.clip(pinv @ (GRAVITY - bias), -0.9 * s.limits.qdd_max,
                          0.9 * s.limits.qdd_max)
        zero = np.zeros(NJ)
        way = [
            (grid.knots[0], problem.q0, problem.qd0, problem.qdd0),
            (grid.t_catch, q_catch, zero, zero),
            (grid.t_release, q_release, qd_rel, qdd_rel),
            (grid.t_end, s.rest_q, zero, zero),
        ]
        states = np.empty((len(grid.knots), NS))
        for a, b in itertools.pairwise(way):
            m = (grid.knots >= a[0]) & (grid.knots <= b[0])
            states[m] = _quintic(a, b, grid.knots[m])
        return states

    def continue_points(self, problem: CatchThrowProblem, sm: SplineMap,
                        previous: JointTrajectory) -> np.ndarray:
        """Warm-start control points (N + 3, 4) on the re-timed grid of ``sm`` from the
        ``previous`` plan: the intervals from the catch on have the same lengths, so the
        trajectory from the catch on is the previous one, time-shifted with the catch, exactly;
        the approach from the new start state follows the previous approach, resampled, as
        closely as the spline allows (least squares), and reaches the previous catch state.
        Only what the new prediction moved is left for the SQP."""
        kc = self.settings.shape.k_catch
        knots = sm.grid.knots
        if problem.caught:
            target = rethrow_states(previous, sm.grid)
            target[0] = problem.start_state
            return sm.from_states(target)
        if previous.jerks.shape[0] != sm.n_intervals:
            target, _ = previous.shifted_to(knots)
            target[0] = problem.start_state
            return sm.from_states(target)
        target = np.empty((knots.size, NS))
        q, qd, qdd, _ = previous.sample_many(knots[:kc])
        target[:kc, :NJ], target[:kc, NJ:2 * NJ], target[:kc, 2 * NJ:] = q, qd, qdd
        target[0] = problem.start_state
        target[kc:] = previous.states[kc:]
        return sm.from_states(target, exact_from=kc)

    def warm_guess(self, problem: CatchThrowProblem, previous: Plan
                   ) -> tuple[np.ndarray, np.ndarray]:
        """A replan's initial trajectory from the ``previous`` plan (:meth:`continue_points`):
        knot states (N + 1, 12) and jerks (N, 4) (what IPOPT gets as the same warm start)."""
        assert previous.trajectory is not None
        sm = SplineMap(self.grid_for(problem), self.settings.jerk_weight)
        c0 = self.continue_points(problem, sm, previous.trajectory)
        return sm.states(c0), sm.jerks(c0)

    def library_points(self, problem: CatchThrowProblem, sm: SplineMap,
                       entry: int) -> np.ndarray:
        """A new catch's control points (N + 3, 4) from the library's plan ``entry``: from the
        catch on its states exactly (the intervals after the catch have the same lengths on
        every grid), the approach a quintic per joint from the start state to its catch
        state, fitted in least squares."""
        assert self.library is not None
        kc = self.settings.shape.k_catch
        knots = sm.grid.knots
        post = self.library.post[entry]
        target = np.empty((knots.size, NS))
        catch = post[0]
        target[:kc + 1] = _quintic(
            (knots[0], problem.q0, problem.qd0, problem.qdd0),
            (knots[kc], catch[:NJ], catch[NJ:2 * NJ], catch[2 * NJ:]), knots[:kc + 1])
        target[0] = problem.start_state
        target[kc:] = post
        return sm.from_states(target, exact_from=kc)

    def initial_guess(self, problem: CatchThrowProblem, grid: TimeGrid
                      ) -> tuple[np.ndarray, np.ndarray]:
        """The cold solve's initial trajectory: knot states (N + 1, 12) and jerks (N, 4) of the
        control points fitted to :meth:`initial_states` (what IPOPT gets as the same guess)."""
        sm = SplineMap(grid, self.settings.jerk_weight)
        c0 = sm.from_states(self.initial_states(problem, grid))
        return sm.states(c0), sm.jerks(c0)


def rethrow_states(previous: JointTrajectory, grid: TimeGrid) -> np.ndarray:
    """Knot states (N + 1, 12) on ``grid`` (a throw replanned in the carry, its release
    moved) from the ``previous`` plan: up to the new release the previous carry stretched in
    time so that its release falls on the new one (speeds and accelerations scaled with the
    stretch), after it the previous recovery shifted with the release."""
    t0, t_new, t_old = float(grid.knots[0]), grid.t_release, previous.t_release
    r = (t_old - t0) / (t_new - t0)  # old seconds per new second before the release
    knots = grid.knots
    before = knots <= t_new
    times = np.where(before, t0 + (knots - t0) * r, knots - t_new + t_old)
    states, _ = previous.shifted_to(times)
    scale = np.where(before, r, 1.0)[:, None]
    states[:, NJ:2 * NJ] *= scale
    states[:, 2 * NJ:] *= scale * scale
    return states


def _quintic(a: tuple, b: tuple, t: np.ndarray) -> np.ndarray:
    """States (T, 12) of the quintic per joint from (t, q, qd, qdd) at ``a`` to that at ``b``."""
    t0, q0, v0, a0 = a
    t1, q1, v1, a1 = b
    big_t = t1 - t0
    tau = ((t - t0) / big_t)[:, None]
    # coefficients in normalised time s in [0, 1]
    v0n, v1n, a0n, a1n = v0 * big_t, v1 * big_t, a0 * big_t**2, a1 * big_t**2
    c0, c1, c2 = q0, v0n, 0.5 * a0n
    c3 = 10 * (q1 - q0) - 6 * v0n - 4 * v1n - 1.5 * a0n + 0.5 * a1n
    c4 = -15 * (q1 - q0) + 8 * v0n + 7 * v1n + 1.5 * a0n - a1n
    c5 = 6 * (q1 - q0) - 3 * v0n - 3 * v1n - 0.5 * a0n + 0.5 * a1n
    q = c0 + tau * (c1 + tau * (c2 + tau * (c3 + tau * (c4 + tau * c5))))
    dq = (c1 + tau * (2 * c2 + tau * (3 * c3 + tau * (4 * c4 + tau * 5 * c5)))) / big_t
    ddq = (2 * c2 + tau * (6 * c3 + tau * (12 * c4 + tau * 20 * c5))) / big_t**2
    return np.hstack([q, dq, ddq])


def _with(stats: SolveStats, **changes: object) -> SolveStats:
    from dataclasses import replace

    return replace(stats, **changes)  # type: ignore[arg-type]


__all__ = ["CONVERGED", "FAILED", "ITERATION_CAP", "REAL_TIME", "Plan", "Planner"]

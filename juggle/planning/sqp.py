"""Sequential quadratic programming on OSQP, with the exact Lagrangian Hessian.

The unknowns are the jerks u (N, 4); the knot states follow exactly (:mod:`condensing`), so
every iterate keeps the start state and the continuity rows. Each iteration:

1. evaluates the nonlinear rows, their Jacobian and the Hessian of ``lambda . c`` at the knots
   (:mod:`constraints`) and maps them onto the jerks;
2. forms the Lagrangian Hessian ``R = d2 cost + T^T (sum lambda_i d2 c_i) T`` and makes it
   positive definite for OSQP by reflecting its negative eigenvalues (``|w|``, with a small
   floor): near a solution this leaves Newton's model intact where it is already convex. The
   constraint curvature matters here: with the cost Hessian alone (Gauss-Newton) full steps
   diverge from the optimum, because the catch, release and cone rows carry large multipliers;
3. solves the QP (:mod:`qp`) for the step and new multipliers; if OSQP finds the linearisation
   infeasible, it solves the elastic QP (l1 slacks on the nonlinear rows) instead. ADMM gets a
   small iteration cap (``ADMM_CAP``; OSQP's polish on the active set usually makes the step
   exact anyway), and a large one (``ADMM_RETRY_CAP``) only when the line search rejects the
   capped step;
4. globalises with Wachter and Biegler's filter line search (IPOPT's): a trial point is
   accepted if it sufficiently reduces the cost or the scaled violation ``sum(violation /
   scale)`` and is not dominated by an earlier iterate in the filter (near feasibility, an
   Armijo decrease of the cost); one second-order correction when the full step is rejected
   (against the Maratos effect), then backtracking. (An l1 merit ``f + mu * violation`` with
   mu above the multipliers rejected most full steps along the curved constraint manifold
   here, and the solver crawled.)

It stops ``converged`` when the largest constraint violation is at most ``tolerance`` (physical
units of each row: m, m/s, m/s^2, N m, rad) and the QP predicts a cost change below
``optimality_tolerance`` relative to the cost; at the iteration cap (``iteration_cap``, with the
remaining violation in the statistics); or ``failed`` when OSQP fails or no step is acceptable.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from juggle.planning import hull
from juggle.planning.condensing import JerkMap
from juggle.planning.constraints import TaskRows, TaskValues
from juggle.planning.grid import TimeGrid
from juggle.planning.problem import Q_MARGIN, SPEED_MARGIN, CatchThrowProblem, PlannerSettings
from juggle.planning.qp import CondensedQP, QPResult
from juggle.planning.trajectory import NJ

CONVERGED = "converged"
ITERATION_CAP = "iteration_cap"
FAILED = "failed"

_MU0 = 10.0
_ARMIJO = 1e-4
_MAX_BACKTRACK = 8
_DEBUG = False
STEP_TOLERANCE = 1e-3  # [rad]: the last full step moves no knot by more (scaled jerk steps)
MERIT_CONE_FLOOR = 1e-5  # [m]: the cone rows weigh no tighter than this in the violation measure
NEGATIVE_CURVATURE_SCALE = 0.01  # what is left of a negative eigenvalue's size (_convexify)
_GAMMA_TH, _GAMMA_F, _S_F, _S_TH, _DELTA = 1e-5, 1e-5, 2.3, 1.1, 1.0  # IPOPT's defaults
ADMM_CAP = 100  # ADMM iterations per QP (polishing usually finishes the job)
ADMM_RETRY_CAP = 5000  # ... and when the line search rejected the capped step


@dataclass(frozen=True)
class SolveStats:
    """How a solve went.

    Attributes:
        status: converged, iteration_cap or failed. iterations: SQP iterations. qp_time: time
        in OSQP [s]. total_time: wall time [s]. violation: largest constraint violation at the
        end (physical units). cost: the objective [rad^2/s^3]. qp_iterations: ADMM iterations
        summed. message: why it failed or stopped early. convexified: how many Hessian
        eigenvalues were reflected, summed over iterations.
    """

    status: str
    iterations: int
    qp_time: float
    total_time: float
    violation: float
    cost: float
    qp_iterations: int
    message: str = ""
    convexified: int = 0


@dataclass(frozen=True)
class SQPResult:
    """The last iterate: jerks (N, 4), knot states (N + 1, 12), multipliers (m,), stats."""

    jerks: np.ndarray
    states: np.ndarray
    lam: np.ndarray
    stats: SolveStats


# the array arguments of CondensedQP.solve: hess, grad, jac, c, lo, hi, final_res, states,
# state_lo, state_hi, u, jerk_max
_QPArgs = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]


@dataclass
class _Step:
    """One QP step and its line search (internal)."""

    res: QPResult | None
    accepted: bool
    alpha: float
    mu: float
    du: np.ndarray
    trial: tuple[float, float, np.ndarray] | None
    elastic: bool
    qp_time: float
    qp_iterations: int
    exact: bool
    qp_status: str


class SQPSolver:
    """The SQP for one grid shape; reusable across problems and replans (keeps its QPs)."""

    def __init__(self, rows: TaskRows, settings: PlannerSettings) -> None:
        self.rows = rows
        self.settings = settings
        # called with the iteration number at the start of every SQP iteration (the live
        # planning process beats its heartbeat there: a long cold solve is not a stall)
        self.on_iteration: Callable[[int], None] | None = None
        lim = settings.limits
        n = settings.shape.n_intervals
        self.state_scale = np.concatenate([np.ones(NJ), lim.qd_max, lim.qdd_max])
        self.state_lo = np.concatenate([lim.q_min + Q_MARGIN, -SPEED_MARGIN * lim.qd_max,
                                        -lim.qdd_max])
        self.state_hi = np.concatenate([lim.q_max - Q_MARGIN, SPEED_MARGIN * lim.qd_max,
                                        lim.qdd_max])
        self.jerk_max = lim.qddd_max
        self.row_scale = rows.scale()
        # the merit function's weights: the QP's row scale, but the cone rows at the first
        # window knots (a ball micrometres from the funnel) no tighter than MERIT_CONE_FLOOR;
        # at their own scale, their second-order change rejects nearly every full step
        self.merit_scale = self.row_scale.copy()
        cone = rows.rows.cone
        self.merit_scale[cone] = np.maximum(self.merit_scale[cone], MERIT_CONE_FLOOR)
        last = rows.last_knot()
        self.hull_bounds = hull.bounds(lim, SPEED_MARGIN)
        self.hull_scale = hull.scale(lim)
        self.qp = CondensedQP(n, last, self.row_scale, self.state_scale, self.hull_bounds,
                              self.hull_scale, False)
        self.qp_elastic = CondensedQP(n, last, self.row_scale, self.state_scale,
                                      self.hull_bounds, self.hull_scale, True)
        self.rest = np.concatenate([settings.rest_q, np.zeros(2 * NJ)])
        self._h = np.ones(n)
        self._elastic_grid: tuple[JerkMap, bool] | None = None

    def reset(self) -> None:
        """Forget every QP warm start and workspace (after a numerical failure)."""
        for qp in (self.qp, self.qp_elastic):
            qp.reset()
            qp.discard()

    # ------------------------------------------------------------------ pieces
    def _violations(self, states: np.ndarray, u: np.ndarray, c: np.ndarray, lo: np.ndarray,
                    hi: np.ndarray) -> tuple[float, float]:
        """(sum of scaled violations, largest physical violation) of every constraint."""
        nl = np.maximum(lo - c, 0.0) + np.maximum(c - hi, 0.0)
        fin = np.abs(states[-1] - self.rest)
        inner = states[1:-1]
        box = np.maximum(self.state_lo - inner, 0.0) + np.maximum(inner - self.state_hi, 0.0)
        pts = hull.points(states, self._h)
        hlo, hhi = self.hull_bounds
        box = np.hstack([box, np.maximum(hlo - pts, 0.0) + np.maximum(pts - hhi, 0.0)])
        scale = np.concatenate([self.state_scale, self.hull_scale])
        jerk = np.maximum(np.abs(u) - self.jerk_max, 0.0)
        scaled = (float((nl / self.merit_scale).sum()) + float((fin / self.state_scale).sum())
                  + float((box / scale).sum()) + float((jerk / self.jerk_max).sum()))
        phys = max(float(nl.max(initial=0.0)), float(fin.max()), float(box.max(initial=0.0)),
                   float(jerk.max(initial=0.0)))
        return scaled, phys

    def _lagrangian_hessian(self, jm: JerkMap, tk: np.ndarray, vals: TaskValues) -> np.ndarray:
        r = jm.hessian()
        if vals.hess is not None:
            r = r + tk.T @ vals.hess @ tk
        return r

    def _convexify(self, r: np.ndarray) -> tuple[np.ndarray, int]:
        """A positive definite Hessian for the QP, in the QP's scaled variables: ``r`` itself
        if it is (Cholesky test), else with each negative eigenvalue w replaced by
        ``NEGATIVE_CURVATURE_SCALE * |w|`` (floored at 1e-8 of the largest): the QP then
        sees a little curvature along directions where the Lagrangian curves down and takes
        long steps there, which the filter line search checks. (Reflecting, ``|w|``, made
        those steps so short that the solver crawled along curved valleys: on 12 random
        instances the median solve took twice as long. Augmenting with the equality rows and
        shifting, IPOPT's inertia correction, rarely gave a definite matrix without
        distorting the step more.) Returns (Hessian, number of eigenvalues replaced)."""
        d = self.qp.d
        rs = r * d[:, None] * d[None, :]
        rs = 0.5 * (rs + rs.T)
        if _is_pd(rs):
            return r, 0
        w, v = np.linalg.eigh(rs)
        floor = 1e-8 * max(float(np.abs(w).max()), 1.0)
        bad = int((w < floor).sum())
        w = np.where(w < floor, np.maximum(NEGATIVE_CURVATURE_SCALE * np.abs(w), floor), w)
        fixed = (v * w) @ v.T
        return fixed / d[:, None] / d[None, :], bad

    # ------------------------------------------------------------------ solve
    def solve(self, problem: CatchThrowProblem, grid: TimeGrid, u0: np.ndarray,
              max_iterations: int, lam0: np.ndarray | None = None,
              warm: bool = False) -> SQPResult:
        """Solve from the jerks ``u0`` (N, 4); ``lam0``: multipliers to start the Hessian with
        (a replan); ``warm``: keep the QP's dual warm start from the previous solve."""
        st, rows = self.settings, self.rows
        start = time.perf_counter()
        jm = JerkMap(grid, st.jerk_weight)
        self._h = grid.h
        self.qp.set_grid(jm.G, grid.h, np.diag(jm.hessian()))
        if not warm:
            self.qp.reset()
        self._elastic_grid = (jm, warm)  # set on the elastic QP only when it is needed
        tk = jm.sensitivity(rows.knots)
        s0 = problem.start_state
        shape = st.shape
        taus = grid.knots[list(shape.cone_knots)] - grid.knots[shape.k_release]
        lo, hi = rows.bounds(problem)
        u = np.array(u0, dtype=float)
        lam = lam0
        mu = _MU0 if lam0 is None else max(_MU0, 1.2 * float(np.abs(lam0 * self.merit_scale)
                                                             .max(initial=0.0)))
        states = jm.states(s0, u)
        vals = rows.evaluate(states[rows.knots], taus, problem, order=2 if lam is not None else 1,
                             lam=lam)
        f = jm.cost(s0, u)
        v_sum, v_max = self._violations(states, u, vals.c, lo, hi)
        self._filter: list[tuple[float, float]] = []
        self._theta_max = 1e4 * max(1.0, v_sum)
        self._theta_min = 1e-4 * max(1.0, v_sum)
        qp_time, qp_iters, convexified = 0.0, 0, 0
        status, message, it = ITERATION_CAP, "", 0
        damping = 0.0  # Levenberg-Marquardt weight, relative to the Hessian's diagonal
        for it in range(1, max_iterations + 1):
            if self.on_iteration is not None:
                self.on_iteration(it)
            grad = jm.gradient(s0, u).ravel()
            assert vals.jac is not None
            ju = vals.jac @ tk
            r, bad = self._convexify(self._lagrangian_hessian(jm, tk, vals))
            convexified += bad
            if damping > 0.0:
                d2 = self.qp.d**-2
                r = r + damping * float(np.mean(np.diag(r) / d2)) * np.diag(d2)
            args: _QPArgs = (r, grad, ju, vals.c, lo, hi, self.rest - states[-1], states,
                             self.state_lo, self.state_hi, u.ravel(), self.jerk_max)
            # far from a solution a rough QP step does (ADMM's tolerance 1e-2; polishing often
            # makes it exact anyway); near one, the full accuracy. ADMM stops at a small
            # iteration cap first; only if the line search rejects that step does it run
            # again with a large one.
            eps = 1e-2 if v_max > 1e-2 else 1e-4
            for cap in (ADMM_CAP, ADMM_RETRY_CAP):
                step_try = self._step(args, eps, cap, mu, jm, s0, u, taus, problem, lo, hi,
                                      f, v_sum)
                qp_time += step_try.qp_time
                qp_iters += step_try.qp_iterations
                if step_try.accepted or step_try.res is None or step_try.exact:
                    break
            res, accepted, alpha = step_try.res, step_try.accepted, step_try.alpha
            if res is None:
                status, message = FAILED, (f"no QP step at iteration {it} (OSQP: "
                                           f"{step_try.qp_status}) with the violation still "
                                           f"{v_max:.3g}: likely infeasible")
                break
            mu, du, elastic = step_try.mu, step_try.du, step_try.elastic
            step = res.step
            first_order = float(grad @ step)  # the cost change the step buys, to first order
            step_size = float(np.abs(step * np.repeat(grid.h**3, NJ)).max())  # ~[rad]
            if _DEBUG:
                print(f"it {it} qp {res.status} {res.iterations} {res.time * 1e3:.1f} ms "
                      f"wall {(time.perf_counter() - start) * 1e3:.0f} ms el {elastic} bad {bad} "
                      f"alpha {alpha:.3g} acc {accepted} f {f:.6g} viol {v_max:.3g} "
                      f"g.dz {first_order:.3g} |dz~| {step_size:.2g} mu {mu:.3g} "
                      f"damp {damping:.2g}")
            if not accepted:
                status, message = FAILED, (f"no acceptable step at iteration {it} (line "
                                           f"search) with the violation still {v_max:.3g}")
                break
            # short steps: the quadratic model is poor here; damp the next ones (a trust region
            # in Levenberg-Marquardt form), and relax the damping again after full steps
            if alpha < 0.5:
                damping = min(max(10.0 * damping, 1e-4), 1e2)
            elif alpha == 1.0:
                damping = damping * 0.5 if damping > 1e-6 else 0.0
            u = u + alpha * du
            lam = res.lam if lam is None else lam + alpha * (res.lam - lam)
            states = jm.states(s0, u)
            assert step_try.trial is not None  # the rows at the accepted point
            f, _, c_new = step_try.trial
            v_sum, v_max = self._violations(states, u, c_new, lo, hi)
            if (v_max <= st.tolerance and alpha == 1.0 and step_size <= STEP_TOLERANCE
                    and abs(first_order) <= st.optimality_tolerance * max(1.0, f)):
                status = CONVERGED
                break
            if it < max_iterations:  # derivatives for the next iteration
                vals = rows.evaluate(states[rows.knots], taus, problem, order=2, lam=lam)
        stats = SolveStats(status, it, qp_time, time.perf_counter() - start, v_max, f,
                           qp_iters, message, convexified)
        lam_out = lam if lam is not None else np.zeros(rows.n_rows)
        return SQPResult(u, states, lam_out, stats)

    def _step(self, args: _QPArgs, eps: float, cap: int, mu: float, jm: JerkMap, s0: np.ndarray,
              u: np.ndarray, taus: np.ndarray, problem: CatchThrowProblem, lo: np.ndarray,
              hi: np.ndarray, f: float, v_sum: float) -> _Step:
        """One QP (elastic if the linearisation is infeasible) and the line search on its step:
        full step, then one second-order correction, then backtracking."""
        qp_time, qp_iters = 0.0, 0
        res = self.qp.solve(*args, eps=eps, max_iter=cap)
        elastic = False
        if not res.ok:
            res = self._elastic().solve(*args, mu=mu, eps=eps, max_iter=cap)
            elastic = True
        qp_time += res.time
        qp_iters += res.iterations
        if not res.ok:
            return _Step(None, False, 0.0, mu, np.zeros_like(u), None, elastic, qp_time,
                         qp_iters, False, res.status)
        exact = res.iterations < cap or res.status.startswith("polished")
        step = res.step
        y_max = max(float(np.abs(res.lam * self.merit_scale).max(initial=0.0)),
                    float(np.abs(res.lam_lin * self.state_scale).max()))
        mu = max(mu, 1.2 * y_max + 1.0)  # the elastic QP's price of a slack
        grad = args[1]
        alpha = 1.0
        du = step.reshape(u.shape)
        gd = float(grad @ step)

        def ok(t: tuple[float, float, np.ndarray], a: float) -> bool:
            return self._filter_accepts(f, v_sum, t[0], t[1], a, gd)

        trial = self._trial(jm, s0, u + du, taus, problem, lo, hi)
        if ok(trial, 1.0):
            return _Step(res, True, alpha, mu, du, trial, elastic, qp_time, qp_iters, exact,
                         res.status)
        # second-order correction: the rows' values at the trial point, less the linear part
        # of the step, with the same Jacobian and Hessian
        ju = args[2]
        args_soc: _QPArgs = (args[0], args[1], args[2], trial[2] - ju @ step, *args[4:])
        qp = self.qp_elastic if elastic else self.qp
        soc = qp.solve(*args_soc, mu=mu if elastic else 0.0, eps=eps, max_iter=cap)
        qp_time += soc.time
        qp_iters += soc.iterations
        if soc.ok:
            t2 = self._trial(jm, s0, u + soc.step.reshape(u.shape), taus, problem, lo, hi)
            if ok(t2, 1.0):
                return _Step(res, True, alpha, mu, soc.step.reshape(u.shape), t2, elastic,
                             qp_time, qp_iters, exact, res.status)
        for _ in range(_MAX_BACKTRACK):
            alpha *= 0.5
            trial = self._trial(jm, s0, u + alpha * du, taus, problem, lo, hi)
            if ok(trial, alpha):
                return _Step(res, True, alpha, mu, du, trial, elastic, qp_time, qp_iters,
                             exact, res.status)
        return _Step(res, False, alpha, mu, du, trial, elastic, qp_time, qp_iters, exact,
                     res.status)

    def _elastic(self) -> CondensedQP:
        """The elastic QP, on the current grid."""
        if self._elastic_grid is not None:
            jm, warm = self._elastic_grid
            self.qp_elastic.set_grid(jm.G, jm.grid.h, np.diag(jm.hessian()))
            if not warm:
                self.qp_elastic.reset()
            self._elastic_grid = None
        return self.qp_elastic

    def _filter_accepts(self, f: float, theta: float, f_t: float, theta_t: float,
                        alpha: float, gd: float) -> bool:
        """Wachter and Biegler's filter test (IPOPT's line search) for a trial point with cost
        ``f_t`` and scaled violation ``theta_t``, reached with step ``alpha`` from ``(f,
        theta)``; ``gd``: the full step's first-order cost change. Records the iterate in the
        filter when the step is accepted for its violation decrease."""
        if theta_t > self._theta_max:
            return False
        for th_j, f_j in self._filter:
            if theta_t >= th_j and f_t >= f_j:
                return False
        if gd < 0.0 and alpha * (-gd) ** _S_F > _DELTA * theta ** _S_TH and (
                theta <= self._theta_min):
            return f_t <= f + _ARMIJO * alpha * gd  # an f-step: Armijo on the cost alone
        if theta_t <= (1.0 - _GAMMA_TH) * theta or f_t <= f - _GAMMA_F * theta:
            self._filter.append(((1.0 - _GAMMA_TH) * theta, f - _GAMMA_F * theta))
            return True
        return False

    def _trial(self, jm: JerkMap, s0: np.ndarray, u: np.ndarray, taus: np.ndarray,
               problem: CatchThrowProblem, lo: np.ndarray,
               hi: np.ndarray) -> tuple[float, float, np.ndarray]:
        """(cost, scaled violation, row values) at the jerks ``u``."""
        states = jm.states(s0, u)
        c = self.rows.evaluate(states[self.rows.knots], taus, problem, order=0).c
        v_sum, _ = self._violations(states, u, c, lo, hi)
        f = jm.cost(s0, u)
        return f, v_sum, c


def _is_pd(m: np.ndarray) -> bool:
    try:
        np.linalg.cholesky(m)
    except np.linalg.LinAlgError:
        return False
    return True


__all__ = ["CONVERGED", "FAILED", "ITERATION_CAP", "SQPResult", "SQPSolver", "SolveStats"]

"""Sequential quadratic programming on OSQP, with the exact Lagrangian Hessian.

The unknowns are the free control points of the trajectory's B-spline
(:mod:`juggle.planning.spline`); the knot states and jerks follow exactly, so every iterate
keeps the start state, the end state and the continuity rows. Each iteration:

1. evaluates the nonlinear rows, their Jacobian and the Hessian of ``lambda . c`` at the knots
   (:mod:`constraints`) and maps them onto the control points (each knot's state depends on
   three control points per joint: the maps are local);
2. solves a QP for the step and new multipliers, in one of two forms of the same QP:

   - the **spline QP** (:mod:`qp`: sparse, a fraction of a millisecond a solve), whenever an
     active set to start from exists (the previous iteration's or the previous plan's), with
     the Lagrangian Hessian made positive definite where needed (:mod:`convexify`);
   - otherwise, or when its rounds do not reach the solution, the **condensed QP** in the
     jerks (:mod:`qp_dense`: dense, several milliseconds), whose ADMM finds an active set, with
     the Hessian's negative eigenvalues replaced by a little curvature
     (``NEGATIVE_CURVATURE_SCALE`` of their size); its multipliers then start the spline QP;
     if its linearisation is infeasible, it is solved in elastic mode (l1 slacks on the
     nonlinear rows);

   the constraint curvature matters: with the cost Hessian alone (Gauss-Newton) full steps
   diverge from the optimum, because the catch, release and cone rows carry large multipliers;
3. globalises with Wachter and Biegler's filter line search (IPOPT's, :mod:`filter`): a
   trial point is accepted if it sufficiently reduces the cost or the scaled violation
   ``sum(violation / scale)`` and is not dominated by an earlier iterate in the filter (near
   feasibility, an Armijo decrease of the cost); one second-order correction when the full
   step is rejected (against the Maratos effect), then backtracking.

It stops ``converged`` when the largest constraint violation is at most ``tolerance`` (physical
units of each row: m, m/s, m/s^2, N m, rad) and the QP predicts a cost change below
``optimality_tolerance`` relative to the cost; ``real_time`` when asked for real-time
iterations (a replan from the previous plan) and a full step left no violation above
``stop_violation`` (relative to each row's typical magnitude); at the iteration cap
(``iteration_cap``, with the remaining violation in the statistics); or ``failed`` when no QP
step or no acceptable step is found.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from juggle.planning import hull
from juggle.planning.condensing import JerkMap
from juggle.planning.constraints import KnotHessian, TaskRows, TaskValues
from juggle.planning.convexify import WindowConvexifier, convexify_dense
from juggle.planning.filter import Filter
from juggle.planning.grid import TimeGrid
from juggle.planning.problem import Q_MARGIN, SPEED_MARGIN, CatchThrowProblem, PlannerSettings
from juggle.planning.qp import QPData, QPResult, SplineQP, free_columns
from juggle.planning.qp_dense import CondensedQP
from juggle.planning.spline import DEGREE, SplineMap
from juggle.planning.trajectory import NJ, NS

CONVERGED = "converged"
REAL_TIME = "real_time"  # a replan that met the real-time tolerance, not iterated to optimality
ITERATION_CAP = "iteration_cap"
FAILED = "failed"

_MU0 = 10.0
_MAX_BACKTRACK = 8
_DEBUG = bool(__import__("os").environ.get("JUGGLE_SQP_DEBUG"))
STEP_TOLERANCE = 1e-3  # [rad]: the last full step moves no control point by more
MERIT_CONE_FLOOR = 1e-5  # [m]: the cone rows weigh no tighter than this in the violation measure
ADMM_CAP = 100  # ADMM iterations of a condensed QP (polishing usually finishes the job)
ADMM_RETRY_CAP = 2000  # ... and when the line search rejected the capped step


@dataclass(frozen=True)
class SolveStats:
    """How a solve went.

    Attributes:
        status: converged, iteration_cap or failed. iterations: SQP iterations. qp_time: time
        in OSQP [s]. total_time: wall time [s]. violation: largest constraint violation at the
        end (physical units). cost: the objective [rad^2/s^3]. qp_iterations: ADMM iterations
        summed. message: why it failed or stopped early. convexified: how many Hessian
        eigenvalues were replaced, summed over iterations. qp_solves: QPs solved.
        qp_exact: of these, the ones whose step met the QP's optimality conditions.
        qp_dense: of these, the ones solved in the condensed form (ADMM, then polish).
        qp_admm_converged: of the condensed ones, those whose ADMM reached its tolerance
        before any polish.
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
    qp_solves: int = 0
    qp_exact: int = 0
    qp_dense: int = 0
    qp_admm_converged: int = 0


@dataclass(frozen=True)
class SQPResult:
    """The last iterate: control points (N + 3, 4), jerks (N, 4), knot states (N + 1, 12),
    multipliers (m,), stats, and the last exact spline QP's multipliers of every row (or
    None)."""

    points: np.ndarray
    jerks: np.ndarray
    states: np.ndarray
    lam: np.ndarray
    stats: SolveStats
    qp_lam: np.ndarray | None = None


@dataclass
class _Counts:
    """QP statistics of one solve (internal)."""

    time: float = 0.0
    iterations: int = 0
    solves: int = 0
    exact: int = 0
    dense: int = 0
    admm_converged: int = 0
    convexified: int = 0

    def add(self, res: QPResult, dense: bool) -> None:
        self.time += res.time
        self.iterations += res.iterations
        self.solves += 1
        self.exact += int(res.exact)
        self.dense += int(dense)
        self.admm_converged += int(dense and res.status.startswith("solved")
                                   and "polished" not in res.status)


@dataclass
class _Route:
    """How the last QP was solved, to solve its second-order correction the same way."""

    dense: bool
    data: QPData
    hess_u: np.ndarray | None = None
    grad_u: np.ndarray | None = None
    jac_u: np.ndarray | None = None
    elastic: bool = False


class _JerkSpace:
    """The condensed QP's view of one grid: jerks as functions of the control points."""

    def __init__(self, sm: SplineMap, jerk_weight: float, knots: np.ndarray) -> None:
        n = sm.n_intervals
        self.jm = JerkMap(sm.grid, jerk_weight)
        dj = np.zeros((n, sm.n_ctrl))
        for r in range(4):
            dj[np.arange(n), np.arange(n) + r] = sm.jerk_basis[:, r]
        self.d = np.kron(dj[:, sm.free], np.eye(NJ))  # du = D dc, (4 N, n)
        self.d_pinv = np.linalg.pinv(self.d)  # exact on steps that keep the end state
        self.tk = self.jm.sensitivity(knots)  # kinematic knot states per jerk
        self.cost_hessian = self.jm.hessian()


class SQPSolver:
    """The SQP for one grid shape; reusable across problems and replans (keeps its QPs)."""

    def __init__(self, rows: TaskRows, settings: PlannerSettings) -> None:
        self.rows = rows
        self.settings = settings
        # called with the iteration number at the start of every SQP iteration (the live
        # planning process beats its heartbeat there: a long cold solve is not a stall)
        self.on_iteration: Callable[[int], None] | None = None
        lim = settings.limits
        shape = settings.shape
        n = shape.n_intervals
        self.n_intervals = n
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
        self.hull_bounds = hull.bounds(lim, SPEED_MARGIN)
        self.hull_scale = hull.scale(lim)
        self._box_scale = np.concatenate([self.state_scale, self.hull_scale])  # _violations
        # the kinematic window: the control points the kinematic knots' states depend on
        k0, k1 = int(rows.knots[0]), int(rows.knots[-1])
        self.window = (k0, k1 + DEGREE - 1)
        self.qp = SplineQP(n, rows.row_knots(), self.row_scale, self.state_scale,
                           self.hull_bounds, self.hull_scale, self.jerk_max, self.window)
        last = rows.last_knot()
        self.dense = CondensedQP(n, last, self.row_scale, self.state_scale, self.hull_bounds,
                                 self.hull_scale, False)
        self.dense_elastic = CondensedQP(n, last, self.row_scale, self.state_scale,
                                         self.hull_bounds, self.hull_scale, True)
        self.rest = np.concatenate([settings.rest_q, np.zeros(2 * NJ)])
        self.n_free = n - DEGREE
        win = free_columns(n, self.window[0], self.window[1] - self.window[0] + 1)
        self._win = win
        self.cvx = WindowConvexifier(NJ * self.n_free, win)  # the window's Hessian fixes
        self._win_sl = self.cvx.win  # the window's free columns are contiguous
        self.filter = Filter()
        # the window's columns in its own numbering: control point w0 + c, joint j -> 4 c + j;
        # each kinematic knot's three control points start at 4 (k - w0); -1 marks a point
        # of the window that the start or end state fixes (short grids)
        w0, w1 = self.window
        ctrl = np.repeat(np.arange(w0, w1 + 1), NJ)
        joint = np.tile(np.arange(NJ), w1 - w0 + 1)
        free = (ctrl >= DEGREE) & (ctrl < n)
        self._win_local = np.where(free, NJ * (ctrl - DEGREE) + joint, -1)
        self._knot_offsets = [NJ * (int(k) - w0) for k in rows.knots]
        self._scatter_key: tuple | None = None
        self._scatter = np.zeros(0, dtype=int)
        self._h = np.ones(n)
        self._sm: SplineMap | None = None
        self._jerk: _JerkSpace | None = None
        self._dense_grid_set = [False, False]
        self._warm = False
        self._dense_inexact = False
        self._a0 = 1.0  # the step the line search starts from (below 1: the trust region)
        self._scaled_max = np.inf

    def reset(self) -> None:
        """Forget every QP warm start and workspace (after a numerical failure)."""
        self.qp.discard()
        for qp in (self.dense, self.dense_elastic):
            qp.reset()
            qp.discard()

    # ------------------------------------------------------------------ pieces
    def sensitivity(self, sm: SplineMap) -> np.ndarray:
        """d s_k / d c for the kinematic knots: (K * 12, n) over the free control points, rows
        ``12 i + 4 o + j`` (i-th kinematic knot, derivative order o, joint j)."""
        t = self._knot_blocks(sm)
        out = np.zeros((t.shape[0], NS, self._win_local.size))
        for i, off in enumerate(self._knot_offsets):
            out[i, :, off:off + NS] = t[i]
        full = np.zeros((t.shape[0] * NS, NJ * self.n_free))
        valid = self._win_local >= 0
        full[:, self._win_local[valid]] = out.reshape(-1, self._win_local.size)[:, valid]
        return full

    def _knot_blocks(self, sm: SplineMap) -> np.ndarray:
        """(K, 12, 12): each kinematic knot's state (order o, joint j) per unit of the three
        control points it depends on (point r, joint j'): ``state_basis[k, o, r] d_jj'``."""
        b = sm.state_basis[self.rows.knots]  # (K, 3, 3)
        return np.einsum("kor,jl->kojrl", b, np.eye(NJ)).reshape(-1, NS, NS)

    def _window_map(self, t: np.ndarray) -> np.ndarray:
        """(12 K, w): the kinematic knots' states per window control point (dense, from the
        knot blocks ``t``)."""
        w = self._win_local.size
        out = np.zeros((t.shape[0], NS, w))
        for i, off in enumerate(self._knot_offsets):
            out[i, :, off:off + NS] = t[i]
        return out.reshape(-1, w)[:, self._win_local >= 0]

    def _to_window(self, t: np.ndarray, tkw: np.ndarray, jac: np.ndarray,
                   blocks: KnotHessian | None) -> tuple[np.ndarray, np.ndarray | None]:
        """The rows' Jacobian over the free control points (m, n) and the Hessian of
        ``lambda . c`` over the window's (w, w), from the state-space Jacobian (m, 12 K) and
        Hessian blocks: ``tkw`` (:meth:`_window_map`) maps the Jacobian; the Hessian is a sum
        of small block products ``T' D T`` (knot blocks ``t`` (K, 12, 12)), scattered."""
        jc = np.zeros((jac.shape[0], NJ * self.n_free))
        jc[:, self._win_sl] = jac @ tkw
        if blocks is None:
            return jc, None
        tt = t.transpose(0, 2, 1)
        diag = tt @ blocks.diag @ t  # (K, 12, 12)
        to = blocks.release
        cross = tt[to] @ blocks.cross @ t[list(blocks.window)]  # (n_cone, 12, 12)
        values = np.concatenate([diag.ravel(), cross.ravel(),
                                 cross.transpose(0, 2, 1).ravel()])
        w = self._win_local.size
        hw = np.bincount(self._hess_scatter(blocks), values, minlength=w * w).reshape(w, w)
        valid = self._win_local >= 0
        return jc, hw[np.ix_(valid, valid)] if not valid.all() else hw

    def _hess_scatter(self, blocks: KnotHessian) -> np.ndarray:
        """Flat indices into the (w, w) window Hessian of the entries of the diagonal blocks,
        the cross blocks and their transposes (cached per knot layout)."""
        key = (blocks.release, blocks.window)
        if self._scatter_key != key:
            w = self._win_local.size
            a = np.arange(NS)
            offs = np.array(self._knot_offsets)
            diag = ((offs[:, None, None] + a[None, :, None]) * w
                    + offs[:, None, None] + a[None, None, :])
            o_to = offs[blocks.release]
            o_w = offs[list(blocks.window)]
            cross = (o_to + a[None, :, None]) * w + o_w[:, None, None] + a[None, None, :]
            cross_t = (o_w[:, None, None] + a[None, :, None]) * w + o_to + a[None, None, :]
            self._scatter = np.concatenate([diag.ravel(), cross.ravel(), cross_t.ravel()])
            self._scatter_key = key
        return self._scatter

    def cost_hessian(self, sm: SplineMap) -> np.ndarray:
        """d2 cost / dc2 (n, n) over the free control points (control point major)."""
        f0, f1 = int(sm.free[0]), int(sm.free[-1]) + 1  # the free points are contiguous
        qf = 2.0 * sm.Q[f0:f1, f0:f1]
        m = qf.shape[0]
        out = np.zeros((m * NJ, m * NJ))
        for j in range(NJ):  # = 2 kron(Q_ff, I_4)
            out[j::NJ, j::NJ] = qf
        return out

    def _violations(self, states: np.ndarray, jerks: np.ndarray, c: np.ndarray,
                    lo: np.ndarray, hi: np.ndarray) -> tuple[float, float]:
        """(sum of scaled violations, largest physical violation) of every constraint; the
        largest scaled one is kept in :attr:`_scaled_max` (the real-time test)."""
        nl = np.maximum(lo - c, 0.0) + np.maximum(c - hi, 0.0)
        inner = states[1:-1]
        box = np.maximum(self.state_lo - inner, 0.0) + np.maximum(inner - self.state_hi, 0.0)
        pts = hull.points(states, self._h)
        hlo, hhi = self.hull_bounds
        box = np.hstack([box, np.maximum(hlo - pts, 0.0) + np.maximum(pts - hhi, 0.0)])
        scale = self._box_scale
        jerk = np.maximum(np.abs(jerks) - self.jerk_max, 0.0)
        nl_s, box_s, jerk_s = nl / self.merit_scale, box / scale, jerk / self.jerk_max
        scaled = float(nl_s.sum()) + float(box_s.sum()) + float(jerk_s.sum())
        limits = max(float(box.max(initial=0.0)), float(jerk.max(initial=0.0)))
        # the real-time test: the task rows relative to their scales, the joint limits (hard:
        # the dense check allows 0.1 %) to the tolerance
        self._scaled_max = (float(nl_s.max(initial=0.0))
                            if limits <= self.settings.tolerance else np.inf)
        phys = max(float(nl.max(initial=0.0)), limits)
        return scaled, phys

    def _jerk_space(self) -> _JerkSpace:
        if self._jerk is None:
            assert self._sm is not None
            self._jerk = _JerkSpace(self._sm, self.settings.jerk_weight, self.rows.knots)
        return self._jerk

    def _dense_qp(self, elastic: bool) -> CondensedQP:
        qp = self.dense_elastic if elastic else self.dense
        k = int(elastic)
        if not self._dense_grid_set[k]:
            js = self._jerk_space()
            qp.set_grid(js.jm.G, js.jm.grid.h, np.diag(js.cost_hessian))
            if not self._warm:
                qp.reset()
            self._dense_grid_set[k] = True
        return qp

    # ------------------------------------------------------------------ solve
    def solve(self, problem: CatchThrowProblem, grid: TimeGrid, c0: np.ndarray,
              max_iterations: int, lam0: np.ndarray | None = None, warm: bool = False,
              stop_violation: float | None = None, sm: SplineMap | None = None,
              qp_warm: np.ndarray | None = None) -> SQPResult:
        """Solve from the control points ``c0`` (N + 3, 4) (its first and last three are set
        from the start state and the rest state); ``lam0``: multipliers to start the Hessian
        and the active set with (a replan); ``warm``: keep the QPs' warm starts from the
        previous solve. ``stop_violation``: a real-time iteration stops, without the
        optimality test, after the first full step that leaves no task row violated by more
        than this fraction of its typical magnitude (the QP's row scales: 1 cm, 0.1 m/s,
        1 m/s^2, 10 N m, ...) and the joint limits met to ``tolerance`` (the status is then
        ``real_time`` unless the optimality test holds too). ``sm``: the spline map of
        ``grid``, if the caller has one. ``qp_warm``: multipliers of every row of the spline
        QP (:attr:`SplineQP.multipliers` of a solve of a similar problem) to start its first
        active set from."""
        st, rows = self.settings, self.rows
        start = time.perf_counter()
        if sm is None or sm.grid is not grid:
            sm = SplineMap(grid, st.jerk_weight)
        self._sm, self._jerk = sm, None
        self._dense_grid_set = [False, False]
        self._warm = warm
        self._dense_inexact = False
        n = self.n_intervals
        s0 = problem.start_state
        c = np.array(c0, dtype=float)
        c[:DEGREE] = sm.start_points(s0)
        c[n:] = sm.end_points(self.rest)
        free = sm.free
        hc = self.cost_hessian(sm)
        self._h = grid.h
        self.qp.set_grid(sm, np.diag(hc))
        self.cvx.set_grid(hc, self.qp.d)
        if not warm:
            self.qp.reset()
        if qp_warm is not None and qp_warm.shape == (self.qp.n_rows,):
            self.qp.set_warm(qp_warm)
        tblocks = self._knot_blocks(sm)
        tkw = self._window_map(tblocks)
        win_valid = self._win_sl  # the window's free columns, in _to_window's order
        shape = st.shape
        taus = grid.knots[list(shape.cone_knots)] - grid.knots[shape.k_release]
        lo, hi = rows.bounds(problem)
        lam = lam0
        mu = _MU0 if lam0 is None else max(_MU0, 1.2 * float(np.abs(lam0 * self.merit_scale)
                                                             .max(initial=0.0)))
        states = sm.states(c)
        jerks = sm.jerks(c)
        vals = rows.evaluate(states[rows.knots], taus, problem, order=2 if lam is not None else 1,
                             lam=lam)
        f = sm.cost(c)
        v_sum, v_max = self._violations(states, jerks, vals.c, lo, hi)
        self.filter.reset(v_sum)
        counts = _Counts()
        status, message, it = ITERATION_CAP, "", 0
        damping = 0.0  # Levenberg-Marquardt weight, relative to the Hessian's diagonal
        for it in range(1, max_iterations + 1):
            if self.on_iteration is not None:
                self.on_iteration(it)
            grad = sm.gradient(c)[free].ravel()
            assert vals.jac is not None
            jc, hw = self._to_window(tblocks, tkw, vals.jac, vals.blocks)
            r = hc
            if hw is not None:
                r = hc.copy()
                r[win_valid, win_valid] += hw
            if damping > 0.0:
                d2 = self.qp.d**-2
                r = r + damping * float(np.mean(np.diag(r) / d2)) * np.diag(d2)
            data = QPData(r, grad, jc, vals.c, lo, hi, states, self.state_lo, self.state_hi,
                          jerks, self.jerk_max)
            # far from a solution a rough condensed step does (ADMM's tolerance 1e-2); near
            # one, the full accuracy
            eps = 1e-2 if v_max > 1e-2 else 1e-4
            for effort in (0, 1):
                step = self._step(data, vals, c, taus, problem, lo, hi, f, v_sum, mu,
                                  lam0 if it == 1 else None, lam, eps, effort, damping, counts)
                if step.accepted or step.res is None or step.res.exact:
                    break
            res, accepted, alpha = step.res, step.accepted, step.alpha
            if res is None:
                status, message = FAILED, (f"no QP step at iteration {it} (OSQP: "
                                           f"{step.qp_status}) with the violation still "
                                           f"{v_max:.3g}: likely infeasible")
                break
            mu = step.mu
            first_order = float(grad @ res.step)  # the cost change the step buys, to first order
            step_size = float(np.abs(res.step).max(initial=0.0))  # [rad]
            if _DEBUG:
                print(f"it {it} qp {res.status} {res.iterations}/{res.rounds} "
                      f"{res.time * 1e3:.2f} ms kkt {res.kkt:.1e} "
                      f"wall {(time.perf_counter() - start) * 1e3:.1f} ms "
                      f"{self.cvx.how} alpha {alpha:.3g} acc {accepted} f {f:.6g} "
                      f"viol {v_max:.3g} g.dz {first_order:.3g} |dc| {step_size:.2g} "
                      f"mu {mu:.3g} damp {damping:.2g}")
            if not accepted:
                status, message = FAILED, (f"no acceptable step at iteration {it} (line "
                                           f"search) with the violation still {v_max:.3g}")
                break
            # short steps: the quadratic model is poor here; damp the next ones (a trust region
            # in Levenberg-Marquardt form), and relax the damping again after full steps
            if alpha < 0.5 * self._a0:
                damping = min(max(10.0 * damping, 1e-4), 1e2)
            elif alpha == self._a0:
                damping = damping * 0.5 if damping > 1e-6 else 0.0
            lam = res.lam if lam is None else lam + alpha * (res.lam - lam)
            assert step.trial is not None  # everything at the accepted point
            t = step.trial
            c, states, jerks, f, v_sum, v_max = t.c, t.states, t.jerks, t.cost, t.v_sum, t.v_max
            self._scaled_max = t.scaled_max
            if (v_max <= st.tolerance and alpha == 1.0 and step_size <= STEP_TOLERANCE
                    and abs(first_order) <= st.optimality_tolerance * max(1.0, f)):
                status = CONVERGED
                break
            if stop_violation is not None and alpha == 1.0 and self._scaled_max <= stop_violation:
                status = REAL_TIME
                break
            if it < max_iterations:  # derivatives for the next iteration
                vals = rows.evaluate(states[rows.knots], taus, problem, order=2, lam=lam)
        stats = SolveStats(status, it, counts.time, time.perf_counter() - start, v_max, f,
                           counts.iterations, message, counts.convexified, counts.solves,
                           counts.exact, counts.dense, counts.admm_converged)
        lam_out = lam if lam is not None else np.zeros(rows.n_rows)
        return SQPResult(c, jerks, states, lam_out, stats, self.qp.multipliers)

    # ------------------------------------------------------------------ one step
    def _solve_qp(self, data: QPData, vals: TaskValues, lam0: np.ndarray | None,
                  lam: np.ndarray | None, mu: float, eps: float, effort: int, damping: float,
                  counts: _Counts) -> tuple[QPResult, _Route]:
        """The step: the spline QP from the warm start if there is one and it gets there,
        else the condensed QP (elastic if that is infeasible). Steps come back in the
        control points."""
        if (self.qp.warm or lam0 is not None) and not self._dense_inexact:
            working = data.lo == data.hi  # equality rows, and rows with a multiplier
            if lam is not None:
                working = working | (np.abs(lam * self.merit_scale) > 1e-9)
            fixed, bad = self.cvx.convexify(data.hess, data.jac, working, damped=damping > 0.0)
            sdata = _with_hess(data, fixed)
            res = self.qp.solve(sdata, lam0=lam0, convex=True)
            counts.add(res, dense=False)
            if _DEBUG and not res.exact:
                print(f"   spline qp not exact: {res.status} {res.iterations}/{res.rounds} "
                      f"{res.time * 1e3:.2f} ms kkt {res.kkt:.1e} ok {res.ok}")
            if res.exact:
                counts.convexified += bad
                return res, _Route(False, sdata)
            if res.ok and self.qp.last_lam_rows is not None:
                # nearly there: the condensed QP's polish starts from this active set
                self._dense_qp(False).set_warm(self.qp.last_lam_rows)
        js = self._jerk_space()
        r_u = js.cost_hessian if vals.blocks is None else (
            js.cost_hessian + js.tk.T @ vals.blocks.dense() @ js.tk)
        if damping > 0.0:
            d2 = self._dense_qp(False).d**-2
            r_u = r_u + damping * float(np.mean(np.diag(r_u) / d2)) * np.diag(d2)
        qp = self._dense_qp(False)
        r_u, bad = convexify_dense(r_u, qp.d)
        counts.convexified += bad
        assert self._sm is not None
        grad_u = js.jm.gradient(self._start_state(data), data.jerks).ravel()
        assert vals.jac is not None
        jac_u = vals.jac @ js.tk
        route = _Route(True, data, r_u, grad_u, jac_u)
        cap = ADMM_CAP if effort == 0 else ADMM_RETRY_CAP
        res = self._dense_solve(route, data, mu, eps, cap, counts)
        # an inexact condensed step hands over no reliable active set: the next iteration
        # goes to the condensed QP again
        self._dense_inexact = not res.exact
        return res, route

    def _start_state(self, data: QPData) -> np.ndarray:
        return data.states[0]

    def _dense_solve(self, route: _Route, data: QPData, mu: float, eps: float, cap: int,
                     counts: _Counts) -> QPResult:
        """The condensed QP for ``route`` on ``data`` (its rows; elastic if infeasible), the
        step mapped back to the control points, its multipliers handed to the spline QP."""
        js = self._jerk_space()
        final = self.rest - data.states[-1]
        assert route.hess_u is not None and route.grad_u is not None
        assert route.jac_u is not None
        qp = self._dense_qp(route.elastic)
        res = qp.solve(route.hess_u, route.grad_u, route.jac_u, data, final, mu=mu, eps=eps,
                       max_iter=cap)
        counts.add(res, dense=True)
        if not route.elastic and (not res.ok or (not res.exact and "infeasible" in res.status)):
            route.elastic = True
            qp = self._dense_qp(True)
            res = qp.solve(route.hess_u, route.grad_u, route.jac_u, data, final, mu=mu,
                           eps=eps, max_iter=cap)
            counts.add(res, dense=True)
        if not res.ok:
            return res
        dc = js.d_pinv @ res.step
        lam_rows = qp.spline_multipliers()
        if lam_rows is not None and not route.elastic:
            self.qp.set_warm(lam_rows)
        return QPResult(True, res.exact, "condensed: " + res.status, dc, res.lam, res.lam_box,
                        res.slack, res.iterations, res.rounds, res.time, res.kkt)

    def _step(self, data: QPData, vals: TaskValues, c: np.ndarray, taus: np.ndarray,
              problem: CatchThrowProblem, lo: np.ndarray, hi: np.ndarray, f: float,
              v_sum: float, mu: float, lam0: np.ndarray | None, lam: np.ndarray | None,
              eps: float, effort: int, damping: float, counts: _Counts) -> _StepResult:
        """One QP and the line search on its step: full step, then one second-order
        correction, then backtracking."""
        res, route = self._solve_qp(data, vals, lam0, lam, mu, eps, effort, damping, counts)
        if not res.ok:
            return _StepResult(None, False, 0.0, mu, np.zeros((self.n_free, NJ)), None,
                               res.status)
        y_max = max(float(np.abs(res.lam * self.merit_scale).max(initial=0.0)),
                    res.lam_box * float(self.state_scale.max()))
        mu = max(mu, 1.2 * y_max + 1.0)  # the elastic QP's price of a slack
        dc = res.step.reshape(self.n_free, NJ)
        gd = float(data.grad @ res.step)
        assert self._sm is not None
        sm = self._sm

        def ok(t: _Trial, a: float) -> bool:
            return self.filter.accepts(f, v_sum, t.cost, t.v_sum, a, gd)

        # a new plan's steps are held to the trust region max_step (the first ones from the
        # cold guess would move the control points by ~1 rad)
        cap_step = self.settings.max_step
        a0 = 1.0
        if cap_step > 0 and not self._warm:
            a0 = min(1.0, cap_step / max(float(np.abs(dc).max()), 1e-300))
        self._a0 = a0
        if a0 < 1.0:
            alpha = a0
            for _ in range(_MAX_BACKTRACK):
                trial = self._trial(sm, c, alpha * dc, taus, problem, lo, hi)
                if ok(trial, alpha):
                    return _StepResult(res, True, alpha, mu, dc, trial, res.status)
                alpha *= 0.5
            return _StepResult(res, False, alpha, mu, dc, trial, res.status)
        trial = self._trial(sm, c, dc, taus, problem, lo, hi)
        if ok(trial, 1.0):
            return _StepResult(res, True, 1.0, mu, dc, trial, res.status)
        # second-order correction: the rows' values at the trial point, less the linear part
        # of the step, with the same Jacobian and Hessian, solved the same way
        soc_c = trial.vals - data.jac @ res.step
        soc_data = QPData(route.data.hess, data.grad, data.jac, soc_c, *_after_c(data))
        if route.dense:
            soc = self._dense_solve(route, soc_data, mu, eps, ADMM_CAP, counts)
        else:
            soc = self.qp.solve(soc_data, convex=True)
            counts.add(soc, dense=False)
        if soc.ok:
            dsoc = soc.step.reshape(self.n_free, NJ)
            t2 = self._trial(sm, c, dsoc, taus, problem, lo, hi)
            if ok(t2, 1.0):
                return _StepResult(res, True, 1.0, mu, dsoc, t2, res.status)
        alpha = 1.0
        for _ in range(_MAX_BACKTRACK):
            alpha *= 0.5
            trial = self._trial(sm, c, alpha * dc, taus, problem, lo, hi)
            if ok(trial, alpha):
                return _StepResult(res, True, alpha, mu, dc, trial, res.status)
        return _StepResult(res, False, alpha, mu, dc, trial, res.status)

    def _trial(self, sm: SplineMap, c: np.ndarray, dc: np.ndarray, taus: np.ndarray,
               problem: CatchThrowProblem, lo: np.ndarray, hi: np.ndarray) -> _Trial:
        """The trial point: the control points ``c`` moved by ``dc`` (free ones), with its
        states, jerks, cost, row values and violations."""
        ct = c.copy()
        ct[sm.free] += dc
        states = sm.states(ct)
        jerks = sm.jerks(ct)
        vals = self.rows.evaluate(states[self.rows.knots], taus, problem, order=0).c
        v_sum, v_max = self._violations(states, jerks, vals, lo, hi)
        return _Trial(ct, states, jerks, sm.cost(ct), v_sum, v_max, vals, self._scaled_max)


@dataclass(frozen=True)
class _Trial:
    """A line search's trial point (internal): control points (N + 3, 4), knot states
    (N + 1, 12), jerks (N, 4), cost, the sum of scaled violations, the largest physical one,
    the row values (m,) and the largest scaled task-row violation (the real-time test)."""

    c: np.ndarray
    states: np.ndarray
    jerks: np.ndarray
    cost: float
    v_sum: float
    v_max: float
    vals: np.ndarray
    scaled_max: float


@dataclass
class _StepResult:
    """One QP step and its line search (internal)."""

    res: QPResult | None
    accepted: bool
    alpha: float
    mu: float
    dc: np.ndarray
    trial: _Trial | None
    qp_status: str


def _with_hess(data: QPData, hess: np.ndarray) -> QPData:
    return QPData(hess, data.grad, data.jac, data.c, *_after_c(data))


def _after_c(data: QPData) -> tuple:
    return (data.lo, data.hi, data.states, data.state_lo, data.state_hi, data.jerks,
            data.jerk_max)


__all__ = ["CONVERGED", "FAILED", "ITERATION_CAP", "REAL_TIME", "SQPResult", "SQPSolver",
           "SolveStats"]

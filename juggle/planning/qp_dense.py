"""The condensed QP in the jerk steps: the SQP's fallback when the spline QP has no active set.

For a step ``du`` (N * 4,) of the jerks the QP is::

    min  du^T R du / 2 + g^T du                          R: Lagrangian Hessian (convexified)
    s.t. s_N + T_N du = rest                              final rows (12)
         lo_s <= s_k + T_k du <= hi_s,  k = 1 .. N - 1    joint position, speed, acceleration
         lo_b <= b_k + W_k du <= hi_b, k = 1 .. N - 1     position and speed between knots
         lo_u <= u + du <= hi_u                            jerk limits
         lo <= c + J du <= hi                              nonlinear rows, linearised

the same QP as the spline QP's (:mod:`juggle.planning.qp`) on the same trajectories: the
jerks that meet the final rows are those of a spline with the end fixed. Every knot state
depends on every earlier jerk, so the QP is small (N * 4 variables) but dense, and a solve
costs several times the spline QP's; but OSQP's ADMM finds an active set here (it does not on
the spline QP), so the SQP uses this form when there is no active set to start from (the first
iteration of a cold solve) or the spline QP's rounds do not reach one, and hands the
multipliers back. In *elastic* mode the nonlinear rows get slacks ``c + J du + p - n``,
``p, n >= 0``, priced at ``mu (p + n)``, so that the QP is feasible even where the
linearisation is not.

Variables are scaled by the cost Hessian's diagonal and rows by their typical magnitudes.
ADMM runs up to an iteration cap, then polishing repeats from each polished point while it is
not the QP's solution (:func:`juggle.planning.qp.kkt_error`); the best point comes back,
exact or not, and the SQP's line search decides.
"""

from __future__ import annotations

import numpy as np
import osqp
import scipy.sparse as sp

from juggle.planning import hull
from juggle.planning.kkt import KKT_TOLERANCE, kkt_error
from juggle.planning.qp import QPData, QPResult, limit_bounds, recovery_bounds
from juggle.planning.trajectory import NJ, NS

# solved, solved inaccurately, or stopped at the iteration cap (osqp 1.x status values)
_USABLE = (osqp.SolverStatus.OSQP_SOLVED, osqp.SolverStatus.OSQP_SOLVED_INACCURATE,
           osqp.SolverStatus.OSQP_MAX_ITER_REACHED)
_POLISH_ROUNDS = 8
_OSQP_SETTINGS = dict(
    verbose=False, eps_abs=1e-4, eps_rel=1e-4, eps_prim_inf=1e-5, eps_dual_inf=1e-5,
    max_iter=10000, polishing=True, polish_refine_iter=5, warm_starting=True,
    adaptive_rho=True, check_termination=10, scaling=10, rho=0.1,
)


class CondensedQP:
    """The QP for one grid shape: fixed pattern, one OSQP workspace, values updated per solve.

    Args:
        n_intervals: N. last_knot: (m,) for each nonlinear row the last knot it depends on.
        row_scale: (m,) typical magnitude of each nonlinear row. state_scale: (12,) typical
        magnitude of q, qd, qdd per joint. hull_bounds: (lo, hi), (12,) each, of the
        Bernstein rows; hull_scale: (12,) their magnitudes (:mod:`juggle.planning.hull`).
        elastic: with slacks on the nonlinear rows.
    """

    def __init__(self, n_intervals: int, last_knot: np.ndarray, row_scale: np.ndarray,
                 state_scale: np.ndarray, hull_bounds: tuple[np.ndarray, np.ndarray],
                 hull_scale: np.ndarray, elastic: bool) -> None:
        self.n_intervals = n = n_intervals
        self.n = nu = NJ * n
        self.m_nl = m = last_knot.size
        self.elastic = elastic
        self.n_vars = nu + (2 * m if elastic else 0)
        self.d = np.ones(nu)  # du = d * du~, set per grid (set_grid)
        self._lin_scale = np.ones(2 * NS * (n - 1) + nu)  # the limit rows' scales (solve)
        self.row_scale = row_scale
        self.state_scale = state_scale
        self.hull_bounds = hull_bounds  # the Bernstein rows' bounds (12,) each (hull.py)
        self.hull_scale = hull_scale
        # rows: final (12) | states at knots 1..N-1 (12 each) | Bernstein points at knots
        #       1..N-1 (12 each) | jerks (nu) | nonlinear (m)
        #       | slack bounds (2m, elastic)
        self.r_final = 0
        self.r_state = NS
        self.r_bulge = NS + NS * (n - 1)
        self.r_jerk = self.r_bulge + hull.N_POINTS * NJ * (n - 1)
        self.r_nl = self.r_jerk + nu
        self.r_slack = self.r_nl + m
        self.n_rows = self.r_slack + (2 * m if elastic else 0)
        rows, cols = [], []

        def add(r: int, c: np.ndarray) -> None:
            rows.append(np.full(c.size, r))
            cols.append(c)

        joint_cols = [NJ * np.arange(n) + j for j in range(NJ)]  # columns of joint j's jerks
        for o in range(3):
            for j in range(NJ):
                add(self.r_final + NJ * o + j, joint_cols[j])
        for k in range(1, n):
            for o in range(3):
                for j in range(NJ):
                    add(self.r_state + NS * (k - 1) + NJ * o + j, joint_cols[j][:k])
        for k in range(1, n):
            for p in range(hull.N_POINTS):
                for j in range(NJ):
                    add(self.r_bulge + NS * (k - 1) + NJ * p + j, joint_cols[j][:k])
        for i in range(nu):
            add(self.r_jerk + i, np.array([i]))
        for r in range(m):
            c = np.arange(NJ * int(last_knot[r]))
            if elastic:
                c = np.concatenate([c, [nu + r, nu + m + r]])
            add(self.r_nl + r, c)
        if elastic:
            for i in range(2 * m):
                add(self.r_slack + i, np.array([nu + i]))
        self._a_struct, self._a_r, self._a_c = _pattern(
            np.concatenate(rows), np.concatenate(cols), (self.n_rows, self.n_vars))
        iu, ju = np.triu_indices(nu)
        p_rows, p_cols = iu, ju
        if elastic:
            extra = np.arange(nu, self.n_vars)
            p_rows, p_cols = np.concatenate([iu, extra]), np.concatenate([ju, extra])
        self._p_struct, self._p_r, self._p_c = _pattern(p_rows, p_cols,
                                                        (self.n_vars, self.n_vars))
        self.A = np.zeros((self.n_rows, self.n_vars))  # scaled values, dense
        if elastic:
            self.A[self.r_nl:self.r_slack, nu:nu + m] = np.eye(m)
            self.A[self.r_nl:self.r_slack, nu + m:] = -np.eye(m)
            self.A[self.r_slack:, nu:] = np.eye(2 * m)
        self.A[self.r_jerk:self.r_nl, :nu] = np.eye(nu)
        self._h = np.ones(n)
        self._solver: osqp.OSQP | None = None
        self._last_px: np.ndarray | None = None
        self._last_ax: np.ndarray | None = None
        self._x: np.ndarray | None = None
        self._y: np.ndarray | None = None

    # ------------------------------------------------------------------ values
    def set_grid(self, g: np.ndarray, h: np.ndarray, hess_diag: np.ndarray | None = None) -> None:
        """Linear rows from the jerk responses ``g`` (3, N + 1, N) of :class:`JerkMap`, and the
        variable scaling: with the cost Hessian's diagonal ``hess_diag`` (N * 4,), Jacobi
        scaling (each scaled jerk has unit curvature in the cost, which cut ADMM's iterations
        and the SQP's on the random instances); without it, 1 / h^3 per interval (``h``: (N,)
        interval lengths [s]; a scaled jerk step then moves its interval's end position by
        O(1)). Unscaled, OSQP reports this kind of QP infeasible (runtime notes)."""
        self.d = np.repeat(1.0 / h**3, NJ)
        if hess_diag is not None:
            self.d = 1.0 / np.sqrt(hess_diag)
        n, d = self.n_intervals, self.d
        eye = np.eye(NJ)
        # response of state (k, o, j) to jerk (i, j'): g[o, k, i] delta_jj'
        full = np.einsum("oki,jl->kojil", g, eye).reshape((n + 1) * NS, n * NJ)
        scale = np.tile(self.state_scale, n + 1)[:, None]
        full = full / scale * d[None, :]
        self.A[self.r_final:self.r_state, :self.n] = full[NS * n:]
        self.A[self.r_state:self.r_bulge, :self.n] = full[NS:NS * n]
        # inner Bernstein points of position and speed at knots 1 .. N - 1 (hull.py)
        gb = np.einsum("kpo,oki->kpi", hull.weights(h), g[:, 1:n])  # (N - 1, 3, N)
        bulge = np.einsum("kpi,jl->kpjil", gb, eye).reshape((n - 1) * NS, n * NJ)
        hs = np.tile(self.hull_scale, n - 1)[:, None]
        self.A[self.r_bulge:self.r_jerk, :self.n] = bulge / hs * d[None, :]
        self._lin_scale = np.concatenate([np.tile(self.state_scale, n - 1),
                                          np.tile(self.hull_scale, n - 1), d])
        self._h = h

    def reset(self) -> None:
        """Forget the warm start and ADMM's adapted step size (a new, unrelated problem): a
        cold solve then does not depend on what was solved before."""
        self._x = self._y = None
        if self._solver is not None:
            self._solver.update_settings(rho=_OSQP_SETTINGS["rho"])

    def discard(self) -> None:
        """Drop the OSQP workspace: the next solve sets it up afresh."""
        self._solver = None
        self._last_px = self._last_ax = None
        self._x = self._y = None

    def solve(self, hess: np.ndarray, grad: np.ndarray, jac: np.ndarray, data: QPData,
              final_res: np.ndarray, mu: float = 0.0, eps: float = 1e-4,
              max_iter: int | None = None) -> QPResult:
        """One QP (physical inputs; scaling is done here).

        Args:
            hess: (n, n) convex Hessian in the jerks. grad: (n,) cost gradient. jac: (m, n)
            nonlinear-row Jacobian; ``data``: the rest (row values and bounds, states, jerks,
            limits: its hess, grad and jac are not used). final_res: (12,) rest - s_N.
            mu: elastic penalty (elastic mode). eps: ADMM's tolerance (OSQP's eps_abs and
            eps_rel). max_iter: ADMM's iteration cap (default: the settings').
        Returns the result with the step in the jerks (n,); :meth:`spline_multipliers` gives
        the multipliers in the spline QP's row order.
        """
        nu, m, d = self.n, self.m_nl, self.d
        rs = self.row_scale
        self.A[self.r_nl:self.r_slack, :nu] = jac / rs[:, None] * d[None, :]
        lq = np.empty(self.n_rows)
        uq = np.empty(self.n_rows)
        ss = self.state_scale
        lq[:NS] = uq[:NS] = final_res / ss
        llo, lhi = limit_bounds(data, self._h, self.hull_bounds)
        lin = slice(self.r_state, self.r_nl)
        lq[lin], uq[lin] = llo / self._lin_scale, lhi / self._lin_scale
        with np.errstate(invalid="ignore"):
            lq[self.r_nl:self.r_slack] = np.where(np.isfinite(data.lo),
                                                  (data.lo - data.c) / rs, -np.inf)
            uq[self.r_nl:self.r_slack] = np.where(np.isfinite(data.hi),
                                                  (data.hi - data.c) / rs, np.inf)
        recovery_bounds(lq[lin], uq[lin])
        q = np.zeros(self.n_vars)
        q[:nu] = grad * d
        p_full = hess * d[:, None] * d[None, :]
        if self.elastic:
            lq[self.r_slack:], uq[self.r_slack:] = 0.0, np.inf
            q[nu:] = mu
            p_full = np.pad(p_full, (0, 2 * m))
            p_full[np.arange(nu, self.n_vars), np.arange(nu, self.n_vars)] = 1e-6 * mu
        ax = self.A[self._a_r, self._a_c]
        px = p_full[self._p_r, self._p_c]
        if not (np.all(np.isfinite(px)) and np.all(np.isfinite(ax)) and np.all(np.isfinite(q))
                and not np.any(np.isnan(lq)) and not np.any(np.isnan(uq))):
            return self._failed("non-finite QP data")
        try:
            return self._solve_osqp(px, ax, q, lq, uq, p_full, eps, max_iter)
        except (osqp.interface.OSQPException, ValueError) as exc:
            # a workspace that failed to set up or update is unusable: start afresh next time
            self.discard()
            return self._failed(f"OSQP error {exc!r}")

    def set_warm(self, lam_rows: np.ndarray) -> None:
        """Start the next solve's polish from these physical multipliers, in the spline QP's
        row order (:meth:`spline_multipliers`; the final rows start at zero)."""
        y = np.zeros(self.n_rows)
        n_lin = self.r_nl - self.r_state
        y[self.r_state:self.r_nl] = lam_rows[:n_lin] * self._lin_scale
        y[self.r_nl:self.r_slack] = lam_rows[n_lin:n_lin + self.m_nl] * self.row_scale
        self._y = y
        self._x = np.zeros(self.n_vars)

    def spline_multipliers(self) -> np.ndarray | None:
        """The last solution's multipliers, physical, in the spline QP's row order (limit
        rows, then nonlinear rows: the final rows have no counterpart there), or None."""
        if self._y is None:
            return None
        y = self._y
        lin = y[self.r_state:self.r_nl] / self._lin_scale
        return np.concatenate([lin, y[self.r_nl:self.r_slack] / self.row_scale])

    def _failed(self, status: str, iterations: int = 0, run_time: float = 0.0) -> QPResult:
        m = self.m_nl
        return QPResult(False, False, status, np.zeros(self.n), np.zeros(m), 0.0,
                        np.zeros(m), iterations, 0, run_time, np.inf)

    def _solve_osqp(self, px: np.ndarray, ax: np.ndarray, q: np.ndarray, lq: np.ndarray,
                    uq: np.ndarray, p_full: np.ndarray, eps: float,
                    max_iter: int | None) -> QPResult:
        """Set up or update the workspace with these values and solve (see :meth:`solve`)."""
        nu, m, d = self.n, self.m_nl, self.d
        rs = self.row_scale
        if self._solver is None:
            self._solver = osqp.OSQP()
            p = sp.csc_matrix((px, self._p_struct.indices, self._p_struct.indptr),
                              shape=self._p_struct.shape)
            a = sp.csc_matrix((ax, self._a_struct.indices, self._a_struct.indptr),
                              shape=self._a_struct.shape)
            self._solver.setup(p, q, a, lq, uq, **_OSQP_SETTINGS)
        elif (self._last_px is not None and self._last_ax is not None
              and np.array_equal(px, self._last_px)
              and np.array_equal(ax, self._last_ax)):
            # same matrices (a second-order correction, a retry): no refactorisation
            self._solver.update(q=q, l=lq, u=uq)
        else:
            _update_all(self._solver, px, ax, q, lq, uq)
        self._last_px, self._last_ax = px, ax
        a_mat = sp.csc_matrix((ax, self._a_struct.indices, self._a_struct.indptr),
                              shape=self._a_struct.shape)
        p_sym = 0.5 * (p_full + p_full.T)

        def error(x: np.ndarray, y: np.ndarray) -> float:
            return kkt_error(p_sym, q, a_mat, lq, uq, x, y)

        solver = self._solver
        iters, rounds, run_time = 0, 0, 0.0
        best: tuple[float, np.ndarray, np.ndarray] | None = None
        status = ""
        if self._y is not None and self._x is not None:
            # Warm path: from the last solution's dual values, let OSQP polish at once (one
            # ADMM iteration, then the exact KKT solve on the active set those values imply),
            # and repeat from each returned point while it is not the QP's solution
            best, n, k, t = self._polish_rounds(solver, np.zeros(self.n_vars), self._y, error)
            iters, rounds, run_time = n, k, t
            status = "polished from the warm start"
        if best is None or best[0] > KKT_TOLERANCE:
            solver.update_settings(eps_abs=eps, eps_rel=eps,
                                   check_termination=_OSQP_SETTINGS["check_termination"],
                                   max_iter=max_iter or _OSQP_SETTINGS["max_iter"])
            y0 = self._y if self._y is not None else np.zeros(self.n_rows)
            solver.warm_start(x=np.zeros(self.n_vars), y=y0)
            res = solver.solve(raise_error=False)
            iters += int(res.info.iter)
            run_time += float(res.info.run_time)
            status = str(res.info.status)
            if res.info.status_val == osqp.SolverStatus.OSQP_NON_CVX:
                # the factorisation failed on these values: the workspace is not to be trusted
                self.discard()
                return self._failed(status, iters, run_time)
            # solved, solved inaccurate, or stopped at the iteration cap with a usable iterate:
            # the SQP's line search decides whether the step is good enough
            if res.info.status_val in _USABLE and res.x is not None and bool(
                    np.all(np.isfinite(res.x))):
                x, y = np.array(res.x), np.array(res.y)
                err = error(x, y)
                if best is None or err < best[0]:
                    best = (err, x, y)
                if err > KKT_TOLERANCE:
                    found, n, k, t = self._polish_rounds(solver, x, y, error)
                    iters, rounds, run_time = iters + n, rounds + k, run_time + t
                    if found is not None and found[0] < best[0]:
                        best = found
                        status += ", then polished"
        if best is None:
            return self._failed(status or "no usable iterate", iters, run_time)
        err, x, y = best
        self._x, self._y = x.copy(), y.copy()
        step = x[:nu] * d
        lam = y[self.r_nl:self.r_slack] / rs
        lam_box = float(np.abs(y[:self.r_nl] / np.concatenate([self.state_scale,
                                                                 self._lin_scale])).max())
        slack = (x[nu:nu + m] - x[nu + m:]) * rs if self.elastic else np.zeros(m)
        exact = err <= KKT_TOLERANCE
        return QPResult(True, exact, status if exact else "inexact: " + status, step, lam,
                        lam_box, slack, iters, rounds, run_time, float(err))

    def _polish_rounds(self, solver: osqp.OSQP, x: np.ndarray, y: np.ndarray, error
                       ) -> tuple[tuple[float, np.ndarray, np.ndarray] | None, int, int, float]:
        """Up to ``_POLISH_ROUNDS`` rounds (one ADMM iteration and a polish), each from the
        last polished point, until one is the QP's solution or OSQP reports the polish as
        failed (its point no better than the ADMM iterate's: here, further rounds seldom
        help); returns the best (error, x, y), ADMM iterations, rounds, time."""
        solver.update_settings(eps_abs=1e3, eps_rel=1e3, check_termination=1, max_iter=1)
        iters, rounds, run_time = 0, 0, 0.0
        best: tuple[float, np.ndarray, np.ndarray] | None = None
        for _ in range(_POLISH_ROUNDS):
            solver.warm_start(x=x, y=y)
            res = solver.solve(raise_error=False)
            iters += int(res.info.iter)
            rounds += 1
            run_time += float(res.info.run_time)
            xs, ys = np.array(res.x), np.array(res.y)
            err = error(xs, ys)
            if best is None or err < best[0]:
                best = (err, xs, ys)
            if err <= KKT_TOLERANCE or res.info.status_polish != 1:
                break
            x, y = xs, ys
        return best, iters, rounds, run_time


def _pattern(rows: np.ndarray, cols: np.ndarray, shape: tuple[int, int]
             ) -> tuple[sp.csc_matrix, np.ndarray, np.ndarray]:
    """A fixed CSC sparsity pattern and, for its stored entries in order, their row and column
    indices (to gather the values from a dense matrix)."""
    struct = sp.csc_matrix((np.ones(rows.size), (rows, cols)), shape=shape)
    struct.sort_indices()
    return struct, struct.indices.copy(), np.repeat(np.arange(shape[1]), np.diff(struct.indptr))


def _update_all(solver: osqp.OSQP, px: np.ndarray, ax: np.ndarray, q: np.ndarray,
                lq: np.ndarray, uq: np.ndarray) -> None:
    """``solver.update(Px=..., Ax=..., q=..., l=..., u=...)``, raising when the new matrices
    cannot be factorised. osqp 1.1's Python ``update`` drops the exit flag of the C
    ``osqp_update_data_mat`` (it prints "new KKT matrix is not quasidefinite" and goes on with
    a broken factorisation, whose ADMM iterates it may then report as solved); the extension
    object it wraps returns that flag."""
    ext = getattr(solver, "_solver", None)
    if ext is None or not hasattr(ext, "update_data_mat"):
        solver.update(Px=px, Ax=ax, q=q, l=lq, u=uq)
        return
    solver.update(q=q, l=lq, u=uq)
    flag = ext.update_data_mat(P_x=px, P_i=None, A_x=ax, A_i=None)
    if flag:
        raise ValueError(f"OSQP could not factorise the updated KKT matrix (exit flag {flag})")

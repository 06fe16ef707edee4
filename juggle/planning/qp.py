"""The SQP's quadratic subproblem in the jerk steps, solved by OSQP on a fixed sparsity pattern.

For a step ``du`` (N * 4,) of the jerks the QP is::

    min  du^T R du / 2 + g^T du                          R: Lagrangian Hessian (convexified)
    s.t. s_N + T_N du = rest                              final rows (12)
         lo_s <= s_k + T_k du <= hi_s,  k = 1 .. N - 1    joint position, speed, acceleration
         lo_b <= b_k + W_k du <= hi_b, k = 1 .. N - 1     position and speed between knots
         lo_u <= u + du <= hi_u                            jerk limits
         lo <= c + J du <= hi                              nonlinear rows, linearised

The rows ``b_k`` are the inner Bernstein control points of each joint's position cubic and speed
quadratic (:mod:`juggle.planning.hull`): by the convex-hull property, bounding them as well
keeps position and speed within their limits over the whole interval, not only at the knots
(the acceleration is linear between knots, the knots bound it). In *elastic* mode the nonlinear
rows get slacks ``c + J du + p - n``, ``p, n >= 0``, priced at ``mu (p + n)``, so that the QP
is feasible even where the linearisation is not.

Structure: T_k has a nonzero for every jerk before knot k of the same joint; a nonlinear row
depending on knot k has one for every jerk before k. That pattern depends on the grid shape
only: it is built once, the OSQP workspace is set up once, and every later solve only updates
values (``update(Px=, Ax=, q=, l=, u=)``) and warm starts. Variables are scaled by the cost
Hessian's diagonal and rows by their typical magnitudes, so that the QP is O(1) for OSQP
(unscaled, OSQP reports this kind of QP infeasible: ``shared/reference/runtime-notes.md``).

OSQP's ADMM converges slowly on this small, dense, ill-conditioned QP (the constraint
curvature spans many decades), but its *polishing* step solves the QP exactly once the active
set is known. So a solve first tries the warm path: from the last solution's multipliers, one
ADMM iteration and a polish, repeated from each polished point (an active-set iteration
driven through the polish); a result is accepted only if it satisfies the QP's optimality
conditions (:func:`_kkt_ok`). Otherwise ADMM runs up to its iteration cap, and polishes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import osqp
import scipy.sparse as sp

from juggle.planning import hull
from juggle.planning.trajectory import NJ, NS

# solved, solved inaccurately, or stopped at the iteration cap (osqp 1.x status values)
_USABLE = (osqp.SolverStatus.OSQP_SOLVED, osqp.SolverStatus.OSQP_SOLVED_INACCURATE,
           osqp.SolverStatus.OSQP_MAX_ITER_REACHED)
_POLISH_ROUNDS = 8
_FULL_RECOVERY = 0.02  # scaled violation of a limit row that one QP step must remove at once
_OSQP_SETTINGS = dict(
    verbose=False, eps_abs=1e-4, eps_rel=1e-4, eps_prim_inf=1e-5, eps_dual_inf=1e-5,
    max_iter=10000, polishing=True, polish_refine_iter=5, warm_starting=True,
    adaptive_rho=True, check_termination=10, scaling=10, rho=0.1,
)


@dataclass(frozen=True)
class QPResult:
    """One QP solve.

    Attributes:
        ok: OSQP solved it (to its tolerance). status: OSQP's status text.
        step: (N * 4,) jerk step [rad/s^3]. lam: (m,) multipliers of the nonlinear rows
        (physical units: d cost / d row). lam_lin: multipliers of the final rows (12,).
        slack: (m,) elastic slack p - n per nonlinear row (zeros when not elastic).
        iterations: ADMM iterations. time: OSQP's run time [s].
    """

    ok: bool
    status: str
    step: np.ndarray
    lam: np.ndarray
    lam_lin: np.ndarray
    slack: np.ndarray
    iterations: int
    time: float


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

    def solve(self, hess: np.ndarray, grad: np.ndarray, jac: np.ndarray, c: np.ndarray,
              lo: np.ndarray, hi: np.ndarray, final_res: np.ndarray, states: np.ndarray,
              state_lo: np.ndarray, state_hi: np.ndarray, u: np.ndarray, jerk_max: np.ndarray,
              mu: float = 0.0, eps: float = 1e-4, max_iter: int | None = None) -> QPResult:
        """One QP (physical inputs; scaling is done here).

        Args:
            hess: (n, n) convex Hessian. grad: (n,) cost gradient. jac: (m, n) nonlinear-row
            Jacobian; c, lo, hi: (m,) their values and bounds. final_res: (12,) rest - s_N.
            states: (N + 1, 12) current knot states; state_lo, state_hi: (12,) limits.
            u: (n,) current jerks; jerk_max: (4,). mu: elastic penalty (elastic mode).
            eps: ADMM's tolerance (OSQP's eps_abs and eps_rel; its polishing usually makes the
            solution exact anyway). max_iter: ADMM's iteration cap (default: the settings').
        """
        nu, m, d = self.n, self.m_nl, self.d
        rs = self.row_scale
        self.A[self.r_nl:self.r_slack, :nu] = jac / rs[:, None] * d[None, :]
        lq = np.empty(self.n_rows)
        uq = np.empty(self.n_rows)
        ss = self.state_scale
        lq[:NS] = uq[:NS] = final_res / ss
        inner = states[1:-1]
        lq[self.r_state:self.r_bulge] = ((state_lo - inner) / ss).ravel()
        uq[self.r_state:self.r_bulge] = ((state_hi - inner) / ss).ravel()
        pts = hull.points(states, self._h)
        hlo, hhi = self.hull_bounds
        lq[self.r_bulge:self.r_jerk] = ((hlo - pts) / self.hull_scale).ravel()
        uq[self.r_bulge:self.r_jerk] = ((hhi - pts) / self.hull_scale).ravel()
        jm = np.tile(jerk_max, self.n_intervals)
        lq[self.r_jerk:self.r_nl] = (-jm - u) / d
        uq[self.r_jerk:self.r_nl] = (jm - u) / d
        lq[self.r_nl:self.r_slack] = np.where(np.isfinite(lo), (lo - c) / rs, -np.inf)
        uq[self.r_nl:self.r_slack] = np.where(np.isfinite(hi), (hi - c) / rs, np.inf)
        # a limit that the current point violates by much (a rough initial guess) must be met
        # halfway by this step, not at once: the QP stays feasible and the violation still
        # vanishes; a small violation (scaled, below _FULL_RECOVERY) is removed at once, or
        # the violation would only halve per iteration near the solution
        sl = slice(self.r_state, self.r_nl)
        lq[sl] = np.where(lq[sl] > _FULL_RECOVERY, np.maximum(0.5 * lq[sl], _FULL_RECOVERY),
                          lq[sl])
        uq[sl] = np.where(uq[sl] < -_FULL_RECOVERY, np.minimum(0.5 * uq[sl], -_FULL_RECOVERY),
                          uq[sl])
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
            return self._solve_osqp(px, ax, q, lq, uq, eps, max_iter)
        except (osqp.interface.OSQPException, ValueError) as exc:
            # a workspace that failed to set up or update is unusable: start afresh next time
            self.discard()
            return self._failed(f"OSQP error {exc!r}")

    def _failed(self, status: str, iterations: int = 0, run_time: float = 0.0) -> QPResult:
        m = self.m_nl
        return QPResult(False, status, np.zeros(self.n), np.zeros(m), np.zeros(NS),
                        np.zeros(m), iterations, run_time)

    def _solve_osqp(self, px: np.ndarray, ax: np.ndarray, q: np.ndarray, lq: np.ndarray,
                    uq: np.ndarray, eps: float, max_iter: int | None) -> QPResult:
        """Set up or update the workspace with these values and solve (see :meth:`solve`)."""
        nu, m, d = self.n, self.m_nl, self.d
        rs, ss = self.row_scale, self.state_scale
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
        solver = self._solver
        iters, run_time = 0, 0.0
        x = y = None
        status = ""
        if self._y is not None and self._x is not None:
            # Warm path: from the last solution's dual values, let OSQP polish at once (one
            # ADMM iteration, then the exact KKT solve on the active set those values imply),
            # and repeat from each polished point while it is not the QP's solution: a
            # primal-dual active-set iteration driven through OSQP's polish.
            x, y, n, t = self._polish_rounds(solver, np.zeros(self.n_vars), self._y, ax, lq, uq)
            iters, run_time = n, t
            status = "polished from the warm start"
        if x is None:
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
                x, y = res.x, res.y
                if not (res.info.status_polish == 1 and _kkt_ok(ax, self._a_r, self._a_c,
                                                                self.n_rows, x, y, lq, uq)):
                    xp, yp, n, t = self._polish_rounds(solver, x, y, ax, lq, uq)
                    iters, run_time = iters + n, run_time + t
                    if xp is not None:
                        x, y, status = xp, yp, status + ", then polished"
        ok = x is not None
        if x is None or y is None:
            x, y = np.zeros(self.n_vars), np.zeros(self.n_rows)
        else:
            self._x, self._y = x.copy(), y.copy()
        step = x[:nu] * d
        lam = y[self.r_nl:self.r_slack] / rs
        lam_lin = y[:NS] / ss
        slack = (x[nu:nu + m] - x[nu + m:]) * rs if self.elastic else np.zeros(m)
        return QPResult(ok, status, step, lam, lam_lin, slack, iters, run_time)

    def _polish_rounds(self, solver: osqp.OSQP, x: np.ndarray, y: np.ndarray, ax: np.ndarray,
                       lq: np.ndarray, uq: np.ndarray
                       ) -> tuple[np.ndarray | None, np.ndarray | None, int, float]:
        """Up to ``_POLISH_ROUNDS`` polishes, each from the last polished point; returns the
        first that satisfies the QP's optimality conditions (or None), ADMM iterations, time."""
        solver.update_settings(eps_abs=1e3, eps_rel=1e3, check_termination=1, max_iter=1)
        iters, run_time = 0, 0.0
        for _ in range(_POLISH_ROUNDS):
            solver.warm_start(x=x, y=y)
            res = solver.solve(raise_error=False)
            iters += int(res.info.iter)
            run_time += float(res.info.run_time)
            if res.info.status_polish != 1:
                break
            if _kkt_ok(ax, self._a_r, self._a_c, self.n_rows, res.x, res.y, lq, uq):
                return res.x, res.y, iters, run_time
            x, y = res.x, res.y
        return None, None, iters, run_time


def _pattern(rows: np.ndarray, cols: np.ndarray, shape: tuple[int, int]
             ) -> tuple[sp.csc_matrix, np.ndarray, np.ndarray]:
    """A fixed CSC sparsity pattern and, for its stored entries in order, their row and column
    indices (to gather the values from a dense matrix)."""
    struct = sp.csc_matrix((np.ones(rows.size), (rows, cols)), shape=shape)
    struct.sort_indices()
    return struct, struct.indices.copy(), np.repeat(np.arange(shape[1]), np.diff(struct.indptr))


def _kkt_ok(ax: np.ndarray, rows: np.ndarray, cols: np.ndarray, n_rows: int, x: np.ndarray,
            y: np.ndarray, lo: np.ndarray, hi: np.ndarray, tol: float = 1e-6) -> bool:
    """A polished point is the QP's solution: feasible, and every multiplier pushes against a
    bound it sits on (the polish solves stationarity on its active set exactly)."""
    if x is None or y is None or not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        return False
    ax_x = np.bincount(rows, weights=ax * x[cols], minlength=n_rows)
    if np.any(ax_x < lo - tol) or np.any(ax_x > hi + tol):
        return False
    eq = hi - lo <= tol
    at_hi = hi - ax_x <= tol
    at_lo = ax_x - lo <= tol
    return bool(np.all(eq | ((y <= 1e-9) | at_hi) & ((y >= -1e-9) | at_lo)))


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

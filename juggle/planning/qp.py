"""The SQP's quadratic subproblem in the control-point steps, solved by OSQP on a fixed pattern.

For a step ``dc`` (n,) of the free control points (:mod:`juggle.planning.spline`; n = 4 (N - 3))
the QP is::

    min  dc^T R dc / 2 + g^T dc                      R: Lagrangian Hessian (convexified)
    s.t. lo_s <= s_k + S_k dc <= hi_s,  k = 1 .. N - 1   joint position, speed, acceleration
         lo_b <= b_k + W_k dc <= hi_b,  k = 1 .. N - 1   position and speed between knots
         lo_u <= u_k + D_k dc <= hi_u,  k = 0 .. N - 1   jerk limits
         lo <= c + J dc <= hi                           nonlinear rows, linearised

The start and end states are not rows: they fix the first and last three control points.
Every row has a few nonzeros (a knot's state depends on three control points per joint, a
jerk on four) and R is banded outside the kinematic window (the control points the nonlinear
rows depend on), so OSQP's factorisations are small: one update and polish take about a
quarter of the time of the condensed jerk QP (:mod:`juggle.planning.qp_dense`).

**How OSQP solves it.** Measured on the planner's QPs (``BENCHMARKS.md``, planner): ADMM does
not converge on them (about 20,000 iterations at the best fixed rho: the Hessian's condition
number in these variables is about 1e9 after Jacobi scaling), but OSQP's *polish* solves the QP
exactly once the active set is right, and the active set of the previous QP (the previous SQP
iteration, or the previous plan in a replan) is nearly always right or one polish away. A
solve therefore runs OSQP as an active-set method: from the previous multipliers and a zero
step, one ADMM iteration and a polish, repeated from each returned point while it is not the
QP's solution. When those rounds do not get there, the QP on the warm start's active set is
solved directly, with a few primal-dual active-set updates (:mod:`juggle.planning.kkt`:
OSQP's polish rejects its own solution when the ADMM iterate it started from looked better,
and then hands back that iterate), and only then OSQP's rounds run again from the start with a
larger ADMM rho. A result is *exact* only if it satisfies the QP's optimality conditions,
stationarity included (:func:`~juggle.planning.kkt.kkt_error`); without a warm start, or when
none of this reaches it, the SQP
solves the condensed QP instead (:mod:`juggle.planning.qp_dense`), whose ADMM finds an
active set, and hands its multipliers back here (:meth:`SplineQP.set_warm`).

Scaling: the variables by the cost Hessian's diagonal (Jacobi), the rows by their typical
magnitudes and then by their largest coefficient. Rows that bound a single free control
point (next to the fixed ends several do: the states, Bernstein points and jerk there all
move with it alone) are merged into one bound per control point: OSQP's polish on parallel
active rows solves a singular system.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import osqp
import scipy.sparse as sp

from juggle.planning import hull
from juggle.planning.kkt import KKT_TOLERANCE, kkt_error_parts, solve_on_active_set
from juggle.planning.spline import DEGREE, SplineMap
from juggle.planning.trajectory import NJ, NS

_INF = 1e30  # OSQP_INFTY
FULL_RECOVERY = 0.02  # scaled violation of a limit row that one QP step must remove at once
POLISH_ROUNDS = 4  # active-set rounds from the warm start (per rho)
_OSQP_SETTINGS = dict(
    verbose=False, eps_abs=1e3, eps_rel=1e3, max_iter=1, check_termination=1,
    polishing=True, polish_refine_iter=4, warm_starting=True, adaptive_rho=False,
    scaling=0, rho=0.1, sigma=1e-6,
)
_RHO = float(_OSQP_SETTINGS["rho"])
RETRY_RHO = 10.0  # ADMM's rho for the second set of rounds
RETRY_ADMM = 25  # ADMM iterations before the first polish of the third set


@dataclass(frozen=True)
class QPResult:
    """One QP solve.

    Attributes:
        ok: a step came back (exact or not). exact: it satisfies the optimality conditions.
        status: how it was found. step: (n,) control point step [rad]. lam: (m,) multipliers
        of the nonlinear rows (physical units: d cost / d row). lam_box: the largest
        multiplier of any limit row (physical). slack: (m,) elastic slack p - n per nonlinear
        row (zeros when not elastic). iterations: ADMM iterations. rounds: polishes.
        time: OSQP's run time [s]. kkt: the optimality error of the step (scaled).
    """

    ok: bool
    exact: bool
    status: str
    step: np.ndarray
    lam: np.ndarray
    lam_box: float
    slack: np.ndarray
    iterations: int
    rounds: int
    time: float
    kkt: float


@dataclass(frozen=True)
class QPData:
    """The values of one QP (physical units; the solvers scale them).

    Attributes:
        hess: (n, n) convex Hessian, symmetric. grad: (n,) cost gradient. jac: (m, n)
        nonlinear-row Jacobian over the free control points; c, lo, hi: (m,) their values and
        bounds. states: (N + 1, 12) current knot states; state_lo, state_hi: (12,) limits.
        jerks: (N, 4) current jerks; jerk_max: (4,).
    """

    hess: np.ndarray
    grad: np.ndarray
    jac: np.ndarray
    c: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    states: np.ndarray
    state_lo: np.ndarray
    state_hi: np.ndarray
    jerks: np.ndarray
    jerk_max: np.ndarray


def free_columns(n_intervals: int, first: int, count: int) -> np.ndarray:
    """Column indices (for all joints, control-point major) of the free control points among
    ``first .. first + count - 1``; the free ones are 3 .. N - 1, column ``4 (i - 3) + j``."""
    idx = np.arange(first, first + count)
    idx = idx[(idx >= DEGREE) & (idx < n_intervals)]
    return (NJ * (idx[:, None] - DEGREE) + np.arange(NJ)[None, :]).ravel()


def limit_bounds(data: QPData, h: np.ndarray, hull_bounds: tuple[np.ndarray, np.ndarray]
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Bounds (lo, hi) on the steps of the limit rows, physical, in the row order of both QPs:
    states at knots 1 .. N - 1 (12 each), Bernstein points there (12 each), jerks (4 per
    interval)."""
    inner = data.states[1:-1]
    pts = hull.points(data.states, h)
    hlo, hhi = hull_bounds
    u = data.jerks.ravel()
    jm = np.tile(data.jerk_max, data.jerks.shape[0])
    lo = np.concatenate([(data.state_lo - inner).ravel(), (hlo - pts).ravel(), -jm - u])
    hi = np.concatenate([(data.state_hi - inner).ravel(), (hhi - pts).ravel(), jm - u])
    return lo, hi


def recovery_bounds(lo: np.ndarray, hi: np.ndarray) -> None:
    """In place, on scaled limit-row bounds: a limit that the current point violates by much
    (a rough initial guess) must be met halfway by this step, not at once (the QP stays
    feasible and the violation still vanishes); a small violation (below FULL_RECOVERY) is
    removed at once."""
    np.copyto(lo, np.maximum(0.5 * lo, FULL_RECOVERY), where=lo > FULL_RECOVERY)
    np.copyto(hi, np.minimum(0.5 * hi, -FULL_RECOVERY), where=hi < -FULL_RECOVERY)


class SplineQP:
    """The QP for one grid shape: fixed pattern, one OSQP workspace, values updated per solve.

    Args:
        n_intervals: N. row_knots: for each nonlinear row the grid knots it depends on.
        row_scale: (m,) typical magnitude of each nonlinear row. state_scale: (12,) typical
        magnitude of q, qd, qdd per joint. hull_bounds: (lo, hi), (12,) each, of the
        Bernstein rows; hull_scale: (12,) their magnitudes (:mod:`juggle.planning.hull`).
        jerk_scale: (4,) typical jerk. window: the first and last control point of the
        kinematic window (where the Hessian may be dense).
    """

    def __init__(self, n_intervals: int, row_knots: list[np.ndarray], row_scale: np.ndarray,
                 state_scale: np.ndarray, hull_bounds: tuple[np.ndarray, np.ndarray],
                 hull_scale: np.ndarray, jerk_scale: np.ndarray,
                 window: tuple[int, int]) -> None:
        self.n_intervals = n = n_intervals
        self.n = nv = NJ * (n - DEGREE)
        self.m_nl = m = len(row_knots)
        self.row_scale = row_scale
        self.hull_bounds = hull_bounds
        # rows: states at knots 1..N-1 (12 each) | Bernstein points there (12 each) |
        #       jerks (4 per interval) | nonlinear (m)
        self.r_bulge = NS * (n - 1)
        self.r_jerk = 2 * NS * (n - 1)
        self.r_nl = self.r_jerk + NJ * n
        self.n_rows = self.r_nl + m
        self._lin_scale = np.concatenate([np.tile(state_scale, n - 1),
                                          np.tile(hull_scale, n - 1), np.tile(jerk_scale, n)])
        rows, cols = [], []

        def add(r: int, c: np.ndarray) -> None:
            rows.append(np.full(c.size, r))
            cols.append(c)

        joint = range(NJ)
        for block in (0, self.r_bulge):
            for k in range(1, n):
                ctrl = free_columns(n, k, 3).reshape(-1, NJ)  # (<= 3, 4)
                for o in range(3):
                    for j in joint:
                        add(block + NS * (k - 1) + NJ * o + j, ctrl[:, j])
        for k in range(n):
            ctrl = free_columns(n, k, 4).reshape(-1, NJ)
            for j in joint:
                add(self.r_jerk + NJ * k + j, ctrl[:, j])
        for r, knots in enumerate(row_knots):
            add(self.r_nl + r,
                np.unique(np.concatenate([free_columns(n, int(k), 3) for k in knots])))
        a_rows, a_cols = np.concatenate(rows), np.concatenate(cols)
        self._a_struct, self._a_r, self._a_c = _pattern(a_rows, a_cols, (self.n_rows, nv))
        # the Hessian: the cost's band (a control point and its three neighbours, per joint),
        # and every pair inside the kinematic window
        ci = np.repeat(np.arange(DEGREE, n), NJ)
        ji = np.tile(np.arange(NJ), n - DEGREE)
        w0, w1 = window
        inside = (ci >= w0) & (ci <= w1)
        keep = (((np.abs(ci[:, None] - ci[None, :]) <= DEGREE) & (ji[:, None] == ji[None, :]))
                | (inside[:, None] & inside[None, :]))
        self.hessian_mask = keep
        iu, ju = np.nonzero(np.triu(keep))
        self._p_struct, self._p_r, self._p_c = _pattern(iu, ju, (nv, nv))
        self._p_flat = self._p_r * nv + self._p_c
        self._p_flat_t = self._p_c * nv + self._p_r
        self._lin = self._a_r < self.r_nl
        self._nl = ~self._lin
        self._nl_r = self._a_r[self._nl] - self.r_nl
        self._nl_c = self._a_c[self._nl]
        self._ax = np.zeros(self._a_r.size)
        self._a_mat = sp.csc_matrix((self._ax.copy(), self._a_struct.indices,
                                     self._a_struct.indptr), shape=self._a_struct.shape)
        # A' for the optimality check: the same arrays read as CSR (shares A's data)
        self._a_t = sp.csr_matrix((self._a_mat.data, self._a_mat.indices, self._a_mat.indptr),
                                  shape=(nv, self.n_rows))
        self._p_full = np.zeros((nv, nv))  # the scaled Hessian of the last solve
        self._single_sorted = np.zeros(0, dtype=int)
        self._single_groups = np.zeros(0, dtype=int)
        self._single_coef = np.zeros(self.r_nl)
        self._lin_zero = np.zeros(self.r_nl, dtype=bool)
        self._lin_equil = np.ones(self.r_nl)
        self._solver: osqp.OSQP | None = None
        self.d = np.ones(nv)
        self._p_scale = np.ones(self._p_r.size)
        self._h = np.ones(n)
        self._lam_rows: np.ndarray | None = None  # physical multipliers of the last solve
        self._last_px: np.ndarray | None = None
        self._last_ax: np.ndarray | None = None
        self.last_scaled: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self.last_lam_rows: np.ndarray | None = None

    # ------------------------------------------------------------------ values
    def _lin_layout(self) -> None:
        """Index arrays of the limit rows' entries (per grid shape, once): which knot, order
        or Bernstein point and control point each entry stands for, and the entries sorted by
        row (for the row maxima)."""
        lin = self._lin
        rl, cl = self._a_r[lin], self._a_c[lin]
        ctrl = cl // NJ + DEGREE
        st = rl < self.r_bulge
        bu = (rl >= self.r_bulge) & (rl < self.r_jerk)
        je = rl >= self.r_jerk
        k_st = rl[st] // NS + 1
        rb = rl[bu] - self.r_bulge
        k_bu = rb // NS + 1
        k_je = (rl[je] - self.r_jerk) // NJ
        self._lay = dict(
            rl=rl, cl=cl, st=st, bu=bu, je=je,
            st_idx=(k_st, (rl[st] % NS) // NJ, ctrl[st] - k_st),
            bu_k=k_bu, bu_p=(rb % NS) // NJ, bu_r=ctrl[bu] - k_bu,
            je_idx=(k_je, ctrl[je] - k_je),
            inv_scale=1.0 / self._lin_scale[rl],
        )
        order = np.argsort(rl, kind="stable")
        self._lay["order"] = order
        self._lay["starts"] = np.flatnonzero(np.r_[True, np.diff(rl[order]) != 0])
        self._lay["rows_sorted"] = rl[order][self._lay["starts"]]
        self._structure: tuple | None = None  # zeros and merged rows, from the first grid

    def set_grid(self, sm: SplineMap, hess_diag: np.ndarray) -> None:
        """The linear rows on the grid of ``sm`` and the variable scaling from the cost
        Hessian's diagonal ``hess_diag`` (n,) (Jacobi: each scaled control point has unit
        curvature in the cost)."""
        if not hasattr(self, "_lay"):
            self._lin_layout()
        lay = self._lay
        self.d = d = 1.0 / np.sqrt(hess_diag)
        self._p_scale = d[self._p_r] * d[self._p_c]  # OSQP's P entries' scaling
        self._h = sm.grid.h
        rl, cl = lay["rl"], lay["cl"]
        out = np.empty(rl.size)
        # state rows: knot k (1..N-1), order o, joint j: state_basis[k, o, ctrl - k]
        out[lay["st"]] = sm.state_basis[lay["st_idx"]]
        # Bernstein rows: point p at knot k, weights of (q, qd, qdd) from hull.weights
        w = hull.weights(sm.grid.h)  # (N - 1, point, order)
        kb = lay["bu_k"]
        basis = sm.state_basis[kb, :, lay["bu_r"]]  # (entries, order)
        out[lay["bu"]] = (w[kb - 1, lay["bu_p"]] * basis).sum(axis=1)
        # jerk rows: interval k, joint j: jerk_basis[k, ctrl - k]
        out[lay["je"]] = sm.jerk_basis[lay["je_idx"]]
        out *= lay["inv_scale"] * d[cl]
        if self._structure is None:
            # coefficients that vanish on every grid (the Bernstein point next to a clamped
            # end does not move with the control point beyond it) are zeros, not round-off;
            # which they are depends on the grid shape only
            zero = np.zeros(rl.size, dtype=bool)
            for block in (lay["st"], lay["bu"], lay["je"]):
                typical = float(np.median(np.abs(out[block])))
                zero |= block & (np.abs(out) <= 1e-9 * typical)
            self._structure = (zero,)
        zero = self._structure[0]
        out[zero] = 0.0
        norm = np.ones(self.r_nl)
        norm[lay["rows_sorted"]] = np.maximum.reduceat(np.abs(out[lay["order"]]),
                                                       lay["starts"])
        self._lin_zero = norm == 0.0  # a row no step can change: freed in every solve
        norm[self._lin_zero] = 1.0
        self._lin_equil = norm  # row equilibration: each row's largest coefficient becomes 1
        out /= norm[rl]
        if len(self._structure) == 1:
            # rows with a single nonzero coefficient: merged into one bound per control point
            # (the first row of each group carries it, the others are freed)
            nz = ~zero
            counts = np.bincount(rl[nz], minlength=self.r_nl)
            single_entry = nz & (counts[rl] == 1)
            srows, scols = rl[single_entry], cl[single_entry]
            order = np.lexsort((srows, scols))
            groups = np.unique(scols[order], return_index=True)[1]
            self._structure = (zero, single_entry, srows, srows[order], groups)
        _, single_entry, srows, self._single_sorted, self._single_groups = self._structure
        self._single_coef = np.zeros(self.r_nl)
        self._single_coef[srows] = out[single_entry]
        self._ax[self._lin] = out
        self._lin_row_scale = self._lin_scale * self._lin_equil

    @property
    def multipliers(self) -> np.ndarray | None:
        """The physical multipliers (n_rows,) of the last exact solve, in this QP's row order
        (a copy), or None."""
        return None if self._lam_rows is None else self._lam_rows.copy()

    @property
    def warm(self) -> bool:
        """Whether a previous solution is there to start the active set from."""
        return self._lam_rows is not None

    def set_warm(self, lam_rows: np.ndarray) -> None:
        """Start the next solve from these physical multipliers (n_rows,), in this QP's row
        order (the dense QP's solution)."""
        self._lam_rows = np.array(lam_rows, dtype=float)

    def reset(self) -> None:
        """Forget the warm start (a new, unrelated problem)."""
        self._lam_rows = None

    def discard(self) -> None:
        """Drop the OSQP workspace: the next solve sets it up afresh."""
        self._solver = None
        self._last_px = self._last_ax = None
        self.reset()

    # ------------------------------------------------------------------ solve
    def solve(self, data: QPData, lam0: np.ndarray | None = None,
              rounds: int = POLISH_ROUNDS, convex: bool = False) -> QPResult:
        """One QP (physical inputs; scaling is done here), by active-set rounds from the warm
        start: the last solve's multipliers (every row), or else ``lam0`` (m,), multipliers
        of the nonlinear rows. Without either nothing is solved (``no warm start``).
        ``convex``: the caller has checked that ``data.hess`` is positive definite (else it is
        checked here: OSQP's matrix update does not notice an indefinite one)."""
        nv, m, d = self.n, self.m_nl, self.d
        rs = self.row_scale
        if lam0 is None and self._lam_rows is None:
            return self._failed("no warm start")
        lq = np.empty(self.n_rows)
        uq = np.empty(self.n_rows)
        llo, lhi = limit_bounds(data, self._h, self.hull_bounds)
        lrs = self._lin_row_scale
        lq[:self.r_nl] = llo / lrs
        uq[:self.r_nl] = lhi / lrs
        recovery_bounds(lq[:self.r_nl], uq[:self.r_nl])
        lq[:self.r_nl][self._lin_zero] = -_INF
        uq[:self.r_nl][self._lin_zero] = _INF
        self._merge_singles(lq, uq)
        # nonlinear rows: scaled by their magnitudes, then by their largest coefficient
        ax = self._ax.copy()
        jr, jc = self._nl_r, self._nl_c
        jvals = data.jac[jr, jc] / rs[jr] * d[jc]
        e = np.zeros(m)
        np.maximum.at(e, jr, np.abs(jvals))
        zero_row = e == 0.0
        e[zero_row] = 1.0
        ax[self._nl] = jvals / e[jr]
        scale_nl = rs * e
        with np.errstate(invalid="ignore"):
            lo_nl = np.where(np.isfinite(data.lo), (data.lo - data.c) / scale_nl, -_INF)
            hi_nl = np.where(np.isfinite(data.hi), (data.hi - data.c) / scale_nl, _INF)
        # a row without a gradient cannot be changed by the step: free it (its violation,
        # if any, stays in the SQP's measure)
        lo_nl[zero_row], hi_nl[zero_row] = -_INF, _INF
        lq[self.r_nl:], uq[self.r_nl:] = lo_nl, hi_nl
        np.clip(lq, -_INF, _INF, out=lq)
        np.clip(uq, -_INF, _INF, out=uq)
        row_scale = np.concatenate([lrs, scale_nl])
        q = data.grad * d
        px = data.hess.ravel()[self._p_flat] * self._p_scale
        if not (np.all(np.isfinite(px)) and np.all(np.isfinite(ax)) and np.all(np.isfinite(q))
                and not np.any(np.isnan(lq)) and not np.any(np.isnan(uq))):
            return self._failed("non-finite QP data")
        if not convex:
            try:
                np.linalg.cholesky(data.hess * d[:, None] * d[None, :])
            except np.linalg.LinAlgError:
                return self._failed("Hessian not positive definite")
        self.last_scaled = (lq, uq, row_scale)
        if self._lam_rows is not None:
            y0 = self._lam_rows * row_scale
            # the step from zero: the last step (the previous iteration's or plan's) is a
            # worse start for the active set (137 of 150 replan QPs exact from it, 145 from 0)
            x0 = np.zeros(nv)
        else:
            assert lam0 is not None
            y0 = np.zeros(self.n_rows)
            y0[self.r_nl:] = lam0 * scale_nl
            x0 = np.zeros(nv)
        try:
            return self._rounds(px, ax, q, lq, uq, x0, y0, row_scale, rounds)
        except (osqp.interface.OSQPException, ValueError) as exc:
            # a workspace that failed to set up or update is unusable: start afresh next time
            self.discard()
            return self._failed(f"OSQP error {exc!r}")

    def _merge_singles(self, lq: np.ndarray, uq: np.ndarray) -> None:
        rows = self._single_sorted
        if rows.size == 0:
            return
        a = self._single_coef[rows]
        lo = np.where(a > 0, lq[rows] / a, uq[rows] / a)
        hi = np.where(a > 0, uq[rows] / a, lq[rows] / a)
        starts = self._single_groups
        glo = np.maximum.reduceat(lo, starts)
        ghi = np.minimum.reduceat(hi, starts)
        # a group whose bounds cross (a very rough point): both at the midpoint
        cross = glo > ghi
        mid = 0.5 * (glo + ghi)
        glo = np.where(cross, mid, glo)
        ghi = np.where(cross, mid, ghi)
        lq[rows], uq[rows] = -_INF, _INF
        carrier = rows[starts]
        ac = self._single_coef[carrier]
        lq[carrier] = np.where(ac > 0, glo * ac, ghi * ac)
        uq[carrier] = np.where(ac > 0, ghi * ac, glo * ac)

    def _failed(self, status: str, iterations: int = 0, run_time: float = 0.0) -> QPResult:
        m = self.m_nl
        return QPResult(False, False, status, np.zeros(self.n), np.zeros(m), 0.0,
                        np.zeros(m), iterations, 0, run_time, np.inf)

    def _rounds(self, px: np.ndarray, ax: np.ndarray, q: np.ndarray, lq: np.ndarray,
                uq: np.ndarray, x: np.ndarray, y: np.ndarray, row_scale: np.ndarray,
                count: int) -> QPResult:
        """Active-set rounds: one ADMM iteration and a polish, from each returned point,
        starting from (x, y); if ``count`` rounds do not get there, the QP solved directly on
        the active set of y and then of the best point
        (:func:`~juggle.planning.kkt.solve_on_active_set`; on 205 replans of a live SIL run
        this took the replans that fell back to the condensed QP from 13 to 1, and their p95
        from 19 to 8 ms), then ``count`` more rounds from (x, y) with ADMM's rho at RETRY_RHO,
        then ``count`` more whose first polish follows RETRY_ADMM ADMM iterations. Measured
        (before the direct solve) on 150 replan QPs: 145 exact in the first set, 148 with
        the second; on 121 QPs of new catches started from the plan library, 109, 109 and
        114. OSQP reports a polish as failed when the ADMM iterate was
        already as good, so every returned point is judged by its optimality error alone."""
        ext = self._setup_or_update(px, ax, q, lq, uq)
        self._a_mat.data[:] = ax
        # OSQP's P: the stored upper triangle, mirrored
        pf = np.zeros(self.n * self.n)
        pf[self._p_flat_t] = px
        pf[self._p_flat] = px
        self._p_full = pf.reshape(self.n, self.n)
        best: tuple[float, np.ndarray, np.ndarray] | None = None
        iters, rounds, run_time = 0, 0, 0.0
        x0, y0 = x, y
        status = "polished from the warm start"
        for rho, admm in ((_RHO, 1), (RETRY_RHO, 1), (_RHO, RETRY_ADMM)):
            if rho != _RHO:
                ext.update_rho(rho)
            x, y = x0, y0
            for i in range(count):
                ext.warm_start(x, y)
                if i == 0 and admm > 1:
                    self._admm_iterations(admm)
                    ext.solve()
                    self._admm_iterations(1)
                else:
                    ext.solve()
                info = ext.info
                iters += int(info.iter)
                rounds += 1
                run_time += float(info.run_time)
                xs, ys = np.array(ext.solution.x), np.array(ext.solution.y)
                err = self._kkt(q, lq, uq, xs, ys)
                if best is None or err < best[0]:
                    best = (err, xs, ys)
                if err <= KKT_TOLERANCE:
                    break
                x, y = xs, ys
            if rho != _RHO:
                ext.update_rho(_RHO)
            assert best is not None
            if best[0] <= KKT_TOLERANCE:
                break
            if rho == _RHO and admm == 1:
                # the first rounds did not get there: the direct solves, and OSQP's other
                # rounds only if neither is the solution
                t0 = time.perf_counter()
                best, how = self._on_active_sets(q, lq, uq, best, y0)
                run_time += time.perf_counter() - t0
                if how is not None:
                    status = f"exact on the {how} active set"
                    break
        assert best is not None
        if best[0] > KKT_TOLERANCE:
            status = "inexact"
        err, x, y = best
        exact = err <= KKT_TOLERANCE
        lam_rows = y / row_scale
        self.last_lam_rows = lam_rows  # the best point's, exact or not (a warm start elsewhere)
        if exact:
            self._lam_rows = lam_rows
        return QPResult(True, exact, status, x * self.d, lam_rows[self.r_nl:],
                        float(np.abs(lam_rows[:self.r_nl]).max(initial=0.0)),
                        np.zeros(self.m_nl), iters, rounds, run_time, float(err))

    def _on_active_sets(self, q: np.ndarray, lq: np.ndarray, uq: np.ndarray,
                        best: tuple[float, np.ndarray, np.ndarray], y0: np.ndarray
                        ) -> tuple[tuple[float, np.ndarray, np.ndarray], str | None]:
        """The QP solved directly (:func:`~juggle.planning.kkt.solve_on_active_set`) on the
        active set of the warm start ``y0``, then on that of the rounds' ``best`` point
        (error, x, y): the better point and whose active set solved it ("warm", "rounds'"),
        or None if neither did."""
        for guess, how in ((y0, "warm"), (best[2], "rounds'")):
            found = solve_on_active_set(self._p_full, q, self._a_mat, lq, uq, guess)
            if found is not None and found[0] < best[0]:
                best = found
            if best[0] <= KKT_TOLERANCE:
                return best, how
        return best, None

    def _admm_iterations(self, k: int) -> None:
        """Let OSQP run ``k`` ADMM iterations before its polish (the termination test, with
        the huge tolerances, passes at the k-th)."""
        assert self._solver is not None
        self._solver.update_settings(max_iter=k, check_termination=k)

    def _kkt(self, q: np.ndarray, lo: np.ndarray, hi: np.ndarray, x: np.ndarray,
             y: np.ndarray) -> float:
        return kkt_error_parts(self._p_full @ x, q, self._a_mat @ x, self._a_t @ y, lo, hi, y)

    def _setup_or_update(self, px: np.ndarray, ax: np.ndarray, q: np.ndarray,
                         lq: np.ndarray, uq: np.ndarray):
        if self._solver is None:
            solver = osqp.OSQP()
            p = sp.csc_matrix((px, self._p_struct.indices, self._p_struct.indptr),
                              shape=self._p_struct.shape)
            a = sp.csc_matrix((ax, self._a_struct.indices, self._a_struct.indptr),
                              shape=self._a_struct.shape)
            solver.setup(p, q, a, lq, uq, **_OSQP_SETTINGS)
            self._solver = solver
        else:
            ext = self._solver._solver
            ext.update_data_vec(q=q, l=lq, u=uq)
            same = (self._last_px is not None and self._last_ax is not None
                    and np.array_equal(px, self._last_px) and np.array_equal(ax, self._last_ax))
            if not same:
                # osqp 1.1's Python update() drops the exit flag of the C update (it prints
                # "new KKT matrix is not quasidefinite" and goes on with a broken
                # factorisation); the extension returns it
                flag = ext.update_data_mat(P_x=px, P_i=None, A_x=ax, A_i=None)
                if flag:
                    raise ValueError(f"OSQP could not factorise the updated KKT matrix "
                                     f"(exit flag {flag})")
        self._last_px, self._last_ax = px, ax
        return self._solver._solver


def _pattern(rows: np.ndarray, cols: np.ndarray, shape: tuple[int, int]
             ) -> tuple[sp.csc_matrix, np.ndarray, np.ndarray]:
    """A fixed CSC sparsity pattern and, for its stored entries in order, their row and column
    indices (to gather the values from a dense matrix)."""
    struct = sp.csc_matrix((np.ones(rows.size), (rows, cols)), shape=shape)
    struct.sum_duplicates()
    struct.sort_indices()
    return struct, struct.indices.copy(), np.repeat(np.arange(shape[1]), np.diff(struct.indptr))

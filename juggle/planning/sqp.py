"""Sequential quadratic programming with OSQP: an l1 trust-region SQP (Sl1QP).

Each iteration linearises the constraints at the current point z (kinematics and inverse
dynamics Jacobians) and solves, with OSQP, the QP for the step dz::

    min  dz^T P dz / 2 + (P z)^T dz + mu * sum(s+ + s-)
    s.t. lo - c(z)  <=  J dz            <=  hi - c(z)     linear rows (exact)
         lo - c(z)  <=  J dz + s+ - s-  <=  hi - c(z)     nonlinear rows (elastic)
         lo_box - z  <=  dz  <=  hi_box - z                              joint limits
         s+, s- >= 0

The elastic slacks keep every QP feasible even where the linearisation is not (far from the
solution); a proximal term ``prox |dz|^2 / 2`` (scaled) acts as the trust region. Steps are
accepted on the l1 merit ``f + mu * sum(violation)`` by the ratio of actual to predicted
reduction, and the proximal weight grows or shrinks with that ratio. Nonlinear rows are scaled
to O(1) by their typical magnitudes, and the variables by powers of their knot interval
(q, h qd, h^2 qdd, h^3 u: ``D``): unscaled, OSQP calls this kind of QP infeasible
(``shared/reference/runtime-notes.md``). The OSQP workspace is set up once per grid shape;
later iterations and replans only update values (``Px`` when the grid is re-timed, ``Ax``,
``q``, ``l``, ``u``) and warm start.

Stops when every constraint holds within the tolerance (physical units) and the step is small
(``converged``), at the iteration cap (``iteration_cap``, with the remaining violation), or when
OSQP fails (``failed``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import osqp
import scipy.sparse as sp

from juggle.planning.grid import TimeGrid
from juggle.planning.problem import CatchThrowProblem
from juggle.planning.trajectory import NJ
from juggle.planning.transcription import Transcription

# Typical magnitudes of q [rad], qd [rad/s], qdd [rad/s^2], u [rad/s^3]: the variable scaling.
_SCALE = (1.0, 4.0, 40.0, 600.0)
_OSQP_SETTINGS = dict(
    verbose=False, eps_abs=1e-4, eps_rel=1e-4, max_iter=10000, polishing=True,
    warm_starting=True, adaptive_rho=True, check_termination=25, scaling=10,
)
# Step control: a proximal curvature ``prox |dz~|^2 / 2`` on every scaled QP variable (a
# Levenberg-Marquardt trust region). It grows when a step is rejected and shrinks when steps go
# well; it also keeps ADMM fast on the l1 (slack) and curvature-free (q, qd) parts of the QP.
_PROX_COLD = 1e-2
_PROX_WARM = 1.0
_PROX_MIN = 1e-3
_PROX_MAX = 1e8
_MU0 = 100.0
_DEBUG = False

CONVERGED = "converged"
ITERATION_CAP = "iteration_cap"
FAILED = "failed"


@dataclass(frozen=True)
class SolveStats:
    """How a solve went: SQP iterations, time in OSQP and in total [s], the final constraint
    violation (max over rows, physical units), the cost, OSQP iterations summed, and status."""

    status: str
    iterations: int
    qp_time: float
    total_time: float
    violation: float
    cost: float
    qp_iterations: int
    message: str = ""


class SQPSolver:
    """Sl1QP for one transcription (one grid shape); reusable across problems and replans."""

    def __init__(self, tr: Transcription) -> None:
        self.tr = tr
        n, m = tr.n_vars, tr.n_rows
        d = np.empty(n)
        for k in range(tr.n_intervals + 1):
            d[tr.s_index(k)] = np.repeat(_SCALE[:3], NJ)
        for k in range(tr.n_intervals):
            d[tr.u_index(k)] = _SCALE[3]
        self.d = d
        self.row_scale = tr.row_scale()
        self.nl = tr.nonlinear_rows
        self.lin = np.setdiff1d(np.arange(m), np.concatenate([self.nl, tr.box_rows]))
        self._build_augmented()
        self._solver: osqp.OSQP | None = None
        self._x: np.ndarray | None = None
        self._y: np.ndarray | None = None
        self.mu = _MU0

    def _build_augmented(self) -> None:
        """The QP matrices with the elastic slacks: fixed structure, value positions."""
        tr, m, n, k = self.tr, self.tr.n_rows, self.tr.n_vars, self.nl.size
        a = tr.A
        ids = sp.csc_matrix((np.arange(1, a.nnz + 1, dtype=float), a.indices, a.indptr),
                            shape=a.shape)
        pick = sp.csc_matrix((np.ones(k), (self.nl, np.arange(k))), shape=(m, k))
        eye = sp.identity(k, format="csc")
        aug = sp.bmat([[ids, -pick * 1e-300, pick * 1e-300],
                       [None, eye * 1e-300, None], [None, None, eye * 1e-300]], format="csc")
        aug.sort_indices()
        # locate A's entries (positive ids) in the augmented data; the rest are slack entries
        data = aug.data
        is_a = data >= 1.0
        self._a_pos = np.empty(a.nnz, dtype=np.int64)
        self._a_pos[data[is_a].astype(np.int64) - 1] = np.flatnonzero(is_a)
        fixed = np.where(is_a, 0.0, np.sign(data))
        self._aug_data = fixed.copy()
        self.A_aug = sp.csc_matrix((fixed, aug.indices, aug.indptr), shape=aug.shape)
        self.n_aug, self.m_aug, self.k = n + 2 * k, m + 2 * k, k
        # P of the QP: the cost and a proximal diagonal on every variable (the l1 slack and the
        # curvature-free q, qd parts would leave ADMM crawling).
        p = tr.P
        n_aug = n + 2 * k
        p_rows = p.indices
        p_cols = np.repeat(np.arange(n), np.diff(p.indptr))
        diag = np.arange(n_aug)
        structure, (self._p_pos, self._p_diag_pos) = _union(
            n_aug, [(p_rows, p_cols), (diag, diag)])
        self._p_data = np.zeros(structure.nnz)
        self.P_aug = structure
        cols = np.repeat(np.arange(n), np.diff(p.indptr))
        self._p_scale = self.d[p.indices] * self.d[cols]
        self._a_col_scale = self.d[np.repeat(np.arange(n), np.diff(a.indptr))]
        self._a_row_scale = 1.0 / self.row_scale[a.indices]

    def solve(self, problem: CatchThrowProblem, grid: TimeGrid, z0: np.ndarray,
              max_iterations: int, warm: bool = False) -> tuple[np.ndarray, SolveStats]:
        """Solve from the initial guess ``z0``; returns the last iterate and the statistics."""
        tr, tol = self.tr, self.tr.settings.tolerance
        start = time.perf_counter()
        self._set_scaling(grid)
        lo, hi = tr.bounds(problem)
        tr.linear_values(grid)
        px = tr.cost_values(grid)
        p_phys = sp.csc_matrix((px, tr.P.indices, tr.P.indptr), shape=tr.P.shape)
        p_sym = p_phys + sp.triu(p_phys, 1).T
        if not warm:
            self._x = self._y = None
            self.mu = _MU0
        prox = _PROX_WARM if warm else _PROX_COLD
        box = tr.box_rows
        self._box_lo, self._box_hi = lo[box], hi[box]
        z = np.clip(self._project(z0, lo, hi), self._box_lo, self._box_hi)
        c = tr.evaluate(z, grid, problem)
        phi, viol = self._merit(z, c, p_sym, lo, hi)
        qp_time, qp_iters, status, message = 0.0, 0, ITERATION_CAP, ""
        it = 0
        for it in range(1, max_iterations + 1):
            grad = p_sym @ z
            t_qp = time.perf_counter()
            res = self._qp(z, c, grad, px, lo, hi, prox)
            qp_time += time.perf_counter() - t_qp
            qp_iters += int(res.info.iter)
            if res.info.status_val not in (1, 2):  # solved, solved inaccurate
                status, message = FAILED, f"QP {res.info.status} at iteration {it}"
                break
            dz = res.x[: tr.n_vars] * self.d
            slack = res.x[tr.n_vars:]
            step = float(np.abs(res.x[: tr.n_vars]).max(initial=0.0))
            lin_viol = float(np.maximum(slack, 0.0).sum())
            # OSQP meets bounds to its tolerance: clip the step onto the joint limits exactly
            z_new = np.clip(z + dz, self._box_lo, self._box_hi)
            dz = z_new - z
            lin_step = self._jac_dot(dz)  # J(z) dz, for a second-order correction
            c_new = tr.evaluate(z_new, grid, problem)
            v_old = float(self._scaled_violation(c, lo, hi).sum())
            v_new = float(self._scaled_violation(c_new, lo, hi).sum())
            f_old, f_new = 0.5 * float(z @ (p_sym @ z)), 0.5 * float(z_new @ (p_sym @ z_new))
            if v_new < 0.9 * v_old and f_new > f_old:
                # the step buys feasibility with cost: make the penalty high enough to prefer
                # it (the usual l1 steering; mu only grows)
                self.mu = min(max(self.mu, 2.0 * (f_new - f_old) / (v_old - v_new)), 1e9)
            phi = f_old + self.mu * v_old
            phi_new = f_new + self.mu * v_new
            viol_new = self._merit(z_new, c_new, p_sym, lo, hi)[1]
            pred = self.mu * v_old - (0.5 * dz @ (p_sym @ dz) + grad @ dz + self.mu * lin_viol)
            rho = (phi - phi_new) / pred if pred > 1e-14 else (1.0 if phi_new <= phi else -1.0)
            if _DEBUG:
                print(f"it {it} qp {res.info.status} {res.info.iter} step {step:.3g} "
                      f"prox {prox:.3g} lin_viol {lin_viol:.3g} pred {pred:.4g} "
                      f"ared {phi - phi_new:.4g} rho {rho:.3g} viol {viol:.3g}->{viol_new:.3g} "
                      f"mu {self.mu:.3g}")
            if rho > 1e-4:
                z, c, phi, viol = z_new, c_new, phi_new, viol_new
                self._x, self._y = res.x, res.y
                if rho > 0.75:
                    prox = max(prox / 4.0, _PROX_MIN)
                elif rho < 0.25:
                    prox = prox * 4.0
            else:
                c = tr.evaluate(z, grid, problem)  # restore the Jacobians of the kept point
                accepted = False
                if v_new > 0.5 * v_old or rho < 0.0:
                    # Second-order correction (against the Maratos effect): solve again with
                    # the constraint values the rejected step met, less its linear part.
                    res2 = self._qp(z, c_new - lin_step, grad, px, lo, hi, prox)
                    qp_iters += int(res2.info.iter)
                    if res2.info.status_val in (1, 2):
                        z2 = np.clip(z + res2.x[: tr.n_vars] * self.d, self._box_lo,
                                     self._box_hi)
                        c2 = tr.evaluate(z2, grid, problem)
                        phi2, viol2 = self._merit(z2, c2, p_sym, lo, hi)
                        if phi2 < phi - 1e-4 * max(pred, 0.0):
                            z, c, phi, viol = z2, c2, phi2, viol2
                            self._x, self._y = res2.x, res2.y
                            accepted = True
                        else:
                            c = tr.evaluate(z, grid, problem)
                if not accepted:
                    prox = prox * 10.0
            # converged: feasible and the QP step (with its proximal term) leaves the Lagrangian
            # gradient at the tolerance: stationarity of the NLP, not just a stalled step
            kkt = prox * step
            if viol <= tol and kkt <= 1e-3 and step <= 1e-3:
                status = CONVERGED
                break
            if prox >= _PROX_MAX:
                message = "no acceptable step"
                break
        stats = SolveStats(status, it, qp_time, time.perf_counter() - start, viol,
                           tr.cost(z, grid), qp_iters, message)
        return z, stats

    def _project(self, z0: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """The point nearest to ``z0`` (in scaled units) that satisfies the linear rows (start,
        continuity, rest) and the joint limits: every QP step keeps them, so the SQP starts on
        them. A small QP (identity cost) solved by OSQP; if it fails, ``z0`` itself."""
        tr = self.tr
        rows = np.concatenate([self.lin, tr.box_rows])
        a = sp.csc_matrix((tr.jacobian_data_linear(), tr.A.indices, tr.A.indptr),
                          shape=tr.A.shape)[rows] @ sp.diags(self.d)
        zs = z0 / self.d
        m = osqp.OSQP()
        m.setup(sp.identity(tr.n_vars, format="csc"), -zs, a.tocsc(), lo[rows], hi[rows],
                verbose=False, eps_abs=1e-9, eps_rel=1e-9, max_iter=20000, polishing=True)
        res = m.solve(raise_error=False)
        if res.info.status_val not in (1, 2):
            return z0.copy()
        return res.x * self.d

    def _set_scaling(self, grid: TimeGrid) -> None:
        """Scale each knot's derivatives by powers of its interval: q, h qd, h^2 qdd, h^3 u.

        Then every continuity row reads like the unit-interval integrator, with O(1)
        coefficients (the scaling the runtime notes recommend)."""
        tr = self.tr
        hk = np.concatenate([grid.h, grid.h[-1:]])
        d = self.d
        for k in range(tr.n_intervals + 1):
            h = float(hk[k])
            d[tr.s_index(k)] = np.repeat([1.0, 1.0 / h, 1.0 / (h * h)], NJ)
        for k in range(tr.n_intervals):
            d[tr.u_index(k)] = 1.0 / float(grid.h[k]) ** 3
        p, a, n = tr.P, tr.A, tr.n_vars
        self._p_scale = d[p.indices] * d[np.repeat(np.arange(n), np.diff(p.indptr))]
        self._a_col_scale = d[np.repeat(np.arange(n), np.diff(a.indptr))]

    def _jac_dot(self, dz: np.ndarray) -> np.ndarray:
        """J(z) dz (physical) with the Jacobian of the last evaluation."""
        tr = self.tr
        jac = sp.csc_matrix((tr.jacobian_data(), tr.A.indices, tr.A.indptr), shape=tr.A.shape)
        return jac @ dz

    # ------------------------------------------------------------------ pieces
    def _scaled_violation(self, c: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Violation of every row, in scaled row units."""
        v = np.maximum(lo - c, 0.0) + np.maximum(c - hi, 0.0)
        return v / self.row_scale

    def _merit(self, z: np.ndarray, c: np.ndarray, p_sym: sp.spmatrix, lo: np.ndarray,
               hi: np.ndarray) -> tuple[float, float]:
        """(l1 merit, max physical violation) at z."""
        v = np.maximum(lo - c, 0.0) + np.maximum(c - hi, 0.0)
        phys = float(v.max(initial=0.0))
        return 0.5 * float(z @ (p_sym @ z)) + self.mu * float((v / self.row_scale).sum()), phys

    def _qp(self, z: np.ndarray, c: np.ndarray, grad: np.ndarray, px: np.ndarray,
            lo: np.ndarray, hi: np.ndarray, prox: float):  # -> osqp result
        tr, k = self.tr, self.k
        jac = tr.jacobian_data()
        self._aug_data[self._a_pos] = jac * self._a_col_scale * self._a_row_scale
        rs = self.row_scale
        lq = np.where(np.isfinite(lo), (lo - c) / rs, -np.inf)
        uq = np.where(np.isfinite(hi), (hi - c) / rs, np.inf)
        box = tr.box_rows
        lq[box] = np.minimum(lq[box], 0.0)  # a point outside the limits may stay (then moves in)
        uq[box] = np.maximum(uq[box], 0.0)
        lq_aug = np.concatenate([lq, np.zeros(2 * k)])
        uq_aug = np.concatenate([uq, np.full(2 * k, np.inf)])
        q = np.concatenate([grad * self.d, np.full(2 * k, self.mu)])
        pd = self._p_data
        pd[:] = 0.0
        pd[self._p_diag_pos] = prox
        pd[self._p_pos] += px * self._p_scale
        if self._solver is None:
            self._solver = osqp.OSQP()
            p = sp.csc_matrix((pd, self.P_aug.indices, self.P_aug.indptr), shape=self.P_aug.shape)
            a = sp.csc_matrix((self._aug_data, self.A_aug.indices, self.A_aug.indptr),
                              shape=self.A_aug.shape)
            self._solver.setup(p, q, a, lq_aug, uq_aug, **_OSQP_SETTINGS)
        else:
            self._solver.update(q=q, l=lq_aug, u=uq_aug, Px=pd, Ax=self._aug_data)
        x0 = np.zeros(self.n_aug)
        y0 = self._y if self._y is not None else np.zeros(self.m_aug)
        self._solver.warm_start(x=x0, y=y0)
        return self._solver.solve(raise_error=False)


def _union(n: int, entries: list[tuple[np.ndarray, np.ndarray]]
           ) -> tuple[sp.csc_matrix, list[np.ndarray]]:
    """The (n, n) CSC structure holding every (rows, cols) list, and for each list the
    positions of its entries in the CSC data array (entries may coincide across lists)."""
    keys = [c.astype(np.int64) * n + r.astype(np.int64) for r, c in entries]  # column-major
    allk = np.unique(np.concatenate(keys))
    rows, cols = allk % n, allk // n
    m = sp.csc_matrix((np.zeros(allk.size), (rows, cols)), shape=(n, n))
    m.sort_indices()
    # CSC data order is column-major sorted: exactly the order of allk
    return m, [np.searchsorted(allk, k) for k in keys]


__all__ = ["CONVERGED", "FAILED", "ITERATION_CAP", "SQPSolver", "SolveStats"]

"""Optimality of a QP point, and the exact solution of a QP on a known active set.

For ``min x'Px/2 + q'x  s.t.  lo <= Ax <= hi`` with OSQP's sign convention (a multiplier
``y_i > 0`` holds row i at its upper bound, ``y_i < 0`` at its lower one):

- :func:`kkt_error` measures how far (x, y) is from the solution: the largest of the primal
  violation, the stationarity residual and the complementarity, in the QP's (scaled) units.
- :func:`active_set_solve` solves the QP exactly when its active set is known: the rows held at
  a bound become equalities and one symmetric linear system (n + k unknowns, k active rows)
  gives x and the active rows' multipliers. This is what OSQP's polish does; OSQP accepts its
  polish only when it improves on the ADMM iterate it started from, and after the one ADMM
  iteration of a warm-started active-set round that iterate sometimes decides the active set
  wrongly although the warm multipliers had it right (13 of 205 live replans of a SIL run:
  the warm start's active set solved 10 of them exactly, OSQP's rounds none).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

KKT_TOLERANCE = 1e-7  # scaled residuals of an exact solution (rows and gradients are O(1))
INFINITE_BOUND = 1e20  # a bound at or beyond this (OSQP's infinity is 1e30) never holds a row


def kkt_error_parts(px: np.ndarray, q: np.ndarray, ax: np.ndarray, aty: np.ndarray,
                    lo: np.ndarray, hi: np.ndarray, y: np.ndarray) -> float:
    """:func:`kkt_error` from the products ``P x``, ``A x`` and ``A' y``."""
    if not (np.all(np.isfinite(px)) and np.all(np.isfinite(aty))):
        return np.inf
    prim = float(max(np.max(lo - ax, initial=0.0), np.max(ax - hi, initial=0.0)))
    size = max(1.0, float(np.abs(q).max(initial=0.0)), float(np.abs(px).max(initial=0.0)))
    stat = float(np.abs(px + q + aty).max(initial=0.0)) / size
    # complementarity: y > 0 only where the upper bound holds with equality, y < 0 at lower
    gap_hi = np.minimum(hi - ax, 1e3)
    gap_lo = np.minimum(ax - lo, 1e3)
    comp = float(max(np.max(np.maximum(y, 0.0) * gap_hi, initial=0.0),
                     np.max(np.maximum(-y, 0.0) * gap_lo, initial=0.0)))
    return max(prim, stat, comp)


def kkt_error(p: sp.spmatrix, q: np.ndarray, a: sp.spmatrix, lo: np.ndarray, hi: np.ndarray,
              x: np.ndarray, y: np.ndarray) -> float:
    """How far (x, y) is from solving ``min x'Px/2 + q'x, lo <= Ax <= hi`` (``p``: the full
    symmetric matrix; OSQP's signs: y > 0 on upper bounds): the largest of the primal
    violation, the stationarity residual ``|Px + q + A'y|`` relative to its terms' size, and
    the complementarity (a multiplier on a row away from that bound), all in scaled units."""
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        return np.inf
    return kkt_error_parts(p @ x, q, a @ x, a.T @ y, lo, hi, y)


def active_sides(y: np.ndarray, lo: np.ndarray, hi: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
    """The active set that multipliers ``y`` (m,) describe, as (at_upper, at_lower) (m,) bool:
    rows with ``y > 0`` at their upper bound, ``y < 0`` at their lower one, and every equality
    row (``lo == hi``, counted as upper); a row whose bound on that side is infinite is left
    out."""
    eq = lo == hi
    up = ((y > 0.0) | eq) & (hi < INFINITE_BOUND)
    down = (y < 0.0) & ~eq & (lo > -INFINITE_BOUND)
    return up, down


def solve_on_active_set(p: np.ndarray, q: np.ndarray, a: sp.spmatrix, lo: np.ndarray,
                        hi: np.ndarray, y_guess: np.ndarray, changes: int = 3
                        ) -> tuple[float, np.ndarray, np.ndarray] | None:
    """The QP solved from the active set of the multipliers ``y_guess`` (m,): the
    equality-constrained solution on it (:func:`active_set_solve`), then up to ``changes``
    primal-dual active-set updates while it is not the QP's solution (rows it violates join
    at the violated bound, active rows whose multiplier has the wrong sign leave). Returns
    the best point as (:func:`kkt_error`, x, y), None if no system on the way was solvable.
    Each solve is one dense (n + k) system: ~0.2 ms for the planner's 108 steps and ~20
    active rows."""
    a = sp.csr_matrix(a)
    at = a.T.tocsr()
    up, down = active_sides(y_guess, lo, hi)
    eq = lo == hi
    best: tuple[float, np.ndarray, np.ndarray] | None = None
    seen: set[bytes] = set()
    for _ in range(changes + 1):
        key = np.packbits(np.concatenate([up, down])).tobytes()
        if key in seen:  # cycling between two sets
            break
        seen.add(key)
        rows = np.flatnonzero(up | down)
        sol = active_set_solve(p, q, a, lo, hi, rows, up[rows])
        if sol is None:
            break
        x, y = sol
        ax = a @ x
        err = kkt_error_parts(p @ x, q, ax, at @ y, lo, hi, y)
        if best is None or err < best[0]:
            best = (err, x, y)
        if err <= KKT_TOLERANCE:
            break
        tol = KKT_TOLERANCE
        up = ((ax > hi + tol) | (up & ((y > 0.0) | eq))) & (hi < INFINITE_BOUND)
        down = ((ax < lo - tol) | (down & (y < 0.0))) & ~up & (lo > -INFINITE_BOUND)
    return best


def active_set_solve(p: np.ndarray, q: np.ndarray, a: sp.spmatrix, lo: np.ndarray,
                     hi: np.ndarray, rows: np.ndarray, at_upper: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray] | None:
    """The solution (x (n,), y (m,)) of ``min x'px/2 + q'x`` with the rows ``rows`` (k,) of
    ``a`` (m, n) held at their upper (``at_upper``) or lower bounds and no other row: the
    KKT system ``[p a_k'; a_k 0] [x; y_k] = [-q; b_k]`` solved densely (``p``: the full
    symmetric (n, n) matrix). None when that system is singular (dependent active rows) or
    the result is not finite. Whether it solves the QP with *every* row is for
    :func:`kkt_error` to say."""
    n, k = p.shape[0], rows.size
    a_k = sp.csr_matrix(a)[rows].toarray() if k else np.zeros((0, n))
    if k > n:
        return None  # more active rows than unknowns: dependent
    kkt = np.zeros((n + k, n + k))
    kkt[:n, :n] = p
    kkt[:n, n:] = a_k.T
    kkt[n:, :n] = a_k
    rhs = np.empty(n + k)
    rhs[:n] = -q
    rhs[n:] = np.where(at_upper, hi[rows], lo[rows])
    try:
        sol = np.linalg.solve(kkt, rhs)
    except np.linalg.LinAlgError:
        return None
    if not np.all(np.isfinite(sol)):
        return None
    y = np.zeros(a.shape[0])
    y[rows] = sol[n:]
    return sol[:n], y

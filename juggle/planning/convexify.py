"""Positive definite Hessians for the SQP's QPs, changed only where the task rows curve.

The Lagrangian Hessian of the planner's NLP is the cost Hessian (positive definite) plus the
task rows' curvature, which lives on the kinematic window only: the control points that the
kinematic knots' states depend on (w = 60 columns of the free control points). The QPs need a
positive definite Hessian; these functions make one with as little change as they can.

- :class:`WindowConvexifier` (the spline QP): everything happens on S, the Schur complement of
  the scaled Hessian onto the window (the Hessian is positive definite exactly when S is).
  With the working set W (the equality rows and the rows with a multiplier; their gradients
  live in the window) and Y an orthonormal basis of the span of W's gradients, S is modified
  in Y only, so that its Schur complement there, ``(Y' S^-1 Y)^-1``, has no eigenvalue below a
  floor (negative ones reflected). When the reduced Hessian on W's null space is positive
  definite (near a solution it is) the result is, and the step, when W is the QP's active set,
  stays Newton's: the reduced Hessian is untouched. Otherwise S's own eigenvalues below a floor
  are replaced. Per-block projection of the Hessian was measured to break convergence (10 % of
  solves, issue 14): the negative curvature is cancelled only on the active rows' null space.
- :func:`convexify_dense` (the condensed QP in the jerks): the eigenvalues below a floor
  replaced by :data:`NEGATIVE_CURVATURE_SCALE` of their size.

Units: the Hessians are over the free control points [rad] (n, n); ``d`` (n,) is the QP's
Jacobi scaling (each scaled variable has unit cost curvature).
"""

from __future__ import annotations

import numpy as np

NEGATIVE_CURVATURE_SCALE = 0.01  # what is left of a negative eigenvalue's size
ACTIVE, WINDOW, PD = "active", "window", "pd"  # how the last Hessian was made definite


def is_pd(m: np.ndarray) -> bool:
    """Whether the symmetric matrix ``m`` is positive definite (Cholesky succeeds)."""
    try:
        np.linalg.cholesky(m)
    except np.linalg.LinAlgError:
        return False
    return True


class WindowConvexifier:
    """The spline QP's Hessian made positive definite on the kinematic window.

    ``n``: free control point columns; ``window`` (w,): the window's columns among them, which
    must be contiguous (a slice views them; fancy indexing copies, 3-5x slower on these
    sizes). :meth:`set_grid` once per grid, then :meth:`convexify` per SQP iteration.
    :attr:`how` says what the last call did: ``pd`` (nothing to do), ``active`` (changed on
    the working set's span), ``window`` (S's small eigenvalues replaced).
    """

    def __init__(self, n: int, window: np.ndarray) -> None:
        window = np.asarray(window, dtype=int)
        self.n = n
        self.window = window
        self.win = slice(int(window[0]), int(window[-1]) + 1)
        if not np.array_equal(np.arange(n)[self.win], window):
            raise ValueError("the window's columns must be contiguous")
        self.out = np.setdiff1d(np.arange(n), window)
        self.d = np.ones(n)
        self._dw2 = np.ones((window.size, window.size))  # d_w d_w'
        self._win_sub = np.zeros((window.size, window.size))
        self.how = ""

    def set_grid(self, hc: np.ndarray, d: np.ndarray) -> None:
        """Per grid: the cost Hessian ``hc`` (n, n) and the QP's scaling ``d`` (n,); keeps what
        eliminating the control points outside the window takes off the window block of the
        scaled Hessian (there only the cost curves: the Schur complement onto the window is
        that block minus this)."""
        self.d = d
        win, out = self.win, self.out
        dw = d[win]
        self._dw2 = dw[:, None] * dw[None, :]
        h_o = hc.take(out, axis=0)
        hs_oo = h_o.take(out, axis=1) * d[out, None] * d[None, out]
        hs_ow = h_o[:, win] * d[out, None] * dw[None, :]
        x = np.linalg.solve(np.linalg.cholesky(hs_oo), hs_ow)
        self._win_sub = x.T @ x

    def schur(self, r: np.ndarray, damped: bool) -> np.ndarray:
        """The Schur complement (w, w) of the scaled Hessian ``r`` (n, n) onto the window:
        positive definite exactly when ``r`` is (outside the window ``r`` is the cost Hessian,
        positive definite); ``damped``: ``r`` carries damping outside the window too, so the
        per-grid elimination does not apply."""
        d, win = self.d, self.win
        rs_ww = r[win, win] * self._dw2
        if damped:
            out = self.out
            dw = d[win]
            r_o = r.take(out, axis=0)
            rs_oo = r_o.take(out, axis=1) * d[out, None] * d[None, out]
            rs_ow = r_o[:, win] * d[out, None] * dw[None, :]
            x = np.linalg.solve(np.linalg.cholesky(0.5 * (rs_oo + rs_oo.T)), rs_ow)
            sub = x.T @ x
        else:
            sub = self._win_sub
        schur = rs_ww - sub
        return 0.5 * (schur + schur.T)

    def convexify(self, r: np.ndarray, jac: np.ndarray, working: np.ndarray,
                  damped: bool = False) -> tuple[np.ndarray, int]:
        """A positive definite Hessian: ``r`` (n, n) itself if it is, else a copy with its
        window block changed (see the module docstring). ``jac`` (m, n): the rows' Jacobian;
        ``working`` (m,) bool: the working set. Returns (Hessian, eigenvalues replaced)."""
        dw = self.d[self.win]
        schur = self.schur(r, damped)
        self.how = PD
        if is_pd(schur):
            return r, 0
        a = jac[working, self.win] * dw[None, :]
        norm = np.linalg.norm(a, axis=1)
        a = a[norm > 0] / norm[norm > 0, None]
        if a.shape[0] > 0:
            y, rr = np.linalg.qr(a.T)
            diag = np.abs(np.diag(rr))
            y = y[:, diag > 1e-9 * max(float(diag.max(initial=0.0)), 1e-300)]
            try:
                t = y.T @ np.linalg.solve(schur, y)  # the working set's S^-1
                ev, v = np.linalg.eigh(0.5 * (t + t.T))
                with np.errstate(divide="ignore"):
                    s_ev = 1.0 / ev  # the Schur complement's eigenvalues
                floor = 1e-6 * max(float(np.abs(s_ev[np.isfinite(s_ev)]).max(initial=0.0)), 1.0)
                bad = ~(s_ev >= floor)
                if np.all(np.isfinite(s_ev)):
                    s2 = np.where(bad, np.maximum(np.abs(s_ev), floor), s_ev)
                    yv = y @ v
                    change = (yv * (s2 - s_ev)) @ yv.T
                    if is_pd(schur + change):
                        self.how = ACTIVE
                        return self._with_window(r, change), int(bad.sum())
            except np.linalg.LinAlgError:
                pass
        self.how = WINDOW
        change, bad_n = modify_window(schur)
        return self._with_window(r, change), bad_n

    def _with_window(self, r: np.ndarray, change: np.ndarray) -> np.ndarray:
        """A copy of ``r`` with the scaled change (w, w) added to its window block."""
        fixed = r.copy()
        fixed[self.win, self.win] += change / self._dw2
        return fixed


def modify_window(schur: np.ndarray) -> tuple[np.ndarray, int]:
    """The change (w, w) to a window's Schur complement that replaces each of its eigenvalues
    w below a floor (1e-8 of the largest) by ``NEGATIVE_CURVATURE_SCALE * |w|`` (at least the
    floor); eigenvalues replaced. Outside the window the Hessian is the cost's (positive
    definite), so the result is positive definite."""
    w, v = np.linalg.eigh(schur)
    floor = 1e-8 * max(float(np.abs(w).max()), 1.0)
    bad = w < floor
    w2 = np.where(bad, np.maximum(NEGATIVE_CURVATURE_SCALE * np.abs(w), floor), w)
    return (v * (w2 - w)) @ v.T, int(bad.sum())


def convexify_dense(r: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, int]:
    """The condensed QP's Hessian (jerks): ``r`` if positive definite (in the QP's scaled
    variables ``d``), else with each eigenvalue w below a floor (1e-8 of the largest) replaced
    by ``NEGATIVE_CURVATURE_SCALE * |w|``: the QP then sees a little curvature along
    directions where the Lagrangian curves down and takes long steps there, which the line
    search checks. (Reflecting, ``|w|``, made those steps so short that the solver crawled
    along curved valleys.) Returns (Hessian, eigenvalues replaced)."""
    rs = r * d[:, None] * d[None, :]
    rs = 0.5 * (rs + rs.T)
    if is_pd(rs):
        return r, 0
    w, v = np.linalg.eigh(rs)
    floor = 1e-8 * max(float(np.abs(w).max()), 1.0)
    bad = int((w < floor).sum())
    w = np.where(w < floor, np.maximum(NEGATIVE_CURVATURE_SCALE * np.abs(w), floor), w)
    return (v * w) @ v.T / d[:, None] / d[None, :], bad


__all__ = ["ACTIVE", "NEGATIVE_CURVATURE_SCALE", "PD", "WINDOW", "WindowConvexifier",
           "convexify_dense", "is_pd", "modify_window"]

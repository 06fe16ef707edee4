"""Condensing: the knot states as an affine function of the jerks, for one time grid.

The continuity rows of the multiple-shooting problem are linear and integrate exactly, so with
the start state ``s_0`` fixed every knot state is

    s_k = F_k s_0 + sum_{i < k} G[:, k, i] u_i          (per joint; the joints do not couple)

with the exact responses to a unit jerk held over interval i = [t_i, t_{i+1}], seen at t_k:

    q:   ((t_k - t_i)^3 - (t_k - t_{i+1})^3) / 6
    qd:  ((t_k - t_i)^2 - (t_k - t_{i+1})^2) / 2
    qdd:  (t_k - t_i)   - (t_k - t_{i+1})               (= h_i)

and the cost ``sum_k int |qdd|^2 + lambda |u_k|^2 dt`` is, per joint, the quadratic
``u^T M u / 2 + b^T u + const`` in the jerks. The SQP works in the jerks alone (the states follow
by :meth:`JerkMap.states`): every iterate satisfies the continuity rows exactly, and the QP is
small and dense (Bock and Plitt's condensing of the multiple-shooting QP).

Shapes: N intervals, N + 1 knots, 4 joints; jerks are flattened interval by interval
(``u.ravel()``, index ``4 i + j``), like the jerk part of the multiple-shooting vector.
"""

from __future__ import annotations

import numpy as np

from juggle.planning.grid import TimeGrid
from juggle.planning.trajectory import NJ, NS


class JerkMap:
    """Knot states and cost as functions of the jerks on one grid."""

    def __init__(self, grid: TimeGrid, jerk_weight: float) -> None:
        t, h = grid.knots, grid.h
        self.grid = grid
        self.n_intervals = h.size
        ta = t[:, None] - t[None, :-1]  # (N + 1, N): t_k - t_i
        tb = t[:, None] - t[None, 1:]  # t_k - t_{i+1}
        before = ta > 0.0  # i < k
        tb = np.where(before, np.maximum(tb, 0.0), 0.0)
        ta = np.where(before, ta, 0.0)
        # (3, N + 1, N): response of (q, qd, qdd) at knot k to a unit jerk over interval i
        self.G = np.stack([(ta**3 - tb**3) / 6.0, (ta**2 - tb**2) / 2.0, ta - tb])
        tau = t - t[0]
        self.F = np.stack([np.ones_like(tau), tau, tau * tau / 2.0])  # free response weights
        # cost per joint: qdd_k = qdd0 + (L u)_k, k = 0 .. N - 1
        ell = self.G[2, :-1]  # (N, N) strictly lower triangular
        c = h**3 / 3.0 + jerk_weight * h
        self.M = (2.0 * ell.T @ (h[:, None] * ell) + (h * h)[:, None] * ell
                  + ell.T * (h * h)[None, :] + np.diag(2.0 * c))
        self._ell, self._h, self._c = ell, h, c

    def states(self, s0: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Knot states (N + 1, 12) from the start state ``s0`` (12,) and jerks ``u`` (N, 4)."""
        q0, qd0, qdd0 = s0[:NJ], s0[NJ:2 * NJ], s0[2 * NJ:]
        f = self.F
        q = q0 + f[1][:, None] * qd0 + f[2][:, None] * qdd0 + self.G[0] @ u
        qd = qd0 + f[1][:, None] * qdd0 + self.G[1] @ u
        qdd = qdd0 + self.G[2] @ u
        return np.hstack([q, qd, qdd])

    def sensitivity(self, knots: np.ndarray) -> np.ndarray:
        """d s_k / d u for the given knots: (len(knots) * 12, N * 4), rows ``12 i + 4 o + j``
        (i-th knot, derivative order o, joint j), columns ``4 i' + j'``."""
        g = self.G[:, knots, :]  # (3, K, N)
        out = np.einsum("oki,jl->kojil", g, np.eye(NJ))  # (K, 3, 4, N, 4)
        return out.reshape(len(knots) * NS, self.n_intervals * NJ)

    def cost(self, s0: np.ndarray, u: np.ndarray) -> float:
        """The exact cost [rad^2/s^3] of the trajectory from ``s0`` with jerks ``u`` (N, 4)."""
        qdd = s0[2 * NJ:] + self._ell @ u
        h = self._h[:, None]
        return float((h * qdd * qdd + h * h * qdd * u + self._c[:, None] * u * u).sum())

    def gradient(self, s0: np.ndarray, u: np.ndarray) -> np.ndarray:
        """d cost / d u (N, 4)."""
        qdd0 = s0[2 * NJ:]
        h = self._h[:, None]
        b = 2.0 * self._ell.T @ (h * qdd0[None, :]) + h * h * qdd0[None, :]
        return self.M @ u + b

    def hessian(self) -> np.ndarray:
        """d2 cost / du2 (N * 4, N * 4) in the flattened jerk order: M (x) I_4."""
        return np.kron(self.M, np.eye(NJ))

"""The planner's trajectories as clamped cubic B-splines: a local parametrisation.

A piecewise-constant-jerk trajectory on the grid's knots ``t_0 < ... < t_N`` is a cubic spline
that is twice continuously differentiable at the inner knots, and every such spline is one of
these trajectories (:mod:`juggle.planning.trajectory`). On the clamped knot vector
``(t_0, t_0, t_0, t_0, t_1, ..., t_{N-1}, t_N, t_N, t_N, t_N)`` the cubic B-splines
``B_0 .. B_{N+2}`` are a basis of that space, and each one lives on four intervals only, so a
trajectory is ``q_j(t) = sum_i c_{i,j} B_i(t)`` with control points ``c`` (N + 3, 4) [rad], and

- the state (q, qd, qdd) at knot k depends on the control points k, k + 1, k + 2 only;
- the jerk on interval k depends on the control points k .. k + 3 only;
- the start state fixes the control points 0, 1, 2; the end state the control points N, N + 1,
  N + 2.

Written in the free control points 3 .. N - 1, the planner's QP has a banded Hessian and rows
with a few nonzeros each (the jerks, by contrast, move every later knot: a dense QP). The jerk
form and this one describe the same trajectories; :class:`SplineMap` converts between them.

The basis at the knots is computed with the Cox-de Boor recursion and its derivatives (Piegl
and Tiller, *The NURBS Book*, 2nd ed., algorithm A2.3), vectorised over the knots.
Units: [rad], [rad/s], [rad/s^2], [rad/s^3], [s]. Shapes: N intervals, 4 joints.
"""

from __future__ import annotations

import numpy as np

from juggle.planning.grid import TimeGrid
from juggle.planning.trajectory import NJ, NS

DEGREE = 3


def clamped_knots(knots: np.ndarray) -> np.ndarray:
    """The clamped knot vector (N + 7,) of a cubic spline on ``knots`` (N + 1,) [s]."""
    return np.concatenate([np.repeat(knots[0], DEGREE), knots, np.repeat(knots[-1], DEGREE)])


def basis_derivatives(u: np.ndarray, span: np.ndarray, x: np.ndarray,
                      orders: int = 3) -> np.ndarray:
    """Values and derivatives of the cubic B-splines that are nonzero on a knot span.

    Args:
        u: the knot vector (clamped). span: (P,) span index s of each point (u[s] <= x <
        u[s + 1], u[s] < u[s + 1]). x: (P,) the points [s]. orders: highest derivative.

    Returns:
        (P, orders + 1, 4): entry [p, d, r] is the d-th derivative of B_{s - 3 + r} at x[p].
    """
    p, n = DEGREE, orders
    npt = x.size
    ndu = np.zeros((npt, p + 1, p + 1))
    left = np.zeros((npt, p + 1))
    right = np.zeros((npt, p + 1))
    ndu[:, 0, 0] = 1.0
    for j in range(1, p + 1):
        left[:, j] = x - u[span + 1 - j]
        right[:, j] = u[span + j] - x
        saved = np.zeros(npt)
        for r in range(j):
            ndu[:, j, r] = right[:, r + 1] + left[:, j - r]  # knot differences
            temp = ndu[:, r, j - 1] / ndu[:, j, r]
            ndu[:, r, j] = saved + right[:, r + 1] * temp
            saved = left[:, j - r] * temp
        ndu[:, j, j] = saved
    ders = np.zeros((npt, n + 1, p + 1))
    ders[:, 0, :] = ndu[:, :, p]
    for r in range(p + 1):
        a = np.zeros((2, npt, p + 1))
        s1, s2 = 0, 1
        a[s1, :, 0] = 1.0
        for k in range(1, n + 1):
            d = np.zeros(npt)
            rk, pk = r - k, p - k
            if r >= k:
                a[s2, :, 0] = a[s1, :, 0] / ndu[:, pk + 1, rk]
                d = a[s2, :, 0] * ndu[:, rk, pk]
            j1 = 1 if rk >= -1 else -rk
            j2 = k - 1 if r - 1 <= pk else p - r
            for j in range(j1, j2 + 1):
                a[s2, :, j] = (a[s1, :, j] - a[s1, :, j - 1]) / ndu[:, pk + 1, rk + j]
                d = d + a[s2, :, j] * ndu[:, rk + j, pk]
            if r <= pk:
                a[s2, :, k] = -a[s1, :, k - 1] / ndu[:, pk + 1, r]
                d = d + a[s2, :, k] * ndu[:, r, pk]
            ders[:, k, r] = d
            s1, s2 = s2, s1
    factor = float(p)
    for k in range(1, n + 1):
        ders[:, k, :] *= factor
        factor *= p - k
    return ders


class SplineMap:
    """Knot states, jerks and the cost of a trajectory as functions of its control points.

    Attributes:
        grid: the knots. n_intervals: N. n_ctrl: N + 3 control points per joint.
        state_basis: (N + 1, 3, 3): [k, o, r] weight of control point k + r in the o-th
        derivative (q, qd, qdd) at knot k.
        jerk_basis: (N, 4): [k, r] weight of control point k + r in the jerk on interval k.
        free: the free control points' indices 3 .. N - 1 (the others are fixed by the start
        and end states).
    """

    def __init__(self, grid: TimeGrid, jerk_weight: float) -> None:
        t, h = grid.knots, grid.h
        n = h.size
        if n < 4:
            raise ValueError("a spline map needs at least 4 intervals")
        self.grid = grid
        self.n_intervals = n
        self.n_ctrl = n + DEGREE
        self.free = np.arange(DEGREE, n)
        u = clamped_knots(t)
        # knot k < N is evaluated in the span of interval k (span index k + 3), knot N in the
        # last span; the span of interval k carries the basis k .. k + 3
        span = np.minimum(np.arange(n + 1), n - 1) + DEGREE
        ders = basis_derivatives(u, span, t, orders=3)  # (N + 1, 4, 4)
        sb = np.empty((n + 1, 3, 3))
        sb[:n] = ders[:n, :3, :3]  # at knot k the basis k + 3 starts: zero to second order
        sb[n] = ders[n, :3, 1:]  # at the end: the basis N .. N + 2
        self.state_basis = sb
        self.jerk_basis = ders[:n, 3, :].copy()  # constant on each span
        # the cost per joint, c^T Q c: interval k weighs (qdd_k, u_k) with the exact integral
        # h qdd^2 + h^2 qdd u + (h^3 / 3 + lambda h) u^2 of |qdd + u tau|^2 + lambda u^2
        a = np.zeros((n, 4))
        a[:, :3] = sb[:n, 2, :]  # qdd at knot k from control points k .. k + 2
        b = self.jerk_basis
        w_aa, w_au, w_uu = h, 0.5 * h * h, h**3 / 3.0 + jerk_weight * h
        local = (w_aa[:, None, None] * a[:, :, None] * a[:, None, :]
                 + w_au[:, None, None] * (a[:, :, None] * b[:, None, :]
                                          + b[:, :, None] * a[:, None, :])
                 + w_uu[:, None, None] * b[:, :, None] * b[:, None, :])  # (N, 4, 4)
        q = np.zeros((self.n_ctrl, self.n_ctrl))
        for r in range(4):
            for s in range(4):
                idx = np.arange(n)
                np.add.at(q, (idx + r, idx + s), local[:, r, s])
        self.Q = q  # cost = sum_j c[:, j]^T Q c[:, j]

    # ------------------------------------------------------------------ evaluation
    def states(self, c: np.ndarray) -> np.ndarray:
        """Knot states (N + 1, 12) of the control points ``c`` (N + 3, 4)."""
        n = self.n_intervals
        idx = np.minimum(np.arange(n + 1), n)  # first control point of each knot
        win = np.stack([c[idx], c[idx + 1], c[idx + 2]], axis=1)  # (N + 1, 3, 4)
        s = np.einsum("kor,krj->koj", self.state_basis, win)
        return s.reshape(n + 1, NS)

    def jerks(self, c: np.ndarray) -> np.ndarray:
        """Jerks (N, 4) on the intervals."""
        n = self.n_intervals
        k = np.arange(n)
        win = np.stack([c[k], c[k + 1], c[k + 2], c[k + 3]], axis=1)  # (N, 4, 4)
        return np.einsum("kr,krj->kj", self.jerk_basis, win)

    def cost(self, c: np.ndarray) -> float:
        """The exact cost [rad^2/s^3] of ``int |qdd|^2 + lambda |qddd|^2 dt``."""
        return float(np.einsum("ij,ik,kj->", c, self.Q, c))

    def gradient(self, c: np.ndarray) -> np.ndarray:
        """d cost / d c (N + 3, 4)."""
        return 2.0 * self.Q @ c

    # ------------------------------------------------------------------ boundaries
    def start_points(self, s0: np.ndarray) -> np.ndarray:
        """Control points 0, 1, 2 (3, 4) of the state ``s0`` (12,) at the first knot."""
        b = self.state_basis[0]  # (o, r), lower triangular in r
        return np.linalg.solve(b, s0.reshape(3, NJ))

    def end_points(self, s_end: np.ndarray) -> np.ndarray:
        """Control points N, N + 1, N + 2 (3, 4) of the state ``s_end`` (12,) at the end."""
        b = self.state_basis[-1]
        return np.linalg.solve(b, s_end.reshape(3, NJ))

    def from_states(self, states: np.ndarray) -> np.ndarray:
        """The control points (N + 3, 4) whose knot states are closest to ``states``
        (N + 1, 12) in least squares (exact for the states of a spline), with the start and
        end states matched exactly. q, h qd and h^2 qdd are weighed alike (h: each knot's
        mean neighbouring interval)."""
        n, nc = self.n_intervals, self.n_ctrl
        c = np.zeros((nc, NJ))
        c[:3] = self.start_points(states[0])
        c[n:] = self.end_points(states[-1])
        h = self.grid.h
        hk = 0.5 * (np.concatenate([[h[0]], h]) + np.concatenate([h, [h[-1]]]))
        w = np.stack([np.ones(n + 1), hk, hk * hk], axis=1)  # (N + 1, 3)
        rows = np.zeros((n - 1, 3, nc))
        for r in range(3):
            rows[np.arange(n - 1), :, np.arange(1, n) + r] = self.state_basis[1:n, :, r]
        a = (rows * w[1:n, :, None]).reshape(-1, nc)
        rhs = (states[1:n].reshape(n - 1, 3, NJ) * w[1:n, :, None]).reshape(-1, NJ)
        fixed = np.concatenate([np.arange(3), np.arange(n, nc)])
        rhs = rhs - a[:, fixed] @ c[fixed]
        free = self.free
        sol, *_ = np.linalg.lstsq(a[:, free], rhs, rcond=None)
        c[free] = sol
        return c


__all__ = ["DEGREE", "SplineMap", "basis_derivatives", "clamped_knots"]

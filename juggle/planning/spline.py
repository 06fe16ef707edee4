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

The basis at the knots is computed in closed form from de Boor's derivative rule
(:func:`knot_basis`), vectorised over the knots.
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


def knot_basis(knots: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The clamped cubic B-splines at the knots ``t_0 .. t_N`` (N + 1,) [s]: ``state`` (N + 1,
    3, 3), the d-th derivative (q, qd, qdd) at knot k per unit of control point k + r, and
    ``jerk`` (N, 4), the third derivative on interval k per unit of control point k + r.

    From the derivative rule of B-splines (de Boor): for ``f = sum c_i B_i`` of degree p,
    ``f' = sum p (c_i - c_{i-1}) / (u_{i+p} - u_i) B_i`` of degree p - 1; and the values of the
    cubic, quadratic and linear B-splines at a knot u_s: ``B_{s-1,3} = (u_s - u_{s-1})^2 /
    ((u_{s+1} - u_{s-1}) (u_{s+2} - u_{s-1}))``, ``B_{s-3,3} = (u_{s+1} - u_s)^2 / ((u_{s+1} -
    u_{s-1}) (u_{s+1} - u_{s-2}))``, ``B_{s-2,3} = 1 - both``; ``B_{s-1,2} = (u_s - u_{s-1}) /
    (u_{s+1} - u_{s-1})``, ``B_{s-2,2} = 1 - that``; ``B_{s-1,1} = 1``. On the clamped knot
    vector no denominator vanishes."""
    u = clamped_knots(knots)
    n = knots.size - 1
    i = np.arange(u.size - 3)
    alpha = np.zeros(u.size)  # 3 / (u_{i+3} - u_i): first derivative, per basis i
    beta = np.zeros(u.size)  # 2 / (u_{i+2} - u_i): second
    with np.errstate(divide="ignore"):
        alpha[i] = np.where(u[i + 3] > u[i], 3.0 / (u[i + 3] - u[i]), 0.0)
        j = np.arange(u.size - 2)
        beta[j] = np.where(u[j + 2] > u[j], 2.0 / (u[j + 2] - u[j]), 0.0)
    s = np.arange(n) + DEGREE  # the span of interval k starts at knot k: u_s = t_k
    state = np.empty((n + 1, 3, 3))
    d1, d0 = u[s + 1] - u[s - 1], u[s] - u[s - 1]
    state[:n, 0, 2] = d0 * d0 / (d1 * (u[s + 2] - u[s - 1]))
    dn = u[s + 1] - u[s]
    state[:n, 0, 0] = dn * dn / (d1 * (u[s + 1] - u[s - 2]))
    state[:n, 0, 1] = 1.0 - state[:n, 0, 0] - state[:n, 0, 2]
    b1 = d0 / d1  # B_{s-1,2}(u_s); B_{s-2,2} = 1 - b1
    a1, a2 = alpha[s - 1], alpha[s - 2]
    state[:n, 1, 0] = -(1.0 - b1) * a2
    state[:n, 1, 1] = (1.0 - b1) * a2 - b1 * a1
    state[:n, 1, 2] = b1 * a1
    bt = beta[s - 1]
    state[:n, 2, 0] = bt * a2
    state[:n, 2, 1] = -bt * (a1 + a2)
    state[:n, 2, 2] = bt * a1
    # the end knot t_N: f = c_{N+2}, f' = c'_{N+2}, f'' = c''_{N+2}
    e = n + DEGREE - 1  # the last basis index N + 2
    state[n, 0] = (0.0, 0.0, 1.0)
    state[n, 1] = (0.0, -alpha[e], alpha[e])
    state[n, 2] = (beta[e] * alpha[e - 1], -beta[e] * (alpha[e] + alpha[e - 1]),
                   beta[e] * alpha[e])
    g = 1.0 / (u[s + 1] - u[s])  # third derivative: (c''_s - c''_{s-1}) / (u_{s+1} - u_s)
    a0, b0 = alpha[s], beta[s]
    jerk = np.empty((n, 4))
    jerk[:, 3] = g * b0 * a0
    jerk[:, 2] = g * (-b0 * (a0 + a1) - bt * a1)
    jerk[:, 1] = g * (b0 * a1 + bt * (a1 + a2))
    jerk[:, 0] = -g * bt * a2
    return state, jerk


_BAND_INDEX: dict[int, np.ndarray] = {}


def _band_sum(local: np.ndarray, size: int) -> np.ndarray:
    """The (size, size) matrix with the (N, 4, 4) blocks ``local`` added at rows and columns
    k .. k + 3 of block k."""
    n = local.shape[0]
    idx = _BAND_INDEX.get(n)
    if idx is None:
        k = np.arange(n)[:, None, None]
        r = np.arange(4)[None, :, None]
        s = np.arange(4)[None, None, :]
        idx = ((k + r) * size + (k + s)).ravel()
        _BAND_INDEX[n] = idx
    return np.bincount(idx, local.ravel(), minlength=size * size).reshape(size, size)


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
        sb, jb = knot_basis(t)
        self.state_basis = sb
        self.jerk_basis = jb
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
        q = _band_sum(local, self.n_ctrl)
        self.Q = q  # cost = sum_j c[:, j]^T Q c[:, j]
        self._basis_matrix: np.ndarray | None = None
        self._jerk_matrix: np.ndarray | None = None
        self._start_inv: np.ndarray | None = None  # the boundary bases' inverses (3, 3)
        self._end_inv: np.ndarray | None = None

    # ------------------------------------------------------------------ evaluation
    def states(self, c: np.ndarray) -> np.ndarray:
        """Knot states (N + 1, 12) of the control points ``c`` (N + 3, 4)."""
        return (self.basis_matrix() @ c).reshape(self.n_intervals + 1, NS)

    def jerks(self, c: np.ndarray) -> np.ndarray:
        """Jerks (N, 4) on the intervals."""
        if self._jerk_matrix is None:
            n = self.n_intervals
            m = np.zeros((n, self.n_ctrl))
            k = np.arange(n)
            for r in range(4):
                m[k, k + r] = self.jerk_basis[:, r]
            self._jerk_matrix = m
        return self._jerk_matrix @ c

    def cost(self, c: np.ndarray) -> float:
        """The exact cost [rad^2/s^3] of ``int |qdd|^2 + lambda |qddd|^2 dt``."""
        return float(np.einsum("ij,ik,kj->", c, self.Q, c))

    def gradient(self, c: np.ndarray) -> np.ndarray:
        """d cost / d c (N + 3, 4)."""
        return 2.0 * self.Q @ c

    # ------------------------------------------------------------------ boundaries
    def start_points(self, s0: np.ndarray) -> np.ndarray:
        """Control points 0, 1, 2 (3, 4) of the state ``s0`` (12,) at the first knot."""
        if self._start_inv is None:  # (o, r), lower triangular in r
            self._start_inv = np.linalg.inv(self.state_basis[0])
        return self._start_inv @ np.reshape(s0, (3, NJ))

    def end_points(self, s_end: np.ndarray) -> np.ndarray:
        """Control points N, N + 1, N + 2 (3, 4) of the state ``s_end`` (12,) at the end."""
        if self._end_inv is None:
            self._end_inv = np.linalg.inv(self.state_basis[-1])
        return self._end_inv @ np.reshape(s_end, (3, NJ))

    def basis_matrix(self) -> np.ndarray:
        """(3 (N + 1), N + 3): row ``3 k + o`` gives the o-th derivative at knot k as a
        combination of the control points (the same for every joint)."""
        if self._basis_matrix is None:
            n = self.n_intervals
            b = np.zeros((n + 1, 3, self.n_ctrl))
            k = np.arange(n + 1)
            for r in range(3):
                b[k, :, k + r] = self.state_basis[:, :, r]
            self._basis_matrix = b.reshape(3 * (n + 1), self.n_ctrl)
        return self._basis_matrix

    def from_states(self, states: np.ndarray, exact_from: int | None = None) -> np.ndarray:
        """The control points (N + 3, 4) whose knot states follow ``states`` (N + 1, 12): the
        start and end states exactly, the others in least squares (q, h qd and h^2 qdd
        weighed alike, h: each knot's mean neighbouring interval; exact for the states of a
        spline). With ``exact_from`` = k, the states from knot k on must be a spline's on
        these intervals (a previous plan's, re-timed before k): they are kept exactly, and
        the control points before them follow the earlier states in least squares."""
        n, nc = self.n_intervals, self.n_ctrl
        c = np.zeros((nc, NJ))
        c[:3] = self.start_points(states[0])
        c[n:] = self.end_points(states[-1])
        h = self.grid.h
        hk = np.empty(n + 1)
        hk[1:-1] = 0.5 * (h[:-1] + h[1:])
        hk[0], hk[-1] = h[0], h[-1]
        w = np.empty((n + 1, 3))
        w[:, 0], w[:, 1], w[:, 2] = 1.0, hk, hk * hk
        wb = self.state_basis * w[:, :, None]  # (N + 1, 3, 3): weighted local basis
        target = states.reshape(n + 1, 3, NJ) * w[:, :, None]

        def fit(k0: int, k1: int, first: int, last: int) -> None:
            """Control points first .. last - 1 from the knots k0 .. k1 - 1 (least squares;
            the other points they depend on are known)."""
            m = k1 - k0
            a = np.zeros((m, 3, nc))
            kk = np.arange(k0, k1)
            for r in range(3):
                a[np.arange(m), :, kk + r] = wb[k0:k1, :, r]
            a2 = a.reshape(3 * m, nc)
            rhs = target[k0:k1].reshape(3 * m, NJ)
            cols = np.arange(first, last)
            rhs = rhs - a2 @ c + a2[:, cols] @ c[cols]
            sub = a2[:, cols]
            c[cols] = np.linalg.solve(sub.T @ sub, sub.T @ rhs)

        if exact_from is None:
            fit(1, n, DEGREE, n)
        else:
            k = int(exact_from)
            fit(k, n, k, n)  # consistent: solved exactly
            fit(1, k, DEGREE, k)
        return c


__all__ = ["DEGREE", "SplineMap", "clamped_knots", "knot_basis"]

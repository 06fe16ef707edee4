"""The nonlinear rows of the catch-and-throw problem, with exact first and second derivatives.

Every nonlinear constraint lives at the kinematic knots K = k_TD .. k_TO + n_cone (the catch,
the carry, the release and the release window) and depends on the joint states there only.
Rows, in this order (``lo <= c <= hi``):

========== ========== ======================================================================
block      rows       meaning
========== ========== ======================================================================
catch      9          x = b_TD, xd = 0, xdd = 0 at the catch knot
align      1          e_h . u_in >= cos(beta) at the catch knot: the funnel faces the ball
                      (u_in = -v_TD / |v_TD|; without a predicted velocity the row is free)
carry      n_carry    (xdd - g) . e_h >= a_min at the carry knots [t_TD, t_TO)
release    6          xdd = g and x + xd T + g T^2 / 2 = b* at the release knot
cone       (F+1) n_c  a_f . d >= 0 at the window knots, d = ball - x, for F pyramid faces, and
                      the separation e_h . d - a_sep tau^2 / 2 >= 0: the ball rises out of the
                      funnel (the cone alone lets the funnel follow the ball within millimetres,
                      so that its recovery swings into the ball still in the funnel)
torque     4 per knot |tau(q, qd, qdd)| <= tau_max at every kinematic knot
========== ========== ======================================================================

The ball after the release follows ``ball(tau) = x_TO + xd_TO tau + g tau^2 / 2``. The cone of
half-angle alpha around e_h is enforced through the pyramid of F flat faces inscribed in it:
``a_f = kappa e_h - cos(theta_f) e_x - sin(theta_f) e_y`` with ``kappa = tan(alpha) cos(pi / F)``
and (e_x, e_y, e_h) the funnel frame, so that every d with ``a_f . d >= 0`` for all f lies inside
the cone. The round form ``d . e_h >= cos(alpha) |d|`` curves like ``1 / |d|`` at the apex,
where d starts (d = 0 at the release) and where its multipliers are large: its Hessian would
dominate the QP by ten orders of magnitude; the faces are flat.

:meth:`TaskRows.evaluate` returns the values, the Jacobian with respect to the stacked knot
states ``(q, qd, qdd)`` of the K knots (columns ``12 i .. 12 i + 11`` for the i-th kinematic
knot), and on request the Hessian of ``lambda . c``: exact for the kinematic rows (from the
per-knot values, Jacobians and weighted Hessians of :class:`~juggle.model.knots.KnotModel`,
compiled or numpy); the torque rows enter without their curvature (Pinocchio has no
second-order RNEA derivatives, and the numpy path must give the same plans).
Units: [m], [m/s], [m/s^2], [N m]; times [s].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from juggle.model.knots import EX, EY, EZ, N_KIN, TAU, XD, XDD, KnotModel, X
from juggle.planning.grid import GridShape
from juggle.planning.problem import TORQUE_MARGIN, CatchThrowProblem, PlannerSettings
from juggle.planning.trajectory import NJ, NS
from juggle.tracking.ballistics import GRAVITY


@dataclass(frozen=True)
class RowBlocks:
    """First row and count of each block of nonlinear rows."""

    catch: slice
    align: slice
    carry: slice
    release: slice
    cone: slice
    torque: slice
    total: int


@dataclass(frozen=True)
class KnotHessian:
    """The Hessian of ``lambda . c`` over the kinematic knots' states, by blocks: it couples
    a knot's state with itself, and the release knot's with each window knot's (the cone
    rows), nothing else.

    Attributes:
        diag: (K, 12, 12) the diagonal blocks. cross: (n_cone, 12, 12) the blocks of the
        release knot's state (rows) and the window knots' (columns). release: index of the
        release knot among the K. window: indices of the window knots.
    """

    diag: np.ndarray
    cross: np.ndarray
    release: int
    window: tuple[int, ...]

    def dense(self) -> np.ndarray:
        """The full (12 K, 12 K) matrix."""
        k = self.diag.shape[0]
        out = np.zeros((k, NS, k, NS))
        out[np.arange(k), :, np.arange(k)] = self.diag
        for j, i in enumerate(self.window):
            out[self.release, :, i] += self.cross[j]
            out[i, :, self.release] += self.cross[j].T
        return out.reshape(k * NS, k * NS)


@dataclass(frozen=True)
class TaskValues:
    """Nonlinear rows at one point.

    Attributes:
        c: (m,) values. jac: (m, 12 K) Jacobian over the kinematic knots' states, or None.
        blocks: the Hessian of ``lambda . c`` (torque rows excluded) by blocks, or None;
        :attr:`hess` is the same as a (12 K, 12 K) matrix.
    """

    c: np.ndarray
    jac: np.ndarray | None = None
    blocks: KnotHessian | None = None

    @property
    def hess(self) -> np.ndarray | None:
        return None if self.blocks is None else self.blocks.dense()


class TaskRows:
    """The nonlinear rows for one grid shape and one set of settings."""

    def __init__(self, shape: GridShape, settings: PlannerSettings, knots: KnotModel) -> None:
        self.shape = shape
        self.settings = settings
        self.model = knots
        self.knots = np.arange(shape.k_catch, shape.k_release + shape.n_cone + 1)
        self.n_knots = k = self.knots.size
        self.i_release = shape.k_release - shape.k_catch
        self.i_cone = [self.i_release + 1 + j for j in range(shape.n_cone)]
        # per window knot: the F faces of the pyramid a_f = kappa e_h - cos e_x - sin e_y, and
        # the separation face e_h (kappa 1, no lateral part) with its tau^2 offset
        self.n_facets = nf = settings.cone_facets + 1
        theta = settings.facet_angles
        self._cos_f = np.append(np.cos(theta), 0.0)
        self._sin_f = np.append(np.sin(theta), 0.0)
        self._kap_f = np.append(np.full(theta.size, settings.cone_slope), 1.0)
        # a_f = kap_f e_h - cos_f e_x - sin_f e_y: the faces from the axes (e_h, e_x, e_y),
        # which are contiguous in the knot values
        self._face_coef = np.stack([self._kap_f, -self._cos_f, -self._sin_f], axis=1)  # (F, 3)
        assert EX.start == EZ.stop and EY.start == EX.stop
        self._axes = slice(EZ.start, EY.stop)
        self._incoming: tuple[CatchThrowProblem | None, np.ndarray] = (None, np.zeros(3))
        self._sep = np.zeros(nf)
        self._sep[-1] = 0.5 * settings.release_separation
        r, rows = 0, []
        for count in (9, 1, shape.n_carry, 6, nf * shape.n_cone, NJ * k):
            rows.append(slice(r, r + count))
            r += count
        self.rows = RowBlocks(catch=rows[0], align=rows[1], carry=rows[2], release=rows[3],
                              cone=rows[4], torque=rows[5], total=r)
        self.n_rows = r
        self.n_cols = NS * k

    # ------------------------------------------------------------------ layout
    def last_knot(self) -> np.ndarray:
        """(m,) for each row the last knot (grid index) whose state it depends on."""
        out = np.empty(self.n_rows, dtype=int)
        s, rows = self.shape, self.rows
        out[rows.catch] = s.k_catch
        out[rows.align] = s.k_catch
        out[rows.carry] = np.array(list(s.carry_knots))
        out[rows.release] = s.k_release
        out[rows.cone] = np.repeat(np.array(list(s.cone_knots)), self.n_facets)
        out[rows.torque] = np.repeat(self.knots, NJ)
        return out

    def row_knots(self) -> list[np.ndarray]:
        """For each row, the grid knots whose states it depends on."""
        s, rows = self.shape, self.rows
        out: list[np.ndarray] = [np.array([s.k_catch])] * (rows.align.stop - rows.catch.start)
        out += [np.array([k]) for k in s.carry_knots]
        out += [np.array([s.k_release])] * (rows.release.stop - rows.release.start)
        for k in s.cone_knots:
            out += [np.array([s.k_release, k])] * self.n_facets
        for kk in self.knots:
            out += [np.array([kk])] * NJ
        assert len(out) == self.n_rows
        return out

    def bounds(self, problem: CatchThrowProblem) -> tuple[np.ndarray, np.ndarray]:
        """Row bounds lo, hi; equality rows are written as ``c = 0`` (targets inside c)."""
        st, rows = self.settings, self.rows
        lo, hi = np.zeros(self.n_rows), np.zeros(self.n_rows)
        lo[rows.align] = st.cos_align if problem.incoming is not None else -np.inf
        hi[rows.align] = np.inf
        if problem.caught:  # the ball is in the funnel already: no catch to make
            lo[rows.catch], hi[rows.catch], lo[rows.align] = -np.inf, np.inf, -np.inf
        lo[rows.carry], hi[rows.carry] = st.a_min, np.inf
        lo[rows.cone], hi[rows.cone] = 0.0, np.inf
        tq = TORQUE_MARGIN * np.tile(st.limits.tau_max, self.n_knots)
        lo[rows.torque], hi[rows.torque] = -tq, tq
        return lo, hi

    def scale(self) -> np.ndarray:
        """(m,) typical magnitude of each row: the QP and the merit function divide by it."""
        rows, s = self.rows, np.ones(self.n_rows)
        s[rows.catch] = np.repeat([0.01, 0.1, 1.0], 3)  # [m], [m/s], [m/s^2]
        s[rows.align] = 0.1  # cosine of an angle
        s[rows.carry] = 1.0  # [m/s^2]
        s[rows.release] = np.repeat([1.0, 0.01], 3)  # [m/s^2], [m]
        # [m]: the ball leaves like tau^3, so the rows near the release are tiny
        n = self.shape.n_cone
        frac = (np.arange(1, n + 1) / n) ** 2  # knot times / cone_time (grid.make_grid)
        s[rows.cone] = np.repeat(1e-3 * frac**3 + 1e-7, self.n_facets)
        s[rows.torque] = 10.0  # [N m]
        return s

    # ------------------------------------------------------------------ evaluation
    def evaluate(self, states: np.ndarray, taus: np.ndarray, problem: CatchThrowProblem,
                 order: int = 1, lam: np.ndarray | None = None) -> TaskValues:
        """Rows at the kinematic knots' states ``states`` (K, 12).

        ``taus``: (n_cone,) times of the window knots after the release [s]. ``order``: 0
        values only, 1 with the Jacobian, 2 also the Hessian of ``lam . c`` (``lam``: (m,)).
        """
        if order == 0:
            v = self.model.values(states)
            return TaskValues(self._values(v, taus, problem)[0])
        v, jv = self.model.jacobians(states)
        c, d, faces = self._values(v, taus, problem)
        jac = self._jacobian(v, jv, d, faces, taus, problem)
        if order < 2:
            return TaskValues(c, jac)
        assert lam is not None
        return TaskValues(c, jac, self._hessian(states, v, jv, d, faces, taus, lam, problem))

    def _values(self, v: np.ndarray, taus: np.ndarray, problem: CatchThrowProblem
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Row values (m,), the ball's offsets d (n_cone, 3) from the funnel at the window
        knots, and the pyramid's faces there (n_cone, F, 3), from the knot values (K, 22)."""
        st, rows = self.settings, self.rows
        i_to, ic = self.i_release, self.i_cone
        c = np.empty(self.n_rows)
        c[rows.catch] = np.concatenate([v[0, X] - problem.catch, v[0, XD], v[0, XDD]])
        c[rows.align] = float(v[0, EZ] @ self._incoming_of(problem))
        n_carry = self.shape.n_carry
        c[rows.carry] = ((v[:n_carry, XDD] - GRAVITY) * v[:n_carry, EZ]).sum(axis=1)
        big_t = problem.flight_time_in(st)
        target = st.target if problem.target is None else problem.target
        land = v[i_to, X] + v[i_to, XD] * big_t + 0.5 * GRAVITY * big_t**2
        c[rows.release] = np.concatenate([v[i_to, XDD] - GRAVITY, land - target])
        tt = taus[:, None]
        ball = v[i_to, X] + v[i_to, XD] * tt + 0.5 * GRAVITY * tt * tt  # (n_cone, 3)
        d = ball - v[ic, X]
        faces = self._face_coef @ v[ic, self._axes].reshape(-1, 3, 3)  # (n_cone, F, 3)
        c[rows.cone] = ((faces @ d[:, :, None])[:, :, 0] - tt**2 * self._sep).ravel()
        c[rows.torque] = v[:, TAU].ravel()
        return c, d, faces

    def _face_jacobians(self, jv: np.ndarray) -> np.ndarray:
        """d a_f / ds (n_cone, F, 3, 12) at the window knots."""
        jc = jv[self.i_cone, self._axes].reshape(len(self.i_cone), 3, 3 * NS)
        return (self._face_coef @ jc).reshape(len(self.i_cone), -1, 3, NS)

    def _incoming_of(self, problem: CatchThrowProblem) -> np.ndarray:
        """:func:`incoming_direction` of ``problem`` (kept for the last problem)."""
        last, u = self._incoming
        if last is not problem:
            u = incoming_direction(problem)
            self._incoming = (problem, u)
        return u

    def _jacobian(self, v: np.ndarray, jv: np.ndarray, d: np.ndarray, faces: np.ndarray,
                  taus: np.ndarray, problem: CatchThrowProblem) -> np.ndarray:
        st, rows, i_to = self.settings, self.rows, self.i_release
        k = self.n_knots
        jac = np.zeros((self.n_rows, k, NS))
        r = rows.catch.start
        jac[r:r + 9, 0] = np.concatenate([jv[0, X], jv[0, XD], jv[0, XDD]])
        jac[rows.align.start, 0] = self._incoming_of(problem) @ jv[0, EZ]
        n_carry = self.shape.n_carry
        idx = np.arange(n_carry)
        rel = v[:n_carry, XDD] - GRAVITY
        jac[rows.carry.start + idx, idx] = (np.einsum("ni,nis->ns", rel, jv[:n_carry, EZ])
                                            + np.einsum("ni,nis->ns", v[:n_carry, EZ],
                                                        jv[:n_carry, XDD]))
        r, big_t = rows.release.start, problem.flight_time_in(st)
        jac[r:r + 3, i_to] = jv[i_to, XDD]
        jac[r + 3:r + 6, i_to] = jv[i_to, X] + big_t * jv[i_to, XD]
        nf, nc = self.n_facets, self.shape.n_cone
        ic = np.array(self.i_cone)
        d_to = jv[i_to, X][None] + taus[:, None, None] * jv[i_to, XD][None]  # (nc, 3, 12)
        cone = jac[rows.cone].reshape(nc, nf, k, NS)
        cone[:, :, i_to] = np.einsum("cfi,cis->cfs", faces, d_to)
        da = self._face_jacobians(jv)  # (nc, F, 3, 12)
        cone[np.arange(nc), :, ic] = (-np.einsum("cfi,cis->cfs", faces, jv[ic, X])
                                      + np.einsum("ci,cfis->cfs", d, da))
        jac[rows.cone] = cone.reshape(nc * nf, k, NS)
        t0 = rows.torque.start
        tq = jac[t0:].reshape(k, NJ, k, NS)
        tq[np.arange(k), :, np.arange(k)] = jv[:, TAU]
        jac[t0:] = tq.reshape(k * NJ, k, NS)
        return jac.reshape(self.n_rows, k * NS)

    def _hessian(self, states: np.ndarray, v: np.ndarray, jv: np.ndarray, d: np.ndarray,
                 faces: np.ndarray, taus: np.ndarray, lam: np.ndarray,
                 problem: CatchThrowProblem) -> KnotHessian:
        """Hessian of ``lam . c`` over the stacked knot states (torque rows left out): the
        per-knot weighted second derivatives, plus the cross terms of the rows that are
        products (carry: (xdd - g) . e_h; cone: a_f . d)."""
        st, rows = self.settings, self.rows
        k, i_to = self.n_knots, self.i_release
        ic = np.array(self.i_cone)
        # weights of x, xd, xdd, e_h, e_x, e_y per knot: lam . c = sum w . (knot values) + ..
        w = np.zeros((k, N_KIN))
        lc = lam[rows.catch]
        w[0, X], w[0, XD], w[0, XDD] = lc[0:3], lc[3:6], lc[6:9]
        w[0, EZ] += lam[rows.align.start] * self._incoming_of(problem)
        n_carry = self.shape.n_carry
        mu = lam[rows.carry]
        w[:n_carry, XDD] += mu[:, None] * v[:n_carry, EZ]
        w[:n_carry, EZ] += mu[:, None] * (v[:n_carry, XDD] - GRAVITY)
        lr = lam[rows.release]
        w[i_to, XDD] += lr[0:3]
        w[i_to, X] += lr[3:6]
        w[i_to, XD] += problem.flight_time_in(st) * lr[3:6]
        nu = lam[rows.cone].reshape(len(self.i_cone), self.n_facets)  # (n_cone, F)
        w_cone = np.einsum("cf,cfi->ci", nu, faces)  # sum_f nu_f a_f: d (lam . c) / d d
        w[i_to, X] += w_cone.sum(axis=0)
        w[i_to, XD] += (taus[:, None] * w_cone).sum(axis=0)
        np.subtract.at(w[:, X], ic, w_cone)
        # a_f is linear in the frame axes: sum_f nu_f d . d2 a_f
        nk, nc_, ns_ = nu @ self._kap_f, nu @ self._cos_f, nu @ self._sin_f
        np.add.at(w[:, EZ], ic, nk[:, None] * d)
        np.subtract.at(w[:, EX], ic, nc_[:, None] * d)
        np.subtract.at(w[:, EY], ic, ns_[:, None] * d)
        blocks = self.model.weighted_hessians(states, w)  # (K, 12, 12)
        # carry: the product (xdd - g) . e also curves through d xdd^T d e + d e^T d xdd
        jx, je = jv[:n_carry, XDD], jv[:n_carry, EZ]
        cross = mu[:, None, None] * np.einsum("nis,nit->nst", jx, je)
        blocks[:n_carry] += cross + cross.transpose(0, 2, 1)
        # cone: sum_f nu_f (D^T da_f + da_f^T D), D = d d / d(s_TO, s_i), da_f on s_i only
        nc = len(self.i_cone)
        jc = jv[self.i_cone, self._axes].reshape(nc, 3, 3 * NS)
        da = ((nu @ self._face_coef)[:, None, :] @ jc).reshape(nc, 3, NS)  # sum_f nu_f da_f
        d_to = jv[i_to, X][None] + taus[:, None, None] * jv[i_to, XD][None]  # (nc, 3, 12)
        to_i = np.einsum("cis,cit->cst", d_to, da)  # (nc, 12, 12): block (TO, i)
        i_i = np.einsum("cis,cit->cst", jv[ic, X], da)
        blocks[ic] -= i_i + i_i.transpose(0, 2, 1)
        return KnotHessian(blocks, to_i, i_to, tuple(self.i_cone))


def incoming_direction(problem: CatchThrowProblem) -> np.ndarray:
    """(3,) unit vector from the catch point toward where the ball comes from (zero without a
    predicted velocity: the alignment row is then free)."""
    if problem.incoming is None:
        return np.zeros(3)
    v = np.asarray(problem.incoming, dtype=float)
    return -v / float(np.linalg.norm(v))

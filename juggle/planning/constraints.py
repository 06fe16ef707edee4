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
knot), and on request the Hessian of ``lambda . c``: exact for the kinematic rows (second
derivatives of x, xd, xdd and e_h from :meth:`ChainKinematics.curvature`); the torque rows enter
without their curvature (Pinocchio has no second-order RNEA derivatives in Python).
Units: [m], [m/s], [m/s^2], [N m]; times [s].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from juggle.model.chain import ChainKinematics, FunnelCurvature, FunnelMotion
from juggle.model.dynamics import Dynamics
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
class TaskValues:
    """Nonlinear rows at one point.

    Attributes:
        c: (m,) values. jac: (m, 12 K) Jacobian over the kinematic knots' states, or None.
        hess: (12 K, 12 K) Hessian of ``lambda . c`` (torque rows excluded), or None.
    """

    c: np.ndarray
    jac: np.ndarray | None = None
    hess: np.ndarray | None = None


class TaskRows:
    """The nonlinear rows for one grid shape and one set of settings."""

    def __init__(self, shape: GridShape, settings: PlannerSettings, chain: ChainKinematics,
                 dynamics: Dynamics) -> None:
        self.shape = shape
        self.settings = settings
        self.chain = chain
        self.dynamics = dynamics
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
        st, rows = self.settings, self.rows
        q, qd, qdd = states[:, :NJ], states[:, NJ:2 * NJ], states[:, 2 * NJ:]
        cv: FunnelCurvature | None = None
        if order >= 2:
            cv = self.chain.curvature(q, qd, qdd)
            m = cv.motion
        else:
            m = self.chain.motion(q, qd, qdd, jacobians=order >= 1)
        i_to, ic = self.i_release, self.i_cone
        c = np.empty(self.n_rows)
        c[rows.catch] = np.concatenate([m.x[0] - problem.catch, m.xd[0], m.xdd[0]])
        u_in = incoming_direction(problem)
        c[rows.align] = float(m.axis[0] @ u_in)
        rel = m.xdd - GRAVITY  # (K, 3): specific force on a seated ball, reversed
        n_carry = self.shape.n_carry
        c[rows.carry] = (rel[:n_carry] * m.axis[:n_carry]).sum(axis=1)
        big_t = st.flight_time
        target = st.target if problem.target is None else problem.target
        land = m.x[i_to] + m.xd[i_to] * big_t + 0.5 * GRAVITY * big_t**2
        c[rows.release] = np.concatenate([rel[i_to], land - target])
        tt = taus[:, None]
        ball = m.x[i_to] + m.xd[i_to] * tt + 0.5 * GRAVITY * tt * tt  # (n_cone, 3)
        d = ball - m.x[ic]
        a = self._faces(m.axis[ic], m.lateral[ic])  # (n_cone, F, 3)
        c[rows.cone] = (np.einsum("cfi,ci->cf", a, d) - taus[:, None] ** 2 * self._sep).ravel()
        jac = np.zeros((self.n_rows, self.n_cols)) if order >= 1 else None
        t0 = rows.torque.start
        for i in range(self.n_knots):
            if jac is None:
                tau = self.dynamics.inverse(q[i], qd[i], qdd[i])
            else:
                tau, dq, dv, da = self.dynamics.inverse_derivatives(q[i], qd[i], qdd[i])
                jac[t0 + NJ * i:t0 + NJ * (i + 1), NS * i:NS * (i + 1)] = np.hstack([dq, dv, da])
            c[t0 + NJ * i:t0 + NJ * (i + 1)] = tau
        if jac is None:
            return TaskValues(c)
        self._jacobian(jac, m, d, a, taus, u_in)
        if order < 2:
            return TaskValues(c, jac)
        assert cv is not None and lam is not None
        return TaskValues(c, jac, self._hessian(cv, d, a, taus, lam, u_in))

    def _faces(self, ez: np.ndarray, lateral: np.ndarray) -> np.ndarray:
        """Face vectors a_f (..., F, 3) from the axes e_h (..., 3) and e_x, e_y (..., 2, 3)."""
        return (self._kap_f[:, None] * ez[..., None, :]
                - self._cos_f[:, None] * lateral[..., None, 0, :]
                - self._sin_f[:, None] * lateral[..., None, 1, :])

    def _face_jacobian(self, axis_q: np.ndarray, lateral_q: np.ndarray) -> np.ndarray:
        """d a_f / dq (F, 3, 4) at one knot from d e_h / dq (3, 4) and d (e_x, e_y) / dq."""
        return (self._kap_f[:, None, None] * axis_q[None]
                - self._cos_f[:, None, None] * lateral_q[None, 0]
                - self._sin_f[:, None, None] * lateral_q[None, 1])

    def _jacobian(self, jac: np.ndarray, m: FunnelMotion, d: np.ndarray, a: np.ndarray,
                  taus: np.ndarray, u_in: np.ndarray) -> None:
        st, rows, i_to = self.settings, self.rows, self.i_release
        assert m.x_q is not None and m.xd_q is not None and m.xd_qd is not None
        assert m.xdd_q is not None and m.xdd_qd is not None and m.xdd_qdd is not None
        assert m.axis_q is not None and m.lateral_q is not None
        r = rows.catch.start
        jac[r:r + 3, 0:NJ] = m.x_q[0]
        jac[r + 3:r + 6, 0:NJ], jac[r + 3:r + 6, NJ:2 * NJ] = m.xd_q[0], m.xd_qd[0]
        jac[r + 6:r + 9, :NS] = np.hstack([m.xdd_q[0], m.xdd_qd[0], m.xdd_qdd[0]])
        jac[rows.align.start, 0:NJ] = u_in @ m.axis_q[0]
        for i in range(self.shape.n_carry):
            rel = m.xdd[i] - GRAVITY
            row = rows.carry.start + i
            jac[row, NS * i:NS * i + NJ] = rel @ m.axis_q[i] + m.axis[i] @ m.xdd_q[i]
            jac[row, NS * i + NJ:NS * i + 2 * NJ] = m.axis[i] @ m.xdd_qd[i]
            jac[row, NS * i + 2 * NJ:NS * (i + 1)] = m.axis[i] @ m.xdd_qdd[i]
        r, c0, big_t = rows.release.start, NS * i_to, st.flight_time
        jac[r:r + 3, c0:c0 + NS] = np.hstack([m.xdd_q[i_to], m.xdd_qd[i_to], m.xdd_qdd[i_to]])
        jac[r + 3:r + 6, c0:c0 + NJ] = m.x_q[i_to] + big_t * m.xd_q[i_to]
        jac[r + 3:r + 6, c0 + NJ:c0 + 2 * NJ] = big_t * m.xd_qd[i_to]
        nf = self.n_facets
        for j, i in enumerate(self.i_cone):
            rr, tau = slice(rows.cone.start + nf * j, rows.cone.start + nf * (j + 1)), taus[j]
            aj = a[j]  # (F, 3) = dc / dd
            jac[rr, c0:c0 + NJ] = aj @ (m.x_q[i_to] + tau * m.xd_q[i_to])
            jac[rr, c0 + NJ:c0 + 2 * NJ] = aj @ (tau * m.xd_qd[i_to])
            da = self._face_jacobian(m.axis_q[i], m.lateral_q[i])  # (F, 3, 4)
            jac[rr, NS * i:NS * i + NJ] = -aj @ m.x_q[i] + np.einsum("i,fil->fl", d[j], da)

    def _hessian(self, cv: FunnelCurvature, d: np.ndarray, a: np.ndarray, taus: np.ndarray,
                 lam: np.ndarray, u_in: np.ndarray) -> np.ndarray:
        """Hessian of ``lam . c`` over the stacked knot states (torque rows left out)."""
        st, rows, m = self.settings, self.rows, cv.motion
        assert m.x_q is not None and m.xdd_q is not None and m.xdd_qd is not None
        assert m.xdd_qdd is not None and m.axis_q is not None and m.xd_qd is not None
        assert m.xd_q is not None and m.lateral_q is not None
        k, i_to = self.n_knots, self.i_release
        # weights of x, xd, xdd, e_h and (e_x, e_y) per knot:
        # lam . c = sum wx.x + wv.xd + wa.xdd + we.e_h + wl.(e_x, e_y)
        wx, wv, wa, we = (np.zeros((k, 3)) for _ in range(4))
        wl = np.zeros((k, 2, 3))
        lc = lam[rows.catch]
        wx[0], wv[0], wa[0] = lc[0:3], lc[3:6], lc[6:9]
        we[0] += lam[rows.align.start] * u_in
        mu = np.zeros(k)
        mu[:self.shape.n_carry] = lam[rows.carry]
        wa += mu[:, None] * m.axis
        we += mu[:, None] * (m.xdd - GRAVITY)
        lr = lam[rows.release]
        wa[i_to] += lr[0:3]
        wx[i_to] += lr[3:6]
        wv[i_to] += st.flight_time * lr[3:6]
        nu = lam[rows.cone].reshape(len(self.i_cone), self.n_facets)  # (n_cone, F)
        w_cone = np.einsum("cf,cfi->ci", nu, a)  # sum_f nu_f a_f: d (lam . c) / d d
        for j, i in enumerate(self.i_cone):
            # d = x_TO + tau xd_TO + ... - x_i, so w . d2 d splits onto the two knots
            wx[i_to] += w_cone[j]
            wv[i_to] += taus[j] * w_cone[j]
            wx[i] -= w_cone[j]
            # a_f is linear in the frame axes: sum_f nu_f d . d2 a_f
            we[i] += (nu[j] @ self._kap_f) * d[j]
            wl[i, 0] -= (nu[j] @ self._cos_f) * d[j]
            wl[i, 1] -= (nu[j] @ self._sin_f) * d[j]
        hq = cv.x_qq  # (K, 3, 4, 4) position Hessian H
        blocks = np.zeros((k, NS, NS))
        qq = (np.einsum("ni,nilj->nlj", wx, hq) + np.einsum("ni,nilj->nlj", wv, cv.xd_qq)
              + np.einsum("ni,nilj->nlj", wa, cv.xdd_qq)
              + np.einsum("ni,nilj->nlj", we, cv.axis_qq)
              + np.einsum("nai,nailj->nlj", wl, cv.lateral_qq))
        q_qd = np.einsum("ni,nilj->nlj", wv, hq) + np.einsum("ni,nilj->nlj", wa, cv.xdd_qqd)
        q_qdd = np.einsum("ni,nilj->nlj", wa, hq)
        qd_qd = 2.0 * q_qdd
        blocks[:, :NJ, :NJ] = qq
        blocks[:, :NJ, NJ:2 * NJ] = q_qd
        blocks[:, NJ:2 * NJ, :NJ] = q_qd.transpose(0, 2, 1)
        blocks[:, :NJ, 2 * NJ:] = q_qdd
        blocks[:, 2 * NJ:, :NJ] = q_qdd.transpose(0, 2, 1)
        blocks[:, NJ:2 * NJ, NJ:2 * NJ] = qd_qd
        # carry: the product (xdd - g) . e also curves through d xdd^T d e + d e^T d xdd
        for i in range(self.shape.n_carry):
            gx = np.hstack([m.xdd_q[i], m.xdd_qd[i], m.xdd_qdd[i]])  # (3, 12)
            ge = np.zeros((3, NS))
            ge[:, :NJ] = m.axis_q[i]
            cross = mu[i] * (gx.T @ ge)
            blocks[i] += cross + cross.T
        hess = np.zeros((self.n_cols, self.n_cols))
        for i in range(k):
            hess[NS * i:NS * (i + 1), NS * i:NS * (i + 1)] = blocks[i]
        # cone: sum_f nu_f (D^T da_f + da_f^T D) over (q_TO, qd_TO, q_i), D = d d / d(...)
        c0 = NS * i_to
        for j, i in enumerate(self.i_cone):
            tau = taus[j]
            dmat = np.hstack([m.x_q[i_to] + tau * m.xd_q[i_to], tau * m.xd_qd[i_to], -m.x_q[i]])
            da = np.einsum("f,fil->il", nu[j], self._face_jacobian(m.axis_q[i], m.lateral_q[i]))
            amat = np.hstack([np.zeros((3, 2 * NJ)), da])
            local = dmat.T @ amat
            idx = np.concatenate([np.arange(c0, c0 + 2 * NJ), np.arange(NS * i, NS * i + NJ)])
            hess[np.ix_(idx, idx)] += local + local.T
        return hess


def incoming_direction(problem: CatchThrowProblem) -> np.ndarray:
    """(3,) unit vector from the catch point toward where the ball comes from (zero without a
    predicted velocity: the alignment row is then free)."""
    if problem.incoming is None:
        return np.zeros(3)
    v = np.asarray(problem.incoming, dtype=float)
    return -v / float(np.linalg.norm(v))

"""Multiple-shooting transcription of the catch-and-throw problem into a sparse NLP.

Variables (physical units), for N intervals::

    z = [s_0, s_1, ..., s_N, u_0, ..., u_{N-1}]      s_k = (q_k, qd_k, qdd_k) (12,), u_k (4,)

Constraint rows, in this order (``lo <= c(z) <= hi``):

========== ======== =========================================================================
block      rows     meaning
========== ======== =========================================================================
init       12       s_0 = the start state
continuity 12 N     s_{k+1} = A(h_k) s_k + B(h_k) u_k (exact integration: linear)
final      12       s_N = (rest_q, 0, 0)
box        n        joint position, speed, acceleration and jerk limits on every variable
catch      9        x = b_TD, xd = 0, xdd = 0 at the catch knot
carry      n_carry  (xdd - g) . e_h >= a_min at the carry knots
release    6        xdd = g and x + xd T + g T^2 / 2 = b* at the release knot
cone       n_cone   d . e_h >= cos(alpha) |d|, d = ball - x, at the release-window knots
torque     4 each   |tau(q, qd, qdd)| <= tau_max at the carry, release and window knots
========== ======== =========================================================================

The cost ``sum_k int |qdd|^2 + lambda |u_k|^2`` is integrated exactly: ``f = z^T P z / 2``.
:class:`Transcription` fixes the sparsity of P and of the constraint Jacobian for one grid shape
and evaluates values and Jacobians for a given grid, problem and z.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from juggle.model.chain import ChainKinematics
from juggle.model.dynamics import Dynamics
from juggle.planning.grid import GridShape, TimeGrid
from juggle.planning.problem import CatchThrowProblem, PlannerSettings
from juggle.planning.sparsity import Pattern
from juggle.planning.trajectory import NJ, NS, interval_cost, transition
from juggle.tracking.ballistics import GRAVITY

_CONE_EPS = 1e-4  # [m] smoothing of |d| in the cone constraint (d = 0 at the release itself)
_Q_MARGIN = 0.005  # [rad] knots stay this far inside the position limits
_LIMIT_MARGIN = 0.985  # knots keep this fraction of the speed/torque limits: the cubic between
# knots may bulge a little beyond its knot values; the dense check holds it to the full limit


@dataclass(frozen=True)
class Rows:
    """First row and count of each constraint block."""

    init: int
    cont: int
    final: int
    box: int
    catch: int
    carry: int
    release: int
    cone: int
    torque: int
    total: int


class Transcription:
    """Structure and evaluation of the NLP for one grid shape."""

    def __init__(self, shape: GridShape, settings: PlannerSettings, chain: ChainKinematics,
                 dynamics: Dynamics) -> None:
        self.shape = shape
        self.settings = settings
        self.chain = chain
        self.dynamics = dynamics
        n = shape.n_intervals
        self.n_intervals = n
        self.n_vars = NS * (n + 1) + NJ * n
        self.kin_knots = np.arange(shape.k_catch, shape.k_release + shape.n_cone + 1)
        self.torque_knots = self.kin_knots
        self._build_pattern()
        self._build_cost_pattern()

    # ------------------------------------------------------------------ indices
    def s_index(self, k: int | np.integer) -> np.ndarray:
        """Variable indices of knot state k (12,)."""
        return np.arange(NS * k, NS * (k + 1))

    def u_index(self, k: int) -> np.ndarray:
        """Variable indices of interval jerk k (4,)."""
        base = NS * (self.n_intervals + 1) + NJ * k
        return np.arange(base, base + NJ)

    def split(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """States (N + 1, 12) and jerks (N, 4) of a variable vector (views)."""
        cut = NS * (self.n_intervals + 1)
        return z[:cut].reshape(-1, NS), z[cut:].reshape(-1, NJ)

    def join(self, states: np.ndarray, jerks: np.ndarray) -> np.ndarray:
        return np.concatenate([states.ravel(), jerks.ravel()])

    # ------------------------------------------------------------------ structure
    def _build_pattern(self) -> None:
        s, n = self.shape, self.n_intervals
        p = Pattern(self.n_vars)
        r_init = p.add_rows(NS)
        self.b_init = p.diagonal(r_init, self.s_index(0))
        r_cont = p.add_rows(NS * n)
        self.b_cont_next, self.b_cont_a, self.b_cont_b = [], [], []
        a_cols = _transition_pattern()
        for k in range(n):
            row = r_cont + NS * k
            self.b_cont_next.append(p.diagonal(row, self.s_index(k + 1)))
            # -A_k s_k: per joint the entries (q,qd,qdd) -> rows; only the structural nonzeros
            blocks = []
            for i in range(NS):
                blocks.append(p.block(row + i, 1, NS * k + a_cols[i]))
            self.b_cont_a.append(blocks)
            self.b_cont_b.append(p.diagonal(row, np.tile(self.u_index(k), 3)))
        self._cont_start = self.b_cont_next[0].start
        self._cont_stop = self.b_cont_b[-1].stop
        assert self._cont_stop - self._cont_start == 48 * n  # one contiguous run per interval
        r_final = p.add_rows(NS)
        self.b_final = p.diagonal(r_final, self.s_index(n))
        r_box = p.add_rows(self.n_vars)
        self.b_box = p.diagonal(r_box, np.arange(self.n_vars))
        r_catch = p.add_rows(9)
        self.b_catch = p.block(r_catch, 9, self.s_index(s.k_catch))
        r_carry = p.add_rows(s.n_carry)
        self.b_carry = [p.block(r_carry + i, 1, self.s_index(k))
                        for i, k in enumerate(s.carry_knots)]
        r_rel = p.add_rows(6)
        self.b_release = p.block(r_rel, 6, self.s_index(s.k_release))
        r_cone = p.add_rows(s.n_cone)
        # A cone row compares the ball's path from the release state with the funnel at knot
        # k, two nearly equal large terms: written over q_k its Jacobian cancels only through
        # the continuity rows, which leaves the QP badly conditioned. Written over what q_k
        # depends on, the release state and the jerks in between, the cancellation is done
        # here instead (same rows on the continuity manifold, which every QP step stays on).
        rel = self.s_index(s.k_release)
        self.b_cone = []
        for i, k in enumerate(s.cone_knots):
            jerks = [self.u_index(j) for j in range(s.k_release, k)]
            self.b_cone.append(p.block(r_cone + i, 1, np.concatenate([rel, *jerks])))
        r_tq = p.add_rows(NJ * len(self.torque_knots))
        self.b_torque = [p.block(r_tq + NJ * i, NJ, self.s_index(k))
                         for i, k in enumerate(self.torque_knots)]
        self.rows = Rows(r_init, r_cont, r_final, r_box, r_catch, r_carry, r_rel, r_cone, r_tq,
                         p.n_rows)
        self.pattern = p
        self.A = p.freeze()
        self.n_rows = p.n_rows
        self._values = np.zeros(p.nnz)
        # rows whose values change every iteration (the rest are linear), and the box rows
        self.nonlinear_rows = np.arange(r_catch, p.n_rows)
        self.box_rows = np.arange(r_box, r_box + self.n_vars)

    def _build_cost_pattern(self) -> None:
        p = Pattern(self.n_vars)
        p.add_rows(self.n_vars)
        self.c_qq, self.c_qu, self.c_uu = [], [], []
        for k in range(self.n_intervals):
            qdd = self.s_index(k)[2 * NJ:]
            u = self.u_index(k)
            for j in range(NJ):
                self.c_qq.append(p.block(int(qdd[j]), 1, [int(qdd[j])]))
                self.c_qu.append(p.block(int(qdd[j]), 1, [int(u[j])]))
                self.c_uu.append(p.block(int(u[j]), 1, [int(u[j])]))
        self.cost_pattern = p
        self.P = p.freeze(upper=True)

    # ------------------------------------------------------------------ values
    def cost_values(self, grid: TimeGrid) -> np.ndarray:
        """P's CSC data for a grid (f = z^T P z / 2; upper triangle)."""
        vals = np.zeros(self.cost_pattern.nnz)
        lam = self.settings.jerk_weight
        for k in range(self.n_intervals):
            w = interval_cost(float(grid.h[k]), lam)
            for j in range(NJ):
                i = NJ * k + j
                vals[self.c_qq[i].start] = 2.0 * w[0, 0]
                vals[self.c_qu[i].start] = 2.0 * w[0, 1]
                vals[self.c_uu[i].start] = 2.0 * w[1, 1]
        return self.cost_pattern.csc_data(vals)

    def cost(self, z: np.ndarray, grid: TimeGrid) -> float:
        """The objective [rad^2/s^3]: exact integral of |qdd|^2 + lambda |qddd|^2."""
        states, jerks = self.split(z)
        qdd = states[:-1, 2 * NJ:]
        h = grid.h[:, None]
        lam = self.settings.jerk_weight
        return float((h * qdd * qdd + h * h * qdd * jerks
                      + (h**3 / 3.0 + lam * h) * jerks * jerks).sum())

    def linear_values(self, grid: TimeGrid) -> None:
        """Fill the values of the linear blocks (continuity depends on the interval lengths)."""
        v = self._values
        v[self.b_init.start:self.b_init.stop] = 1.0
        v[self.b_final.start:self.b_final.stop] = 1.0
        v[self.b_box.start:self.b_box.stop] = 1.0
        # Each interval's continuity values are contiguous: +I on s_{k+1} (12), -A(h) on s_k
        # (24 structural entries, row by row) and -B(h) on u_k (12).
        h = grid.h[:, None]
        one = np.ones((self.n_intervals, NJ))
        a_q = np.stack([-one, -h * one, -0.5 * h * h * one], axis=2).reshape(-1, 3 * NJ)
        a_qd = np.stack([-one, -h * one], axis=2).reshape(-1, 2 * NJ)
        vals = np.hstack([np.ones((self.n_intervals, NS)), a_q, a_qd, -one,
                          -h**3 / 6.0 * one, -0.5 * h * h * one, -h * one])
        v[self._cont_start:self._cont_stop] = vals.ravel()
        # how the cone knots' q depend on the release state and the jerks after it
        k0 = self.shape.k_release
        self._cone_maps = [_cone_map(grid, k0, k) for k in self.shape.cone_knots]

    def row_scale(self) -> np.ndarray:
        """Typical magnitude of each row (n_rows,): nonlinear rows are divided by it so that all
        are O(1) in the QP and the merit function."""
        rows, s = self.rows, np.ones(self.n_rows)
        s[rows.catch:rows.catch + 3] = 0.01  # [m]
        s[rows.catch + 3:rows.catch + 6] = 0.1  # [m/s]
        s[rows.catch + 6:rows.catch + 9] = 1.0  # [m/s^2]
        s[rows.carry:rows.release] = 1.0  # [m/s^2]
        s[rows.release:rows.release + 3] = 1.0  # [m/s^2]
        s[rows.release + 3:rows.release + 6] = 0.01  # [m]
        s[rows.cone:rows.torque] = 0.001  # [m]
        s[rows.torque:rows.total] = 10.0  # [N m]
        return s

    def bounds(self, problem: CatchThrowProblem) -> tuple[np.ndarray, np.ndarray]:
        """Row bounds lo, hi (physical units); inequality rows use +-inf on their open side."""
        st, lim, rows = self.settings, self.settings.limits, self.rows
        lo, hi = np.zeros(self.n_rows), np.zeros(self.n_rows)
        s0 = problem.start_state
        lo[rows.init:rows.init + NS] = hi[rows.init:rows.init + NS] = s0
        rest = np.concatenate([st.rest_q, np.zeros(2 * NJ)])
        lo[rows.final:rows.final + NS] = hi[rows.final:rows.final + NS] = rest
        box_lo = np.concatenate([lim.q_min + _Q_MARGIN, -_LIMIT_MARGIN * lim.qd_max, -lim.qdd_max])
        box_hi = np.concatenate([lim.q_max - _Q_MARGIN, _LIMIT_MARGIN * lim.qd_max, lim.qdd_max])
        n_knots = self.n_intervals + 1
        lo_box = np.concatenate([np.tile(box_lo, n_knots), np.tile(-lim.qddd_max,
                                                                    self.n_intervals)])
        hi_box = np.concatenate([np.tile(box_hi, n_knots), np.tile(lim.qddd_max,
                                                                  self.n_intervals)])
        # the first and last knots are fixed by their own rows: no bounds that could conflict
        for k in (0, self.n_intervals):
            lo_box[self.s_index(k)], hi_box[self.s_index(k)] = -np.inf, np.inf
        lo[rows.box:rows.box + self.n_vars], hi[rows.box:rows.box + self.n_vars] = lo_box, hi_box
        lo[rows.carry:rows.carry + self.shape.n_carry] = st.a_min
        hi[rows.carry:rows.carry + self.shape.n_carry] = np.inf
        lo[rows.cone:rows.cone + self.shape.n_cone] = 0.0
        hi[rows.cone:rows.cone + self.shape.n_cone] = np.inf
        tq = _LIMIT_MARGIN * np.tile(lim.tau_max, len(self.torque_knots))
        lo[rows.torque:rows.total], hi[rows.torque:rows.total] = -tq, tq
        # catch, release: equalities at zero (the targets are inside the functions)
        return lo, hi

    def evaluate(self, z: np.ndarray, grid: TimeGrid, problem: CatchThrowProblem,
                 jacobians: bool = True) -> np.ndarray:
        """Constraint values c(z) (n_rows,); with ``jacobians`` also fills the Jacobian values
        (read them with :meth:`jacobian_data`)."""
        s, st, rows = self.shape, self.settings, self.rows
        states, jerks = self.split(z)
        c = np.empty(self.n_rows)
        # linear rows: A z with the current linear values
        c[rows.init:rows.init + NS] = states[0]
        h = grid.h[:, None]
        q0, qd0, qdd0 = states[:-1, :NJ], states[:-1, NJ:2 * NJ], states[:-1, 2 * NJ:]
        pred = np.hstack([q0 + h * (qd0 + h * (0.5 * qdd0 + h / 6.0 * jerks)),
                          qd0 + h * (qdd0 + 0.5 * h * jerks), qdd0 + h * jerks])
        c[rows.cont:rows.cont + NS * self.n_intervals] = (states[1:] - pred).ravel()
        c[rows.final:rows.final + NS] = states[-1]
        c[rows.box:rows.box + self.n_vars] = z
        # nonlinear rows: kinematics at the catch, carry, release and window knots
        ks = self.kin_knots
        q, qd, qdd = states[ks, :NJ], states[ks, NJ:2 * NJ], states[ks, 2 * NJ:]
        m = self.chain.motion(q, qd, qdd, jacobians=jacobians)
        i_td, i_to = 0, s.k_release - s.k_catch
        catch = problem.catch
        c[rows.catch:rows.catch + 3] = m.x[i_td] - catch
        c[rows.catch + 3:rows.catch + 6] = m.xd[i_td]
        c[rows.catch + 6:rows.catch + 9] = m.xdd[i_td]
        rel = m.xdd - GRAVITY  # (K, 3)
        carry_idx = np.arange(s.n_carry)
        c[rows.carry:rows.carry + s.n_carry] = (rel[carry_idx] * m.axis[carry_idx]).sum(axis=1)
        big_t = st.flight_time
        target = st.target if problem.target is None else problem.target
        c[rows.release:rows.release + 3] = rel[i_to]
        land = m.x[i_to] + m.xd[i_to] * big_t + 0.5 * GRAVITY * big_t**2
        c[rows.release + 3:rows.release + 6] = land - target
        taus = grid.knots[list(s.cone_knots)] - grid.knots[s.k_release]
        cone_idx = np.arange(i_to + 1, i_to + 1 + s.n_cone)
        ball = (m.x[i_to] + m.xd[i_to] * taus[:, None] + 0.5 * GRAVITY * taus[:, None] ** 2)
        d = ball - m.x[cone_idx]  # (n_cone, 3)
        dn = np.sqrt((d * d).sum(axis=1) + _CONE_EPS**2)
        e = m.axis[cone_idx]
        c[rows.cone:rows.cone + s.n_cone] = (d * e).sum(axis=1) - st.cos_cone * dn
        # torques
        tq_rows = rows.torque
        v = self._values
        for i, k in enumerate(self.torque_knots):
            sk = states[k]
            if jacobians:
                tau, dq, dv, da = self.dynamics.inverse_derivatives(sk[:NJ], sk[NJ:2 * NJ],
                                                                     sk[2 * NJ:])
                blk = self.b_torque[i]
                v[blk.start:blk.stop] = np.hstack([dq, dv, da]).ravel()
            else:
                tau = self.dynamics.inverse(sk[:NJ], sk[NJ:2 * NJ], sk[2 * NJ:])
            c[tq_rows + NJ * i:tq_rows + NJ * i + NJ] = tau
        if jacobians:
            self._kinematic_jacobians(m, d, dn, e, taus, i_td, i_to, cone_idx)
        return c

    def _kinematic_jacobians(self, m, d, dn, e, taus, i_td, i_to, cone_idx) -> None:
        st, v = self.settings, self._values
        z34 = np.zeros((3, NJ))
        # catch (9 x 12): [x; xd; xdd] over (q, qd, qdd)
        jc = np.block([[m.x_q[i_td], z34, z34],
                       [m.xd_q[i_td], m.xd_qd[i_td], z34],
                       [m.xdd_q[i_td], m.xdd_qd[i_td], m.xdd_qdd[i_td]]])
        v[self.b_catch.start:self.b_catch.stop] = jc.ravel()
        # carry rows: (xdd - g) . e
        for i, blk in enumerate(self.b_carry):
            rel = m.xdd[i] - GRAVITY
            row = np.concatenate([rel @ m.axis_q[i] + m.axis[i] @ m.xdd_q[i],
                                  m.axis[i] @ m.xdd_qd[i], m.axis[i] @ m.xdd_qdd[i]])
            v[blk.start:blk.stop] = row
        # release (6 x 12)
        big_t = st.flight_time
        jr = np.block([[m.xdd_q[i_to], m.xdd_qd[i_to], m.xdd_qdd[i_to]],
                       [m.x_q[i_to] + big_t * m.xd_q[i_to], big_t * m.xd_qd[i_to], z34]])
        v[self.b_release.start:self.b_release.stop] = jr.ravel()
        # cone rows: over (s_TO, u_TO .. u_{k-1}), q_k substituted (see _build_pattern)
        for i, blk in enumerate(self.b_cone):
            tau, j = taus[i], cone_idx[i]
            w = e[i] - st.cos_cone * d[i] / dn[i]  # dc/dd
            g_k = -w @ m.x_q[j] + d[i] @ m.axis_q[j]  # dc/dq_k
            dq_ds, dq_du = self._cone_maps[i]
            row_s = g_k @ dq_ds
            row_s[:NJ] += w @ (m.x_q[i_to] + tau * m.xd_q[i_to])
            row_s[NJ:2 * NJ] += w @ (tau * m.xd_qd[i_to])
            v[blk.start:blk.stop] = np.concatenate([row_s, g_k @ dq_du])

    def jacobian_data_linear(self) -> np.ndarray:
        """CSC data with the linear blocks only (nonlinear blocks zero): for projections."""
        v = self._values.copy()
        v[self.b_catch.start:] = 0.0
        return self.pattern.csc_data(v)

    def jacobian_data(self) -> np.ndarray:
        """CSC data of the constraint Jacobian (after :meth:`linear_values` and
        :meth:`evaluate` with jacobians)."""
        return self.pattern.csc_data(self._values)


def _cone_map(grid: TimeGrid, k0: int, k: int) -> tuple[np.ndarray, np.ndarray]:
    """d q_k / d s_k0 (4, 12) and d q_k / d (u_k0 .. u_{k-1}) (4, 4 (k - k0)) through the exact
    interval integration."""
    ds = np.eye(NS)  # d s_j / d s_k0
    du: list[np.ndarray] = []  # d s_j / d u_i for i < j
    for j in range(k0, k):
        a, b = transition(float(grid.h[j]))
        ds = a @ ds
        du = [a @ m for m in du] + [b]
    return ds[:NJ], np.hstack(du)[:NJ]


def _transition_pattern() -> list[np.ndarray]:
    """For each of the 12 state rows, the columns (within s_k) where A(h) is nonzero."""
    cols = []
    for i in range(NS):
        order, j = divmod(i, NJ)  # 0: q, 1: qd, 2: qdd
        cols.append(np.array([o * NJ + j for o in range(order, 3)]))
    return cols

"""An independent reference: the same NLP (same grid, same constraints) in CasADi, solved by IPOPT.

For the tests, the benchmarks and ``juggle plan --compare``; the kinematics and dynamics come
from :mod:`juggle.model.casadi_model` (written from the same model parameters as Pinocchio's,
and held to them by tests).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from juggle.model.casadi_model import CasadiModel, _ca
from juggle.model.robot import RobotModel
from juggle.planning import hull
from juggle.planning.constraints import incoming_direction
from juggle.planning.grid import TimeGrid
from juggle.planning.problem import (
    Q_MARGIN,
    SPEED_MARGIN,
    TORQUE_MARGIN,
    CatchThrowProblem,
    PlannerSettings,
)
from juggle.planning.trajectory import NJ, NS
from juggle.tracking.ballistics import GRAVITY


@dataclass(frozen=True)
class ReferenceResult:
    """IPOPT's answer: status text, success flag, variables, cost, wall time [s], iterations,
    and the multipliers of the constraints and of the variable bounds (to warm-start the next
    solve with)."""

    status: str
    success: bool
    z: np.ndarray
    cost: float
    time: float
    iterations: int
    lam_g: np.ndarray | None = None
    lam_x: np.ndarray | None = None


class ReferenceSolver:
    """The planner's NLP (:mod:`juggle.planning.transcription`) in CasADi, solved by IPOPT.

    The NLP is built once, with the problem data as parameters (start state, catch point,
    throw target, interval lengths), and expanded to CasADi's scalar graph (``expand``): a
    fair, fast IPOPT, like the compiled planners it stands for.
    """

    def __init__(self, robot: RobotModel, settings: PlannerSettings, expand: bool = True,
                 max_iter: int = 500, tol: float = 1e-8) -> None:
        self.model = CasadiModel(robot)
        self.settings = settings
        ca = _ca()
        st, shape, lim = settings, settings.shape, settings.limits
        n = shape.n_intervals
        s = ca.MX.sym("s", NS, n + 1)
        u = ca.MX.sym("u", NJ, n)
        p_s0, p_catch, p_target = ca.MX.sym("s0", NS), ca.MX.sym("catch", 3), ca.MX.sym("b", 3)
        p_h = ca.MX.sym("h", n)
        p_u, p_free = ca.MX.sym("u_in", 3), ca.MX.sym("align_free", 1)
        g, lbg, ubg = [], [], []

        def add(expr, lo, hi):
            g.append(expr)
            lbg.append(np.broadcast_to(lo, (expr.shape[0],)))
            ubg.append(np.broadcast_to(hi, (expr.shape[0],)))

        add(s[:, 0] - p_s0, 0.0, 0.0)
        cost = 0
        lam = st.jerk_weight
        for k in range(n):
            h = p_h[k]
            q, qd, qdd = s[:NJ, k], s[NJ:2 * NJ, k], s[2 * NJ:, k]
            nxt = ca.vertcat(q + h * qd + h * h / 2 * qdd + h**3 / 6 * u[:, k],
                             qd + h * qdd + h * h / 2 * u[:, k], qdd + h * u[:, k])
            add(s[:, k + 1] - nxt, 0.0, 0.0)
            cost += (h * ca.sumsqr(qdd) + h * h * ca.dot(qdd, u[:, k])
                     + (h**3 / 3 + lam * h) * ca.sumsqr(u[:, k]))
        rest = np.concatenate([st.rest_q, np.zeros(2 * NJ)])
        add(s[:, n], rest, rest)
        hull_lo, hull_hi = hull.bounds(lim, SPEED_MARGIN)
        for k in range(1, n):  # inner Bernstein points of position and speed (hull.py)
            q, qd, qdd = s[:NJ, k], s[NJ:2 * NJ, k], s[2 * NJ:, k]
            add(ca.vertcat(q + p_h[k] / 3 * qd, q - p_h[k - 1] / 3 * qd, qd + p_h[k] / 2 * qdd),
                hull_lo, hull_hi)

        def motion(k: int):
            return self.model.motion(s[:NJ, k], s[NJ:2 * NJ, k], s[2 * NJ:, k])

        x, xd, xdd, e_td = motion(shape.k_catch)
        add(ca.vertcat(x - p_catch, xd, xdd), 0.0, 0.0)
        # the catch alignment; without a predicted velocity u_in = 0 and align_free = 2 lifts it
        add(ca.dot(e_td, p_u) + p_free, st.cos_align, np.inf)
        gv = ca.DM(GRAVITY)
        for k in shape.carry_knots:
            _, _, xdd_k, e_k = motion(k)
            add(ca.dot(xdd_k - gv, e_k), st.a_min, np.inf)
        x_to, xd_to, xdd_to, _ = motion(shape.k_release)
        big_t = st.flight_time
        add(ca.vertcat(xdd_to - gv, x_to + xd_to * big_t + 0.5 * gv * big_t**2 - p_target),
            0.0, 0.0)
        kappa, theta = st.cone_slope, st.facet_angles
        for k in shape.cone_knots:
            tau = ca.sum1(p_h[shape.k_release:k])
            x_k, _, _, _ = motion(k)
            rot = self.model.frame(s[:NJ, k])
            d = x_to + xd_to * tau + 0.5 * gv * tau * tau - x_k
            for th in theta:
                face = kappa * rot[:, 2] - np.cos(th) * rot[:, 0] - np.sin(th) * rot[:, 1]
                add(ca.dot(face, d), 0.0, np.inf)
            add(ca.dot(rot[:, 2], d) - 0.5 * st.release_separation * tau * tau, 0.0, np.inf)
        for k in range(shape.k_catch, shape.k_release + shape.n_cone + 1):
            tq = self.model.inverse(s[:NJ, k], s[NJ:2 * NJ, k], s[2 * NJ:, k])
            add(tq, -TORQUE_MARGIN * lim.tau_max, TORQUE_MARGIN * lim.tau_max)
        # our layout is [s_0..s_N (12 each), u_0..u_{N-1}]; casadi reshapes column-major,
        # which for a (12, N+1) matrix is exactly knot after knot
        zvar = ca.vertcat(ca.reshape(s, -1, 1), ca.reshape(u, -1, 1))
        par = ca.vertcat(p_s0, p_catch, p_target, p_h, p_u, p_free)
        box_lo = np.concatenate([lim.q_min + Q_MARGIN, -SPEED_MARGIN * lim.qd_max, -lim.qdd_max])
        box_hi = np.concatenate([lim.q_max - Q_MARGIN, SPEED_MARGIN * lim.qd_max, lim.qdd_max])
        self._lbx = np.concatenate([np.tile(box_lo, n + 1), np.tile(-lim.qddd_max, n)])
        self._ubx = np.concatenate([np.tile(box_hi, n + 1), np.tile(lim.qddd_max, n)])
        for k in (0, n):
            self._lbx[NS * k:NS * (k + 1)], self._ubx[NS * k:NS * (k + 1)] = -np.inf, np.inf
        self._lbg, self._ubg = np.concatenate(lbg), np.concatenate(ubg)
        gexpr = ca.vertcat(*g)
        nlp = {"x": zvar, "p": par, "f": cost, "g": gexpr}
        opts = {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False, "ipopt.tol": tol,
                "ipopt.max_iter": max_iter, "ipopt.constr_viol_tol": 1e-9,
                "ipopt.linear_solver": "mumps", "expand": expand}
        self._solver = ca.nlpsol("ref", "ipopt", nlp, opts)
        # warm starts (replans): IPOPT from the previous primal-dual point, the barrier
        # started small and the point pushed off its bounds by little (IPOPT's options for
        # warm starts; with its defaults a warm start costs as many iterations as a cold one)
        warm_opts = {**opts, "ipopt.warm_start_init_point": "yes",
                     "ipopt.warm_start_bound_push": 1e-9, "ipopt.warm_start_bound_frac": 1e-9,
                     "ipopt.warm_start_slack_bound_push": 1e-9,
                     "ipopt.warm_start_slack_bound_frac": 1e-9,
                     "ipopt.warm_start_mult_bound_push": 1e-9, "ipopt.mu_init": 1e-6}
        self._opts = (nlp, warm_opts)
        self._warm_solver = None
        self._g = ca.Function("g", [zvar, par], [gexpr])

    def _params(self, problem: CatchThrowProblem, grid: TimeGrid) -> np.ndarray:
        if problem.flight_time is not None and problem.flight_time != self.settings.flight_time:
            raise ValueError(f"the IPOPT reference is built for flight_time "
                             f"{self.settings.flight_time:g} s, not {problem.flight_time:g} s")
        target = self.settings.target if problem.target is None else problem.target
        free = 2.0 if problem.incoming is None else 0.0
        return np.concatenate([problem.start_state, problem.catch, target, grid.h,
                               incoming_direction(problem), [free]])

    def constraints(self, z: np.ndarray, problem: CatchThrowProblem,
                    grid: TimeGrid) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The constraint values g(z) and their bounds (lbg, ubg), in the NLP's row order:
        init, continuity, final, hull, catch, align, carry, release, cone (with the
        separation), torque."""
        return (np.array(self._g(z, self._params(problem, grid))).ravel(), self._lbg,
                self._ubg)

    def solve(self, problem: CatchThrowProblem, grid: TimeGrid, z0: np.ndarray,
              warm: ReferenceResult | None = None) -> ReferenceResult:
        """IPOPT from the initial guess ``z0`` (the multiple-shooting layout); ``warm``: a
        previous result whose multipliers start a warm-started solve (IPOPT's warm-start
        options) from ``z0``."""
        args = dict(x0=z0, p=self._params(problem, grid), lbx=self._lbx, ubx=self._ubx,
                    lbg=self._lbg, ubg=self._ubg)
        solver = self._solver
        if warm is not None and warm.lam_g is not None and warm.lam_x is not None:
            if self._warm_solver is None:
                nlp, opts = self._opts
                self._warm_solver = _ca().nlpsol("ref_warm", "ipopt", nlp, opts)
            solver = self._warm_solver
            args.update(lam_g0=warm.lam_g, lam_x0=warm.lam_x)
        start = time.perf_counter()
        res = solver(**args)
        elapsed = time.perf_counter() - start
        stats = solver.stats()
        return ReferenceResult(stats["return_status"], bool(stats["success"]),
                               np.array(res["x"]).ravel(), float(res["f"]), elapsed,
                               int(stats.get("iter_count", -1)),
                               np.array(res["lam_g"]).ravel(), np.array(res["lam_x"]).ravel())

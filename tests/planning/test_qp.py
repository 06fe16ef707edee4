"""The planner's QP in its two forms, against an exact active-set solver (qpOASES)."""

import numpy as np
import pytest
import scipy.sparse as sp

from juggle.config import load_config
from juggle.planning.condensing import JerkMap
from juggle.planning.instances import random_instances
from juggle.planning.kkt import KKT_TOLERANCE, kkt_error
from juggle.planning.planner import Planner
from juggle.planning.problem import CatchThrowProblem, PlannerSettings
from juggle.planning.qp import POLISH_ROUNDS, SplineQP

CFG = load_config()


@pytest.fixture(scope="module")
def captured(robot):
    """The spline QPs of a cold solve and of two replans, each with the scaled matrices OSQP
    saw and the step it returned."""
    planner = Planner(robot, PlannerSettings.from_config(CFG))
    qp = planner.solver.qp
    out = []
    original = SplineQP.solve
    solves = []
    original_sqp = planner.solver.solve

    def sqp(problem, grid, *args, **kwargs):
        solves.append(problem)
        return original_sqp(problem, grid, *args, **kwargs)

    planner.solver.solve = sqp

    def solve(self, data, lam0=None, rounds=POLISH_ROUNDS, convex=False):
        res = original(self, data, lam0=lam0, rounds=rounds, convex=convex)
        if res.ok and self.last_scaled is not None:
            lq, uq, _ = self.last_scaled
            p = sp.csc_matrix((self._last_px, self._p_struct.indices, self._p_struct.indptr),
                              shape=self._p_struct.shape).toarray()
            a = sp.csc_matrix((self._last_ax, self._a_struct.indices, self._a_struct.indptr),
                              shape=self._a_struct.shape).toarray()
            out.append(dict(p=p + np.triu(p, 1).T, q=data.grad * self.d, a=a, lo=lq, hi=uq,
                            d=self.d.copy(), res=res, data=data, sm=planner.solver._sm,
                            problem=solves[-1]))
        return res

    SplineQP.solve = solve
    try:
        problem = random_instances(CFG, 1, seed=5)[0]
        plan = planner.plan(problem)
        for k in range(2):
            t0 = problem.t0 + 0.05 * (k + 1)
            q, qd, qdd = plan.trajectory.sample(t0)
            nxt = CatchThrowProblem(t0, q, qd, qdd, problem.t_catch + 0.002,
                                    problem.catch + np.array([0.003, -0.002, 0.0]),
                                    problem.target)
            plan = planner.plan(nxt, warm=plan)
            assert plan.ok
    finally:
        SplineQP.solve = original
        planner.solver.solve = original_sqp
    assert len(out) >= 5
    return planner, qp, out


def _qpoases(p, q, a, lo, hi):
    ca = pytest.importorskip("casadi")
    solver = ca.conic("s", "qpoases", {"h": ca.Sparsity.dense(*p.shape),
                                       "a": ca.Sparsity.dense(*a.shape)},
                      {"printLevel": "none"})
    r = solver(h=p, g=q, a=a, lba=np.maximum(lo, -1e20), uba=np.minimum(hi, 1e20),
               lbx=-1e20, ubx=1e20)
    return np.array(r["x"]).ravel(), np.array(r["lam_a"]).ravel()


def test_exact_spline_qp_steps_are_the_qp_solution(captured):
    _, _, out = captured
    exact = [o for o in out if o["res"].exact]
    assert len(exact) >= 0.8 * len(out)  # warm-started, nearly every QP is solved exactly
    for o in exact:
        x, y = _qpoases(o["p"], o["q"], o["a"], o["lo"], o["hi"])
        assert kkt_error(sp.csc_matrix(o["p"]), o["q"], sp.csc_matrix(o["a"]), o["lo"],
                         o["hi"], x, y) < 1e-9
        step = x * o["d"]
        # the QP is ill-conditioned (condition number ~1e6 in these variables): optimality to
        # KKT_TOLERANCE pins the step to about 1e-4 of its size
        err = np.linalg.norm(o["res"].step - step) / np.linalg.norm(step)
        assert err < 1e-3, err


def test_the_condensed_form_solves_the_same_qp(captured):
    """The dense jerk-space QP of the same data, its step mapped back to the control points,
    equals the spline QP's exact step (on QPs whose limits are all met: the halving rule for
    rough points depends on each form's scaling)."""
    planner, qp, out = captured
    solver = planner.solver
    from juggle.planning.sqp import _JerkSpace

    checked = 0
    for o in out:
        lo, hi = o["lo"][:qp.r_nl], o["hi"][:qp.r_nl]
        if not o["res"].exact or np.any(lo > 0) or np.any(hi < 0):
            continue
        data = o["data"]
        sm = o["sm"]
        js = _JerkSpace(sm, planner.settings.jerk_weight, planner.rows.knots)
        grid = sm.grid
        # the same Hessian, written in the jerks (exact on steps that keep the end state)
        hess_u = js.d_pinv.T @ data.hess @ js.d_pinv
        # plus curvature across the end-state rows, which the final rows pin anyway
        hess_u += 1e-3 * np.mean(np.diag(hess_u)) * (np.eye(js.d.shape[0])
                                                     - js.d @ js.d_pinv)
        # the rows' Jacobian in the jerks: a row depends on the jerks before its knots only
        taus = (grid.knots[list(planner.settings.shape.cone_knots)]
                - grid.knots[planner.settings.shape.k_release])
        rows = planner.rows
        jac_u = rows.evaluate(data.states[rows.knots], taus, o["problem"]).jac @ js.tk
        dense = solver.dense
        jm = JerkMap(grid, planner.settings.jerk_weight)
        dense.set_grid(jm.G, grid.h, np.diag(jm.hessian()))
        dense.reset()
        res = dense.solve(hess_u, js.d_pinv.T @ data.grad, jac_u, data,
                          solver.rest - data.states[-1], max_iter=4000)
        assert res.ok
        dc = js.d_pinv @ res.step
        if res.exact:
            err = np.linalg.norm(dc - o["res"].step) / np.linalg.norm(o["res"].step)
            assert err < 1e-4, err
            checked += 1
    assert checked >= 1


def test_kkt_error_is_zero_only_at_the_solution(captured):
    _, _, out = captured
    o = out[-1]
    p, a = sp.csc_matrix(o["p"]), sp.csc_matrix(o["a"])
    x, y = _qpoases(o["p"], o["q"], o["a"], o["lo"], o["hi"])
    assert kkt_error(p, o["q"], a, o["lo"], o["hi"], x, y) < 1e-9
    # a primal point moved off the solution, or multipliers of the wrong sign, are not
    assert kkt_error(p, o["q"], a, o["lo"], o["hi"], x * 1.01, y) > KKT_TOLERANCE
    wrong = y.copy()
    k = int(np.flatnonzero(np.abs(y) > 1e-6)[0])
    wrong[k] = -wrong[k]
    assert kkt_error(p, o["q"], a, o["lo"], o["hi"], x, wrong) > KKT_TOLERANCE
    assert kkt_error(p, o["q"], a, o["lo"], o["hi"], np.full_like(x, np.nan), y) == np.inf


def test_single_column_rows_are_merged_into_one_bound(captured):
    """Next to the fixed ends, the state, Bernstein and jerk rows of a joint move with one
    control point alone: the QP keeps one of them, with the tightest bounds."""
    _, qp, _ = captured
    assert qp._single_sorted.size > 0
    groups = np.split(qp._single_sorted, qp._single_groups[1:])
    assert max(g.size for g in groups) >= 5

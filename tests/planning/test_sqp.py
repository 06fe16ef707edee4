"""The SQP's pieces: the convexification on the kinematic window, and the trust region of
new plans."""

import numpy as np
import pytest

from juggle.config import load_config
from juggle.planning.instances import random_instances
from juggle.planning.planner import Planner
from juggle.planning.problem import PlannerSettings
from juggle.planning.spline import SplineMap

CFG = load_config()


@pytest.fixture(scope="module")
def planner(robot):
    return Planner(robot, PlannerSettings.from_config(CFG))


@pytest.fixture(scope="module")
def window_case(planner):
    """The solver set up on a real grid: the cost Hessian, and an indefinite curvature on
    the window as the task rows bring it."""
    problem = random_instances(CFG, 1, seed=3)[0]
    grid = planner.grid_for(problem)
    solver = planner.solver
    sm = SplineMap(grid, planner.settings.jerk_weight)
    hc = solver.cost_hessian(sm)
    solver.qp.set_grid(sm, np.diag(hc))
    solver._prepare_window(hc)
    return solver, hc


def _indefinite(solver, hc, rng, scale):
    win = solver._win
    g = rng.normal(size=(win.size, win.size))
    r = hc.copy()
    r[np.ix_(win, win)] += scale * (g + g.T) * float(np.mean(np.diag(hc)[win]))
    return r


def test_a_positive_definite_hessian_is_left_alone(window_case):
    solver, hc = window_case
    m = solver.rows.n_rows
    lo, hi = np.zeros(m), np.ones(m)
    fixed, bad = solver._convexify(hc, np.zeros((m, hc.shape[0])), lo, hi, None)
    assert bad == 0 and fixed is hc


def test_the_window_schur_complement_decides_definiteness(window_case, rng):
    solver, hc = window_case
    for scale in (1e-3, 0.05, 0.5):
        r = _indefinite(solver, hc, rng, scale)
        d = solver.qp.d
        rs = r * d[:, None] * d[None, :]
        full_pd = np.linalg.eigvalsh(0.5 * (rs + rs.T)).min() > 0
        schur_pd = np.linalg.eigvalsh(solver._window_schur(r, damped=False)).min() > 0
        assert full_pd == schur_pd
        # the per-grid elimination equals the direct one
        np.testing.assert_allclose(solver._window_schur(r, damped=False),
                                   solver._window_schur(r, damped=True), atol=1e-9)


def test_convexified_on_the_working_set_keeps_the_reduced_hessian(window_case, rng):
    """Negative curvature along the working set's gradients only (the reduced Hessian on
    their null space positive definite): the result is positive definite, differs from r in
    the window block only, and keeps the reduced Hessian (Newton's step on the working
    set)."""
    solver, hc = window_case
    win = solver._win
    d = solver.qp.d
    dw = d[win]
    n, m = hc.shape[0], solver.rows.n_rows
    out = np.setdiff1d(np.arange(n), win)
    for k in (1, 5, 20):
        a = rng.normal(size=(k, win.size))  # the gradients, in the QP's scaled variables
        y, _ = np.linalg.qr(a.T)
        r = hc.copy()
        r[np.ix_(win, win)] -= 50.0 * (y @ y.T) / dw[:, None] / dw[None, :]
        jac = np.zeros((m, n))
        jac[:k, win] = a / dw[None, :]
        lo, hi = np.zeros(m), np.ones(m)
        hi[:k] = 0.0  # equality rows: the working set
        fixed, bad = solver._convexify(r, jac, lo, hi, None)
        assert solver._how == "active" and bad > 0
        assert np.linalg.eigvalsh(0.5 * (fixed + fixed.T)).min() > 0
        np.testing.assert_array_equal(fixed[np.ix_(out, out)], r[np.ix_(out, out)])
        np.testing.assert_array_equal(fixed[np.ix_(out, win)], r[np.ix_(out, win)])
        q, _ = np.linalg.qr((jac[:k] * d[None, :]).T, mode="complete")
        z = q[:, k:]
        rs, fs = r * d[:, None] * d[None, :], fixed * d[:, None] * d[None, :]
        np.testing.assert_allclose(z.T @ fs @ z, z.T @ rs @ z, atol=1e-9 * np.abs(rs).max())


def test_without_a_working_set_the_window_is_modified(window_case, rng):
    solver, hc = window_case
    n, m = hc.shape[0], solver.rows.n_rows
    r = _indefinite(solver, hc, rng, 0.5)
    fixed, bad = solver._convexify(r, np.zeros((m, n)), np.zeros(m), np.ones(m), None)
    assert solver._how == "window" and bad > 0
    assert np.linalg.eigvalsh(0.5 * (fixed + fixed.T)).min() > 0


def test_new_plans_take_steps_within_the_trust_region(planner):
    """planner.max_step caps how far one SQP iteration of a new plan moves a control point;
    replans (small steps anyway) are not capped."""
    solver = planner.solver
    cap = planner.settings.max_step
    assert cap > 0
    moves = []
    original = solver._step

    def step(*args, **kwargs):
        out = original(*args, **kwargs)
        if out.accepted:
            moves.append(out.alpha * float(np.abs(out.dc).max()))
        return out

    solver._step = step
    try:
        for problem in random_instances(CFG, 3, seed=5):
            plan = planner.plan(problem)
            assert plan.ok
    finally:
        del solver._step
    assert moves and max(moves) <= cap * (1 + 1e-9)
    assert max(moves) > 0.5 * cap  # the cap binds on the first steps from the cold guess

"""The spline QP's Hessian made positive definite on the kinematic window, and the condensed
QP's eigenvalue floor (juggle/planning/convexify.py), on a real grid of the planner."""

import numpy as np
import pytest

from juggle.config import load_config
from juggle.planning.convexify import ACTIVE, PD, WINDOW, WindowConvexifier, convexify_dense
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
    cvx = WindowConvexifier(hc.shape[0], solver.cvx.window)
    cvx.set_grid(hc, solver.qp.d)
    return cvx, hc


def _indefinite(cvx, hc, rng, scale):
    win = cvx.window
    g = rng.normal(size=(win.size, win.size))
    r = hc.copy()
    r[np.ix_(win, win)] += scale * (g + g.T) * float(np.mean(np.diag(hc)[win]))
    return r


def test_a_positive_definite_hessian_is_left_alone(window_case):
    cvx, hc = window_case
    m = 10
    fixed, bad = cvx.convexify(hc, np.zeros((m, hc.shape[0])), np.zeros(m, dtype=bool))
    assert bad == 0 and fixed is hc and cvx.how == PD


def test_the_window_schur_complement_decides_definiteness(window_case, rng):
    cvx, hc = window_case
    for scale in (1e-3, 0.05, 0.5):
        r = _indefinite(cvx, hc, rng, scale)
        d = cvx.d
        rs = r * d[:, None] * d[None, :]
        full_pd = np.linalg.eigvalsh(0.5 * (rs + rs.T)).min() > 0
        schur_pd = np.linalg.eigvalsh(cvx.schur(r, damped=False)).min() > 0
        assert full_pd == schur_pd
        # the per-grid elimination equals the direct one
        np.testing.assert_allclose(cvx.schur(r, damped=False), cvx.schur(r, damped=True),
                                   atol=1e-9)


def test_convexified_on_the_working_set_keeps_the_reduced_hessian(window_case, rng):
    """Negative curvature along the working set's gradients only (the reduced Hessian on
    their null space positive definite): the result is positive definite, differs from r in
    the window block only, and keeps the reduced Hessian (Newton's step on the working
    set)."""
    cvx, hc = window_case
    win = cvx.window
    d = cvx.d
    dw = d[win]
    n, m = hc.shape[0], 40
    out = np.setdiff1d(np.arange(n), win)
    for k in (1, 5, 20):
        a = rng.normal(size=(k, win.size))  # the gradients, in the QP's scaled variables
        y, _ = np.linalg.qr(a.T)
        r = hc.copy()
        r[np.ix_(win, win)] -= 50.0 * (y @ y.T) / dw[:, None] / dw[None, :]
        jac = np.zeros((m, n))
        jac[:k, win] = a / dw[None, :]
        working = np.arange(m) < k
        fixed, bad = cvx.convexify(r, jac, working)
        assert cvx.how == ACTIVE and bad > 0
        assert np.linalg.eigvalsh(0.5 * (fixed + fixed.T)).min() > 0
        np.testing.assert_array_equal(fixed[np.ix_(out, out)], r[np.ix_(out, out)])
        np.testing.assert_array_equal(fixed[np.ix_(out, win)], r[np.ix_(out, win)])
        q, _ = np.linalg.qr((jac[:k] * d[None, :]).T, mode="complete")
        z = q[:, k:]
        rs, fs = r * d[:, None] * d[None, :], fixed * d[:, None] * d[None, :]
        np.testing.assert_allclose(z.T @ fs @ z, z.T @ rs @ z, atol=1e-9 * np.abs(rs).max())


def test_without_a_working_set_the_window_is_modified(window_case, rng):
    cvx, hc = window_case
    n, m = hc.shape[0], 10
    r = _indefinite(cvx, hc, rng, 0.5)
    fixed, bad = cvx.convexify(r, np.zeros((m, n)), np.zeros(m, dtype=bool))
    assert cvx.how == WINDOW and bad > 0
    assert np.linalg.eigvalsh(0.5 * (fixed + fixed.T)).min() > 0
    # only the window block changed
    out = np.setdiff1d(np.arange(n), cvx.window)
    np.testing.assert_array_equal(fixed[np.ix_(out, out)], r[np.ix_(out, out)])


def test_the_window_must_be_contiguous():
    with pytest.raises(ValueError, match="contiguous"):
        WindowConvexifier(10, np.array([1, 2, 4]))


def test_the_condensed_floor_keeps_definite_hessians_and_fixes_the_rest(rng):
    d = rng.uniform(0.5, 2.0, size=6)
    g = rng.normal(size=(6, 6))
    pd = g @ g.T + np.eye(6)
    same, bad = convexify_dense(pd, d)
    assert same is pd and bad == 0
    w = np.array([-3.0, -1e-3, 0.5, 1.0, 2.0, 4.0])
    q, _ = np.linalg.qr(g)
    rs = (q * w) @ q.T  # the scaled Hessian, two negative eigenvalues
    r = rs / d[:, None] / d[None, :]
    fixed, bad = convexify_dense(r, d)
    assert bad == 2
    ev = np.linalg.eigvalsh(fixed * d[:, None] * d[None, :])
    np.testing.assert_allclose(np.sort(ev), np.sort([0.03, 1e-5, 0.5, 1.0, 2.0, 4.0]),
                               rtol=1e-9, atol=1e-12)

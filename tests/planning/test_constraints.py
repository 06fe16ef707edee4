"""The nonlinear rows: Jacobian and Lagrangian Hessian against finite differences."""

import numpy as np
import pytest

from juggle.config import load_config
from juggle.model.knots import KnotModel
from juggle.planning.constraints import TaskRows
from juggle.planning.problem import CatchThrowProblem, PlannerSettings
from tests.conftest import random_states

CFG = load_config()


@pytest.fixture(scope="module", params=["compiled", "numpy"])
def rows(robot, request):
    st = PlannerSettings.from_config(CFG)
    return TaskRows(st.shape, st, KnotModel(robot, request.param))


def _point(robot, rows, rng):
    q, qd, qdd = random_states(robot, rng, rows.n_knots)
    states = np.hstack([q, qd, qdd])
    n = rows.shape.n_cone
    taus = 0.06 * (np.arange(1, n + 1) / n) ** 2
    rest = np.array(CFG.robot.rest_q)
    problem = CatchThrowProblem(0.0, rest, np.zeros(4), np.zeros(4), 0.6,
                                np.array([0.45, 0.0, 1.0]),
                                incoming=np.array([-0.9, -1.2, -4.4]))  # with the align row
    return states, taus, problem


def _central_difference(f, x, h=1e-6):
    """d f / d x (m, n) by central differences; ``f`` maps an (n,) vector to an (m,) one."""
    cols = []
    for i in range(x.size):
        e = np.zeros(x.size)
        e[i] = h
        cols.append((f(x + e) - f(x - e)) / (2 * h))
    return np.stack(cols, axis=1)


def test_jacobian_matches_finite_differences(robot, rows, rng):
    states, taus, problem = _point(robot, rows, rng)
    jac = rows.evaluate(states, taus, problem, order=1).jac
    fd = _central_difference(
        lambda x: rows.evaluate(x.reshape(states.shape), taus, problem, order=0).c,
        states.ravel())
    scale = np.maximum(1.0, np.abs(fd).max(axis=1, keepdims=True))
    assert np.max(np.abs(fd - jac) / scale) < 1e-6


def test_hessian_matches_finite_differences_of_the_jacobian(robot, rows, rng):
    states, taus, problem = _point(robot, rows, rng)
    lam = rng.normal(size=rows.n_rows)
    lam[rows.rows.torque] = 0.0  # the torque rows' curvature is left out by design
    hess = rows.evaluate(states, taus, problem, order=2, lam=lam).hess
    assert np.allclose(hess, hess.T, atol=1e-9)
    fd = _central_difference(
        lambda x: lam @ rows.evaluate(x.reshape(states.shape), taus, problem, order=1).jac,
        states.ravel())
    scale = max(1.0, np.abs(fd).max())
    assert np.max(np.abs(fd - hess)) < 1e-5 * scale

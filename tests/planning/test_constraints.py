"""The nonlinear rows: Jacobian and Lagrangian Hessian against finite differences."""

import numpy as np
import pytest

from juggle.config import load_config
from juggle.model.chain import ChainKinematics
from juggle.model.dynamics import Dynamics
from juggle.planning.constraints import TaskRows
from juggle.planning.problem import CatchThrowProblem, PlannerSettings
from tests.conftest import random_states

CFG = load_config()


@pytest.fixture(scope="module")
def rows(robot):
    st = PlannerSettings.from_config(CFG)
    return TaskRows(st.shape, st, ChainKinematics(robot), Dynamics(robot))


def _point(robot, rows, rng):
    q, qd, qdd = random_states(robot, rng, rows.n_knots)
    states = np.hstack([q, qd, qdd])
    n = rows.shape.n_cone
    taus = 0.06 * (np.arange(1, n + 1) / n) ** 2
    rest = np.array(CFG.robot.rest_q)
    problem = CatchThrowProblem(0.0, rest, np.zeros(4), np.zeros(4), 0.6,
                                np.array([0.45, 0.0, 1.0]))
    return states, taus, problem


def test_jacobian_matches_finite_differences(robot, rows, rng):
    states, taus, problem = _point(robot, rows, rng)
    jac = rows.evaluate(states, taus, problem, order=1).jac
    h = 1e-6
    flat = states.ravel()
    fd = np.empty_like(jac)
    for i in range(flat.size):
        e = np.zeros(flat.size)
        e[i] = h
        up = rows.evaluate((flat + e).reshape(states.shape), taus, problem, order=0).c
        dn = rows.evaluate((flat - e).reshape(states.shape), taus, problem, order=0).c
        fd[:, i] = (up - dn) / (2 * h)
    scale = np.maximum(1.0, np.abs(fd).max(axis=1, keepdims=True))
    assert np.max(np.abs(fd - jac) / scale) < 1e-6


def test_hessian_matches_finite_differences_of_the_jacobian(robot, rows, rng):
    states, taus, problem = _point(robot, rows, rng)
    lam = rng.normal(size=rows.n_rows)
    lam[rows.rows.torque] = 0.0  # the torque rows' curvature is left out by design
    hess = rows.evaluate(states, taus, problem, order=2, lam=lam).hess
    assert np.allclose(hess, hess.T, atol=1e-9)
    h = 1e-6
    flat = states.ravel()
    fd = np.empty_like(hess)
    for i in range(flat.size):
        e = np.zeros(flat.size)
        e[i] = h
        up = rows.evaluate((flat + e).reshape(states.shape), taus, problem, order=1).jac
        dn = rows.evaluate((flat - e).reshape(states.shape), taus, problem, order=1).jac
        fd[:, i] = lam @ (up - dn) / (2 * h)
    scale = max(1.0, np.abs(fd).max())
    assert np.max(np.abs(fd - hess)) < 1e-5 * scale

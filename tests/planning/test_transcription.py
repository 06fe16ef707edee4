"""The NLP transcription: Jacobians against finite differences, the CasADi reference model
against Pinocchio."""

import numpy as np
import pytest
import scipy.sparse as sp

from juggle.config import load_config
from juggle.model.dynamics import Dynamics
from juggle.model.kinematics import Kinematics
from juggle.planning.planner import Planner
from juggle.planning.problem import CatchThrowProblem, PlannerSettings

CFG = load_config()


@pytest.fixture(scope="module")
def planner(robot):
    return Planner(robot, PlannerSettings.from_config(CFG))


def _problem():
    rest = np.array(CFG.robot.rest_q)
    return CatchThrowProblem(0.0, rest, np.zeros(4), np.zeros(4), 0.6, np.array([0.45, 0.0, 1.0]))


def test_constraint_jacobian_matches_finite_differences(planner, rng):
    tr, pr = planner.tr, _problem()
    grid = planner.grid_for(pr)
    z = planner.initial_guess(pr, grid) + rng.normal(size=tr.n_vars) * 0.01
    tr.linear_values(grid)
    tr.evaluate(z, grid, pr)
    jac = sp.csc_matrix((tr.jacobian_data(), tr.A.indices, tr.A.indptr), shape=tr.A.shape)
    jac = jac.toarray()
    h = 1e-6
    fd = np.empty_like(jac)
    for i in range(tr.n_vars):
        e = np.zeros(tr.n_vars)
        e[i] = h
        fd[:, i] = (tr.evaluate(z + e, grid, pr, jacobians=False)
                    - tr.evaluate(z - e, grid, pr, jacobians=False)) / (2 * h)
    scale = np.maximum(1.0, np.abs(fd).max(axis=1, keepdims=True))
    rows = tr.rows
    other = np.r_[0:rows.cone, rows.torque:rows.total]
    assert np.max(np.abs(fd - jac)[other] / scale[other]) < 1e-6
    # The cone rows are written over the release state and the jerks after it (q_k
    # substituted through the exact integration): they equal the true derivative along every
    # direction that keeps the continuity rows, which is where every QP step goes.
    for _ in range(5):
        du = rng.normal(size=(tr.n_intervals, 4))
        ds = np.zeros((tr.n_intervals + 1, 12))
        ds[0] = rng.normal(size=12) * 0.1
        for k in range(tr.n_intervals):
            hk = grid.h[k]
            q, qd, qdd = ds[k, :4], ds[k, 4:8], ds[k, 8:]
            ds[k + 1] = np.concatenate([q + hk * qd + hk**2 / 2 * qdd + hk**3 / 6 * du[k],
                                        qd + hk * qdd + hk**2 / 2 * du[k], qdd + hk * du[k]])
        dz = tr.join(ds, du)
        dz /= np.abs(dz).max()
        along = (tr.evaluate(z + h * dz, grid, pr, jacobians=False)
                 - tr.evaluate(z - h * dz, grid, pr, jacobians=False)) / (2 * h)
        cone = slice(rows.cone, rows.torque)
        np.testing.assert_allclose((jac @ dz)[cone], along[cone], rtol=1e-5, atol=1e-6)


def test_cost_matrix_equals_the_cost_function(planner, rng):
    tr, pr = planner.tr, _problem()
    grid = planner.grid_for(pr)
    z = rng.normal(size=tr.n_vars)
    p = sp.csc_matrix((tr.cost_values(grid), tr.P.indices, tr.P.indptr), shape=tr.P.shape)
    p = p + sp.triu(p, 1).T
    assert 0.5 * z @ (p @ z) == pytest.approx(tr.cost(z, grid), rel=1e-12)


def test_casadi_reference_model_equals_pinocchio(robot, rng):
    from juggle.planning.reference import CasadiModel

    cm, kin, dyn = CasadiModel(robot), Kinematics(robot), Dynamics(robot)
    for _ in range(20):
        q, qd, qdd = rng.uniform(-1.5, 1.5, 4), rng.normal(size=4) * 3, rng.normal(size=4) * 30
        x, xd, xdd, e = (np.array(v).ravel() for v in cm.motion(q, qd, qdd))
        s = kin.state(q, qd, qdd)
        for a, b in ((x, s.x), (xd, s.xd), (xdd, s.xdd), (e, s.axis)):
            np.testing.assert_allclose(a, b, atol=1e-12)
        np.testing.assert_allclose(np.array(cm.inverse(q, qd, qdd)).ravel(),
                                   dyn.inverse(q, qd, qdd), atol=1e-10)

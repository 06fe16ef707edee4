"""The NLP as stated: our rows equal the CasADi reference's rows, and the CasADi model equals
Pinocchio."""

from dataclasses import replace

import numpy as np
import pytest

from juggle.config import load_config
from juggle.model.dynamics import Dynamics
from juggle.model.kinematics import Kinematics
from juggle.planning.condensing import JerkMap
from juggle.planning.planner import Planner
from juggle.planning.problem import CatchThrowProblem, PlannerSettings

CFG = load_config()


@pytest.fixture(scope="module")
def planner(robot):
    return Planner(robot, PlannerSettings.from_config(CFG))


def _problem():
    rest = np.array(CFG.robot.rest_q)
    return CatchThrowProblem(0.0, rest, np.zeros(4), np.zeros(4), 0.6, np.array([0.45, 0.0, 1.0]))


def test_reference_rows_equal_ours(robot, planner, rng):
    from juggle.planning.reference import ReferenceSolver

    pr = replace(_problem(), incoming=np.array([-1.0, -1.2, -4.4]))  # with the alignment row
    grid = planner.grid_for(pr)
    _, u = planner.initial_guess(pr, grid)
    u = u + rng.normal(scale=50.0, size=u.shape)
    jm = JerkMap(grid, planner.settings.jerk_weight)
    states = jm.states(pr.start_state, u)
    z = planner.tr.join(states, u)
    ref = ReferenceSolver(robot, planner.settings, expand=False)
    g, lbg, ubg = ref.constraints(z, pr, grid)
    n = grid.h.size
    linear = 12 * (n + 2) + 12 * (n - 1)  # init, continuity, final, hull
    np.testing.assert_allclose(g[:12 * (n + 1)], 0.0, atol=1e-9)
    rows = planner.rows
    taus = grid.knots[list(planner.settings.shape.cone_knots)] - grid.t_release
    ours = rows.evaluate(states[rows.knots], taus, pr, order=0).c
    lo, hi = rows.bounds(pr)
    np.testing.assert_allclose(g[linear:], ours, atol=1e-9)
    np.testing.assert_array_equal(lbg[linear:], lo)
    np.testing.assert_array_equal(ubg[linear:], hi)


def test_condensed_cost_equals_the_transcription_cost(planner, rng):
    pr = _problem()
    grid = planner.grid_for(pr)
    u = rng.normal(scale=200.0, size=(grid.h.size, 4))
    jm = JerkMap(grid, planner.settings.jerk_weight)
    z = planner.tr.join(jm.states(pr.start_state, u), u)
    assert jm.cost(pr.start_state, u) == pytest.approx(planner.tr.cost(z, grid), rel=1e-12)
    assert planner.tr.violations(z, grid, pr)["continuity"] < 1e-9


def test_casadi_reference_model_equals_pinocchio(robot, rng):
    from juggle.planning.reference import CasadiModel

    cm, kin, dyn = CasadiModel(robot), Kinematics(robot), Dynamics(robot)
    for _ in range(20):
        q, qd, qdd = rng.uniform(-1.5, 1.5, 4), rng.normal(size=4) * 3, rng.normal(size=4) * 30
        x, xd, xdd, e = (np.array(v).ravel() for v in cm.motion(q, qd, qdd))
        s = kin.state(q, qd, qdd)
        for a, b in ((x, s.x), (xd, s.xd), (xdd, s.xdd), (e, s.axis)):
            np.testing.assert_allclose(a, b, atol=1e-12)
        np.testing.assert_allclose(np.array(cm.frame(q)), kin.pose(q).rotation, atol=1e-12)
        np.testing.assert_allclose(np.array(cm.inverse(q, qd, qdd)).ravel(),
                                   dyn.inverse(q, qd, qdd), atol=1e-10)


def test_reference_warm_start_resumes_from_its_solution(robot, planner):
    """IPOPT warm-started (its warm-start options, its own multipliers) from its solution of
    the same problem stays there, in a few iterations instead of a cold solve's ~30."""
    from juggle.planning.reference import ReferenceSolver

    pr = _problem()
    grid = planner.grid_for(pr)
    ref = ReferenceSolver(robot, planner.settings)
    cold = ref.solve(pr, grid, planner.tr.join(*planner.initial_guess(pr, grid)))
    assert cold.success and cold.lam_g is not None and cold.lam_x is not None
    warm = ref.solve(pr, grid, cold.z, warm=cold)
    assert warm.success, warm.status
    assert abs(warm.cost - cold.cost) <= 1e-6 * cold.cost
    assert warm.iterations < cold.iterations // 2, (warm.iterations, cold.iterations)

"""The planner end to end: random instances checked densely, infeasible ones refused, and the
same NLP solved by IPOPT (the reference solver) for the cost."""

import numpy as np
import pytest

from juggle.config import load_config
from juggle.model.kinematics import Kinematics
from juggle.planning.condensing import JerkMap
from juggle.planning.instances import random_instances
from juggle.planning.planner import Planner
from juggle.planning.problem import CatchThrowProblem, PlannerSettings
from juggle.planning.sqp import CONVERGED, FAILED
from juggle.planning.verify import TASK_TOLERANCE
from juggle.tracking.ballistics import GRAVITY

CFG = load_config()
N_INSTANCES = 20  # the issue: at least 20 random instances against IPOPT


@pytest.fixture(scope="module")
def planner(robot):
    return Planner(robot, PlannerSettings.from_config(CFG))


@pytest.fixture(scope="module")
def solved(planner):
    problems = random_instances(CFG, N_INSTANCES, seed=11)
    return [(p, planner.plan(p)) for p in problems]


def test_random_instances_converge_and_hold_every_constraint_densely(planner, solved, robot):
    kin = Kinematics(robot)
    lim = planner.settings.limits
    for problem, plan in solved:
        assert plan.status == CONVERGED, plan.stats.message
        assert plan.ok and plan.stats.violation <= planner.settings.tolerance
        check = plan.verification
        assert check.ok and check.task_ok, check.excess
        traj = plan.trajectory
        # starts at the given state, ends at rest at the rest configuration
        q, qd, qdd = traj.sample(problem.t0)
        np.testing.assert_allclose(np.concatenate([q, qd, qdd]), problem.start_state,
                                   atol=1e-9)
        np.testing.assert_allclose(traj.states[-1, :4], CFG.robot.rest_q, atol=1e-4)
        np.testing.assert_allclose(traj.states[-1, 4:], 0.0, atol=1e-4)
        # an independent dense look, every millisecond: joint limits, the catch and release
        t = np.arange(traj.t_start, traj.t_end, 1e-3)
        qs, qds, qdds, _ = traj.sample_many(t)
        assert np.all(qs <= lim.q_max + 1e-6) and np.all(qs >= lim.q_min - 1e-6)
        assert np.all(np.abs(qds) <= lim.qd_max * (1 + 1e-3))
        assert np.all(np.abs(qdds) <= lim.qdd_max * (1 + 1e-3))
        catch = kin.state(*traj.sample(traj.t_catch))
        assert np.linalg.norm(catch.x - problem.catch) < TASK_TOLERANCE["catch_position"]
        assert np.linalg.norm(catch.xd) < TASK_TOLERANCE["catch_velocity"]
        release = kin.state(*traj.sample(traj.t_release))
        assert np.linalg.norm(release.xdd - GRAVITY) < TASK_TOLERANCE["release_acceleration"]
        big_t = planner.settings.flight_time
        land = release.x + release.xd * big_t + 0.5 * GRAVITY * big_t**2
        assert np.linalg.norm(land - problem.target) < TASK_TOLERANCE["release_target"]
        # the ball path the plan reports is the ballistic one from the release
        np.testing.assert_allclose(plan.ball_path(np.array([traj.t_release + big_t]))[0],
                                   problem.target, atol=TASK_TOLERANCE["release_target"])


def test_sqp_matches_ipopt_on_the_same_nlp(planner, solved, robot):
    from juggle.planning.reference import ReferenceSolver

    ref = ReferenceSolver(robot, planner.settings)
    compared = 0
    for problem, plan in solved:
        grid = plan.grid
        u0 = planner.fit_jerks(problem, grid, planner.initial_states(problem, grid))
        jm = JerkMap(grid, planner.settings.jerk_weight)
        z0 = planner.tr.join(jm.states(problem.start_state, u0), u0)
        res = ref.solve(problem, grid, z0)
        assert res.success, res.status
        assert plan.stats.violation <= 1e-4
        gap = (plan.stats.cost - res.cost) / res.cost
        assert gap <= 0.01, f"SQP cost {plan.stats.cost:.6g} vs IPOPT {res.cost:.6g}"
        if gap < -0.01:
            # a better local minimum than IPOPT found from the cold guess: IPOPT started at
            # the SQP's solution must stay there (it is a minimum of the same NLP)
            z = planner.tr.join(plan.trajectory.states, plan.trajectory.jerks)
            again = ref.solve(problem, grid, z)
            assert again.success and abs(again.cost - plan.stats.cost) <= 1e-4 * res.cost
        compared += 1
    assert compared >= 20


def test_a_catch_out_of_reach_fails_without_a_trajectory(planner):
    rest = np.array(CFG.robot.rest_q)
    far = CatchThrowProblem(0.0, rest, np.zeros(4), np.zeros(4), 0.7,
                            np.array([2.5, 0.0, CFG.catch.plane_z]))
    plan = planner.plan(far)
    assert plan.status == FAILED and plan.trajectory is None and not plan.ok
    assert "out of reach" in plan.stats.message


def test_too_little_time_fails_without_a_trajectory(planner):
    rest = np.array(CFG.robot.rest_q)
    soon = CatchThrowProblem(0.0, rest, np.zeros(4), np.zeros(4), 0.15,
                             np.array([0.6, -0.25, CFG.catch.plane_z]))
    plan = planner.plan(soon)
    assert plan.status == FAILED and plan.trajectory is None and not plan.ok
    with pytest.raises(ValueError):
        plan.ball_path(np.array([1.0]))
    # a catch before the start is refused before any solving
    before = CatchThrowProblem(1.0, rest, np.zeros(4), np.zeros(4), 0.9,
                               np.array([0.6, -0.25, CFG.catch.plane_z]))
    assert planner.plan(before).status == FAILED

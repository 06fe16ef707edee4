"""The planner end to end: random instances checked densely, infeasible ones refused, and the
same NLP solved by IPOPT (the reference solver) for the cost."""

from dataclasses import replace

import numpy as np
import pytest

from juggle.config import load_config
from juggle.model import wam4
from juggle.model.kinematics import Kinematics
from juggle.planning.condensing import JerkMap
from juggle.planning.instances import random_instances
from juggle.planning.planner import Planner
from juggle.planning.problem import CatchThrowProblem, PlannerSettings
from juggle.planning.sqp import CONVERGED, FAILED
from juggle.planning.verify import TASK_TOLERANCE, verify
from juggle.tracking.ballistics import GRAVITY

CFG = load_config()
N_INSTANCES = 20  # the issue: at least 20 random instances against IPOPT


@pytest.fixture(scope="module")
def planner(robot):
    planner = Planner(robot, PlannerSettings.from_config(CFG))
    assert planner.knots.backend == "compiled", planner.knots.reason  # CI has a C compiler
    return planner


@pytest.fixture(scope="module")
def solved(planner):
    problems = random_instances(CFG, N_INSTANCES, seed=11)
    return [(p, planner.plan(p)) for p in problems]


# the paper's problem (eqs. 1-5): no release separation beyond the cone, the funnel's own
# 27 deg cone, the 60 ms release window the planner issue was verified with (the instances
# give no incoming velocity, so the catch alignment is off too)
PAPER = load_config(None, ["planner.release_separation=0", "planner.cone_time=0.06",
                           "planner.cone_half_angle=27"])


@pytest.fixture(scope="module")
def paper_planner(robot):
    return Planner(robot, PlannerSettings.from_config(PAPER))


@pytest.fixture(scope="module")
def paper_solved(paper_planner):
    problems = random_instances(PAPER, N_INSTANCES, seed=11)
    return [(p, paper_planner.plan(p)) for p in problems]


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



def test_the_thrown_ball_stays_off_the_funnel_walls(planner, solved, robot):
    """The release cone (24 deg) sits inside the walls' 27 deg cone, where a ball centre
    touches them: checked every 0.5 ms over the release window, each plan's ball stays at
    least 1 deg inside it (with the release cone at 27 deg these plans went 0.4-0.9 deg
    beyond, and in the simulation a third of the throws grazed the wall)."""
    walls = replace(planner.settings, cos_cone=float(np.cos(wam4.FUNNEL_HALF_ANGLE)))
    for problem, plan in solved:
        check = verify(plan.trajectory, problem, walls, Kinematics(robot), None, step=5e-4,
                       knots=planner.knots)
        assert check.excess["cone"] < -np.deg2rad(1.0), np.rad2deg(check.excess["cone"])

def _ipopt_gaps(planner, solved, robot):
    """(SQP cost - IPOPT cost) / IPOPT cost per instance, IPOPT from the SQP's initial guess."""
    from juggle.planning.reference import ReferenceSolver

    ref = ReferenceSolver(robot, planner.settings)
    gaps = []
    for problem, plan in solved:
        assert plan.status == CONVERGED and plan.stats.violation <= 1e-4
        grid = plan.grid
        res = ref.solve(problem, grid, planner.tr.join(*planner.initial_guess(problem, grid)))
        assert res.success, res.status
        gaps.append((plan.stats.cost - res.cost) / res.cost)
    return np.array(gaps)


def test_with_the_release_separation_the_sqp_mostly_finds_ipopts_minimum(planner, solved,
                                                                         robot):
    """The default problem adds the release separation (the ball rises out of the funnel) over
    a 0.1 s window: a less convex NLP with several local minima (the arm's redundant
    configurations). Measured on these 20 instances: all within 1 % of IPOPT's cost (with
    the 24 deg release cone; with 27 deg one was 1 % below); without the trust region
    (planner.max_step = 0) 18, the others 3.2 and 4.0 % above (27 deg: 17, 3.4 to 15 %).
    The margin here is for rounding on other machines."""
    gaps = _ipopt_gaps(planner, solved, robot)
    assert np.sum(gaps <= 0.01) >= 18, np.round(100 * gaps, 2)
    assert gaps.max() <= 0.1, np.round(100 * gaps, 2)


def test_sqp_matches_ipopt_on_the_same_nlp(paper_planner, paper_solved, robot):
    """The paper's problem: the SQP's cost is within 1 % of IPOPT's on every instance."""
    from juggle.planning.reference import ReferenceSolver

    planner, solved = paper_planner, paper_solved
    ref = ReferenceSolver(robot, planner.settings)
    compared = 0
    for problem, plan in solved:
        grid = plan.grid
        z0 = planner.tr.join(*planner.initial_guess(problem, grid))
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


def test_the_numpy_kernels_give_the_same_plans(robot, solved):
    """The compiled kernels (the default where a C compiler exists) and the numpy ones: the
    same trajectory, to rounding, from the same problem."""
    numpy_planner = Planner(robot, PlannerSettings.from_config(
        load_config(None, ["planner.kernels=numpy"])))
    assert numpy_planner.knots.backend == "numpy"
    for problem, plan in solved[:3]:
        other = numpy_planner.plan(problem)
        assert other.status == plan.status
        np.testing.assert_allclose(other.trajectory.states, plan.trajectory.states,
                                   rtol=1e-6, atol=1e-7)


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


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"catch": np.array([np.nan, 0.0, 1.0])}, "catch = [nan  0.  1.]: not finite"),
        ({"t_catch": np.inf}, "t_catch = [inf]: not finite"),
        ({"q0": np.full(4, np.nan)}, "q0 = [nan nan nan nan]: not finite"),
        ({"q0": np.array([0.0, -2.5, -1.57, 1.57])}, "start position of joint 2 = -2.500 rad"),
        ({"qd0": np.array([50.0, 0.0, 0.0, 0.0])}, "start speed of joint 1 = 50.000"),
        ({"target": np.array([np.nan, 0.0, 1.0])}, "target = [nan  0.  1.]: not finite"),
        ({"qdd0": np.zeros(3)}, "qdd0 has 3 values, expected 4"),
        ({"carry_time": np.nan}, "carry_time = nan: expected a time in (0.05, 2] s"),
        ({"carry_time": 0.01}, "carry_time = 0.01: expected a time"),
        ({"flight_time": np.inf}, "flight_time = inf: expected a time in [0.2, 3] s"),
        ({"flight_time": 0.1}, "flight_time = 0.1: expected a time"),
    ],
)
def test_bad_problems_fail_with_the_field_named(planner, change, message):
    from dataclasses import replace

    rest = np.array(CFG.robot.rest_q)
    good = CatchThrowProblem(0.0, rest, np.zeros(4), np.zeros(4), 0.65,
                             np.array([0.5, 0.05, CFG.catch.plane_z]))
    plan = planner.plan(replace(good, **change))
    assert plan.status == FAILED and not plan.ok
    assert plan.stats.message.startswith(message)


@pytest.mark.parametrize("flight_time", [0.8, 1.0])
def test_a_problem_with_its_own_flight_time_lands_on_the_target_then(planner, flight_time):
    """Collision avoidance shortens or lengthens a throw's flight: the release state reaches
    the target after the problem's flight time, not the settings'."""
    from juggle.planning.verify import TASK_TOLERANCE

    rest = np.array(CFG.robot.rest_q)
    problem = CatchThrowProblem(0.0, rest, np.zeros(4), np.zeros(4), 0.65,
                                np.array([0.5, 0.05, CFG.catch.plane_z]),
                                flight_time=flight_time)
    plan = planner.plan(problem)
    assert plan.ok and plan.verification.ok
    t_land = plan.grid.t_release + flight_time
    land = plan.ball_path(np.array([t_land]))[0]
    np.testing.assert_allclose(land, CFG.throw.target, atol=TASK_TOLERANCE["release_target"])
    nominal = plan.ball_path(np.array([plan.grid.t_release + CFG.throw.flight_time]))[0]
    assert np.linalg.norm(nominal - np.array(CFG.throw.target)) > 0.05


def test_the_planner_stays_usable_after_failures(planner):
    rest = np.array(CFG.robot.rest_q)
    z = np.zeros(4)
    for p in (CatchThrowProblem(0.0, rest, z, z, 1e-5, np.array([0.5, 0.0, CFG.catch.plane_z])),
              CatchThrowProblem(0.0, rest, z, z, 0.7, np.array([0.5, 0.0, CFG.catch.plane_z]),
                                np.array([1e6, 0.0, 1.0]))):
        assert planner.plan(p).status == FAILED
    good = planner.plan(CatchThrowProblem(0.0, rest, z, z, 0.65,
                                          np.array([0.5, 0.05, CFG.catch.plane_z])))
    assert good.status == CONVERGED and good.ok


def test_a_qp_workspace_that_osqp_rejects_is_rebuilt(planner):
    """Non-finite QP data never reaches OSQP, and a workspace whose factorisation failed is
    dropped (the next solve sets it up again): the spline QP and the condensed one."""
    from juggle.planning.qp import QPData
    from juggle.planning.spline import SplineMap

    solver = planner.solver
    problem = random_instances(CFG, 1, seed=3)[0]
    plan = planner.plan(problem)
    assert plan.ok
    grid = plan.grid
    sm = SplineMap(grid, planner.settings.jerk_weight)
    states = plan.trajectory.states
    qp = solver.qp
    n, m = qp.n, qp.m_nl
    good = QPData(np.eye(n), np.zeros(n), np.zeros((m, n)), np.zeros(m), -np.ones(m),
                  np.ones(m), states, solver.state_lo, solver.state_hi, plan.trajectory.jerks,
                  solver.jerk_max)
    qp.set_grid(sm, np.diag(solver.cost_hessian(sm)))
    qp.set_warm(np.zeros(qp.n_rows))
    from dataclasses import replace

    res = qp.solve(replace(good, grad=np.full(n, np.nan)))
    assert not res.ok and res.status == "non-finite QP data"
    res = qp.solve(replace(good, hess=-np.eye(n)))  # not convex: refused before OSQP
    assert not res.ok and res.status == "Hessian not positive definite"
    # a workspace whose update fails is dropped, and the next solve sets one up afresh
    ext = qp._solver._solver

    class Broken:
        def __getattr__(self, name):
            if name == "update_data_mat":
                return lambda **kw: 1  # OSQP's exit flag of a failed factorisation
            return getattr(ext, name)

    qp._solver._solver = Broken()
    res = qp.solve(replace(good, hess=2.0 * np.eye(n)))
    assert not res.ok and "could not factorise" in res.status and qp._solver is None
    qp.set_warm(np.zeros(qp.n_rows))
    assert qp.solve(good).ok  # a fresh workspace
    dense = solver.dense
    jm = JerkMap(grid, planner.settings.jerk_weight)
    dense.set_grid(jm.G, grid.h, np.diag(jm.hessian()))
    nu = dense.n
    args = (np.eye(nu), np.full(nu, np.nan), np.zeros((m, nu)), good, np.zeros(12))
    res = dense.solve(*args)
    assert not res.ok and res.status == "non-finite QP data"
    res = dense.solve(-np.eye(nu), np.zeros(nu), np.zeros((m, nu)), good, np.zeros(12))
    assert not res.ok and dense._solver is None
    assert dense.solve(np.eye(nu), np.zeros(nu), np.zeros((m, nu)), good, np.zeros(12)).ok


def test_a_throw_replanned_in_the_carry_moves_the_release_and_keeps_the_ball_seated(
        planner, solved):
    """A ``caught`` problem: from 0.1 s into a plan's carry, the release 0.05 s later and the
    target 7 cm off; the catch rows are free, the ball seated from the start (dense check)."""
    problem, plan = solved[0]
    tr = plan.trajectory
    t0 = tr.t_catch + 0.1
    q, qd, qdd = tr.sample(t0)
    t_release = tr.t_release + 0.05
    t_split = t0 + 0.4 * (t_release - t0)
    target = np.array(CFG.throw.target) + np.array([0.05, 0.05, 0.0])
    caught = CatchThrowProblem(t0, q, qd, qdd, t_split, problem.catch, target=target,
                               carry_time=t_release - t_split, caught=True)
    lo, hi = planner.rows.bounds(caught)
    rows = planner.rows.rows
    assert np.all(np.isneginf(lo[rows.catch])) and np.all(np.isposinf(hi[rows.catch]))
    alone = planner.plan(caught)  # it needs the plan that caught the ball
    assert alone.status == FAILED and "caught the ball" in alone.stats.message
    re = planner.plan(caught, warm=plan)
    assert re.status == CONVERGED, re.stats.message
    assert re.verification.task_ok and re.trajectory.t_catch == pytest.approx(t0)
    assert re.trajectory.t_release == pytest.approx(t_release)
    np.testing.assert_allclose(re.trajectory.states[0], caught.start_state, atol=1e-12)
    land = re.release[0] + re.release[1] * CFG.throw.flight_time + \
        0.5 * GRAVITY * CFG.throw.flight_time ** 2
    np.testing.assert_allclose(land, target, atol=1e-3)
    # the dense check holds the seat from the start: with the knots of the first phase moved
    # so that the funnel drops away under the ball there, the carry fails; labelled as a plan
    # that caught at the end of that phase, the same trajectory passes (the phase unchecked)
    kin = Kinematics(planner.robot)
    k = planner.settings.shape.k_catch
    dropped = re.trajectory.states.copy()
    axis = kin.state(*np.split(dropped[k // 2], 3)).axis
    jac = kin.fk_jacobian(dropped[k // 2, :4])[2][:3]
    dropped[1:k - 1, 8:] += (np.linalg.pinv(jac) @ (-30.0 * axis))[None, :]
    drop = replace(re.trajectory, states=dropped)
    assert verify(drop, caught, planner.settings, kin, planner.dyn).excess["carry"] > \
        TASK_TOLERANCE["carry"]
    late = replace(drop, t_catch=t_split)
    assert verify(late, replace(caught, caught=False), planner.settings, kin,
                  planner.dyn).excess["carry"] <= TASK_TOLERANCE["carry"]

"""The replanning policy: when it plans, from which state, and what it keeps."""

from dataclasses import replace

import numpy as np
import pytest

from juggle.config import load_config
from juggle.planning.online import CARRY, IDLE, RECOVERY, VACANT, OnlinePlanner, Prediction
from juggle.planning.planner import Planner
from juggle.planning.problem import PlannerSettings

CFG = load_config()


@pytest.fixture(scope="module")
def planner(robot):
    return Planner(robot, PlannerSettings.from_config(CFG))


def _catch(t, dx=0.0):
    return Prediction(1, t, np.array([0.5 + dx, 0.1, CFG.catch.plane_z]))


def test_idle_arm_gets_a_plan_that_starts_after_the_latency(planner):
    online = OnlinePlanner(planner, CFG)
    assert online.phase(0.0) == IDLE
    d = online.update(0.0, _catch(0.7))
    assert d.plan is not None and d.plan.ok
    traj = d.plan.trajectory
    assert traj.t_start == pytest.approx(CFG.planner.latency)
    np.testing.assert_allclose(traj.states[0, :4], CFG.robot.rest_q)
    assert online.phase(0.3) == VACANT and online.phase(0.75) == CARRY
    assert online.phase(traj.t_release + 0.01) == RECOVERY
    assert online.phase(traj.t_end + 0.01) == IDLE


def test_replans_continue_the_current_plan_and_respect_the_rate(planner):
    online = OnlinePlanner(planner, CFG)
    first = online.update(0.0, _catch(0.7)).plan
    skipped = online.update(0.01, _catch(0.7, 0.004))
    assert skipped.plan is None and "rate" in skipped.reason
    now = 1.0 / CFG.planner.rate_hz + 0.001
    d = online.update(now, _catch(0.695, 0.01))
    assert d.plan is not None and online.stats.warm == 1
    t0 = now + CFG.planner.latency
    q, qd, qdd = first.trajectory.sample(t0)
    np.testing.assert_allclose(d.plan.trajectory.states[0], np.concatenate([q, qd, qdd]),
                               atol=1e-12)
    assert d.plan.problem.catch[0] == pytest.approx(0.51)


def test_a_prediction_that_barely_moved_keeps_the_plan_when_asked(planner):
    cfg = load_config(None, ["planner.replan_min_move=0.002", "planner.replan_min_delay=0.002"])
    online = OnlinePlanner(planner, cfg)
    first = online.update(0.0, _catch(0.7)).plan
    assert first is not None and first.ok
    later = 1.0 / cfg.planner.rate_hz + 0.001
    d = online.update(later, _catch(0.7005, 0.001))  # 1 mm and 0.5 ms: the plan stands
    assert d.plan is None and d.code == "skipped" and online.current is first
    assert online.stats.skipped_small == 1
    d = online.update(later, _catch(0.7, 0.003))  # 3 mm: replanned
    assert d.plan is not None and online.stats.warm == 1
    # the default (the paper's): every prediction at the rate replans
    default = OnlinePlanner(planner, CFG)
    default.update(0.0, _catch(0.7))
    assert default.update(later, _catch(0.7005, 0.001)).plan is not None


def test_no_replanning_during_the_carry_with_nothing_in_the_way(planner):
    online = OnlinePlanner(planner, CFG)
    plan = online.update(0.0, _catch(0.7)).plan
    t = 0.5 * (plan.trajectory.t_catch + plan.trajectory.t_release)
    d = online.update(t, _catch(0.7, 0.02))
    assert d.plan is None and d.phase == CARRY
    assert online.current is plan


def test_new_ball_during_recovery_cancels_it_after_the_follow_through(planner):
    online = OnlinePlanner(planner, CFG)
    plan = online.update(0.0, _catch(0.7)).plan
    other = np.array([0.4, -0.1, CFG.catch.plane_z])
    early = plan.trajectory.t_release + 0.05  # the thrown ball is still in the funnel
    d = online.update(early, Prediction(2, early + 0.65, other))
    assert d.plan is None and d.phase == RECOVERY and "follow-through" in d.reason
    t = plan.trajectory.t_release + CFG.planner.follow_through  # t0 = t + latency: past it
    assert online.update(t, _catch(t + 0.6)).plan is None  # the ball just thrown
    d = online.update(t, Prediction(2, t + 0.65, other))
    assert d.plan is not None and online.ball == 2
    start = d.plan.trajectory.states[0]
    q, qd, qdd = plan.trajectory.sample(t + CFG.planner.latency)
    np.testing.assert_allclose(start, np.concatenate([q, qd, qdd]), atol=1e-12)
    assert np.abs(start[4:8]).max() > 0.1  # mid-recovery: the arm is moving


def test_an_imminent_catch_is_not_given_up_for_another_ball(planner):
    """Near the catch the tracker labels the landing ball Held by Robot and selects the next
    one: the arm stays committed to the catch it is about to make."""
    online = OnlinePlanner(planner, CFG)
    plan = online.update(0.0, _catch(0.7)).plan
    other = Prediction(2, 1.5, np.array([0.4, -0.1, CFG.catch.plane_z]))
    late = plan.trajectory.t_catch - 0.5 * CFG.planner.min_lead
    d = online.update(late, other)
    assert d.plan is None and d.phase == VACANT and "imminent" in d.reason
    assert online.current is plan and online.ball == 1
    early = 0.3  # the catch is 0.4 s away: another ball may still take over
    assert online.update(early, other).plan is not None and online.ball == 2


def test_leads_outside_the_window_are_not_planned(planner):
    online = OnlinePlanner(planner, CFG)
    assert online.update(0.0, _catch(0.05)).plan is None
    assert online.update(0.0, _catch(5.0)).plan is None
    assert online.stats.skipped_lead == 2 and online.current is None


def test_failed_plan_keeps_the_current_one(planner):
    online = OnlinePlanner(planner, CFG)
    plan = online.update(0.0, _catch(0.7)).plan
    far = Prediction(2, 0.5, np.array([2.5, 0.0, CFG.catch.plane_z]))  # out of reach
    d = online.update(0.1, far)
    assert d.plan is None and d.attempted is not None and not d.attempted.ok
    assert online.current is plan and online.stats.failed == 1


def test_withdrawn_plan_gives_back_the_one_before(planner):
    online = OnlinePlanner(planner, CFG)
    first = online.update(0.0, _catch(0.7)).plan
    now = 1.0 / CFG.planner.rate_hz + 0.001
    second = online.update(now, _catch(0.695, 0.01)).plan
    assert second is not None and online.current is second
    assert online.update(now + 0.001, _catch(0.695)).code == "skipped"  # the rate limit
    online.withdraw()  # the live process: the replan was ready too late
    assert online.current is first and online.ball == 1
    assert online.stats.withdrawn == 1
    online.withdraw()  # once per plan: nothing older to give back
    assert online.current is first and online.stats.withdrawn == 1
    # the next replan starts from the plan the arm really follows
    later = now + 2.0 / CFG.planner.rate_hz
    d = online.update(later, _catch(0.69, 0.01))
    q, qd, qdd = first.trajectory.sample(later + CFG.planner.latency)
    np.testing.assert_allclose(d.plan.trajectory.states[0], np.concatenate([q, qd, qdd]),
                               atol=1e-12)


def test_withdrawing_a_first_plan_leaves_the_arm_idle(planner):
    online = OnlinePlanner(planner, CFG)
    d = online.update(0.0, _catch(0.7))
    assert d.code == "planned"
    online.withdraw()
    assert online.current is None and online.ball is None and online.phase(0.1) == IDLE


def test_setpoint_jump_is_zero_at_the_start_and_grows_with_lateness(planner):
    """The live process takes a late plan only if switching to it steps the PD torque
    little: at its start time the new plan continues the old one exactly."""
    kp, kd = np.array(CFG.control.kp), np.array(CFG.control.kd)
    online = OnlinePlanner(planner, CFG)
    assert np.all(online.setpoint_jump(0.0, kp, kd) == 0)  # no plan before: nothing to step
    first = online.update(0.0, _catch(0.7)).plan
    # the first plan against the rest pose it starts from
    np.testing.assert_allclose(online.setpoint_jump(first.trajectory.t_start, kp, kd), 0.0,
                               atol=1e-9)
    now = 1.0 / CFG.planner.rate_hz + 0.001
    second = online.update(now, _catch(0.68, 0.05)).plan  # the catch moved 5 cm, 20 ms
    t0 = second.trajectory.t_start
    np.testing.assert_allclose(online.setpoint_jump(t0, kp, kd), 0.0, atol=1e-6)
    steps = [online.setpoint_jump(t0 + late, kp, kd).max() for late in (0.02, 0.1)]
    assert 0 < steps[0] < steps[1]


def test_a_late_plan_is_withdrawn_when_too_late_or_when_it_steps_the_torque(planner):
    kp, kd = np.array(CFG.control.kp), np.array(CFG.control.kd)
    online = OnlinePlanner(planner, CFG)
    online.update(0.0, _catch(0.7))
    now = 1.0 / CFG.planner.rate_hz + 0.001
    t0 = online.update(now, _catch(0.68, 0.05)).plan.trajectory.t_start
    period = 0.002

    def late(dt, late_max=0.1, jump_max=20.0):
        return online.too_late(t0 + dt, late_max, jump_max, kp, kd, period)

    assert not late(-0.01)  # ready before its start: it continues the current plan exactly
    assert late(0.2)  # beyond late_max
    step = online.setpoint_jump(t0 + 0.05 + period, kp, kd).max()
    assert step > 0
    assert late(0.05, jump_max=0.5 * step) and not late(0.05, jump_max=2.0 * step)


def test_adaptive_carry_shortens_the_carry_when_the_next_ball_is_close(planner, robot):
    """With planner.carry_min the catch releases sooner when another ball lands close behind;
    without it (the default) the plan is the same as without a next ball."""
    cfg = load_config(overrides=("planner.carry_min=0.25",))
    online = OnlinePlanner(Planner(robot, PlannerSettings.from_config(cfg)), cfg)
    p = cfg.planner
    t_next = 0.7 + 0.3 + p.follow_through + p.next_approach  # room for a 0.3 s carry
    d = online.update(0.0, Prediction(1, 0.7, np.array([0.5, 0.1, cfg.catch.plane_z]),
                                      next_t=t_next))
    assert d.plan is not None and d.plan.ok
    assert d.plan.problem.carry_time == pytest.approx(0.3)
    traj = d.plan.trajectory
    assert traj.t_release - traj.t_catch == pytest.approx(0.3)
    # a replan of the same ball with the next one gone keeps the shorter carry
    now = 1.0 / p.rate_hz + 0.001
    d = online.update(now, Prediction(1, 0.7, np.array([0.505, 0.1, cfg.catch.plane_z])))
    assert d.plan is not None and d.plan.problem.carry_time == pytest.approx(0.3)
    default = OnlinePlanner(planner, CFG)  # carry_min: null
    d = default.update(0.0, Prediction(1, 0.7, np.array([0.5, 0.1, CFG.catch.plane_z]),
                                       next_t=t_next))
    assert d.plan.problem.carry_time is None
    traj = d.plan.trajectory
    assert traj.t_release - traj.t_catch == pytest.approx(CFG.planner.carry_time)


def _blocking_ball(plan, at=0.6):
    """A ball hanging (for 0.1 s) on ``plan``'s thrown ball's path ``at`` s after the release."""
    from juggle.planning.clearance import BallPath

    t = plan.grid.t_release + at
    p = plan.ball_path(np.array([t]))[0]
    return BallPath(t - 0.05, p, np.zeros(3), t + 0.05)


def test_without_avoidance_the_other_balls_change_nothing(robot):
    """planner.avoid_collisions false: a plan is today's plan, whatever is in the air; on with
    a clear sky it is the same plan too (each from a fresh planner: the solver keeps its last
    QP's state, so a second solve on one planner differs in the last digits)."""
    def fresh():
        return Planner(robot, PlannerSettings.from_config(CFG))

    off_cfg = load_config(overrides=("planner.avoid_collisions=false",))
    first = OnlinePlanner(fresh(), off_cfg).update(0.0, _catch(0.7)).plan
    blocked = Prediction(1, 0.7, _catch(0.7).point, others=(_blocking_ball(first),))
    off = OnlinePlanner(fresh(), off_cfg).update(0.0, blocked)
    assert off.slack is None and not off.moved
    clear = OnlinePlanner(fresh(), CFG).update(0.0, _catch(0.7))
    for d in (off, clear):
        assert d.plan.problem.target is None and d.plan.problem.carry_time is None
        np.testing.assert_array_equal(d.plan.trajectory.states, first.trajectory.states)


def test_a_ball_in_the_way_moves_the_throw_and_the_plan_keeps_clear(planner):
    """A ball hangs where the nominal throw of a second catch would pass (the same catch from
    rest 3 s later: the first plan moved by 3 s). Without a plan library the throw's path is
    expected from the first plan's release."""
    online = OnlinePlanner(planner, CFG)
    first = online.update(0.0, _catch(0.7)).plan
    blocker = _blocking_ball(first, at=0.6)
    shifted = type(blocker)(blocker.t0 + 3.0, blocker.p0, blocker.v0, blocker.t_end + 3.0)
    d = online.update(3.0, Prediction(2, 3.7, _catch(3.7).point, others=(shifted,)))
    assert d.plan is not None and d.plan.ok and d.moved
    assert d.slack is not None and d.slack >= 0.0  # from the solved plan's own release
    p = d.plan.problem
    moved_target = p.target is not None and np.linalg.norm(
        p.target - np.array(CFG.throw.target)) <= CFG.planner.avoid_target_tolerance + 1e-9
    moved_carry = p.carry_time is not None and CFG.planner.avoid_carry_window[0] <= \
        p.carry_time <= CFG.planner.avoid_carry_window[1]
    assert moved_target or moved_carry
    assert online.stats.avoid_moved == 1
    # the nominal throw would have met it
    assert online.plan_slack(first, (blocker,)) < 0.0
    # a replan of the same ball keeps the moved throw while it stays clear
    now = 3.0 + 1.0 / CFG.planner.rate_hz + 0.001
    d2 = online.update(now, Prediction(2, 3.7, _catch(3.7, 0.004).point, others=(shifted,)))
    assert d2.plan is not None
    assert d2.plan.problem.carry_time == p.carry_time
    if p.target is None:
        assert d2.plan.problem.target is None
    else:
        np.testing.assert_array_equal(d2.plan.problem.target, p.target)


def test_the_funnel_slack_sees_a_ball_on_the_funnels_path(planner):
    """A ball hanging where the funnel will be 0.2 s before the catch: the plan's funnel
    slack is short by about the funnel's reach; the same ball 1 m away leaves room."""
    from juggle.planning.clearance import FUNNEL_CENTRE, FUNNEL_REACH, BallPath

    online = OnlinePlanner(planner, CFG)
    d = online.update(0.0, _catch(0.7))
    plan = d.plan
    t = 0.5
    q, qd, qdd = plan.trajectory.sample(t)
    m = planner.chain.motion(q[None], qd[None], qdd[None], jacobians=False)
    at = m.x[0] + FUNNEL_CENTRE * m.axis[0]
    hanging = BallPath(t - 0.005, at, np.zeros(3), t + 0.005)
    s = online.avoid
    need = FUNNEL_REACH + s.radius + s.margin
    assert online.funnel_slack(plan, (hanging,), 0.0) == pytest.approx(-need, abs=0.02)
    away = BallPath(t - 0.005, at + [0.0, 0.0, 1.0], np.zeros(3), t + 0.005)
    assert online.funnel_slack(plan, (away,), 0.0) == pytest.approx(1.0 - need, abs=0.02)
    # the partner's next throw predicted there is the ball caught next: not counted
    phantom = BallPath(t - 0.005, at, np.zeros(3), t + 0.005, predicted=True)
    assert online.funnel_slack(plan, (phantom,), 0.0) == float("inf")
    # after the follow-through, or before now, the funnel's path is not looked at
    assert online.funnel_slack(plan, (hanging,), 0.6) == float("inf")
    late = BallPath(plan.grid.t_release + 0.4, at, np.zeros(3), plan.grid.t_release + 0.5)
    assert online.funnel_slack(plan, (late,), 0.0) == float("inf")
    # the decision carries it when avoidance is on and something is in the air
    fresh = OnlinePlanner(planner, CFG)
    d = fresh.update(0.0, Prediction(1, 0.7, _catch(0.7).point, others=(hanging,)))
    assert d.funnel_slack is not None and d.funnel_slack < 0 and fresh.stats.funnel_close == 1


def test_a_fast_partner_beat_shortens_the_carry_and_the_follow_through(planner):
    """planner.beat_cycle: with the partner throwing every 0.732 s (the 5-ball rate) the
    catch carries 0.23 s and a new catch may replace the recovery 0.14 s after the release;
    without a beat, or with it off, the paper's 0.4 s and our 0.25 s."""
    online = OnlinePlanner(planner, CFG)
    fast = Prediction(1, 0.7, _catch(0.7).point, beat=0.732)
    assert online.cycle(fast) == (pytest.approx(0.23), pytest.approx(0.14))
    assert online.cycle(_catch(0.7)) == (0.4, 0.25)
    d = online.update(0.0, fast)
    assert d.plan is not None and d.plan.problem.carry_time == pytest.approx(0.23)
    release = d.plan.grid.t_release
    nxt = Prediction(2, release + 0.7, _catch(0.7).point, beat=0.732)
    held = online.update(release + 0.1 - CFG.planner.latency, nxt)
    assert "follow-through" in held.reason
    moved_on = online.update(release + 0.15 - CFG.planner.latency, nxt)
    assert moved_on.plan is not None  # 0.15 s after the release: past the 0.14 s
    off = OnlinePlanner(planner, load_config(overrides=("planner.beat_cycle=false",)))
    assert off.cycle(fast) == (0.4, 0.25)


def test_a_shortened_carry_is_never_lengthened_to_keep_clear(planner):
    """The throw's carry may move within planner.avoid_carry_window, but one the beat or the
    next ball shortened only shorter: to no less than beat_carry_min and at most 0.1 s."""
    online = OnlinePlanner(planner, CFG)
    assert online.carry_window(0.4) == (0.3, 0.5)
    assert online.carry_window(0.23) == (pytest.approx(0.2), 0.23)
    assert online.carry_window(0.34) == (pytest.approx(0.24), 0.34)
    fast = Prediction(1, 0.7, _catch(0.7).point, beat=0.732)
    first = online.update(0.0, fast).plan  # carries 0.23 s (the beat)
    blocker = _blocking_ball(first, at=0.3)
    shifted = type(blocker)(blocker.t0 + 3.0, blocker.p0, blocker.v0, blocker.t_end + 3.0)
    d = online.update(3.0, Prediction(2, 3.7, _catch(3.7).point, others=(shifted,),
                                      beat=0.732))
    assert d.plan is not None and d.moved
    assert d.plan.problem.carry_time is not None and d.plan.problem.carry_time <= 0.23 + 1e-9
    assert online._variants is not None
    carries = {v.carry for v in online._variants[1]}
    assert max(carries) == pytest.approx(0.23) and min(carries) >= 0.2 - 1e-9


def test_a_replan_moves_the_throw_around_the_catchs_own_carry(planner):
    """A carry the avoidance moved (0.4 -> 0.3 s) is not the next replan's nominal one: the
    replan of the same ball chooses again around 0.4 s, within planner.avoid_carry_window,
    and does not walk the carry down (0.3, then 0.2 s, whose throws fell short)."""
    online = OnlinePlanner(planner, CFG)
    first = online.update(0.0, _catch(0.7)).plan
    blocker = _blocking_ball(first, at=0.1)
    shifted = type(blocker)(blocker.t0 + 3.0, blocker.p0, blocker.v0, blocker.t_end + 3.0)
    d = online.update(3.0, Prediction(2, 3.7, _catch(3.7).point, others=(shifted,)))
    assert d.plan is not None and d.moved and d.plan.problem.carry_time == pytest.approx(0.3)
    again = Prediction(2, 3.7, _catch(3.7, 0.004).point)
    assert online.carry_for(again, True, online.cycle(again)) is None  # 0.4 s
    # a ball in the way of the moved throw too: the choice is again among 0.3 .. 0.5 s
    moved = _blocking_ball(d.plan, at=0.1)
    now = 3.0 + 1.0 / CFG.planner.rate_hz + 0.001
    d2 = online.update(now, replace(again, others=(shifted, moved)))
    assert d2.plan is not None
    assert online._variants is not None and online._variants[0] == pytest.approx(0.4)
    assert min(v.carry for v in online._variants[1]) == pytest.approx(0.3)


def _in_carry(online):
    """A first plan (the nominal throw) and a time 0.1 s into its carry."""
    plan = online.update(0.0, _catch(0.7)).plan
    assert plan is not None and plan.ok
    return plan, plan.trajectory.t_catch + 0.1


def test_a_ball_tracked_in_the_way_during_the_carry_gets_the_throw_replanned(planner):
    """The partner's throw made after the catch was planned (tracked: the next ball to catch,
    the prediction's own path) hangs on the planned throw's path: the throw is replanned from
    the arm's state in the carry, clear of it, with the ball seated until the new release."""
    from juggle.planning.sqp import CONVERGED

    online = OnlinePlanner(planner, CFG)
    first, t = _in_carry(online)
    blocker = _blocking_ball(first, at=0.3)
    assert online.plan_slack(first, (blocker,)) < 0.0
    d = online.update(t, Prediction(2, t + 0.8, _catch(t + 0.8).point, own=blocker))
    assert d.rethrow and d.phase == CARRY and d.plan is not None, d.reason
    plan = d.plan
    assert plan.status == CONVERGED and plan.verification.task_ok
    assert plan.problem.caught and online.current is plan and online.ball == 1
    t0 = t + CFG.planner.latency
    np.testing.assert_allclose(plan.trajectory.states[0],
                               np.concatenate(first.trajectory.sample(t0)), atol=1e-12)
    assert plan.trajectory.t_catch == t0  # the ball rides from the start (payload, phase)
    assert online.phase(t0 + 1e-3) == CARRY
    assert d.slack is not None and online.plan_slack(plan, (blocker,)) >= 0.0
    # the release window of the catch's carry: from the catch, within the avoidance's window
    carry = plan.trajectory.t_release - first.trajectory.t_catch
    lo, hi = CFG.planner.avoid_carry_window
    assert lo - 1e-9 <= carry <= hi + 1e-9
    assert online.stats.rethrown == 1
    # once clear, the next calls in the carry keep it
    later = t + 1.0 / CFG.planner.rate_hz + 0.001
    again = online.update(later, Prediction(2, t + 0.8, _catch(t + 0.8).point, own=blocker))
    assert again.plan is None and online.current is plan


def test_no_rethrow_when_switched_off_or_only_a_guess_is_in_the_way(planner):
    off = OnlinePlanner(planner, load_config(overrides=("planner.avoid_rethrow=false",)))
    first, t = _in_carry(off)
    blocker = _blocking_ball(first, at=0.3)
    d = off.update(t, Prediction(2, t + 0.8, _catch(t + 0.8).point, own=blocker))
    assert d.plan is None and d.attempted is None and off.current is first
    # a predicted partner throw (not tracked yet) does not call for a re-throw
    online = OnlinePlanner(planner, CFG)
    first, t = _in_carry(online)
    guess = replace(_blocking_ball(first, at=0.3), predicted=True)
    d = online.update(t, Prediction(2, t + 0.8, _catch(t + 0.8).point, others=(guess,)))
    assert d.plan is None and d.attempted is None and online.current is first


def test_a_failed_rethrow_is_not_tried_again_for_the_same_catch(planner):
    """A re-throw whose solve fails leaves the planned release in place, and the next call
    tries another throw (here the first re-throw solve is made to fail)."""
    import time

    online = OnlinePlanner(planner, CFG)
    first, t = _in_carry(online)
    blocker = _blocking_ball(first, at=0.3)
    tried = []
    real = planner.plan

    def failing_once(problem, warm=None, **kw):
        tried.append(problem)
        if len(tried) == 1:
            return planner._failed(problem, None, "made to fail", time.perf_counter())
        return real(problem, warm=warm, **kw)

    online.planner = type("P", (), {"plan": staticmethod(failing_once),
                                    "library": None, "chain": planner.chain})()
    pred = Prediction(2, t + 0.8, _catch(t + 0.8).point, own=blocker)
    d = online.update(t, pred)
    assert d.code == "failed" and online.current is first and online.stats.rethrow_failed == 1
    d = online.update(t + 1.0 / CFG.planner.rate_hz + 0.001, pred)
    assert len(tried) == 2 and tried[1].caught
    a, b = tried
    same = (np.isclose(a.t_catch + a.carry_time, b.t_catch + b.carry_time)
            and a.flight_time == b.flight_time and (
                (a.target is None and b.target is None) or (
                    a.target is not None and b.target is not None
                    and np.allclose(a.target, b.target))))
    assert not same

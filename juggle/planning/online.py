"""Online replanning (paper III-B): when to plan, from which state, and which plan to keep.

:class:`OnlinePlanner` is called with every new touchdown prediction of the ball the tracker
selected (or None when no ball is to be caught). It runs the paper's policy:

- **idle** (no plan, or the last one has ended): a selected ball gets a new plan from the
  arm's resting state;
- **vacant** (the arm is approaching a catch): every new prediction of the same ball replans
  the whole trajectory, warm-started from the current plan shifted in time; a different ball
  gets a new plan, unless the planned catch is closer than ``min_lead``: then the arm is
  committed (the tracker labels a ball that is about to land in the funnel Held by Robot a
  moment early, and the selection moves on to the next ball);
- **carry** (between catch and release): the release happens as planned, unless collision
  avoidance finds its ball would meet a ball now tracked in flight (``planner.avoid_rethrow``,
  :meth:`OnlinePlanner.rethrow`): then the throw is replanned from the arm's state;
- **recovery** (after the release): a new incoming ball cancels the recovery and gets a new
  catch plan from the current state, once the follow-through (``planner.follow_through``
  after the release: the thrown ball leaves the funnel) has run.

The planner runs at most ``planner.rate_hz`` times a second, whatever the reason (a replan, a
new catch, a retry after a failed plan), so that an infeasible ball cannot take all the
compute. Every plan starts where the controller will be when it takes effect: the current plan
sampled ``planner.latency`` after the call. A catch sooner than ``min_lead`` after that is not
planned (too late), one later than ``max_lead`` waits for a better prediction. A failed plan never
replaces the current one: the arm keeps what it has (the count is in the statistics).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from juggle.config.schema import Config
from juggle.planning.avoidance import (
    AvoidSettings,
    ThrowVariant,
    choose,
    variants,
)
from juggle.planning.carry import beat_cycle, choose_carry
from juggle.planning.online_values import Decision, OnlineStats, Prediction
from juggle.planning.planner import Plan, Planner
from juggle.planning.problem import CatchThrowProblem
from juggle.planning.schedule import PlanSchedule
from juggle.planning.sqp import CONVERGED, REAL_TIME
from juggle.planning.throw_avoidance import ThrowAvoidance
from juggle.planning.trajectory import JointTrajectory

RETHROW_LEAD = 0.1  # [s] the least time from a re-throw's start to its release
# the share of the time to the release that a re-throw's grid gives its first phase (the
# approach phase of a catch; here the ball rides through it, its catch rows free): with 0.02 s
# for its 12 intervals the SQP took 20-80 iterations on random instances, with 0.4 of the time
# 5-7 on the same ones
RETHROW_SPLIT = 0.4
IDLE = "idle"
VACANT = "vacant"
CARRY = "carry"
RECOVERY = "recovery"


class OnlinePlanner(ThrowAvoidance):
    """The replanning policy around a :class:`Planner`; holds the plan the controller runs."""

    def __init__(self, planner: Planner, cfg: Config) -> None:
        self.planner = planner
        p = cfg.planner
        self.min_period = 1.0 / p.rate_hz
        self.latency = p.latency
        self.min_lead = p.min_lead
        self.follow_through = p.follow_through
        self.beat_on, self.beat_carry_min = p.beat_cycle, p.beat_carry_min
        self.cone_time = p.cone_time
        self._follow = p.follow_through  # the current plan's follow-through [s]
        self._nominal: float | None = None  # its carry before the avoidance moved it [s]
        self.carry_time, self.carry_min, self.next_approach = (p.carry_time, p.carry_min,
                                                               p.next_approach)
        self.max_lead = p.max_lead
        self.min_move, self.min_delay = p.replan_min_move, p.replan_min_delay
        self.rest = np.array(cfg.robot.rest_q)
        self.target = np.array(cfg.throw.target, dtype=float)
        self.flight_time = cfg.throw.flight_time
        self.avoid = AvoidSettings.from_config(cfg) if p.avoid_collisions else None
        self.rethrow_on = p.avoid_collisions and p.avoid_rethrow
        self._t_caught = np.nan  # the current plan's catch time [s] (re-throws keep it)
        self._rethrow_failed: list[ThrowVariant] = []  # re-throws of this catch that failed
        self._release_offset: np.ndarray | None = None  # release - catch of the last plan
        self._variants: tuple[float, list[ThrowVariant]] | None = None  # by nominal carry
        self.current: Plan | None = None
        self.ball: int | None = None  # the ball the current plan catches
        self._last_solve = -np.inf
        self._previous: tuple[Plan | None, int | None, float, float | None] | None = None
        self.schedule: PlanSchedule[JointTrajectory] = PlanSchedule()  # as the controller's
        self.stats = OnlineStats()

    @property
    def trajectory(self) -> JointTrajectory | None:
        """The trajectory the controller should track (None: hold)."""
        return self.current.trajectory if self.current is not None else None

    def phase(self, t: float) -> str:
        """The arm's phase at time ``t`` [s] under the current plan."""
        traj = self.trajectory
        if traj is None or t >= traj.t_end:
            return IDLE
        if t < traj.t_catch:
            return VACANT
        if t < traj.t_release:
            return CARRY
        return RECOVERY

    def state_at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, qd, qdd) the controller will command at ``t``: the plan in effect then
        (:class:`~juggle.planning.schedule.PlanSchedule`; the rest pose before any)."""
        return self._sample(self.schedule.at(t), t)

    def _sample(self, traj: JointTrajectory | None,
                t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if traj is None:
            return self.rest.copy(), np.zeros(4), np.zeros(4)
        return traj.sample(t)

    def setpoint_jump(self, t: float, kp: np.ndarray, kd: np.ndarray) -> np.ndarray:
        """How much the controller's PD torque would step at ``t`` [s] if it switched from the
        plan before the newest to the newest: ``kp |dq| + kd |dqd|`` per joint (4,) [N m]
        (gains [N m/rad], [N m s/rad]). Zero without a newer plan; a plan ready before its
        start time continues the previous one and steps by nothing."""
        if self._previous is None:
            return np.zeros(4)
        new = self.state_at(t)
        old = self._sample(self.schedule.before_newest_at(t), t)
        return np.asarray(kp) * np.abs(new[0] - old[0]) + np.asarray(kd) * np.abs(new[1] - old[1])

    def too_late(self, now: float, late_max: float, jump_max: float, kp: np.ndarray,
                 kd: np.ndarray, period: float) -> bool:
        """Whether the newest plan, ready at ``now`` [s], is withdrawn as too late: it is ready
        after its start time and either more than ``late_max`` [s] after it, or switching to
        it one control ``period`` [s] from now steps the PD torque by more than ``jump_max``
        [N m] on a joint (:meth:`setpoint_jump`). False without a plan."""
        traj = self.trajectory
        if traj is None or self._previous is None:
            return False
        late = now - traj.t_start
        if late <= 0:
            return False
        if late > late_max:
            return True
        return bool(np.max(self.setpoint_jump(now + period, kp, kd)) > jump_max)

    def withdraw(self) -> None:
        """The newest plan did not reach the arm (the live system drops a plan that is ready
        too late): the plan before it is current again. Once per plan; counted."""
        if self._previous is None:
            return
        self.current, self.ball, self._follow, self._nominal = self._previous
        self._previous = None
        self.schedule.drop_newest()
        self.stats.withdrawn += 1

    def _stands(self, prediction: Prediction) -> bool:
        """Whether the current plan already serves ``prediction``: it met its tolerance and
        the prediction is within ``planner.replan_min_move`` [m] of its catch point and
        ``planner.replan_min_delay`` [s] of its catch time."""
        cur = self.current
        if cur is None or (self.min_move <= 0.0 and self.min_delay <= 0.0):
            return False
        if cur.status not in (CONVERGED, REAL_TIME):
            return False
        moved = float(np.linalg.norm(np.asarray(prediction.point) - cur.problem.catch))
        return moved < self.min_move and abs(prediction.t - cur.problem.t_catch) < self.min_delay

    def carry_for(self, prediction: Prediction, same: bool,
                  cycle: tuple[float, float]) -> float | None:
        """The catch's carry time [s] (None: ``planner.carry_time``): no longer than the
        ``cycle``'s (:meth:`cycle`), shorter when the next ball is close behind
        (:func:`~juggle.planning.carry.choose_carry`); a replan of the same ball never carries
        longer than its current plan's own (the carry before collision avoidance moved it:
        a moved carry is the avoidance's to move back)."""
        longest, follow = cycle
        carry = min(longest, choose_carry(prediction.t, prediction.next_t, self.carry_time,
                                          self.carry_min, follow, self.next_approach))
        if same and self.current is not None and self._nominal is not None:
            carry = min(carry, self._nominal)
        return None if carry == self.carry_time else carry

    def cycle(self, prediction: Prediction) -> tuple[float, float]:
        """The longest carry and the follow-through [s] for ``prediction``'s catch: fitted to
        the partner's beat where it is known and short
        (:func:`~juggle.planning.carry.beat_cycle`), else ``planner.carry_time`` and
        ``planner.follow_through``."""
        return beat_cycle(prediction.beat if self.beat_on else None, self.carry_time,
                          self.follow_through, self.next_approach, self.beat_carry_min,
                          self.cone_time)

    def is_replan(self, now: float, prediction: Prediction | None) -> bool:
        """Whether :meth:`update` at ``now`` would replan the current plan for ``prediction``
        (warm-started) rather than plan a new catch: the same ball, in the vacant phase."""
        return (prediction is not None and prediction.ball == self.ball
                and self.phase(now) == VACANT)

    def update(self, now: float, prediction: Prediction | None) -> Decision:
        """One call per new prediction (or with None when no ball is selected)."""
        phase = self.phase(now)
        if prediction is None:
            return Decision(None, phase, "no ball to catch")
        if phase == CARRY:
            return self.rethrow(now, prediction)
        same = self.is_replan(now, prediction)
        traj = self.trajectory
        if phase == VACANT and not same and traj is not None and \
                traj.t_catch - now < self.min_lead:
            return Decision(None, phase, "committed to the imminent catch")
        if phase == RECOVERY and prediction.ball == self.ball:
            return Decision(None, phase, "the ball just thrown")
        t0 = now + self.latency
        if phase == RECOVERY and traj is not None and t0 < traj.t_release + self._follow:
            return Decision(None, phase, "follow-through: the thrown ball is leaving the funnel")
        lead = prediction.t - t0
        if lead < self.min_lead:
            self.stats.skipped_lead += 1
            return Decision(None, phase, f"catch in {lead:.3f} s: too late to plan")
        if lead > self.max_lead:
            self.stats.skipped_lead += 1
            return Decision(None, phase, f"catch in {lead:.3f} s: waiting for a closer one")
        if now - self._last_solve < self.min_period:  # replans and retries of failed plans
            self.stats.skipped_rate += 1
            return Decision(None, phase, "replanning rate limit")
        if same and self._stands(prediction):
            self.stats.skipped_small += 1
            return Decision(None, phase, "the plan stands: the prediction moved too little")
        q, qd, qdd = self.state_at(t0)
        cycle = self.cycle(prediction)
        nominal = self.carry_for(prediction, same, cycle)
        carry, target, flight = nominal, None, None
        choice = self._avoid(prediction, same, nominal)
        if choice is not None:
            v = choice.variant
            carry = None if v.carry == self.carry_time else v.carry
            target = None if not np.any(v.target != self.target) else v.target
            flight = None if v.flight_time == self.flight_time else v.flight_time
        problem = CatchThrowProblem(t0, q, qd, qdd, prediction.t, np.asarray(prediction.point),
                                    target=target, incoming=prediction.velocity,
                                    carry_time=carry, flight_time=flight)
        plan = self.planner.plan(problem, warm=self.current if same else None)
        self._last_solve = now
        self.stats.solve_times.append(plan.stats.total_time)
        if not plan.ok:
            self.stats.failed += 1
            return Decision(None, phase, f"plan failed: {plan.stats.message}", plan)
        if same:
            self.stats.warm += 1
        else:
            self.stats.cold += 1
        if plan.release is not None:
            self._release_offset = plan.release[0] - plan.problem.catch
        slack = funnel = None
        if choice is not None:
            slack = self.plan_slack(plan, prediction.others)
            funnel = self.funnel_slack(plan, prediction.others, now)
            self.stats.avoid_moved += choice.moved
            self.stats.avoid_unclear += slack < 0.0
            self.stats.funnel_close += funnel < 0.0
        self._previous = (self.current, self.ball, self._follow, self._nominal)
        self.current, self.ball = plan, prediction.ball
        self._follow, self._nominal = cycle[1], nominal
        self._t_caught = plan.grid.t_catch
        self._rethrow_failed = []
        if plan.trajectory is not None:
            self.schedule.prune(now)
            self.schedule.add(plan.trajectory)
        kind = "replanned" if same else "new catch"
        return Decision(plan, phase, f"{kind}: {plan.status} in {plan.stats.iterations} "
                        "iterations", plan, slack, choice is not None and choice.moved, funnel)

    def rethrow(self, now: float, prediction: Prediction) -> Decision:
        """In the carry: keep the planned release, unless its ball would meet a ball now
        tracked in flight (among ``prediction``'s others and its own ball: the partner's throw
        made after the catch was planned, whose path the plan could only guess). Then the
        throw is chosen again (:func:`~juggle.planning.avoidance.choose`; release times at
        least :data:`RETHROW_LEAD` away) and solved from the arm's state (a ``caught``
        problem, warm-started from the current plan), and taken only if it converges and holds
        every task constraint densely (the ball stays seated): otherwise the current plan
        stands, and the next call (one solve per ``planner.rate_hz`` period, as for the other
        plans) tries the next best throw."""
        hold = Decision(None, CARRY, "carrying: the release happens as planned")
        s, cur = self.avoid, self.current
        if (s is None or not self.rethrow_on or cur is None or cur.release is None
                or cur.trajectory is None or not np.isfinite(self._t_caught)):
            return hold
        tracked = [o for o in prediction.others if not o.predicted]
        if prediction.own is not None:
            tracked.append(prediction.own)
        if not tracked or self.plan_slack(cur, tuple(tracked)) >= 0.0:
            return hold
        t0 = now + self.latency
        if cur.trajectory.t_release - t0 < RETHROW_LEAD:
            return Decision(None, CARRY, "carrying: too close to the release to re-throw")
        if now - self._last_solve < self.min_period:
            self.stats.skipped_rate += 1
            return Decision(None, CARRY, "replanning rate limit")
        self._last_solve = now
        nominal = self.carry_time if self._nominal is None else self._nominal
        window = self.carry_window(nominal)
        t_c, release = self._t_caught, cur.release[0]
        options = [v for v in variants(nominal, self.target, self.flight_time,
                                       replace(s, carry_window=window))
                   if t_c + v.carry >= t0 + RETHROW_LEAD and not any(
                       _same_throw(v, f) for f in self._rethrow_failed)]
        others = tracked + [o for o in prediction.others if o.predicted]
        choice = choose(t_c, release, options, others, s) if options else None
        if choice is not None and not choice.clear:  # clear of what is known, at least
            choice = choose(t_c, release, options, tracked, s)
        if choice is None or not choice.clear:
            self.stats.rethrow_unclear += 1
            return Decision(None, CARRY, "carrying: no throw keeps clear of the tracked balls")
        v = choice.variant
        t_release = t_c + v.carry
        t_split = t0 + RETHROW_SPLIT * (t_release - t0)
        q, qd, qdd = self.state_at(t0)
        problem = CatchThrowProblem(
            t0, q, qd, qdd, t_split, cur.problem.catch,
            target=None if not np.any(v.target != self.target) else v.target,
            carry_time=t_release - t_split,
            flight_time=None if v.flight_time == self.flight_time else v.flight_time,
            caught=True)
        plan = self.planner.plan(problem, warm=cur)
        self.stats.solve_times.append(plan.stats.total_time)
        check = plan.verification
        if not (plan.ok and plan.status == CONVERGED and check is not None and check.task_ok):
            self.stats.rethrow_failed += 1
            self._rethrow_failed.append(v)  # the next call tries another throw
            why = plan.stats.message or plan.status
            return Decision(None, CARRY, f"re-throw failed: {why}", plan)
        assert plan.trajectory is not None
        self.stats.rethrown += 1
        slack = self.plan_slack(plan, tuple(others))
        self._previous = (self.current, self.ball, self._follow, self._nominal)
        self.current = plan
        self.schedule.prune(now)
        self.schedule.add(plan.trajectory)
        return Decision(plan, CARRY, f"re-thrown to keep clear: {plan.status} in "
                        f"{plan.stats.iterations} iterations", plan, slack, True, None,
                        rethrow=True)


def _same_throw(a: ThrowVariant, b: ThrowVariant) -> bool:
    """Whether two variants are the same throw (carry, target and flight time)."""
    return (a.carry == b.carry and a.flight_time == b.flight_time
            and bool(np.all(a.target == b.target)))

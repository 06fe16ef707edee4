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
- **carry** (between catch and release): no replanning, the release happens as planned;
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

from dataclasses import dataclass, field, replace

import numpy as np

from juggle.config.schema import Config
from juggle.planning.avoidance import (
    AvoidSettings,
    Choice,
    ThrowVariant,
    choose,
    slacks,
    thrown_path,
    variants,
)
from juggle.planning.carry import beat_cycle, choose_carry
from juggle.planning.clearance import FUNNEL_CENTRE, FUNNEL_REACH, BallPath, moving_approaches
from juggle.planning.planner import Plan, Planner
from juggle.planning.problem import CatchThrowProblem
from juggle.planning.schedule import PlanSchedule
from juggle.planning.sqp import CONVERGED, REAL_TIME
from juggle.planning.trajectory import JointTrajectory

IDLE = "idle"
VACANT = "vacant"
CARRY = "carry"
RECOVERY = "recovery"
FUNNEL_STEP = 0.01  # [s] between the samples of the funnel's path (funnel_slack)


@dataclass(frozen=True)
class Prediction:
    """The selected ball's predicted touchdown: ball id, time [s], point (3,) [m] and, if known,
    the ball's velocity there (3,) [m/s] (the catch then faces the ball); ``next_t``: the next
    other ball's touchdown time [s] if one is in flight (adaptive carry,
    :mod:`juggle.planning.carry`); ``others``: the other balls' predicted paths
    (:func:`juggle.planning.avoidance.traffic`, collision-aware throwing); ``beat``: the
    partner's period between throws [s] if known (:func:`juggle.planning.carry.beat_cycle`)."""

    ball: int
    t: float
    point: np.ndarray
    velocity: np.ndarray | None = None
    next_t: float | None = None
    others: tuple[BallPath, ...] = ()
    beat: float | None = None


@dataclass(frozen=True)
class Decision:
    """What one call did: ``plan`` is a new plan for the controller or None (keep the current
    one); ``phase`` the phase it was taken in; ``reason`` says why, for logs and dashboards."""

    plan: Plan | None
    phase: str
    reason: str
    attempted: Plan | None = None
    slack: float | None = None  # the plan's clearance slack [m] (collision avoidance on)
    moved: bool = False  # the throw was moved off the nominal one to keep clear
    funnel_slack: float | None = None  # the funnel's clearance slack from the other balls [m]

    @property
    def code(self) -> str:
        """``planned`` (a new plan), ``failed`` (a solve without a plan), ``skipped`` (not
        solved: the rate limit, a catch too late to plan, or a replan the prediction did not
        call for) or ``none`` (nothing to do)."""
        if self.attempted is not None:
            return "planned" if self.plan is not None else "failed"
        if "limit" in self.reason or "too late" in self.reason or "plan stands" in self.reason:
            return "skipped"
        return "none"


@dataclass
class OnlineStats:
    """Counters over a session."""

    cold: int = 0
    warm: int = 0
    failed: int = 0
    skipped_rate: int = 0
    skipped_lead: int = 0
    skipped_small: int = 0  # replans not made: the prediction moved too little
    withdrawn: int = 0
    avoid_moved: int = 0  # plans whose throw was moved to keep clear of the other balls
    avoid_unclear: int = 0  # plans with no throw that kept clear (the best one was made)
    funnel_close: int = 0  # plans whose funnel path comes closer to another ball than needed
    solve_times: list[float] = field(default_factory=list)


class OnlinePlanner:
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
            return Decision(None, phase, "carrying: the release happens as planned")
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
        if plan.trajectory is not None:
            self.schedule.prune(now)
            self.schedule.add(plan.trajectory)
        kind = "replanned" if same else "new catch"
        return Decision(plan, phase, f"{kind}: {plan.status} in {plan.stats.iterations} "
                        "iterations", plan, slack, choice is not None and choice.moved, funnel)

    # -- collision-aware throwing ------------------------------------------------------------

    def plan_slack(self, plan: Plan, others: tuple[BallPath, ...]) -> float:
        """The clearance slack [m] of ``plan``'s thrown ball from ``others``, from its planned
        release (inf without a release or others)."""
        if plan.release is None or self.avoid is None or not others:
            return float("inf")
        p = plan.problem
        target = self.target if p.target is None else p.target
        flight = self.flight_time if p.flight_time is None else p.flight_time
        path = thrown_path(plan.release[0], plan.grid.t_release, target, flight)
        return float(slacks([path], list(others), self.avoid)[0])

    def funnel_slack(self, plan: Plan, others: tuple[BallPath, ...], now: float) -> float:
        """The clearance slack [m] of ``plan``'s funnel from the balls in flight among
        ``others`` (those it does not catch; not the partner's next throws, which are the
        balls it catches next) from ``now`` to the end of the follow-through
        after its release: the least distance of the funnel's sphere
        (:data:`~juggle.planning.clearance.FUNNEL_REACH`) from a ball's centre, every
        :data:`FUNNEL_STEP`, less the ball's radius, its prediction's uncertainty and the
        margin (inf without a trajectory, a release or others)."""
        traj, s = plan.trajectory, self.avoid
        flying = [o for o in others if not o.predicted]
        if traj is None or plan.release is None or s is None or not flying:
            return float("inf")
        t_from = max(now, traj.t_start)
        t_until = min(traj.t_end, plan.grid.t_release + self._follow)
        if t_until < t_from:
            return float("inf")
        times = np.arange(t_from, t_until + 1e-9, FUNNEL_STEP)
        q, qd, qdd, _ = traj.sample_many(times)
        m = self.planner.chain.motion(q, qd, qdd, jacobians=False)
        centre = m.x + FUNNEL_CENTRE * m.axis
        d = moving_approaches(times, centre, flying)
        std = np.array([o.std for o in flying])
        return float(np.min(d - (FUNNEL_REACH + s.radius + s.sigmas * std + s.margin)))

    def release_guess(self, catch: np.ndarray) -> np.ndarray:
        """Where a new catch at ``catch`` (3,) [m] is expected to release its ball (3,) [m]:
        from the plan library (:meth:`Planner.release_guess`), or without one the last plan's
        release moved with the catch."""
        if self.planner.library is None and self._release_offset is not None:
            return np.asarray(catch, dtype=float) + self._release_offset
        return self.planner.release_guess(catch)

    def carry_window(self, nominal: float) -> tuple[float, float]:
        """The carry times [s] a throw of the ``nominal`` carry may take to keep clear:
        ``planner.avoid_carry_window``, except that a carry the beat cycle or the next ball
        shortened (below ``planner.carry_time``) may be shortened further (to
        ``planner.beat_carry_min``, by at most 0.1 s) but never lengthened: a longer one
        takes the time the next catch's approach needs (at the 5-ball rate, 1.366 Hz, such
        throws left 14 of 150 balls without a plan, against 2 with the rule;
        BENCHMARKS.md, sim)."""
        assert self.avoid is not None
        lo, hi = self.avoid.carry_window
        if nominal < self.carry_time:
            lo, hi = min(lo, max(self.beat_carry_min, nominal - 0.1)), min(hi, nominal)
        return lo, hi

    def _avoid(self, prediction: Prediction, same: bool, carry: float | None) -> Choice | None:
        """The throw for this catch (None: avoidance off or nothing in the way): a replan keeps
        its throw while that stays clear; otherwise :func:`choose` among the variants around
        the nominal throw."""
        s = self.avoid
        if s is None or not prediction.others:
            return None
        others = list(prediction.others)
        cur = self.current
        if same and cur is not None and cur.release is not None:
            keep = self.plan_slack(cur, prediction.others)
            if keep >= 0.0:
                p = cur.problem
                c = self.carry_time if p.carry_time is None else p.carry_time
                t = self.target if p.target is None else p.target
                f = self.flight_time if p.flight_time is None else p.flight_time
                moved = c != self.carry_time or f != self.flight_time or bool(
                    np.any(t != self.target))
                return Choice(ThrowVariant(c, t, f, 1.0 if moved else 0.0), keep, keep)
            release = cur.release[0]
        else:
            release = self.release_guess(np.asarray(prediction.point))
        nominal = self.carry_time if carry is None else carry
        if self._variants is None or self._variants[0] != nominal:  # the same every call
            window = self.carry_window(nominal)
            self._variants = (nominal, variants(nominal, self.target, self.flight_time,
                                                replace(s, carry_window=window)))
        return choose(prediction.t, release, self._variants[1], others, s)

"""The avoidance half of :class:`~juggle.planning.online.OnlinePlanner` (issue 17): which throw
a plan makes, and how clear of the other balls its ball and its funnel keep.

:class:`ThrowAvoidance` is a mixin: the online planner holds the state it reads (the current
plan, the avoidance settings, the nominal throw) and calls :meth:`ThrowAvoidance._avoid` before
each solve and the slacks after it. Times [s], positions [m].
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from juggle.planning.avoidance import (
    AvoidSettings,
    Choice,
    ThrowVariant,
    choose,
    slacks,
    thrown_path,
    variants,
)
from juggle.planning.clearance import FUNNEL_CENTRE, FUNNEL_REACH, BallPath, moving_approaches
from juggle.planning.online_values import Prediction
from juggle.planning.planner import Plan, Planner

FUNNEL_STEP = 0.01  # [s] between the samples of the funnel's path (funnel_slack)


class ThrowAvoidance:
    """Collision-aware throwing for the online planner (mixed into
    :class:`~juggle.planning.online.OnlinePlanner`, which sets these attributes)."""

    planner: Planner
    avoid: AvoidSettings | None
    current: Plan | None
    target: np.ndarray
    flight_time: float
    carry_time: float
    beat_carry_min: float
    _follow: float
    _release_offset: np.ndarray | None
    _variants: tuple[float, list[ThrowVariant]] | None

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

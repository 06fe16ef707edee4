"""The values the online planner (:mod:`juggle.planning.online`) takes and gives: the selected
ball's prediction, what one call decided, and the counters over a session."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from juggle.planning.clearance import BallPath
from juggle.planning.planner import Plan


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
    own: BallPath | None = None  # the selected ball's own path (a throw replanned in the carry)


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
    rethrow: bool = False  # the plan re-throws the ball in the funnel (not the selected one)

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
    rethrown: int = 0  # throws replanned in the carry to keep clear of a tracked ball
    rethrow_failed: int = 0  # ... whose solve gave no plan that held every constraint
    rethrow_unclear: int = 0  # carries where no throw would have kept clear (none tried)
    solve_times: list[float] = field(default_factory=list)

"""Ground truth of a simulated session: what happened to every partner throw, and why.

The simulation knows where every ball really is, so each throw toward the robot gets an outcome
that no tracker error can blur (the tracker's own view of the trial, from its phase events, is
reported beside it):

- **success** (robot side): the robot caught the ball (it sat in the funnel) and its throw
  reached the partner's region;
- otherwise the first cause that applies, in this order: ``ball_collision`` (the ball touched
  another ball and then failed), ``bounced_out`` (caught, but it
  left the funnel within :data:`BOUNCE_TIME` of the catch), ``throw_missed`` (thrown by the
  robot but fell before the partner's region), ``no_feasible_plan`` (no plan for this ball ever
  reached the arm), ``outside_workspace`` (the tracker predicted its touchdown outside the
  workspace, so the robot never tried), ``missed_catch`` (planned, but the ball fell past the
  funnel or came back to the partner uncaught). ``dropped_by_partner`` exists for completeness:
  the scripted partner catches every ball that reaches its region.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

SUCCESS = "success"
CAUSE_COLLISION = "ball_collision"
CAUSE_BOUNCED_OUT = "bounced_out"
CAUSE_THROW_MISSED = "throw_missed"
CAUSE_NO_PLAN = "no_feasible_plan"
CAUSE_OUTSIDE = "outside_workspace"
CAUSE_MISSED_CATCH = "missed_catch"
CAUSE_PARTNER_DROPPED = "dropped_by_partner"
CAUSE_STUCK = "stuck"  # in play too long (kept in the funnel, lodged on the arm): taken out
CAUSES = (CAUSE_MISSED_CATCH, CAUSE_BOUNCED_OUT, CAUSE_COLLISION, CAUSE_NO_PLAN, CAUSE_OUTSIDE,
          CAUSE_THROW_MISSED, CAUSE_PARTNER_DROPPED, CAUSE_STUCK)
BOUNCE_TIME = 0.15  # [s] leaving the funnel sooner than this after the catch is a bounce
SEATED_TIME = 0.03  # [s] a ball counts as caught after this long in the funnel


@dataclass
class ThrowRecord:
    """One partner throw toward the robot and what became of it (mutable while it plays out).

    Attributes:
        index: throw number. t: takeoff [s]. ball: pool index. target: (3,) touchdown target
        [m]. t_target: its time [s]. planned: a plan for this ball reached the arm.
        predicted_outside: the tracker's last touchdown prediction lay outside the workspace.
        collided: touched another ball before the outcome. t_in_funnel: since when it sits in
        the funnel [s]. t_caught: when it counted as caught. t_left: when it left the funnel.
        outcome: :data:`SUCCESS`, a cause, or None while open. t_end: when it was decided.
        attempt: the attempt of the trial protocol it belongs to (1, 2, ...; 0: no protocol).
        slack: the clearance slack of the robot's last plan for it [m] (collision avoidance
        on: predicted distance from the other balls minus the clearance needed; None: off or
        not planned). moved: that plan's throw was moved off the nominal one to keep clear.
        funnel_slack: that plan's funnel clearance slack from the other balls [m] (the same
        terms, the funnel a sphere; :meth:`juggle.planning.online.OnlinePlanner.funnel_slack`).
    """

    index: int
    t: float
    ball: int
    target: np.ndarray
    t_target: float
    planned: bool = False
    predicted_outside: bool = False
    collided: bool = False
    t_in_funnel: float | None = None
    t_caught: float | None = None
    t_left: float | None = None
    outcome: str | None = None
    t_end: float | None = None
    attempt: int = 0
    slack: float | None = None
    moved: bool = False
    funnel_slack: float | None = None

    @property
    def caught(self) -> bool:
        return self.t_caught is not None

    @property
    def success(self) -> bool:
        return self.outcome == SUCCESS

    def in_funnel(self, t: float, inside: bool) -> None:
        """Feed whether the ball sits in the funnel at time ``t`` [s]."""
        if self.outcome is not None:
            return
        if inside:
            if self.t_in_funnel is None:
                self.t_in_funnel = t
            if self.t_caught is None and t - self.t_in_funnel >= SEATED_TIME:
                self.t_caught = self.t_in_funnel
        else:
            if self.t_caught is not None and self.t_left is None:
                self.t_left = t
            self.t_in_funnel = None

    def reached_partner(self, t: float) -> None:
        """The ball arrived in the partner's region (descending)."""
        if self.outcome is not None:
            return
        if self.caught and self.t_left is not None:
            self.outcome = SUCCESS  # a collision on the way does not matter if it arrived
        else:
            self.outcome = self._miss_cause()
        self.t_end = t

    def fell(self, t: float) -> None:
        """The ball touched the floor."""
        if self.outcome is not None:
            return
        if self.caught:
            assert self.t_caught is not None
            if self.collided:
                self.outcome = CAUSE_COLLISION
            elif self.t_left is not None and self.t_left - self.t_caught < BOUNCE_TIME:
                self.outcome = CAUSE_BOUNCED_OUT
            elif self.t_left is None:
                self.outcome = CAUSE_BOUNCED_OUT  # fell with the funnel: it never settled
            else:
                self.outcome = CAUSE_THROW_MISSED
        else:
            self.outcome = self._miss_cause()
        self.t_end = t

    def stuck(self, t: float) -> None:
        """The ball stayed in play too long (the trial protocol's operator takes it out)."""
        if self.outcome is None:
            self.outcome, self.t_end = CAUSE_STUCK, t

    def _miss_cause(self) -> str:
        if self.collided:
            return CAUSE_COLLISION
        if not self.planned:
            return CAUSE_OUTSIDE if self.predicted_outside else CAUSE_NO_PLAN
        return CAUSE_MISSED_CATCH

    def as_dict(self) -> dict[str, object]:
        """JSON-friendly record."""
        return {
            "index": self.index, "t": round(self.t, 4), "ball": self.ball,
            "target": [round(float(v), 4) for v in self.target], "outcome": self.outcome,
            "caught": self.caught, "planned": self.planned, "collided": self.collided,
            "t_caught": None if self.t_caught is None else round(self.t_caught, 4),
            "t_end": None if self.t_end is None else round(self.t_end, 4),
            "attempt": self.attempt,
            "slack": None if self.slack is None or not math.isfinite(self.slack)
            else round(self.slack, 4),
            "moved": self.moved,
            "funnel_slack": None if self.funnel_slack is None
            or not math.isfinite(self.funnel_slack) else round(self.funnel_slack, 4),
        }

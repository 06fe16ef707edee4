"""Trial metrics from the phase-event stream (paper IV: success rates, streaks, Table II).

Shared by the simulation, live trials and replays: everything is computed from
:class:`~juggle.tracking.events.PhaseEvent` values alone.

- A **cycle** starts when a ball leaves the partner's hand toward the robot and ends when the
  same ball is back in the partner's hand (success: the robot caught it on the way) or falls
  (failure, with the fall's cause). A ball that returns to the partner without a robot catch is a
  failure too. Cycles still open at the end of the stream are not counted.
- A **robot catch** is a Flight to Robot -> Held by Robot transition. A cycle is a robot-side
  success when the robot caught the ball and threw it back without failing on its side: the
  ball reached the partner, or it fell because the partner missed it.
- **Streaks** are runs of successful cycles in the order the cycles started; the expected streak
  length is the mean number of successes that follow a success, p / (1 - p) for a success rate
  p (with no failure at all it is the observed streak, a lower bound).
- **Throw metrics** (Table II) are over the partner's throws toward the robot: the period
  between throws (mean and std of the intervals), the touchdown variability (RMS distance of the
  fitted catch-plane crossings from their mean) and the apex height (mean and std) [m].
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from juggle.tracking import events as ev
from juggle.tracking.events import PhaseEvent
from juggle.tracking.phases import Phase


@dataclass(frozen=True)
class Cycle:
    """One ball's trip partner -> robot -> partner. ``cause`` is None for a success."""

    track: int
    t_start: float
    t_end: float
    robot_caught: bool
    success: bool
    cause: str | None


@dataclass(frozen=True)
class ThrowMetrics:
    """Table II of the paper over the partner's throws toward the robot (NaN when undefined)."""

    throws: int
    period_mean: float
    period_std: float
    td_variability: float
    apex_mean: float
    apex_std: float


@dataclass(frozen=True)
class TrialMetrics:
    """Everything a trial summary reports."""

    cycles: tuple[Cycle, ...]
    throws_to_robot: int
    robot_catches: int
    robot_successes: int
    cycle_success_rate: float
    robot_success_rate: float
    max_streak: int
    expected_streak: float
    failures: dict[str, int] = field(default_factory=dict)
    throw: ThrowMetrics | None = None

    def as_dict(self) -> dict[str, object]:
        """JSON-friendly summary (NaN becomes None)."""

        def num(x: float) -> float | None:
            return None if isinstance(x, float) and not math.isfinite(x) else x

        out: dict[str, object] = {
            "cycles": len(self.cycles),
            "throws_to_robot": self.throws_to_robot,
            "robot_catches": self.robot_catches,
            "robot_successes": self.robot_successes,
            "robot_success_rate": num(self.robot_success_rate),
            "cycle_success_rate": num(self.cycle_success_rate),
            "max_streak": self.max_streak,
            "expected_streak": num(self.expected_streak),
            "failures": dict(self.failures),
        }
        if self.throw is not None:
            out["throw_metrics"] = {k: num(v) for k, v in vars(self.throw).items()}
        return out


class CycleBuilder:
    """Completes cycles from phase events fed in time order, one event at a time (the live
    tracking process counts attempts with it; :func:`cycles_of` for a whole stream)."""

    def __init__(self) -> None:
        self._open: dict[int, dict] = {}

    def add(self, e: PhaseEvent) -> Cycle | None:
        """Feed one event; returns the cycle it completed, if any."""
        if e.new is Phase.FLIGHT_TO_ROBOT and e.old is Phase.HELD_BY_HUMAN:
            self._open[e.track] = {"t": e.t, "caught": False, "returned": False}
            return None
        c = self._open.get(e.track)
        if c is None:
            return None
        if e.old is Phase.FLIGHT_TO_ROBOT and e.new is Phase.HELD_BY_ROBOT:
            c["caught"] = True
        elif e.old is Phase.HELD_BY_ROBOT and e.new is Phase.FLIGHT_TO_HUMAN:
            c["returned"] = True
        elif e.new is Phase.HELD_BY_HUMAN:
            ok = c["caught"] and c["returned"] and e.old is Phase.FLIGHT_TO_HUMAN
            cause = None if ok else (e.cause or ev.CAUSE_NOT_CAUGHT)
            del self._open[e.track]
            return Cycle(e.track, c["t"], e.t, c["caught"], ok, cause)
        elif e.new is Phase.FELL_TO_GROUND or e.new is None:
            del self._open[e.track]
            return Cycle(e.track, c["t"], e.t, c["caught"], False, e.cause or ev.CAUSE_LOST)
        return None


def cycles_of(events: Iterable[PhaseEvent]) -> list[Cycle]:
    """The completed cycles of an event stream, in the order they started."""
    builder = CycleBuilder()
    done = [c for e in sorted(events, key=lambda e: e.t) if (c := builder.add(e)) is not None]
    done.sort(key=lambda c: c.t_start)
    return done


def td_variability(points: np.ndarray) -> float:
    """RMS distance [m] of touchdown points (N, 2) from their mean (NaN for fewer than 2)."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(pts) < 2:
        return math.nan
    return float(np.sqrt(((pts - pts.mean(axis=0)) ** 2).sum(axis=1).mean()))


def streaks(successes: Iterable[bool]) -> list[int]:
    """Lengths of the maximal runs of True."""
    runs, n = [], 0
    for ok in successes:
        if ok:
            n += 1
        elif n:
            runs.append(n)
            n = 0
    if n:
        runs.append(n)
    return runs


def expected_streak(successes: list[bool]) -> float:
    """p / (1 - p) for the success rate p; with no failure, the length of the observed run."""
    if not successes:
        return math.nan
    p = sum(successes) / len(successes)
    return float(len(successes)) if p == 1.0 else p / (1.0 - p)


def throw_metrics(events: Iterable[PhaseEvent]) -> ThrowMetrics:
    """Table II metrics of the partner's throws toward the robot."""
    starts, touchdowns, apexes = [], [], []
    for e in events:
        if e.old is Phase.HELD_BY_HUMAN and e.new is Phase.FLIGHT_TO_ROBOT:
            starts.append(e.t)
        if e.old is Phase.FLIGHT_TO_ROBOT and e.flight is not None:
            apexes.append(e.flight.apex_z)
            if e.flight.touchdown is not None:
                touchdowns.append(e.flight.touchdown.position[:2])
    starts.sort()
    periods = np.diff(starts) if len(starts) > 1 else np.array([])
    tdv = td_variability(np.array(touchdowns))
    return ThrowMetrics(
        throws=len(starts),
        period_mean=float(periods.mean()) if periods.size else math.nan,
        period_std=float(periods.std(ddof=1)) if periods.size > 1 else math.nan,
        td_variability=tdv,
        apex_mean=float(np.mean(apexes)) if apexes else math.nan,
        apex_std=float(np.std(apexes, ddof=1)) if len(apexes) > 1 else math.nan,
    )


def trial_metrics(events: Iterable[PhaseEvent]) -> TrialMetrics:
    """All trial metrics of an event stream."""
    events = list(events)
    cycles = cycles_of(events)
    throws = sum(1 for e in events
                 if e.old is Phase.HELD_BY_HUMAN and e.new is Phase.FLIGHT_TO_ROBOT)
    catches = sum(1 for e in events
                  if e.old is Phase.FLIGHT_TO_ROBOT and e.new is Phase.HELD_BY_ROBOT)
    ok = [c.success for c in cycles]
    robot_ok = [c.robot_caught and (c.success or c.cause == ev.CAUSE_PARTNER_MISSED)
                for c in cycles]
    runs = streaks(ok)
    failures = Counter(c.cause for c in cycles if c.cause is not None)
    n = len(cycles)
    return TrialMetrics(
        cycles=tuple(cycles),
        throws_to_robot=throws,
        robot_catches=catches,
        robot_successes=sum(robot_ok),
        cycle_success_rate=sum(ok) / n if n else math.nan,
        robot_success_rate=sum(robot_ok) / n if n else math.nan,
        max_streak=max(runs, default=0),
        expected_streak=expected_streak(ok),
        failures=dict(sorted(failures.items())),
        throw=throw_metrics(events),
    )

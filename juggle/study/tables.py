"""The paper's Tables I and II from study sessions (pure functions of their throws).

A :class:`Throw` is one partner throw toward the robot with what became of its cycle: from the
tracker's view (all a lab has: its phase events, :func:`tracked_throws`) or from a
simulation's ground truth (:func:`truth_throws`). Throws are grouped into the protocol's
attempts (:mod:`juggle.tracking.attempts`), the first ``discard`` attempts of a session are not
scored.

- **Table I** (per condition): cycle success over the scored throws of all participants, with
  the lowest and highest participant's rate; the longest streak of any participant, with the
  lowest and highest participant's longest; attempts and throws.
- **Table II** (per condition): the period between throws (within an attempt: the pause between
  attempts is not a throw interval), the touchdown variability (RMS distance of the touchdown
  points from their mean) and the apex height. *Averaged*: each participant's figure, then
  the mean over participants and, as ±, the std of the participants' means (the paper: "± std
  across 8 participants"). *Pooled*: all throws of all participants together, ± the std of all
  throws.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from juggle.tracking.attempts import Attempt, scored, split_attempts
from juggle.tracking.events import PhaseEvent
from juggle.tracking.metrics import cycles_of, streaks, td_variability
from juggle.tracking.phases import Phase
from juggle.tracking.selection import share_inside


@dataclass(frozen=True)
class Throw:
    """One throw toward the robot: its cycle's start and end [s], success, touchdown (x, y)
    [m] (NaN if unknown: for a caught ball the catch point) and apex height [m] (NaN)."""

    t_start: float
    t_end: float
    success: bool
    touchdown: tuple[float, float]
    apex: float


@dataclass(frozen=True)
class SessionThrows:
    """The scored throws of one session (one participant in one condition), by attempt."""

    participant: int
    condition: int
    attempts: tuple[Attempt, ...]

    @property
    def throws(self) -> list[Throw]:
        return [c for a in self.attempts for c in a.cycles]  # type: ignore[misc]


def tracked_throws(events: Iterable[PhaseEvent]) -> list[Throw]:
    """The tracker's throws: its completed cycles, each with the flight that started it (the
    touchdown and apex of that flight's fit)."""
    events = sorted(events, key=lambda e: e.t)
    flights: dict[int, list[PhaseEvent]] = {}
    for e in events:
        if e.old is Phase.FLIGHT_TO_ROBOT and e.flight is not None:
            flights.setdefault(e.track, []).append(e)
    out = []
    for c in cycles_of(events):
        f = next((e.flight for e in flights.get(c.track, ()) if c.t_start <= e.t <= c.t_end
                  and e.flight is not None), None)
        td = (math.nan, math.nan)
        apex = math.nan
        if f is not None:
            apex = float(f.apex_z)
            if f.touchdown is not None:
                td = (float(f.touchdown.position[0]), float(f.touchdown.position[1]))
        out.append(Throw(c.t_start, c.t_end, c.success, td, apex))
    return out


def truth_throws(records: Iterable[dict]) -> dict[int, list[Throw]]:
    """A simulation's ground truth (``throws.jsonl`` records) by the world's attempt number:
    the target touchdown point, no apex (the tracker measures it)."""
    out: dict[int, list[Throw]] = {}
    for r in records:
        if r.get("outcome") is None:
            continue
        t_end = r["t_end"] if r.get("t_end") is not None else r["t"]
        out.setdefault(int(r.get("attempt", 0)), []).append(
            Throw(float(r["t"]), float(t_end), r["outcome"] == "success",
                  (float(r["target"][0]), float(r["target"][1])), math.nan))
    return out


def session_throws(participant: int, condition: int, throws: Sequence[Throw],
                   discard: int) -> SessionThrows:
    """A session's scored attempts from its throws (split as the protocol counts)."""
    return SessionThrows(participant, condition,
                         tuple(scored(split_attempts(throws, condition), discard)))


def session_from_attempts(participant: int, condition: int, by_attempt: dict[int, list[Throw]],
                          discard: int) -> SessionThrows:
    """A session's scored attempts as numbered by the world (ground truth)."""
    attempts = [Attempt(k, tuple(sorted(v, key=lambda t: t.t_start)))
                for k, v in sorted(by_attempt.items())]
    return SessionThrows(participant, condition, tuple(scored(attempts, discard)))


def _max_streak(ok: Sequence[bool]) -> int:
    return max(streaks(ok), default=0)


def _rate(ok: Sequence[bool]) -> float:
    return sum(ok) / len(ok) if ok else math.nan


def in_workspace(throws: Sequence[Throw], workspace: np.ndarray | None) -> float:
    """Share [%] of ``throws`` whose touchdown (x, y) lies in the ``workspace`` polygon (V, 2)
    [m], of those with a known touchdown (NaN without a workspace or touchdowns). Every throw
    outside is a drop whatever the robot does (the paper: "any drop, including cases where the
    human throw missed the robot's reachable workspace, counts as a failure"), so this is the
    highest cycle success the partners' throws allow."""
    if workspace is None:
        return math.nan
    known = [t.touchdown for t in throws if math.isfinite(t.touchdown[0])]
    return 100.0 * share_inside(np.array(known, dtype=float), workspace)


def table1(sessions: Sequence[SessionThrows],
           workspace: np.ndarray | None = None) -> dict[int, dict[str, float]]:
    """Table I per condition: success [%] with min and max over participants, max streak with
    min and max, attempts, throws, participants; with the ``workspace`` polygon (V, 2) [m]
    also ``in_workspace``, the share of throws that came down in it (:func:`in_workspace`)."""
    out = {}
    for cond in sorted({s.condition for s in sessions}):
        group = [s for s in sessions if s.condition == cond]
        per_ok = [[t.success for t in sorted(s.throws, key=lambda t: t.t_start)]
                  for s in group]
        rates = [_rate(ok) for ok in per_ok if ok]
        streaks = [_max_streak(ok) for ok in per_ok]
        pooled = [x for ok in per_ok for x in ok]
        out[cond] = {
            "success": 100.0 * _rate(pooled),
            "success_min": 100.0 * min(rates) if rates else math.nan,
            "success_max": 100.0 * max(rates) if rates else math.nan,
            "max_streak": max(streaks, default=0),
            "max_streak_min": min(streaks, default=0),
            "max_streak_max": max(streaks, default=0),
            "attempts": sum(len(s.attempts) for s in group),
            "throws": len(pooled),
            "participants": len({s.participant for s in group}),
            "in_workspace": in_workspace([t for s in group for t in s.throws], workspace),
        }
    return out


def _periods(s: SessionThrows) -> list[float]:
    out = []
    for a in s.attempts:
        ts = sorted(c.t_start for c in a.cycles)
        out += np.diff(ts).tolist()
    return out


def _td_rms(points: np.ndarray) -> float:
    """Touchdown variability of the known (finite) points."""
    return td_variability(points[np.isfinite(points).all(axis=1)])


def _mean_std(x: Sequence[float]) -> tuple[float, float]:
    a = np.array([v for v in x if math.isfinite(v)], dtype=float)
    if a.size == 0:
        return math.nan, math.nan
    return float(a.mean()), float(a.std(ddof=1)) if a.size > 1 else math.nan


def participant_figures(s: SessionThrows) -> dict[str, float]:
    """One participant's Table I and II figures in one condition."""
    throws = sorted(s.throws, key=lambda t: t.t_start)
    ok = [t.success for t in throws]
    per = _periods(s)
    pm, ps = _mean_std(per) if s.condition > 1 else (math.nan, math.nan)
    am, asd = _mean_std([t.apex for t in throws])
    return {"attempts": len(s.attempts), "throws": len(throws), "successes": sum(ok),
            "success_rate": _rate(ok), "max_streak": _max_streak(ok),
            "period_mean": pm, "period_std": ps,
            "td_variability": _td_rms(np.array([t.touchdown for t in throws]).reshape(-1, 2)),
            "apex_mean": am, "apex_std": asd}


def table2(sessions: Sequence[SessionThrows]) -> dict[int, dict[str, dict[str, float]]]:
    """Table II per condition: ``averaged`` and ``pooled`` rows (period mean and std, TD
    variability, apex mean and std); a 1-ball condition has no period."""
    out = {}
    for cond in sorted({s.condition for s in sessions}):
        group = [s for s in sessions if s.condition == cond]
        figs = [participant_figures(s) for s in group]
        pm, ps = _mean_std([f["period_mean"] for f in figs])
        am, asd = _mean_std([f["apex_mean"] for f in figs])
        tds = [f["td_variability"] for f in figs if math.isfinite(f["td_variability"])]
        averaged = {"period_mean": pm, "period_std": ps,
                    "td_variability": float(np.mean(tds)) if tds else math.nan,
                    "apex_mean": am, "apex_std": asd}
        throws = [t for s in group for t in s.throws]
        periods = [p for s in group for p in _periods(s)] if cond > 1 else []
        qm, qs = _mean_std(periods)
        bm, bs = _mean_std([t.apex for t in throws])
        pooled = {"period_mean": qm, "period_std": qs,
                  "td_variability": _td_rms(np.array([t.touchdown for t in throws])
                                            .reshape(-1, 2)),
                  "apex_mean": bm, "apex_std": bs}
        out[cond] = {"averaged": averaged, "pooled": pooled}
    return out

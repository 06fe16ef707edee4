"""Attempts of the paper's trial protocol (section IV-A), from the cycles a trial produced.

An attempt runs until a drop: with one ball every catch-and-return cycle is an attempt of its
own (Table I: 320 attempts, 320 throws); with more balls the cycles run on until one fails,
and that failure ends the attempt. Cycles that had already started when the failing one ended
(the balls still in the air after the drop) belong to the same attempt, and so do those that
start within :data:`ATTEMPT_GRACE` of it (a throw already under way when the drop was seen:
the tracker's release and drop times are a frame or two off the truth's, and a partner does
not start a new attempt before picking the dropped ball up); the next attempt begins with the
first cycle that starts later. The first ``discard`` attempts of a
condition are warm-up and not scored (the paper: 10 of 50 / 20 / 50).

Works on the tracker's :class:`~juggle.tracking.metrics.Cycle` values (all a lab has) and on
anything with the same ``t_start``, ``t_end`` and ``success`` attributes.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

from juggle.tracking.metrics import streaks

ATTEMPT_GRACE = 0.5  # [s] a cycle starting this soon after the drop is still the drop's attempt


class _CycleLike(Protocol):
    @property
    def t_start(self) -> float: ...
    @property
    def t_end(self) -> float: ...
    @property
    def success(self) -> bool: ...


@dataclass(frozen=True)
class Attempt:
    """One attempt: its number (1, 2, ...) and its cycles in the order they started."""

    index: int
    cycles: tuple[_CycleLike, ...]

    @property
    def throws(self) -> int:
        return len(self.cycles)

    @property
    def successes(self) -> int:
        return sum(1 for c in self.cycles if c.success)

    @property
    def dropped(self) -> bool:
        """It ended with a failure (the last attempt of a run may end on the stop instead)."""
        return any(not c.success for c in self.cycles)


def split_attempts(cycles: Sequence[_CycleLike], balls: int) -> list[Attempt]:
    """The attempts of ``cycles`` (any order) in a condition of ``balls`` balls."""
    ordered = sorted(cycles, key=lambda c: c.t_start)
    out: list[Attempt] = []
    current: list[_CycleLike] = []
    ends_at: float | None = None  # the failure that ends the current attempt
    for c in ordered:
        if ends_at is not None and c.t_start >= ends_at + ATTEMPT_GRACE:
            out.append(Attempt(len(out) + 1, tuple(current)))
            current, ends_at = [], None
        current.append(c)
        if balls <= 1:
            out.append(Attempt(len(out) + 1, tuple(current)))
            current = []
        elif not c.success and ends_at is None:
            ends_at = c.t_end
    if current:
        out.append(Attempt(len(out) + 1, tuple(current)))
    return out


def scored(attempts: Sequence[Attempt], discard: int) -> list[Attempt]:
    """The attempts that count: all but the first ``discard``."""
    return list(attempts[discard:])


def attempt_figures(attempts: Sequence[Attempt]) -> dict[str, float | int | None]:
    """Table I's row of some (scored) attempts: attempts, throws, successful cycles, cycle
    success rate, the longest run of successful cycles (in the order they started)."""
    cycles = sorted((c for a in attempts for c in a.cycles), key=lambda c: c.t_start)
    ok = [c.success for c in cycles]
    return {"attempts": len(attempts), "throws": len(cycles), "successes": sum(ok),
            "success_rate": round(sum(ok) / len(ok), 6) if ok else None,
            "max_streak": max(streaks(ok), default=0)}

"""The time grid of a catch-and-throw plan: knots placed so that catch and release fall on knots.

The trajectory runs through three phases, each with its own number of intervals:

- **approach** ``[t0, t_TD]``: from the current state to the catch, ``n_approach`` equal
  intervals. When the touchdown prediction moves, the grid is re-timed: the same knots, with the
  approach intervals stretched or shrunk to end exactly at the new ``t_TD``;
- **carry** ``[t_TD, t_TO]``: ``n_carry`` equal intervals of ``carry / n_carry``;
- **recovery** ``[t_TO, t_end]``: first ``n_cone`` short intervals covering the clean-release
  window ``(t_TO, t_TO + cone_time]``, then ``n_recovery - n_cone`` equal intervals to the end.
  The window's knots sit at ``cone_time (i / n_cone)^2`` after the release, dense near it:
  the ball leaves the funnel like ``tau^3`` (position, speed and acceleration are equal at the
  release), so the direction in which it leaves is decided in the first few milliseconds.

Times [s]. Knot k sits at ``knots[k]``; interval k runs from knot k to knot k + 1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class GridShape:
    """Interval counts per phase: the sparsity pattern of the QP depends on these only."""

    n_approach: int = 12
    n_carry: int = 8
    n_recovery: int = 10
    n_cone: int = 4

    def __post_init__(self) -> None:
        if min(self.n_approach, self.n_carry, self.n_recovery) < 1:
            raise ValueError("every phase needs at least one interval")
        if not 1 <= self.n_cone < self.n_recovery:
            raise ValueError("the release window needs 1 .. n_recovery - 1 intervals")

    @property
    def n_intervals(self) -> int:
        """Total number of intervals N (there are N + 1 knots)."""
        return self.n_approach + self.n_carry + self.n_recovery

    @property
    def k_catch(self) -> int:
        """Knot index of the catch (t_TD)."""
        return self.n_approach

    @property
    def k_release(self) -> int:
        """Knot index of the release (t_TO)."""
        return self.n_approach + self.n_carry

    @property
    def carry_knots(self) -> range:
        """Knots of the carry phase [t_TD, t_TO) where the ball must stay seated."""
        return range(self.k_catch, self.k_release)

    @property
    def cone_knots(self) -> range:
        """Knots in the clean-release window (t_TO, t_TO + cone_time]."""
        return range(self.k_release + 1, self.k_release + self.n_cone + 1)


@dataclass(frozen=True)
class TimeGrid:
    """Knot times of one plan.

    Attributes:
        shape: the interval counts. knots: (N + 1,) knot times [s]. h: (N,) interval lengths.
    """

    shape: GridShape
    knots: np.ndarray
    h: np.ndarray

    @property
    def t_catch(self) -> float:
        return float(self.knots[self.shape.k_catch])

    @property
    def t_release(self) -> float:
        return float(self.knots[self.shape.k_release])

    @property
    def t_end(self) -> float:
        return float(self.knots[-1])


def make_grid(shape: GridShape, t0: float, t_catch: float, carry: float, recovery: float,
              cone_time: float) -> TimeGrid:
    """The grid from ``t0`` through the catch at ``t_catch`` [s], a carry of ``carry`` [s] and
    a recovery of ``recovery`` [s], whose first ``cone_time`` [s] is the release window."""
    if not t_catch > t0:
        raise ValueError(f"the catch at {t_catch:.3f} s must come after the start {t0:.3f} s")
    if not 0.0 < cone_time < recovery:
        raise ValueError("the release window must be shorter than the recovery")
    s = shape
    approach = np.full(s.n_approach, (t_catch - t0) / s.n_approach)
    carry_h = np.full(s.n_carry, carry / s.n_carry)
    cone_h = cone_time * np.diff((np.arange(s.n_cone + 1) / s.n_cone) ** 2)
    rest_h = np.full(s.n_recovery - s.n_cone, (recovery - cone_time) / (s.n_recovery - s.n_cone))
    h = np.concatenate([approach, carry_h, cone_h, rest_h])
    knots = t0 + np.concatenate([[0.0], np.cumsum(h)])
    knots[s.k_catch] = t_catch  # exact, whatever the rounding of the sums
    h = np.diff(knots)
    return TimeGrid(s, knots, h)

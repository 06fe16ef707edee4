"""The partner's rhythm: when the next throws toward the robot will leave the partner's hand.

Collision-aware throwing (issue 17) needs the paths of the balls the robot's throw will meet.
Most are in flight when the robot plans and the tracker predicts them; but the ones that cost
the most throws are not thrown yet: the robot's ball comes down to the partner's hand just
after the partner has thrown the next one up from it (at 0.5 Hz every collision of a 150-throw
session was of this kind; BENCHMARKS.md, sim). A partner juggles to a rhythm, so the next throw
is predictable from the last ones: :class:`PartnerRhythm` keeps the launches it has seen (time,
position and velocity, from the tracker's flights to the robot) and predicts the next ones at
the median interval, each as the recent throws' paths moved to that time (the direction of
the next throw is not known; the recent ones sample it).

A launch time is the tracker's start of the flight (``phase_since`` of a ball in flight to the
robot: its first measurement, found in hindsight); its state there is the ball's latest
estimate between ``settle`` and ``refine`` after it, propagated back under gravity. Times [s],
positions [m], velocities [m/s].
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from juggle.tracking.ballistics import GRAVITY
from juggle.tracking.phases import Phase


@dataclass(frozen=True)
class Launch:
    """One partner throw seen: launch time [s], position (3,) [m] and velocity (3,) [m/s]."""

    t: float
    p0: np.ndarray
    v0: np.ndarray


class PartnerRhythm:
    """The launches of the partner's throws toward the robot, and the next ones predicted.

    ``window``: launches kept; ``settle`` [s]: how long after its launch a ball's velocity is
    first taken as its launch velocity (``refine`` [s]: the last time); ``sigma_floor`` [s]:
    the least timing uncertainty of a prediction; ``max_gap`` [s]: a longer interval is a
    pause, not a beat.
    """

    def __init__(self, window: int = 6, settle: float = 0.06, refine: float = 0.3,
                 sigma_floor: float = 0.03, max_gap: float = 3.0) -> None:
        self.window, self.settle, self.refine = window, settle, refine
        self.sigma_floor, self.max_gap = sigma_floor, max_gap
        self.launches: list[Launch] = []

    def observe(self, t: float,
                balls: Iterable[tuple[Phase, float, np.ndarray, np.ndarray]]) -> None:
        """One tracker output at ``t``: ``balls`` as (phase, phase_since, position, velocity).
        A ball in flight to the robot is recorded from ``settle`` after its launch, and its
        launch state refined from each later estimate up to ``refine`` after it."""
        for phase, since, pos, vel in balls:
            if phase is not Phase.FLIGHT_TO_ROBOT or not math.isfinite(since):
                continue
            dt = t - since
            if dt < self.settle or dt > self.refine:
                continue
            p, v = np.asarray(pos, dtype=float), np.asarray(vel, dtype=float)
            if not (np.all(np.isfinite(p)) and np.all(np.isfinite(v))):
                continue
            v0 = v - GRAVITY * dt
            p0 = p - v0 * dt - 0.5 * GRAVITY * dt * dt
            launch = Launch(float(since), p0, v0)
            same = [i for i, x in enumerate(self.launches) if abs(x.t - launch.t) < 1e-6]
            if same:
                self.launches[same[0]] = launch
                continue
            self.launches.append(launch)
            self.launches.sort(key=lambda x: x.t)
            del self.launches[:-self.window]

    def beat(self) -> tuple[float, float] | None:
        """(period, sigma) [s] of the recent launches: the median interval and the intervals'
        standard deviation (at least ``sigma_floor``; from a single interval, a tenth of it);
        None before the first interval."""
        ts = np.array([launch.t for launch in self.launches])
        gaps = np.diff(ts)
        gaps = gaps[(gaps > 0.05) & (gaps < self.max_gap)]
        if gaps.size == 0:
            return None
        period = float(np.median(gaps))
        spread = float(np.std(gaps)) if gaps.size > 1 else 0.1 * period
        return period, max(self.sigma_floor, spread)

    def next_launches(self, t_from: float, t_until: float) -> list[float]:
        """Predicted launch times [s] in (``t_from`` - 2 sigma, ``t_until``]: the last launch
        plus whole periods (a beat more than 2 sigma overdue is taken as skipped)."""
        beat = self.beat()
        if beat is None or not self.launches:
            return []
        period, sigma = beat
        t = self.launches[-1].t + period
        out: list[float] = []
        while t <= t_until and len(out) < 8:
            if t > t_from - 2.0 * sigma:
                out.append(t)
            t += period
        return out

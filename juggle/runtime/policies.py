"""The small decision rules of the live processes, as pure classes (tested without processes).

- :class:`Window`: rolling percentiles of a measured quantity (latencies, period errors).
- :class:`Heartbeats`: the supervisor's stall detection from heartbeat sequence numbers.
- :class:`PlannerSilence`: what the control process does when the planner stops beating.
- :class:`InvalidRun`: consecutive invalid mocap frames, and when they become a fault.
- :class:`LatencyEstimate`: how far ahead a live plan must start to cover its solve time.
- :class:`StartOffsets`: one such estimate per kind of planner call (new catch, small and
  large replan).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np


class Window:
    """The last ``size`` values of a measurement; percentiles on request."""

    def __init__(self, size: int = 2000) -> None:
        self._values: deque[float] = deque(maxlen=size)
        self.count = 0

    def add(self, value: float) -> None:
        self._values.append(value)
        self.count += 1

    def percentile(self, q: float) -> float:
        """The ``q``-th percentile (0-100) of the window; NaN when empty."""
        if not self._values:
            return math.nan
        return float(np.percentile(np.fromiter(self._values, float), q))

    def max(self) -> float:
        return max(self._values) if self._values else math.nan


@dataclass(frozen=True)
class Stall:
    """A process whose heartbeat stopped: its name and for how long [s]."""

    process: str
    silent_for: float
    limit: float


class Heartbeats:
    """Stall detection: a process is stalled when its heartbeat (the seq of its status slot)
    has not changed for ``periods`` of its nominal period, and at least ``floor`` [s]."""

    def __init__(self, periods: dict[str, float], count: int, floor: float) -> None:
        self.limits = {name: max(count * p, floor) for name, p in periods.items()}
        self._seen: dict[str, tuple[int, float]] = {}
        self.longest: dict[str, float] = {}  # the longest silence seen per process [s]

    def observe(self, name: str, seq: int, now: float) -> Stall | None:
        """Feed the heartbeat ``seq`` of ``name`` seen at ``now`` [s]; a :class:`Stall` if it
        has been unchanged for longer than the limit."""
        last = self._seen.get(name)
        if last is None or seq != last[0]:
            self._seen[name] = (seq, now)
            return None
        silent = now - last[1]
        limit = self.limits[name]
        if silent > self.longest.get(name, 0.0):
            self.longest[name] = silent
        return Stall(name, silent, limit) if silent > limit else None

    def report(self) -> dict[str, dict[str, float]]:
        """Per process: the longest silence the watchdog saw and its limit [s] (the
        summary's ``watchdog``)."""
        return {n: {"longest_silence_s": round(self.longest.get(n, 0.0), 4),
                    "limit_s": round(lim, 4)} for n, lim in self.limits.items()}

    def closest(self) -> tuple[str, float] | None:
        """The process whose longest silence came closest to its limit, and that fraction of
        the limit (None before any silence)."""
        ratios = [(n, t / self.limits[n]) for n, t in self.longest.items() if t > 0]
        return max(ratios, key=lambda r: r[1]) if ratios else None

    def silence(self, name: str, now: float) -> float:
        """Seconds since the heartbeat of ``name`` last changed (0 if never seen)."""
        last = self._seen.get(name)
        return 0.0 if last is None else now - last[1]


class PlannerSilence:
    """Control's reaction to a silent planner: ``run`` while it beats, ``hold`` (the last
    setpoint, no trajectory) after ``hold_after`` [s] of silence, ``stop`` (safe stop) after
    ``stop_after`` [s]. A planner that beats again ends a hold (not a stop)."""

    RUN, HOLD, STOP = "run", "hold", "stop"

    def __init__(self, hold_after: float, stop_after: float) -> None:
        self.hold_after = hold_after
        self.stop_after = max(stop_after, hold_after)
        self._beat = -1
        self._since = math.nan
        self.stopped = False

    def update(self, beat: int, now: float) -> str:
        if beat != self._beat or math.isnan(self._since):
            self._beat, self._since = beat, now
        if self.stopped:
            return self.STOP
        silent = now - self._since
        if silent > self.stop_after:
            self.stopped = True
            return self.STOP
        return self.HOLD if silent > self.hold_after else self.RUN

    def silent_for(self, now: float) -> float:
        return 0.0 if math.isnan(self._since) else now - self._since


class InvalidRun:
    """Counts frames whose markers are not all finite; ``limit`` in a row is a fault."""

    def __init__(self, limit: int) -> None:
        self.limit = limit
        self.run = 0
        self.total = 0

    def update(self, markers: np.ndarray) -> bool:
        """Feed one frame's markers (M, 3); True when the run of bad frames reaches the limit."""
        if markers.size and not np.isfinite(markers).all():
            self.run += 1
            self.total += 1
        else:
            self.run = 0
        return self.run >= self.limit


class LatencyEstimate:
    """The start offset of a live plan [s]: the ``quantile`` of the last ``size`` solve times,
    times ``margin``, within [``floor``, ``ceiling``] (``floor`` before any solve)."""

    def __init__(self, floor: float, ceiling: float, size: int = 20, quantile: float = 90.0,
                 margin: float = 1.2) -> None:
        self.floor, self.ceiling = floor, max(floor, ceiling)
        self.quantile, self.margin = quantile, margin
        self._solves: deque[float] = deque(maxlen=size)

    def add(self, solve_time: float) -> None:
        if math.isfinite(solve_time) and solve_time >= 0:
            self._solves.append(solve_time)

    @property
    def samples(self) -> int:
        """Solve times held (at most ``size``)."""
        return len(self._solves)

    @property
    def value(self) -> float:
        if not self._solves:
            return self.floor
        q = float(np.percentile(np.fromiter(self._solves, float), self.quantile)) * self.margin
        return min(max(q, self.floor), self.ceiling)


# A replan whose prediction moved less than this from the plan's own (catch point [m], catch
# time [s]) is a small one: on 205 replans of a SIL run, 185 took one SQP iteration (catch
# moved 1.2 mm at p50, 10 mm at most), those of 2-3 iterations had moved 11-110 mm; the slow
# large ones would set the start offset of every small one.
SMALL_REPLAN = (0.005, 0.005)

NEW_CATCH, SMALL_REPLAN_KIND, LARGE_REPLAN_KIND = "new catch", "small replan", "large replan"
RETHROW_KIND = "rethrow"  # a throw replanned in the carry (its own solve times: 5-12 iterations)


class StartOffsets:
    """The start offsets of live plans: a :class:`LatencyEstimate` for new catches, one for
    replans whose prediction moved little (:data:`SMALL_REPLAN`) and one for the others, all
    with the same settings (``floor``, ``ceiling`` [s], ``size``, ``quantile`` [%],
    ``margin``)."""

    def __init__(self, floor: float, ceiling: float, size: int, quantile: float,
                 margin: float) -> None:
        self.estimates = {k: LatencyEstimate(floor, ceiling, size, quantile, margin)
                          for k in (NEW_CATCH, SMALL_REPLAN_KIND, LARGE_REPLAN_KIND,
                                    RETHROW_KIND)}

    @staticmethod
    def kind(replan: bool, catch: np.ndarray | None = None, t_catch: float = math.nan,
             planned_catch: np.ndarray | None = None, planned_t: float = math.nan,
             rethrow: bool = False) -> str:
        """The kind of a call: a re-throw (``rethrow``: in the carry), else a new catch unless
        ``replan``; a replan is small when its prediction (``catch`` (3,) [m], ``t_catch``
        [s]) is within :data:`SMALL_REPLAN` of the current plan's (``planned_catch``,
        ``planned_t``)."""
        if rethrow:
            return RETHROW_KIND
        if not replan:
            return NEW_CATCH
        if catch is None or planned_catch is None:
            return LARGE_REPLAN_KIND
        moved = float(np.linalg.norm(np.asarray(catch) - np.asarray(planned_catch)))
        late = abs(t_catch - planned_t)
        if moved < SMALL_REPLAN[0] and late < SMALL_REPLAN[1]:
            return SMALL_REPLAN_KIND
        return LARGE_REPLAN_KIND

    def value(self, kind: str) -> float:
        """The start offset [s] for a call of ``kind``. A large replan is never given less
        than a small one, and before its first solve it gets a new catch's offset; a re-throw
        before its first one gets a large replan's."""
        est = self.estimates
        if kind == RETHROW_KIND and not est[RETHROW_KIND].samples:
            kind = LARGE_REPLAN_KIND
        if kind == LARGE_REPLAN_KIND:
            large = est[LARGE_REPLAN_KIND]
            prior = large.value if large.samples else est[NEW_CATCH].value
            return max(prior, est[SMALL_REPLAN_KIND].value)
        return est[kind].value

    def add(self, kind: str, solve_time: float) -> None:
        """A successful solve of ``kind`` took ``solve_time`` [s]."""
        self.estimates[kind].add(solve_time)

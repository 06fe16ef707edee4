"""Run the tracker over a recorded take as if it were live."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from juggle.config.schema import Config
from juggle.io.takes import Take
from juggle.tracking.events import PhaseEvent, TrackerOutput
from juggle.tracking.metrics import TrialMetrics, trial_metrics
from juggle.tracking.tracker import Tracker, TrackerStats


@dataclass(frozen=True)
class TrackedTake:
    """The tracker's output for every frame of a take, its events, metrics and counters."""

    outputs: tuple[TrackerOutput, ...]
    events: tuple[PhaseEvent, ...]
    metrics: TrialMetrics
    stats: TrackerStats
    track_ids: tuple[int, ...]


def track_take(take: Take, cfg: Config,
               progress: Callable[[int, int], None] | None = None) -> TrackedTake:
    """Feed every frame of ``take`` to a fresh tracker; ``progress(done, total)`` if given."""
    tracker = Tracker.from_config(cfg)
    outputs: list[TrackerOutput] = []
    events: list[PhaseEvent] = []
    ids: set[int] = set()
    total = len(take)
    for i in range(total):
        funnel = None if take.funnel is None else take.funnel[i]
        out = tracker.step(float(take.t[i]), take.markers[i], funnel)
        outputs.append(out)
        events.extend(out.events)
        ids.update(b.id for b in out.balls)
        if progress is not None and (i % 500 == 0 or i == total - 1):
            progress(i + 1, total)
    return TrackedTake(tuple(outputs), tuple(events), trial_metrics(events), tracker.stats,
                       tuple(sorted(ids)))

"""``juggle export``: a run log (``juggle run`` or ``juggle sim``) as an MCAP file for Foxglove.

The log's records of every channel the topics are made from (:data:`~juggle.foxglove.topics.
CHANNELS`) are merged by their run clock time and fed to one
:class:`~juggle.foxglove.topics.Converter`; its messages go to an MCAP file through the
Foxglove SDK's writer, on channels with Foxglove's schemas (protobuf) or JSON schemas of our
own (:mod:`juggle.foxglove.channels`). Every message's log time is its record's run clock
time, so the file scrubs like the run went (the run starts at time 0).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from juggle.config import Config
from juggle.errors import JuggleError
from juggle.foxglove.channels import TopicChannels
from juggle.foxglove.topics import CHANNELS, Converter
from juggle.runtime.logfiles import LogError, RunLog, load_run


class ExportError(JuggleError):
    """A log cannot be exported."""


@dataclass(frozen=True)
class ExportResult:
    """A written file: ``path``, messages per topic, the first and last time [s], and the
    records of each channel that went in."""

    path: Path
    counts: dict[str, int]
    span: tuple[float, float]
    records: dict[str, int]


def merged_order(channels: dict[str, np.ndarray]) -> tuple[list[str], np.ndarray, np.ndarray]:
    """The records of ``channels`` by time: (names, channel index (R,), record index (R,)),
    stable (records of one time in channel order, then in their own order)."""
    names = [c for c in CHANNELS if c in channels and len(channels[c])]
    if not names:
        return names, np.zeros(0, int), np.zeros(0, int)
    t = np.concatenate([channels[c]["t"] for c in names])
    which = np.concatenate([np.full(len(channels[c]), k) for k, c in enumerate(names)])
    index = np.concatenate([np.arange(len(channels[c])) for c in names])
    order = np.lexsort((index, which, t))
    return names, which[order], index[order]


def run_config(run: RunLog) -> Config:
    """The configuration the run logged (its config.yaml)."""
    from juggle.config.loader import build

    if not run.config:
        raise ExportError(f"{run.path}: no config.yaml: the scene cannot be drawn without the "
                          "run's configuration")
    try:
        return build(Config, run.config)
    except JuggleError as exc:
        raise ExportError(f"{run.path}/config.yaml: {exc}") from None


def export_log(log_dir: str | Path, out: str | Path | None = None, *, overwrite: bool = False,
               progress: Callable[[int, int], None] | None = None) -> ExportResult:
    """Write the log in ``log_dir`` as MCAP to ``out`` (default ``<log_dir>/run.mcap``);
    ``progress(done, total)`` is called every few thousand records."""
    import foxglove

    log_dir = Path(log_dir)
    if (log_dir / "events.jsonl").is_file() and not (log_dir / "channels.json").is_file():
        raise ExportError(f"{log_dir}: a session log without time series (it was run with "
                          "logging.series false): nothing to draw")
    try:
        run = load_run(log_dir)
    except LogError as exc:
        raise ExportError(str(exc)) from None
    cfg = run_config(run)
    path = Path(out) if out is not None else log_dir / "run.mcap"
    if path.exists() and not overwrite:
        raise ExportError(f"{path} exists (--force overwrites it)")
    names, which, index = merged_order(run.channels)
    if not len(which):
        raise ExportError(f"{log_dir}: the log has no records to export")
    conv = Converter(cfg)
    ctx = foxglove.Context()
    topics = TopicChannels(ctx)
    writer = foxglove.open_mcap(path, allow_overwrite=True, context=ctx)
    t_first = float(run.channels[names[which[0]]]["t"][index[0]])
    t_last = t_first
    try:
        for m in conv.static(t_first):
            topics.log(m)
        total = len(which)
        for k, (c, i) in enumerate(zip(which, index, strict=True)):
            name = names[c]
            recs = run.channels[name]
            for m in conv.convert(name, recs[i:i + 1]):
                topics.log(m)
                t_last = max(t_last, m.t)
            if progress is not None and (k % 5000 == 0 or k == total - 1):
                progress(k + 1, total)
    finally:
        writer.close()
    return ExportResult(path, dict(topics.counts), (t_first, t_last),
                        {n: len(run.channels[n]) for n in names})

"""The files of a run log: writing them as records arrive, and reading them back in one call.

A run directory ``<logging.dir>/<YYYYmmdd-HHMMSS>/`` holds:

- ``config.yaml``: the resolved configuration; ``processes.json``: name, pid, CPU, scheduler
  of every process (written when they start); ``channels.json``: the record layout of every
  logged channel;
- ``<channel>.bin``: the channel's records, raw and appended as they come (numpy structured
  records, see :mod:`juggle.runtime.records`);
- ``events.jsonl``: phase events, decided throws (ground truth of the simulation) and the
  supervisor's notes (start, faults, safe stops), one JSON object per line;
- ``summary.json``: the trial metrics, written at the end of the run.

:func:`load_run` reads a directory back; a file cut by a crash (a partial record at the end of
a ``.bin``, a partial last line of ``events.jsonl``) loses only that record or line.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from juggle.ipc.layout import describe, from_description
from juggle.runtime.codec import decode_event, phase_of
from juggle.runtime.records import untext
from juggle.sim.log import LogError
from juggle.tracking.events import PhaseEvent

__all__ = ["LogError", "LogWriter", "RunLog", "event_dicts", "load_run", "write_channels"]


class LogWriter:
    """Appends records to ``<dir>/<channel>.bin`` and, with ``event_lines``, the JSON lines
    of events, throws and notes to ``events.jsonl`` (the lockstep session writes its own)."""

    def __init__(self, run_dir: str | Path, channels: Iterable[str],
                 event_lines: bool = True) -> None:
        self.dir = Path(run_dir)
        flags = os.O_WRONLY | os.O_CREAT | os.O_APPEND
        self._fds = {c: os.open(self.dir / f"{c}.bin", flags, 0o644) for c in channels}
        self._events = os.open(self.dir / "events.jsonl", flags, 0o644) if event_lines else -1
        self.records = 0
        self.bytes = 0

    def write(self, channel: str, records: np.ndarray) -> None:
        data = records.tobytes()
        _write_all(self._fds[channel], data)  # unbuffered: in the page cache at once
        self.records += len(records)
        self.bytes += len(data)
        if self._events < 0:
            return
        lines = [json.dumps(e) for e in event_dicts(channel, records)]
        if lines:
            _write_all(self._events, ("\n".join(lines) + "\n").encode())

    def close(self) -> None:
        """Sync and close every file (idempotent: a second call closes no reused fd)."""
        fds = [*self._fds.values(), *([self._events] if self._events >= 0 else [])]
        for fd in fds:
            with contextlib.suppress(OSError):
                os.fsync(fd)
            os.close(fd)
        self._fds.clear()
        self._events = -1


def _write_all(fd: int, data: bytes) -> None:
    """``os.write`` until all of ``data`` is written: a short write left as it is would shift
    every later record of the file (only a partial *last* record is tolerated on reading)."""
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view):]


def _f(x: Any) -> float | None:
    v = float(x)
    return v if math.isfinite(v) else None


def event_dicts(channel: str, records: np.ndarray) -> list[dict[str, Any]]:
    """The JSON lines of ``events.jsonl`` for records of ``channel`` (events, throws, notes)."""
    out: list[dict[str, Any]] = []
    if channel == "events":
        for r in records:
            old, new = phase_of(int(r["old"])), phase_of(int(r["new"]))
            out.append({"kind": "phase", "t": _f(r["t_event"]), "track": int(r["track"]),
                        "old": None if old is None else old.value,
                        "new": None if new is None else new.value,
                        "cause": untext(r["cause"]) or None})
    elif channel == "throws":
        for r in records:
            out.append({"kind": "throw", "t": _f(r["t_end"]), "index": int(r["index"]),
                        "t_throw": _f(r["t_throw"]), "outcome": untext(r["outcome"]),
                        "caught": bool(r["caught"]), "collided": bool(r["collided"])})
    elif channel == "notes":
        for r in records:
            out.append({"kind": untext(r["kind"]), "t": _f(r["t"]),
                        "process": untext(r["process"]), "message": untext(r["message"])})
    return out


def write_channels(run_dir: str | Path, specs: Iterable[Any], names: Iterable[str]) -> None:
    """``channels.json``: the layout of each logged channel (spec: a ChannelSpec)."""
    wanted = set(names)
    table = {s.name: {"descr": describe(s.dtype), "itemsize": s.dtype.itemsize}
             for s in specs if s.name in wanted}
    (Path(run_dir) / "channels.json").write_text(json.dumps(table, indent=1))


@dataclass
class RunLog:
    """A run read back. ``channels[name]``: structured array of the channel's records (fields
    as in :mod:`juggle.runtime.records`; ``t`` is the run clock [s]); ``events``: the lines
    of events.jsonl; ``truncated``: channels whose file ended in a partial record."""

    path: Path
    config: dict[str, Any]
    processes: list[dict[str, Any]]
    channels: dict[str, np.ndarray]
    events: list[dict[str, Any]]
    summary: dict[str, Any] | None
    truncated: list[str] = field(default_factory=list)

    def table(self, channel: str) -> dict[str, np.ndarray]:
        """The channel as flat columns (``q_0`` .. ``q_3`` for a (4,) field), text decoded:
        ``pandas.DataFrame(run.table("control"))``."""
        recs = self.channels[channel]
        cols: dict[str, np.ndarray] = {}
        for name in recs.dtype.names or ():
            col = recs[name]
            if col.dtype.kind == "S":
                cols[name] = np.array([untext(v) for v in col], dtype=object)
            elif col.ndim == 1:
                cols[name] = col
            else:
                flat = col.reshape(len(col), int(np.prod(col.shape[1:])))  # also if empty
                for j in range(flat.shape[1]):
                    cols[f"{name}_{j}"] = flat[:, j]
        return cols

    def phase_events(self) -> list[PhaseEvent]:
        """The tracker's phase events as library values (for trial metrics)."""
        return [decode_event(r) for r in self.channels.get("events", [])]

    def notes(self, kind: str | None = None) -> list[dict[str, Any]]:
        """The supervisor's notes (faults, safe stops, ...), of one ``kind`` if given."""
        keep = ("phase", "throw")
        return [e for e in self.events if e.get("kind") not in keep
                and (kind is None or e.get("kind") == kind)]


def load_run(path: str | Path) -> RunLog:
    """Read a run directory (see the module docstring); tolerant of files cut by a crash."""
    import yaml

    p = Path(path)
    layout_file = p / "channels.json"
    if not layout_file.is_file():
        raise LogError(f"{p}: not a run log (no channels.json)")
    layout = json.loads(layout_file.read_text())
    channels: dict[str, np.ndarray] = {}
    truncated = []
    for name, spec in layout.items():
        dtype = from_description(spec["descr"])
        f = p / f"{name}.bin"
        raw = f.read_bytes() if f.is_file() else b""
        whole = len(raw) // dtype.itemsize
        if whole * dtype.itemsize != len(raw):
            truncated.append(name)
        channels[name] = np.frombuffer(raw[:whole * dtype.itemsize], dtype=dtype).copy()
    cfg_file, proc_file, sum_file = p / "config.yaml", p / "processes.json", p / "summary.json"
    config = yaml.safe_load(cfg_file.read_text()) if cfg_file.is_file() else {}
    processes = _json_or(proc_file, [])
    summary = _json_or(sum_file, None)
    events = []
    ev = p / "events.jsonl"
    if ev.is_file():
        for line in ev.read_text(errors="replace").splitlines():
            try:
                events.append(json.loads(line))
            except json.JSONDecodeError:
                continue  # a line cut by a crash
    return RunLog(p, config or {}, processes, channels, events, summary, truncated)


def _json_or(path: Path, default: Any) -> Any:
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return default

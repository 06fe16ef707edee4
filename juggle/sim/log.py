"""The log of a simulated session: one directory, files written as things happen.

``<logging.dir>/sim-<UTC start time>-s<seed>/`` holds

- ``config.yaml``: the resolved configuration of the run;
- ``session.json``: what the session runs (balls, throws, frequency, seed, collisions), from
  the command line and the configuration;
- ``events.jsonl``: the tracker's phase events, one JSON object per line (t, track, old, new,
  cause), appended and flushed as they happen, so that the file is readable after a crash;
- ``throws.jsonl``: the ground truth of every partner throw once its outcome is decided;
- ``summary.json``: the session summary (``juggle sim --json`` prints the same), written at the
  end;
- with ``logging.series``, the live run's channels (``channels.json``, ``<channel>.bin``:
  :mod:`juggle.sim.recorder`), which :func:`juggle.runtime.logfiles.load_run` reads.

:func:`load_session_log` reads a directory back (plain dicts and lists).
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import IO, TYPE_CHECKING

import numpy as np
import yaml

from juggle.config import Config, plain
from juggle.errors import JuggleError
from juggle.sim.truth import ThrowRecord
from juggle.tracking.ballistics import Touchdown
from juggle.tracking.events import FlightSummary, PhaseEvent
from juggle.tracking.phases import Phase

if TYPE_CHECKING:
    from juggle.sim.recorder import SessionRecorder


class LogError(JuggleError):
    """A log directory cannot be written or read."""


def event_record(e: PhaseEvent) -> dict[str, object]:
    """A phase event as a JSON-friendly dict (with the finished flight's fit, if any: the
    report's Table II and catch map come from it)."""
    out: dict[str, object] = {"t": round(e.t, 4), "track": e.track,
                              "old": None if e.old is None else e.old.value,
                              "new": None if e.new is None else e.new.value, "cause": e.cause}
    f = e.flight
    if f is not None:
        td = f.touchdown
        out["flight"] = {
            "t_start": round(f.t_start, 4), "t_end": round(f.t_end, 4),
            "origin": _round(f.origin), "velocity": _round(f.velocity),
            "apex_z": round(float(f.apex_z), 5), "samples": f.samples,
            "touchdown": None if td is None else {
                "t": round(float(td.t), 4), "position": _round(td.position),
                "velocity": _round(td.velocity), "std_xy": _round(td.std_xy),
                "std_t": round(float(td.std_t), 6)},
        }
    return out


def _round(a: object, digits: int = 5) -> list[float]:
    return [round(float(v), digits) for v in np.asarray(a, dtype=float).ravel()]


def phase_event(d: dict) -> PhaseEvent:
    """A :func:`event_record` back as a PhaseEvent (flight included)."""
    flight = None
    f = d.get("flight")
    if f is not None:
        td = f.get("touchdown")
        touchdown = None if td is None else Touchdown(
            float(td["t"]), np.array(td["position"]), np.array(td["velocity"]),
            np.array(td["std_xy"]), float(td["std_t"]))
        flight = FlightSummary(float(f["t_start"]), float(f["t_end"]), np.array(f["origin"]),
                               np.array(f["velocity"]), float(f["apex_z"]), touchdown,
                               int(f["samples"]))
    return PhaseEvent(float(d["t"]), int(d["track"]),
                      None if d["old"] is None else Phase(d["old"]),
                      None if d["new"] is None else Phase(d["new"]), d.get("cause"), flight)


class SessionLog:
    """Writes one session's log directory; use as a context manager."""

    def __init__(self, root: str | Path, cfg: Config, seed: int, name: str = "sim") -> None:
        stamp = time.strftime("%Y%m%d-%H%M%S", time.gmtime())
        base = Path(root) / f"{name}-{stamp}-s{seed}"
        path, k = base, 1
        while path.exists():
            k += 1
            path = base.with_name(f"{base.name}-{k}")
        try:
            path.mkdir(parents=True)
            with (path / "config.yaml").open("w") as f:
                yaml.safe_dump(plain(cfg), f, sort_keys=False, default_flow_style=None)
            self._events: IO[str] = (path / "events.jsonl").open("w")
            self._throws: IO[str] = (path / "throws.jsonl").open("w")
            self.series: SessionRecorder | None = None
            if cfg.logging.series:
                from juggle.sim.recorder import SessionRecorder

                self.series = SessionRecorder(path, cfg)
        except OSError as exc:
            raise LogError(f"cannot write the session log under {root}: {exc}") from None
        self.path = path

    def event(self, e: PhaseEvent) -> None:
        self._events.write(json.dumps(event_record(e)) + "\n")
        self._events.flush()

    def throw(self, rec: ThrowRecord) -> None:
        self._throws.write(json.dumps(rec.as_dict()) + "\n")
        self._throws.flush()

    def session(self, settings: dict[str, object]) -> None:
        with (self.path / "session.json").open("w") as f:
            json.dump(settings, f, indent=2)
            f.write("\n")

    def summary(self, summary: dict[str, object]) -> None:
        with (self.path / "summary.json").open("w") as f:
            json.dump(summary, f, indent=2)
            f.write("\n")

    def close(self) -> None:
        for f in (self._events, self._throws):
            if not f.closed:
                f.close()
        if self.series is not None:
            self.series.close()

    def __enter__(self) -> SessionLog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def load_session_log(path: str | Path) -> dict[str, object]:
    """A session log directory as ``{"config", "session", "events", "throws", "summary"}``; a
    truncated last line (a crash mid-write) is skipped, a missing summary or session is None."""
    p = Path(path)
    if not (p / "events.jsonl").is_file():
        raise LogError(f"{p}: not a session log (no events.jsonl)")

    def lines(name: str) -> list[dict]:
        out = []
        with (p / name).open() as f:
            for line in f:
                try:
                    out.append(json.loads(line))
                except json.JSONDecodeError:
                    continue
        return out

    session = None
    if (p / "session.json").is_file():
        with (p / "session.json").open() as f:
            session = json.load(f)
    summary = None
    if (p / "summary.json").is_file():
        with (p / "summary.json").open() as f:
            summary = json.load(f)
    with (p / "config.yaml").open() as f:
        config = yaml.safe_load(f)
    return {"config": config, "session": session, "events": lines("events.jsonl"),
            "throws": lines("throws.jsonl"), "summary": summary}

"""Study sessions from their logs: a `juggle sim` session directory or a `juggle run` run.

Either log gives the participant (``partner.participant``), the condition (``study.condition``,
else ``balls.count``) and ``study.discard`` from its ``config.yaml``, the tracker's phase events
(the tracker's view) and, where a simulated world ran, the ground truth of every throw with
its attempt.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import yaml

from juggle.errors import JuggleError
from juggle.study.tables import (
    SessionThrows,
    session_from_attempts,
    session_throws,
    tracked_throws,
    truth_throws,
)


class StudyLogError(JuggleError):
    """A directory is not a session log the report can read."""


@dataclass(frozen=True)
class StudyLog:
    """One session of the study: who, which condition, the tracker's view and the truth."""

    path: Path
    participant: int
    condition: int
    discard: int
    tracked: SessionThrows
    truth: SessionThrows | None


def load_study_log(path: str | Path) -> StudyLog:
    """Read a session or run directory (StudyLogError naming it if it is neither)."""
    p = Path(path)
    cfg_file = p / "config.yaml"
    if not cfg_file.is_file():
        raise StudyLogError(f"{p}: not a session log (no config.yaml)")
    try:
        cfg = yaml.safe_load(cfg_file.read_text()) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise StudyLogError(f"{cfg_file}: cannot read: {exc}") from None
    study = cfg.get("study") or {}
    partner = cfg.get("partner") or {}
    condition = study.get("condition") or (cfg.get("balls") or {}).get("count") or 3
    participant = int(partner.get("participant") or 1)
    discard = int(study.get("discard", 0)) if study.get("condition") else 0
    if (p / "throws.jsonl").is_file():  # a lockstep session
        from juggle.sim.log import load_session_log, phase_event

        log = load_session_log(p)
        raw_events: list[dict] = log["events"]  # type: ignore[assignment]
        raw_throws: list[dict] = log["throws"]  # type: ignore[assignment]
        events = [phase_event(d) for d in raw_events]
        truth = truth_throws(raw_throws)
    elif (p / "channels.json").is_file():  # a live run
        from juggle.runtime.logfiles import load_run
        from juggle.runtime.records import untext

        run = load_run(p)
        events = run.phase_events()
        th = run.channels.get("throws")
        truth = None
        if th is not None and len(th):
            has_attempt = "attempt" in (th.dtype.names or ())
            truth = truth_throws(
                {"t": float(r["t_throw"]), "t_end": None if math.isnan(r["t_end"])
                 else float(r["t_end"]), "outcome": untext(r["outcome"]) or None,
                 "target": [float(v) for v in r["target"]],
                 "attempt": int(r["attempt"]) if has_attempt else 0}
                for r in th)
    else:
        raise StudyLogError(f"{p}: neither a `juggle sim` session (throws.jsonl) nor a "
                            "`juggle run` log (channels.json)")
    tracked = session_throws(participant, int(condition), tracked_throws(events), discard)
    gt = None if truth is None else session_from_attempts(participant, int(condition), truth,
                                                          discard)
    return StudyLog(p, participant, int(condition), discard, tracked, gt)

"""The lockstep session's time series, written as a live run's channels.

With ``logging.series`` (default on) a ``juggle sim`` log directory holds, beside its events,
throws and summary (:mod:`juggle.sim.log`), the channels a ``juggle run`` log holds, in the
same record layouts (:mod:`juggle.runtime.records`) and files (``channels.json`` and
``<channel>.bin``, :mod:`juggle.runtime.logfiles`), so :func:`~juggle.runtime.logfiles.load_run`
reads both and ``juggle export`` turns either into an MCAP file. Every record's ``t`` is the
session's simulated time [s].

| channel | one record per |
|---|---|
| ``frames`` | mocap frame delivered (the markers before the plausibility gate) |
| ``truth`` | mocap exposure: the true positions of the balls in view |
| ``tracks`` | tracker output |
| ``events`` | tracker phase event |
| ``decisions`` | planner call |
| ``plans`` | plan handed to the controller |
| ``control`` | control tick: the state used and the torques commanded |
| ``joints`` | control tick, after the physics step: the state and the torques applied |
| ``throws`` | partner throw decided (ground truth) |

Records are kept in per-channel batches and appended when a batch is full, every
:data:`FLUSH_EVERY` seconds of simulated time, and at :meth:`SessionRecorder.close`: a crash
loses at most that much, and the files stay readable (only whole records are written).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from juggle.config.schema import Config
from juggle.planning.online import Decision, Prediction
from juggle.planning.trajectory import JointTrajectory
from juggle.runtime.codec import (
    encode_balls,
    encode_control,
    encode_decision,
    encode_event,
    encode_frame,
    encode_plan,
    encode_throw,
)
from juggle.runtime.logfiles import LogWriter, write_channels
from juggle.runtime.records import MAX_VISIBLE, channel_specs
from juggle.sim.truth import ThrowRecord
from juggle.tracking.events import PhaseEvent, TrackerOutput

CHANNELS = ("frames", "truth", "tracks", "events", "decisions", "plans", "control", "joints",
            "throws")
BATCH = 512  # records per channel kept before they are appended
FLUSH_EVERY = 1.0  # [s] of simulated time between appends of every batch


class SessionRecorder:
    """Appends the session's records to ``<run_dir>/<channel>.bin`` (see the module)."""

    def __init__(self, run_dir: str | Path, cfg: Config, batch: int = BATCH) -> None:
        specs = [s for s in channel_specs(cfg) if s.name in CHANNELS]
        write_channels(run_dir, specs, CHANNELS)
        self._writer = LogWriter(run_dir, CHANNELS, event_lines=False)
        self._buf = {s.name: np.zeros(batch, s.dtype) for s in specs}
        self._n = dict.fromkeys(CHANNELS, 0)
        self.seq = dict.fromkeys(CHANNELS, 0)  # records committed per channel
        self._flushed_at = 0.0
        self._cur: np.ndarray = self._buf[CHANNELS[0]][:1]
        self.closed = False

    # ------------------------------------------------------------------ records
    def frame(self, t: float, t_frame: float, markers: np.ndarray) -> int:
        """A delivered mocap frame; returns its seq."""
        encode_frame(self._next("frames"), t_frame, markers)
        return self._commit("frames", t)

    def truth(self, t: float, positions: np.ndarray) -> None:
        """The true positions (B, 3) [m] of the balls in view at an exposure."""
        rec = self._next("truth")
        pos = np.asarray(positions, dtype=float).reshape(-1, 3)[:MAX_VISIBLE]
        rec["t_sim"], rec["n"] = t, len(pos)
        rec["pos"][0][:] = np.nan
        rec["pos"][0][:len(pos)] = pos
        self._commit("truth", t)

    def tracks(self, t: float, out: TrackerOutput, frame_seq: int,
               funnel: np.ndarray | None) -> int:
        """A tracker output; returns its seq (the ``balls_seq`` of the planner call)."""
        encode_balls(self._next("tracks"), out, frame_seq, funnel)
        return self._commit("tracks", t)

    def event(self, t: float, e: PhaseEvent) -> None:
        encode_event(self._next("events"), e)
        self._commit("events", t)

    def decision(self, t: float, decision: Decision, prediction: Prediction | None, *,
                 balls_seq: int, t_frame: float, latency: float, plan_seq: int) -> None:
        """A planner call at ``t`` (``plan_seq``: the newest plan after it)."""
        rec = self._next("decisions")
        encode_decision(rec, decision, prediction, balls_seq=balls_seq, t_frame=t_frame,
                        t_call=t, latency=latency)
        rec["plan_seq"] = plan_seq
        self._commit("decisions", t)

    def plan(self, t: float, traj: JointTrajectory, ball: int, balls_seq: int, t_frame: float,
             solve_s: float) -> int:
        """A plan handed to the controller; returns its seq (its id)."""
        rec = self._next("plans")
        encode_plan(rec, traj)
        rec["plan_id"] = self.seq["plans"] + 1
        rec["ball"], rec["balls_seq"], rec["t_frame"] = ball, balls_seq, t_frame
        rec["solve_s"] = solve_s
        return self._commit("plans", t)

    def control(self, t: float, q: np.ndarray, qd: np.ndarray, tau: np.ndarray, mode: int,
                stage: str, plan_seq: int) -> None:
        """A control tick at ``t`` on the state (q, qd) measured at ``t``; ``plan_seq``: the
        newest plan handed over by then (as the live controller logs it; the one in effect is
        the latest started of those, :class:`~juggle.planning.schedule.PlanSchedule`)."""
        encode_control(self._next("control"), t_tick=t, period_err=0.0, t_state=t, q=q, qd=qd,
                       tau=tau, mode=mode, stage=stage, plan_seq=plan_seq)
        self._commit("control", t)

    def joints(self, t: float, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> None:
        """The arm's state at ``t`` and the torques (4,) [N m] applied in the step before."""
        rec = self._next("joints")
        rec["t_state"], rec["q"], rec["qd"], rec["tau"] = t, q, qd, tau
        self._commit("joints", t)

    def throw(self, t: float, r: ThrowRecord) -> None:
        encode_throw(self._next("throws"), r)
        self._commit("throws", t)

    # ------------------------------------------------------------------ batches
    def _next(self, channel: str) -> np.ndarray:
        """The (1,) record to fill next (the encoders set every field)."""
        i = self._n[channel]
        rec = self._buf[channel][i:i + 1]
        self._cur = rec
        return rec

    def _commit(self, channel: str, t: float) -> int:
        rec = self._cur  # the record of the last _next
        seq = self.seq[channel] = self.seq[channel] + 1
        rec["seq"], rec["t"] = seq, t
        self._n[channel] += 1
        if self._n[channel] == len(self._buf[channel]):
            self._write(channel)
        if t - self._flushed_at >= FLUSH_EVERY:
            self.flush()
            self._flushed_at = t
        return self.seq[channel]

    def _write(self, channel: str) -> None:
        n = self._n[channel]
        if n:
            self._writer.write(channel, self._buf[channel][:n])
            self._n[channel] = 0

    def flush(self) -> None:
        """Append every batch now."""
        for c in CHANNELS:
            self._write(c)

    def close(self) -> None:
        """Append what is left, sync and close the files (idempotent)."""
        if self.closed:
            return
        self.flush()
        self._writer.close()
        self.closed = True

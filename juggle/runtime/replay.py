"""Replay a run log: its recorded mocap stream through tracking and planning again, offline.

:func:`replay` feeds every recorded mocap frame (``frames``) to a fresh
:class:`~juggle.tracking.tracker.Tracker` with the funnel position the live tracker used for
that frame (the ``funnel`` of the ``tracks`` record of the same ``frame_seq``; None when the
log has no such record), and compares each output with the recorded one (``tracks``): accepted,
number of tracks, ids, phases, ball states, selected ball, touchdown prediction. The phase
events are compared with the recorded ``events``.

Then the planner: every recorded planner call (``decisions``, in order) is made again on a fresh
:class:`~juggle.planning.online.OnlinePlanner` with the replayed tracker output of the
``balls_seq`` it saw (encoded and decoded with :mod:`juggle.runtime.codec`, as live), the call
time ``t_call`` and start offset ``latency`` the live call used. The decision code and, for a
plan, the trajectory (catch and release times, knot times, states) are compared with the
recorded ones (``plans``, by plan id).

The tracker and the planner are deterministic, so an unchanged build replays a log exactly
(tolerance :data:`TOLERANCE`); a changed setting (``overrides``, as ``--set``) shows where the
outputs move. The replay is open loop: the funnel positions are the recorded ones, so a planner
change alters the plans, not the balls' flights or the tracker's view of them.

Pure library code (no processes, no shared memory): :func:`replay` returns a
:class:`ReplayResult` of frozen dataclasses.
"""

from __future__ import annotations

import math
import time
from collections import Counter
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from juggle.config.fields import build
from juggle.config.loader import apply_overrides
from juggle.config.schema import Config
from juggle.model.robot import load_robot
from juggle.planning.avoidance import TrafficModel
from juggle.planning.library import attach_library
from juggle.planning.online import Decision, OnlinePlanner, Prediction
from juggle.planning.planner import Planner
from juggle.planning.problem import PlannerSettings
from juggle.planning.warmup import warm_up
from juggle.runtime.codec import (
    encode_balls,
    frame_markers,
    prediction_of,
    with_traffic,
)
from juggle.runtime.logfiles import LogError, RunLog
from juggle.runtime.records import BALLS, DECISION, DECISIONS, EVENT, FRAME, untext
from juggle.runtime.replay_compare import (
    compare_balls,
    compare_frame_events,
    compare_input,
    compare_slack,
    deviation,
    events_by_frame,
)
from juggle.tracking.events import PhaseEvent
from juggle.tracking.metrics import trial_metrics
from juggle.tracking.selection import Workspace
from juggle.tracking.tracker import Tracker

__all__ = ["TOLERANCE", "Difference", "PlannerComparison", "ReplayResult", "TrackerComparison",
           "decision_code", "replay", "replay_config"]

TOLERANCE = 1e-9  # [s, m, rad, ...] absolute: the code is deterministic
TRACKER_KINDS = ("accepted", "tracks", "ids", "phases", "state", "selected", "touchdown",
                 "events")
PLANNER_KINDS = ("input", "decision", "plan", "avoidance")

Progress = Callable[[int, int], None]


# -- results ---------------------------------------------------------------------------------

@dataclass(frozen=True)
class Difference:
    """One place where the replay differs from the log: ``kind`` (a tracker field, ``events``,
    or ``input``/``decision``/``plan`` of the planner), the time [s] (frame time for the
    tracker, call time for the planner), the frame or balls ``seq``, and what differed."""

    kind: str
    t: float
    seq: int
    what: str


@dataclass(frozen=True)
class TrackerComparison:
    """The tracker's replay. ``frames``: frames fed; ``compared``: of them with a recorded
    output (the rest had none: the run stopped before the tracker got to them, or the record
    was lost); ``gaps``: frames without a recorded output between frames that have one (the
    live tracker skipped them or the logger lost them); ``differing``: compared frames with
    any difference, ``by_kind``: per kind (:data:`TRACKER_KINDS`; ``events``: the frame's
    phase events). ``rejected``: frames the replayed tracker rejected. ``events_*``: phase
    events recorded (all of the log), compared (those of the compared frames: a frame's events
    are published with the same time stamp as its output), replayed (all), and the differing
    ones (plus the differences in count per frame)."""

    frames: int
    compared: int
    gaps: int
    rejected: int
    differing: int
    by_kind: dict[str, int]
    events_recorded: int
    events_compared: int
    events_replayed: int
    events_differing: int


@dataclass(frozen=True)
class PlannerComparison:
    """The planner's replay. ``decisions``: recorded planner calls; ``replayed``: of them made
    again (``unmatched``: calls whose frame is not in the log, left out); ``recorded`` and
    ``replayed_counts``: decision codes (:data:`juggle.runtime.records.DECISIONS`) of the
    replayed calls, live and replayed; ``differing``: calls with any difference, ``by_kind``
    per kind (:data:`PLANNER_KINDS`: the prediction the call got, its decision code, its
    plan). ``plans_compared``: calls planned both live and in the replay whose recorded plan
    is in the log (``plans_missing``: planned live but the record is not in the log).
    ``max_*``: the largest deviation of a compared plan (catch and release time, knot time
    [s], state (q, qd, qdd) entry; NaN without a compared plan). ``solve_ms_p50_*``: median
    solve time, live and replayed [ms]."""

    decisions: int
    replayed: int
    unmatched: int
    recorded: dict[str, int]
    replayed_counts: dict[str, int]
    differing: int
    by_kind: dict[str, int]
    plans_compared: int
    plans_missing: int
    max_t_catch: float
    max_t_release: float
    max_knot: float
    max_state: float
    solve_ms_p50_recorded: float
    solve_ms_p50_replayed: float


@dataclass(frozen=True)
class ReplayResult:
    """Everything a replay found. ``differences``: the first ``max_differences`` of them in
    the order of the stream (frames and planner calls as they were made live); ``notes``: what
    could not be replayed and why (an empty log, a cut file, ...). ``recorded_metrics`` /
    ``replayed_metrics``: the trial metrics (:meth:`TrialMetrics.as_dict
    <juggle.tracking.metrics.TrialMetrics.as_dict>`: ``cycles`` is their number) of all the
    recorded and of the replayed phase events (they differ also when the log holds events of
    frames it lacks: a cut ``frames.bin``); ``robot``: the ground-truth robot results of the
    run's summary.json (None without one); ``run_notes``: the supervisor's notes of the run
    (faults, stops)."""

    path: str
    overrides: tuple[str, ...]
    realtime: bool
    tolerance: float
    span: float
    wall_time: float
    truncated: tuple[str, ...]
    notes: tuple[str, ...]
    tracker: TrackerComparison
    planner: PlannerComparison
    differences: tuple[Difference, ...]
    recorded_metrics: dict[str, Any]
    replayed_metrics: dict[str, Any]
    robot: dict[str, Any] | None
    run_notes: tuple[dict[str, Any], ...] = field(default=())

    @property
    def metrics_equal(self) -> bool:
        return _same_metrics(self.recorded_metrics, self.replayed_metrics, self.tolerance)

    @property
    def total_differences(self) -> int:
        """Differences found (``differences`` keeps the first few): per kind, of the compared
        frames and of the replayed planner calls."""
        return sum(self.tracker.by_kind.values()) + sum(self.planner.by_kind.values())

    @property
    def identical(self) -> bool:
        """True when no replayed output differs from the recorded one it is compared with
        (compared frames, their events, replayed planner calls)."""
        return self.tracker.differing == 0 and self.planner.differing == 0

    def as_dict(self) -> dict[str, Any]:
        """JSON-friendly (NaN and infinities become None)."""
        out = _jsonable(asdict(self))
        out["identical"] = self.identical
        out["total_differences"] = self.total_differences
        out["metrics_equal"] = self.metrics_equal
        return out


# -- configuration ---------------------------------------------------------------------------

def replay_config(run: RunLog, overrides: Iterable[str] = ()) -> Config:
    """The run's own configuration (its config.yaml) with ``key.path=value`` overrides."""
    if not run.config:
        raise LogError(f"{run.path}: no config.yaml: cannot replay without the run's "
                       "configuration")
    return build(Config, apply_overrides(run.config, overrides))


def decision_code(decision: Decision) -> str:
    """The logged decision code of a planner call (:attr:`Decision.code`, as the planning
    process logs it)."""
    return decision.code


# -- the replay ------------------------------------------------------------------------------

@dataclass
class _Call:
    """A recorded planner call and the frame whose tracker output it saw."""

    rec: np.void
    frame_seq: int | None


def replay(run: RunLog, cfg: Config | None = None, *, overrides: Iterable[str] = (),
           realtime: bool = False, max_differences: int = 20, tolerance: float = TOLERANCE,
           progress: Progress | None = None) -> ReplayResult:
    """Replay ``run`` with ``cfg`` (default: the run's configuration with ``overrides``).

    ``realtime``: feed the frames (and make the planner calls) at their recorded times relative
    to the first frame, else as fast as possible. ``progress(done, total)`` is called now and
    then (frames and planner calls). A log without frames or decisions gives a result that says
    so in ``notes``."""
    overrides = tuple(overrides)
    if cfg is None:
        cfg = replay_config(run, overrides)
    start = time.perf_counter()
    notes: list[str] = []
    ch = run.channels
    frames = _sorted(ch.get("frames"), FRAME)
    tracks = _sorted(ch.get("tracks"), BALLS)
    decisions = _sorted(ch.get("decisions"), DECISION)
    plans = ch.get("plans")
    if run.truncated:
        notes.append("cut by a crash (a partial last record dropped): "
                     + ", ".join(run.truncated))
    if not len(frames):
        notes.append("no mocap frames in the log: nothing to replay")
    if len(frames) and not len(tracks):
        notes.append("no recorded tracker outputs: every frame is fed without a funnel "
                     "position and nothing is compared")

    by_frame = {int(s): i for i, s in enumerate(tracks["frame_seq"].tolist())}
    calls, planner_ok = _calls(decisions, tracks, frames, notes)
    plan_recs = {} if plans is None else {int(p): i for i, p in
                                          enumerate(plans["plan_id"].tolist())}
    wanted = {c.frame_seq for c in calls if c.frame_seq is not None}

    diffs = _Diffs(max_differences)
    tracker = Tracker.from_config(cfg)
    adaptive = cfg.planner.carry_min is not None  # the next ball's touchdown, as live
    plane_z = cfg.catch.plane_z if adaptive else None
    workspace = Workspace(np.array(cfg.catch.workspace)) if adaptive else None
    online = _online_planner(cfg) if planner_ok and calls else None
    # collision avoidance's view of the same records, as the planning process had it
    traffic = TrafficModel.for_config(cfg)
    staging = np.zeros(1, dtype=BALLS)
    predictions: dict[int, Prediction | None] = {}
    events: list[PhaseEvent] = []
    kinds: Counter[str] = Counter()
    compared = differing = ev_compared = ev_differing = 0
    live_events = events_by_frame(_sorted(ch.get("events"), EVENT), tracks)
    ev_staging = np.zeros(1, dtype=EVENT)
    pc = _PlannerCheck(plans, plan_recs, tolerance, diffs)

    n_frames = len(frames)
    total = n_frames + len(calls)
    done = 0
    next_call = 0
    t_origin = float(frames["t"][0]) if n_frames else 0.0  # the run clock, as t_call
    wall_origin = time.monotonic()

    def pace(t: float) -> None:
        if realtime and math.isfinite(t):
            wait = (t - t_origin) - (time.monotonic() - wall_origin)
            if wait > 0:
                time.sleep(wait)

    def run_calls(until: float, seen: int) -> None:
        """Make the pending planner calls (in their order) made live before ``until`` [s,
        run clock] whose frame has been fed (``seen``: the last frame's seq)."""
        nonlocal next_call, done
        while next_call < len(calls):
            call = calls[next_call]
            t_call = float(call.rec["t_call"])
            if call.frame_seq is not None and call.frame_seq > seen:
                break  # its frame comes later
            if t_call >= until:
                break
            next_call += 1
            done += 1
            if call.frame_seq is None or online is None:
                continue
            pace(t_call)
            pc.check(online, call, predictions.get(call.frame_seq))
            if progress is not None:
                progress(done, total)

    last_seq = 0
    for i in range(n_frames):
        rec = frames[i]
        seq, t_frame, t_pub = int(rec["seq"]), float(rec["t_frame"]), float(rec["t"])
        run_calls(t_pub, last_seq)
        pace(t_pub)
        j = by_frame.get(seq)
        funnel = None
        if j is not None:
            f = np.array(tracks[j]["funnel"], dtype=np.float64)
            funnel = f if np.isfinite(f).all() else None
        out = tracker.step(t_frame, frame_markers(rec), funnel)
        events.extend(out.events)
        if j is not None or seq in wanted:
            encode_balls(staging, out, seq, funnel)
            if seq in wanted:
                predictions[seq] = with_traffic(traffic, staging[0],
                                                prediction_of(staging[0], plane_z, workspace))
        if j is not None:
            compared += 1
            found = compare_balls(tracks[j], staging[0], tolerance)
            recorded = live_events.get(seq, [])
            ev_compared += len(recorded)
            ev_found = compare_frame_events(recorded, out.events, tolerance, ev_staging)
            ev_differing += len(ev_found)
            found += [("events", what) for what in ev_found]
            if found:
                differing += 1
                for kind, what in found:
                    kinds[kind] += 1
                    diffs.add(Difference(kind, t_frame, seq, what))
        last_seq = seq
        done += 1
        if progress is not None and (i % 100 == 0 or i == n_frames - 1):
            progress(done, total)
    run_calls(math.inf, last_seq)

    recorded_events = run.phase_events()
    tr = TrackerComparison(
        frames=n_frames, compared=compared, gaps=_gaps(tracks),
        rejected=tracker.stats.frames_rejected,
        differing=differing, by_kind={k: kinds[k] for k in TRACKER_KINDS if kinds[k]},
        events_recorded=len(recorded_events), events_compared=ev_compared,
        events_replayed=len(events), events_differing=ev_differing)
    if tr.gaps:
        notes.append(f"{tr.gaps} frame(s) without a recorded tracker output between frames "
                     "with one: the live tracker skipped them or the logger lost them")
    if not len(decisions):
        notes.append("no planner decisions in the log: the planner is not replayed")
    unmatched = sum(1 for c in calls if c.frame_seq is None)
    if unmatched:
        notes.append(f"{unmatched} planner call(s) whose frame is not in the log: not replayed")
    solved_live = [float(c.rec["solve_s"]) for c in calls if c.frame_seq is not None]
    pl = PlannerComparison(
        decisions=len(decisions),
        replayed=pc.calls, unmatched=unmatched,
        recorded=dict(sorted(pc.recorded.items())),
        replayed_counts=dict(sorted(pc.replayed.items())),
        differing=pc.differing, by_kind={k: pc.kinds[k] for k in PLANNER_KINDS if pc.kinds[k]},
        plans_compared=pc.plans_compared, plans_missing=pc.plans_missing,
        max_t_catch=pc.deviation("t_catch"), max_t_release=pc.deviation("t_release"),
        max_knot=pc.deviation("knot"), max_state=pc.deviation("state"),
        solve_ms_p50_recorded=_median_ms(solved_live),
        solve_ms_p50_replayed=_median_ms(pc.solve_times),
    )
    recorded_metrics = _metrics(recorded_events)
    replayed_metrics = _metrics(events)
    robot = run.summary.get("robot") if isinstance(run.summary, dict) else None
    return ReplayResult(
        path=str(run.path), overrides=overrides, realtime=realtime, tolerance=tolerance,
        span=_span(frames), wall_time=time.perf_counter() - start,
        truncated=tuple(run.truncated), notes=tuple(notes), tracker=tr, planner=pl,
        differences=tuple(diffs.kept), recorded_metrics=recorded_metrics,
        replayed_metrics=replayed_metrics, robot=robot, run_notes=tuple(run.notes()),
    )


# -- pieces ----------------------------------------------------------------------------------

class _Diffs:
    def __init__(self, limit: int) -> None:
        self.limit = max(0, limit)
        self.kept: list[Difference] = []

    def add(self, d: Difference) -> None:
        if len(self.kept) < self.limit:
            self.kept.append(d)


def _sorted(recs: np.ndarray | None, dtype: np.dtype) -> np.ndarray:
    """A channel's records in seq order (no records when the log lacks the channel)."""
    if recs is None:
        return np.zeros(0, dtype=dtype)
    return recs[np.argsort(recs["seq"], kind="stable")]


def _online_planner(cfg: Config) -> OnlinePlanner:
    robot = load_robot(cfg.robot.model or None)
    online = OnlinePlanner(Planner(robot, PlannerSettings.from_config(cfg)), cfg)
    attach_library(online.planner, cfg)
    warm_up(online.planner, cfg)  # as the live planning process did: the same solver state
    return online


def _calls(decisions: np.ndarray, tracks: np.ndarray, frames: np.ndarray,
           notes: list[str]) -> tuple[list[_Call], bool]:
    """Each recorded planner call with the frame_seq of the balls record it saw."""
    if not len(decisions):
        return [], False
    names = decisions.dtype.names or ()
    if "t_call" not in names or "latency" not in names:
        notes.append("the decisions have no t_call/latency (a log of an older build): the "
                     "planner is not replayed")
        return [], False
    by_balls = dict(zip(tracks["seq"].tolist(), tracks["frame_seq"].tolist(), strict=True))
    fed = set(frames["seq"].tolist())
    by_time: dict[float, int] = {}
    for s, t in zip(frames["seq"].tolist(), frames["t_frame"].tolist(), strict=True):
        by_time[t] = s  # a repeated frame time: the tracker's output of the last one
    calls = []
    for rec in decisions:
        fs = by_balls.get(int(rec["balls_seq"]))
        if fs is None:  # its tracks record is not in the log: find the frame by its time
            fs = by_time.get(float(rec["t_frame"]))
        calls.append(_Call(rec, fs if fs in fed else None))
    return calls, True


class _PlannerCheck:
    """Makes recorded planner calls again and compares their outcome."""

    def __init__(self, plans: np.ndarray | None, plan_recs: dict[int, int], tol: float,
                 diffs: _Diffs) -> None:
        self.plans, self.plan_recs, self.tol, self.diffs = plans, plan_recs, tol, diffs
        self.calls = self.differing = self.plans_compared = self.plans_missing = 0
        self.recorded: Counter[str] = Counter()
        self.replayed: Counter[str] = Counter()
        self.kinds: Counter[str] = Counter()
        self.max = {"t_catch": 0.0, "t_release": 0.0, "knot": 0.0, "state": 0.0}
        self.solve_times: list[float] = []

    def deviation(self, what: str) -> float:
        """The largest deviation of ``what`` over the compared plans (NaN without one)."""
        return self.max[what] if self.plans_compared else math.nan

    def check(self, online: OnlinePlanner, call: _Call, prediction: Prediction | None) -> None:
        rec = call.rec
        t_call, seq = float(rec["t_call"]), int(rec["balls_seq"])
        online.latency = float(rec["latency"])
        decision = online.update(t_call, prediction)
        self.calls += 1
        if decision.attempted is not None:
            self.solve_times.append(decision.attempted.stats.total_time)
        live = DECISIONS[int(rec["decision"])] if 0 <= int(rec["decision"]) < len(DECISIONS) \
            else f"code {int(rec['decision'])}"
        code = decision_code(decision)
        if live == "late" and code == "planned":  # the live process withdrew it: ready too late
            online.withdraw()
            code = "late"
        self.recorded[live] += 1
        self.replayed[code] += 1
        found: list[tuple[str, str]] = []
        what = compare_input(rec, prediction, self.tol)
        if what:
            found.append(("input", what))
        if code != live:
            found.append(("decision", f"decision: recorded {live} ({untext(rec['reason'])}), "
                                      f"replayed {code} ({decision.reason})"))
        elif code == "planned" and decision.plan is not None and \
                decision.plan.trajectory is not None:
            j = self.plan_recs.get(int(rec["plan_seq"]))
            if j is None or self.plans is None:
                self.plans_missing += 1
            else:
                self.plans_compared += 1
                what = self._compare_plan(self.plans[j], decision)
                if what:
                    found.append(("plan", what))
            what = compare_slack(rec, decision, self.tol)
            if what:
                found.append(("avoidance", what))
        if found:
            self.differing += 1
            for kind, what in found:
                self.kinds[kind] += 1
                self.diffs.add(Difference(kind, t_call, seq, what))

    def _compare_plan(self, rec: np.void, decision: Decision) -> str:
        traj = decision.plan.trajectory  # type: ignore[union-attr]
        assert traj is not None
        n = int(rec["n"])
        parts = []
        dc = abs(float(rec["t_catch"]) - traj.t_catch)
        dr = abs(float(rec["t_release"]) - traj.t_release)
        self.max["t_catch"] = max(self.max["t_catch"], dc)
        self.max["t_release"] = max(self.max["t_release"], dr)
        if dc > self.tol:
            parts.append(f"t_catch {float(rec['t_catch']):.6f} -> {traj.t_catch:.6f} s")
        if dr > self.tol:
            parts.append(f"t_release {float(rec['t_release']):.6f} -> {traj.t_release:.6f} s")
        if n != len(traj.knots):
            parts.append(f"knots {n} -> {len(traj.knots)}")
            self.max["knot"] = self.max["state"] = math.inf
            return f"plan {int(rec['plan_id'])}: " + ", ".join(parts)
        dk = deviation(rec["knots"][:n], traj.knots)
        ds = deviation(rec["states"][:n], traj.states)
        dj = deviation(rec["jerks"][:n - 1], traj.jerks)
        self.max["knot"] = max(self.max["knot"], dk)
        self.max["state"] = max(self.max["state"], ds)
        if dk > self.tol:
            parts.append(f"knot times by {dk:.3g} s")
        if ds > self.tol:
            q, qd, qdd = (deviation(rec["states"][:n, k:k + 4], traj.states[:, k:k + 4])
                          for k in (0, 4, 8))
            parts.append(f"states by {q:.3g} rad, {qd:.3g} rad/s, {qdd:.3g} rad/s^2")
        if dj > self.tol and not parts:
            parts.append(f"jerks by {dj:.3g}")
        return f"plan {int(rec['plan_id'])}: " + ", ".join(parts) if parts else ""


def _gaps(tracks: np.ndarray) -> int:
    if len(tracks) < 2:
        return 0
    fs = np.unique(tracks["frame_seq"])
    return int(fs[-1] - fs[0] + 1 - len(fs))


def _median_ms(values: list[float]) -> float:
    v = [x for x in values if math.isfinite(x)]
    return float(np.median(v)) * 1e3 if v else math.nan


def _span(frames: np.ndarray) -> float:
    if not len(frames):
        return 0.0
    t = frames["t_frame"][np.isfinite(frames["t_frame"])]
    return float(t.max() - t.min()) if t.size else 0.0


def _metrics(events: list[PhaseEvent]) -> dict[str, Any]:
    return trial_metrics(events).as_dict()  # "cycles": their number


def _same_metrics(a: Any, b: Any, tol: float) -> bool:
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same_metrics(a[k], b[k], tol) for k in a)
    if isinstance(a, float) and isinstance(b, float):
        if math.isnan(a) and math.isnan(b):
            return True
        return abs(a - b) <= tol
    return bool(a == b)


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if isinstance(x, float | np.floating):
        v = float(x)
        return v if math.isfinite(v) else None
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x

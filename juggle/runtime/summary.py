"""The trial summary of a live run, computed from its log (``summary.json``)."""

from __future__ import annotations

import math
from collections import Counter
from typing import Any

import numpy as np

from juggle.config import Config
from juggle.hardware.natnet.receiver import REJECT_REASONS
from juggle.runtime.logfiles import RunLog
from juggle.runtime.records import DECISIONS, MODES, STATS, untext
from juggle.sim.truth import SUCCESS
from juggle.tracking.metrics import expected_streak, streaks, trial_metrics


def _num(x: float, digits: int = 6) -> float | None:
    x = float(x)
    return round(x, digits) if math.isfinite(x) else None


def _pct(values: np.ndarray, q: float, scale: float = 1.0) -> float | None:
    v = values[np.isfinite(values)]
    return _num(float(np.percentile(v, q)) * scale, 3) if v.size else None


TRUTH_CHANNELS = ("throws", "truth", "status.sim")  # written by the sim process only


def summarize(run: RunLog, cfg: Config) -> dict[str, Any]:
    """Robot results (ground truth), the tracker's trial metrics, planner, controller and
    channel figures of one run.

    ``world`` is ``runtime.world``. In the lab (``lab``) there is no ground truth: the keys
    that come from the sim process (``robot``, and the channels of :data:`TRUTH_CHANNELS`
    under ``channels``) are absent, not zero; ``tracked`` (what the tracker saw) is the
    run's result then."""
    ch = run.channels
    lab = cfg.runtime.world == "lab"
    tracked = trial_metrics(run.phase_events()).as_dict()
    tracked.pop("cycles", None)
    out: dict[str, Any] = {"duration": _num(_last_time(run), 3),
                           "world": cfg.runtime.world}
    if not lab:
        out["robot"] = _robot(ch.get("throws", np.zeros(0)))
    channels = _channels(run)
    if lab:
        channels = {k: v for k, v in channels.items() if k not in TRUTH_CHANNELS}
    return out | {
        "tracked": tracked,
        "planner": _planner(ch.get("decisions")),
        "control": _control(ch.get("control"), cfg)
        | _status(ch.get("status.control"), "control", CONTROL_COUNTERS),
        "mocap": _status(ch.get("status.mocap"), "mocap", MOCAP_COUNTERS),
        "channels": channels,
        "notes": run.notes(),
    }


def _robot(throws: np.ndarray) -> dict[str, Any]:
    """The robot's results from the ground truth of the decided throws (sim process)."""
    outcomes = [untext(o) for o in throws["outcome"]] if len(throws) else []
    ok = [o == SUCCESS for o in outcomes]
    return {
        "throws": len(outcomes), "catches": int(throws["caught"].sum()) if len(throws) else 0,
        "successes": int(sum(ok)),
        "success_rate": _num(sum(ok) / len(ok)) if ok else None,
        "max_streak": max(streaks(ok), default=0),
        "expected_streak": _num(expected_streak(ok)) if ok else None,
        "failures": dict(Counter(o for o in outcomes if o != SUCCESS)),
    }


def _last_time(run: RunLog) -> float:
    ts = [float(a["t"][-1]) for a in run.channels.values() if len(a)]
    return max(ts, default=math.nan)


def _planner(dec: np.ndarray | None) -> dict[str, Any]:
    if dec is None or not len(dec):
        return {"calls": 0}
    codes = Counter(DECISIONS[int(c)] for c in dec["decision"])
    solved = dec["solve_s"][np.isfinite(dec["solve_s"])]
    span = float(dec["t"][-1] - dec["t"][0]) if len(dec) > 1 else math.nan
    # a plan is late when its solve took longer than the start offset it was planned with:
    # it is ready after its own start time (withdrawn, or joined by the arm mid-way)
    code = dec["decision"]
    made = (code == DECISIONS.index("planned")) | (code == DECISIONS.index("late"))
    late = int((made & (dec["solve_s"] > dec["latency"])).sum())
    n_made = int(made.sum())
    return {
        "calls": len(dec), "plans": codes.get("planned", 0), "failed": codes.get("failed", 0),
        "withdrawn_late": codes.get("late", 0),
        "late_plans": late, "late_plan_fraction": _num(late / n_made) if n_made else None,
        "skipped": codes.get("skipped", 0),
        "solve_ms_p50": _pct(solved, 50, 1e3), "solve_ms_p99": _pct(solved, 99, 1e3),
        "plan_rate_hz": _num(codes.get("planned", 0) / span, 3) if span > 0 else None,
        "mocap_to_plan_ms_p50": _pct(dec["t_call"] - dec["t_frame"], 50, 1e3),
    }


CONTROL_COUNTERS = ("overruns", "motor_clipped", "can_unsolicited", "can_malformed")
# what the mocap process rejected (NatNet datagrams by reason; markers at the plausibility gate)
MOCAP_COUNTERS = ("frames", "bad_packets", *REJECT_REASONS, "missed", "resets",
                  "implausible_outside", "implausible_jump")


def _status(st: np.ndarray | None, process: str, keys: tuple[str, ...]) -> dict[str, Any]:
    """A process's own counters ``keys``, from its last sampled status record (a counter the
    process does not set, e.g. the NatNet ones with the simulated cameras, is None)."""
    if st is None or not len(st):
        return {}
    names = STATS[process]
    last = st["stats"][-1]
    out: dict[str, Any] = {}
    for key in keys:
        v = last[names.index(key)]
        out[key] = int(v) if math.isfinite(v) else None
    return out


def _control(ctl: np.ndarray | None, cfg: Config) -> dict[str, Any]:
    if ctl is None or not len(ctl):
        return {"ticks": 0}
    tau = ctl["tau"]
    limit = np.asarray(cfg.robot.limits.tau_max)
    finite = np.isfinite(tau).all(axis=1)
    inside = finite & (np.abs(tau) <= limit * (1 + 1e-9)).all(axis=1)
    modes = Counter(MODES[int(m)] for m in ctl["mode"])
    period = 1.0 / cfg.control.rate_hz
    gaps = np.diff(ctl["t_tick"])
    return {
        "ticks": len(ctl), "modes": dict(modes),
        "commands_outside_limits": int((~inside).sum()),
        "period_err_us_p50": _pct(ctl["period_err"], 50, 1e6),
        "period_err_us_p99": _pct(ctl["period_err"], 99, 1e6),
        "period_err_us_max": _num(float(np.nanmax(ctl["period_err"])) * 1e6, 1),
        "missed_ticks": int(np.maximum(np.round(gaps / period) - 1, 0).sum()) if len(gaps)
        else 0,
        "final_mode": MODES[int(ctl["mode"][-1])],
        "final_stage": untext(ctl["stage"][-1]),
    }


def _channels(run: RunLog) -> dict[str, Any]:
    out: dict[str, Any] = {n: {"records": len(a)} for n, a in run.channels.items()}
    frames, tracks = run.channels.get("frames"), run.channels.get("tracks")
    if frames is not None and tracks is not None and len(frames) and len(tracks):
        t_pub = dict(zip(frames["seq"].tolist(), frames["t"].tolist(), strict=True))
        lat = np.array([t - t_pub[s] for s, t in zip(tracks["frame_seq"].tolist(),
                                                     tracks["t"].tolist(), strict=True)
                        if s in t_pub])
        out["frames"]["to_tracking_us_p50"] = _pct(lat, 50, 1e6)
        out["frames"]["to_tracking_us_p99"] = _pct(lat, 99, 1e6)
        seqs = frames["seq"]
        out["frames"]["missing"] = int(seqs[-1] - seqs[0] + 1 - len(seqs))
    plans, ctl = run.channels.get("plans"), run.channels.get("control")
    if plans is not None and ctl is not None and len(plans) and len(ctl):
        first: dict[int, float] = {}
        for s, t in zip(ctl["plan_seq"].tolist(), ctl["t"].tolist(), strict=True):
            first.setdefault(s, t)
        lat = np.array([first[s] - t for s, t in zip(plans["seq"].tolist(),
                                                     plans["t"].tolist(), strict=True)
                        if s in first])
        out["plans"]["to_control_us_p50"] = _pct(lat, 50, 1e6)
        out["plans"]["to_control_us_p99"] = _pct(lat, 99, 1e6)
    return out

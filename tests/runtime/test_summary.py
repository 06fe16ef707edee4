"""The trial summary of a live run, from a small run log built by hand."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from juggle.config import load_config
from juggle.runtime import codec
from juggle.runtime.logfiles import RunLog
from juggle.runtime.records import (
    BALLS,
    CONTROL,
    DECISION,
    DECISIONS,
    EVENT,
    FRAME,
    MODES,
    THROW,
    max_knots,
    plan_dtype,
    text,
)
from juggle.runtime.summary import summarize
from juggle.sim.truth import SUCCESS
from juggle.tracking import Phase
from juggle.tracking.events import PhaseEvent
from juggle.tracking.metrics import trial_metrics

CFG = load_config()
TAU_MAX = np.asarray(CFG.robot.limits.tau_max)
PERIOD = 1.0 / CFG.control.rate_hz


def records(dtype, n, t0=0.0, dt=0.01):
    recs = np.zeros(n, dtype)
    recs["seq"] = np.arange(1, n + 1)
    recs["t"] = t0 + dt * np.arange(n)
    return recs


def throws(outcomes, caught):
    recs = records(THROW, len(outcomes), t0=1.0, dt=2.0)
    for i, (o, c) in enumerate(zip(outcomes, caught, strict=True)):
        recs[i]["index"], recs[i]["outcome"], recs[i]["caught"] = i, text(o, 24), c
    return recs


OUTCOMES = [SUCCESS, SUCCESS, "missed_catch", SUCCESS, SUCCESS, SUCCESS, "bounced_out",
            SUCCESS]
CAUGHT = [True, True, False, True, True, True, True, True]


def decisions():
    codes = ["planned", "none", "failed", "planned", "skipped", "planned", "none", "planned"]
    recs = records(DECISION, len(codes), t0=2.0, dt=0.5)  # 3.5 s from first to last call
    recs["decision"] = [DECISIONS.index(c) for c in codes]
    recs["solve_s"] = np.nan
    tried = [i for i, c in enumerate(codes) if c in ("planned", "failed")]
    recs["solve_s"][tried] = [0.010, 0.020, 0.030, 0.040, 0.050]
    recs["t_frame"] = recs["t"] - 0.5  # t: published, half a second after the frame ...
    recs["t_call"] = recs["t_frame"] + 0.012  # ... but the call came 12 ms after it
    recs["latency"] = 0.035  # the start offset: the plans solved in 40 and 50 ms are late
    return recs


def control():
    n = 12
    recs = records(CONTROL, n, t0=0.5, dt=PERIOD)
    recs["t_tick"] = 0.5 + PERIOD * np.arange(n)
    recs["t_tick"][8:] += 2 * PERIOD  # two ticks missed between 7 and 8
    recs["period_err"] = 1e-6 * np.arange(n)  # 0 .. 11 us
    recs["tau"] = 0.5 * TAU_MAX
    recs["tau"][2] = TAU_MAX  # exactly at the limit: inside
    recs["tau"][3, 1] = 1.01 * TAU_MAX[1]  # above
    recs["tau"][4, 2] = -1.5 * TAU_MAX[2]  # below
    recs["tau"][5, 0] = np.nan  # not a command at all
    recs["mode"] = [MODES.index(m) for m in ["track"] * 9 + ["damp", "damp", "idle"]]
    recs["stage"] = [b"run"] * 9 + [b"damp", b"damp", b"idle"]
    recs["plan_seq"] = [0, 0, 1, 1, 1, 1, 2, 2, 2, 2, 2, 2]
    return recs


EVENTS = [
    PhaseEvent(0.1, 1, None, Phase.HELD_BY_HUMAN),
    PhaseEvent(0.6, 1, Phase.HELD_BY_HUMAN, Phase.FLIGHT_TO_ROBOT),
    PhaseEvent(1.4, 1, Phase.FLIGHT_TO_ROBOT, Phase.HELD_BY_ROBOT),
    PhaseEvent(1.9, 1, Phase.HELD_BY_ROBOT, Phase.FLIGHT_TO_HUMAN),
    PhaseEvent(2.7, 1, Phase.FLIGHT_TO_HUMAN, Phase.HELD_BY_HUMAN),
    PhaseEvent(3.6, 1, Phase.HELD_BY_HUMAN, Phase.FLIGHT_TO_ROBOT),
    PhaseEvent(4.5, 1, Phase.FLIGHT_TO_ROBOT, Phase.FELL_TO_GROUND, "missed_catch"),
]


def event_records():
    recs = records(EVENT, len(EVENTS))
    for i, e in enumerate(EVENTS):
        codec.encode_event(recs[i:i + 1], e)
    return recs


def frames_and_tracks():
    fr = records(FRAME, 6, t0=1.0, dt=0.01)
    fr["seq"] = [1, 2, 3, 5, 6, 9]  # 4, 7 and 8 were lost: 3 missing
    tr = records(BALLS, 4, t0=1.0)
    tr["frame_seq"] = [1, 2, 3, 4]  # frame 4 is not in the log: no latency for it
    tr["t"] = fr["t"][[0, 1, 2, 0]] + [0.0002, 0.0004, 0.0006, 0.0]
    return fr, tr


def plans(ctl):
    p = records(plan_dtype(max_knots(CFG)), 3)
    p["seq"] = [1, 2, 3]  # plan 3 never reached the controller
    first = {1: ctl["t"][2], 2: ctl["t"][6]}
    p["t"][0], p["t"][1] = first[1] - 0.0003, first[2] - 0.0005
    return p


NOTES = [{"kind": "start", "t": 0.0, "process": "supervisor", "message": "run"},
         {"kind": "fault", "t": 4.2, "process": "control", "message": "safe stop"}]


@pytest.fixture
def run():
    ctl = control()
    fr, tr = frames_and_tracks()
    channels = {"throws": throws(OUTCOMES, CAUGHT), "decisions": decisions(), "control": ctl,
                "events": event_records(), "frames": fr, "tracks": tr, "plans": plans(ctl),
                "notes": records(np.dtype([("seq", "u8"), ("t", "f8")]), 0)}
    events = [{"kind": "phase", "t": 0.1}, {"kind": "throw", "t": 2.0}, *NOTES]
    return RunLog(Path("/nonexistent"), {}, [], channels, events, None)


def test_robot_results_from_the_throws(run):
    robot = summarize(run, CFG)["robot"]
    assert robot["throws"] == 8 and robot["catches"] == 7 and robot["successes"] == 6
    assert robot["success_rate"] == 0.75
    assert robot["max_streak"] == 3  # S S x S S S x S
    assert robot["expected_streak"] == pytest.approx(3.0)  # p / (1 - p) with p = 0.75
    assert robot["failures"] == {"missed_catch": 1, "bounced_out": 1}


def test_all_returned():
    ch = {"throws": throws([SUCCESS] * 4, [True] * 4)}
    robot = summarize(RunLog(Path("run"), {}, [], ch, [], None), CFG)["robot"]
    assert robot["success_rate"] == 1.0 and robot["max_streak"] == 4
    assert robot["expected_streak"] == 4.0 and robot["failures"] == {}


def test_tracked_metrics_are_the_trackers(run):
    tracked = summarize(run, CFG)["tracked"]
    expected = trial_metrics(EVENTS).as_dict()
    expected.pop("cycles")
    assert tracked == expected
    assert tracked["throws_to_robot"] == 2 and tracked["robot_catches"] == 1
    assert tracked["failures"] == {"missed_catch": 1}


def test_planner_figures(run):
    planner = summarize(run, CFG)["planner"]
    assert planner["calls"] == 8
    assert (planner["plans"], planner["failed"], planner["skipped"]) == (4, 1, 1)
    assert planner["solve_ms_p50"] == pytest.approx(30.0)
    assert planner["solve_ms_p99"] == pytest.approx(49.6)
    assert planner["plan_rate_hz"] == pytest.approx(4 / 3.5, abs=1e-3)
    assert planner["mocap_to_plan_ms_p50"] == pytest.approx(12.0)  # from the call's time
    assert planner["late_plans"] == 2  # the failed plan (20 ms) is not counted
    assert planner["late_plan_fraction"] == pytest.approx(0.5)


def test_control_figures(run):
    c = summarize(run, CFG)["control"]
    assert c["ticks"] == 12
    assert c["modes"] == {"track": 9, "damp": 2, "idle": 1}
    assert c["commands_outside_limits"] == 3  # above, below and NaN; at the limit is inside
    assert c["period_err_us_p50"] == pytest.approx(5.5)
    assert c["period_err_us_p99"] == pytest.approx(10.89)
    assert c["period_err_us_max"] == pytest.approx(11.0)
    assert c["missed_ticks"] == 2
    assert c["final_mode"] == "idle" and c["final_stage"] == "idle"


def test_channel_figures(run):
    ch = summarize(run, CFG)["channels"]
    assert ch["throws"] == {"records": 8}
    assert ch["notes"] == {"records": 0}
    fr = ch["frames"]
    assert fr["records"] == 6 and fr["missing"] == 3
    assert fr["to_tracking_us_p50"] == pytest.approx(400.0)
    assert fr["to_tracking_us_p99"] == pytest.approx(596.0)
    pl = ch["plans"]
    assert pl["records"] == 3
    assert pl["to_control_us_p50"] == pytest.approx(400.0)
    assert pl["to_control_us_p99"] == pytest.approx(498.0)


def test_duration_and_notes(run):
    s = summarize(run, CFG)
    last = max(float(a["t"][-1]) for a in run.channels.values() if len(a))
    assert s["duration"] == pytest.approx(last, abs=1e-3)
    assert s["duration"] == pytest.approx(15.0)  # the last throw, at 1 + 7 * 2 s
    assert s["notes"] == NOTES


def test_the_summary_is_json(run):
    s = summarize(run, CFG)
    assert json.loads(json.dumps(s, allow_nan=False)) == s


def test_an_empty_run():
    s = summarize(RunLog(Path("run"), {}, [], {}, [], None), CFG)
    assert s["robot"]["throws"] == 0 and s["robot"]["success_rate"] is None
    assert s["robot"]["max_streak"] == 0 and s["robot"]["expected_streak"] is None
    assert s["planner"] == {"calls": 0}
    assert s["control"] == {"ticks": 0}
    assert s["channels"] == {}
    assert s["duration"] is None and s["notes"] == []
    assert s["tracked"]["throws_to_robot"] == 0
    json.dumps(s, allow_nan=False)


def test_empty_channels_and_unsolved_decisions():
    dec = records(DECISION, 1, t0=3.0)
    dec["decision"], dec["solve_s"], dec["t_frame"] = 0, np.nan, np.nan
    ch = {name: records(dt, 0) for name, dt in (("throws", THROW), ("control", CONTROL),
                                                ("frames", FRAME), ("tracks", BALLS))}
    ch["decisions"] = dec
    s = summarize(RunLog(Path("run"), {}, [], ch, [], None), CFG)
    p = s["planner"]
    assert p["calls"] == 1 and p["plans"] == 0
    assert p["solve_ms_p50"] is None and p["plan_rate_hz"] is None
    assert p["mocap_to_plan_ms_p50"] is None
    assert s["control"] == {"ticks": 0}
    assert s["channels"]["frames"] == {"records": 0}
    assert s["duration"] == 3.0
    assert not math.isnan(s["duration"])
    json.dumps(s, allow_nan=False)

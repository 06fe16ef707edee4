"""The live dashboard and the headless status line: pure functions of a snapshot."""

import math

import numpy as np
import pytest
from rich.console import Console

from juggle.control.stop import Stage
from juggle.runtime import codec
from juggle.runtime.dashboard import (
    STAGES,
    ProcessView,
    Snapshot,
    SnapshotTaker,
    render,
    status_line,
    streaks,
)
from juggle.runtime.policies import Heartbeats
from juggle.runtime.records import BALLS, PROCESSES, STATE_NAMES, STATS, STATUS, THROW, text
from juggle.sim.truth import SUCCESS
from juggle.tracking import Phase


def view(name, state="running", stats=None, beat_age=0.004, message=""):
    return ProcessView(name, state, 1000 + PROCESSES.index(name), beat_age, stats or {},
                       message)


def snapshot(**kw):
    procs = (
        view("sim", stats={"sim_time": 12.0}),
        view("mocap"),
        view("tracking", stats={"latency_us_p50": 180.0, "latency_us_p99": 950.0,
                                "dropped": 0.0}),
        view("planning", stats={"solve_ms_p50": 8.25, "solve_ms_p99": 31.0, "replan_hz": 14.0,
                                "mocap_to_plan_ms_p50": 11.5}),
        view("control", stats={"period_err_us_p99": 42.4, "overruns": 3.0, "stage": 0.0,
                               "plan_latency_us_p50": 120.0}),
        view("logger", stats={"dropped": 0.0}, message="x" * 100),
        view("foxglove", stats={"messages": 1234.0, "dropped": 0.0, "slow_viewers": 1.0}),
    )
    base = dict(t=12.34, duration=60.0, processes=procs,
                balls=((1, "held_by_human"), (2, "flight_to_robot"), (3, "held_by_robot")),
                selected=2, outcomes=(True, True, False, True, True, True), watchdog="ok")
    base.update(kw)
    return Snapshot(**base)


def text_of(renderable) -> str:
    console = Console(record=True, width=120)
    with console.capture() as cap:
        console.print(renderable)
    return cap.get()


def test_streaks_current_and_best():
    assert streaks(()) == (0, 0)
    assert streaks((True, True, False, True)) == (1, 2)
    assert streaks((True, True, True)) == (3, 3)
    assert streaks((True, False)) == (0, 1)
    assert streaks((False, True, True, True, False, True, True)) == (2, 3)


def test_stage_names_follow_the_controller_stages():
    assert tuple(s.value for s in Stage) == STAGES


def test_snapshot_lookups():
    s = snapshot()
    p = s.process("planning")
    assert p is not None and p.stats["replan_hz"] == 14.0
    assert s.process("nobody") is None
    assert s.stat("control", "overruns") == 3.0
    assert math.isnan(s.stat("control", "unknown"))
    assert math.isnan(s.stat("nobody", "overruns"))


def test_status_line():
    line = status_line(snapshot())
    assert "\n" not in line
    assert line.startswith("t=  12.3s throws 6 caught 0 returned 5 (83%) streak 3/3 |")
    assert "plan p50 8.2 ms p99 31.0 ms" in line  # 8.25 rounds half to even
    assert "control p99 err 42 us overruns 3 run" in line
    assert line.endswith("watchdog ok")


@pytest.mark.parametrize("stage", list(range(len(STAGES))))
def test_status_line_names_the_stage(stage):
    s = snapshot()
    procs = tuple(view("control", stats={"stage": float(stage)}) if p.name == "control" else p
                  for p in s.processes)
    assert f" {STAGES[stage]} | watchdog" in status_line(snapshot(processes=procs))


def test_status_line_before_anything_is_known():
    s = Snapshot(0.0, None, (), (), None, (), "ok")
    line = status_line(s)
    assert "throws 0 caught 0 returned 0 (-) streak 0/0" in line
    assert "plan p50 - ms p99 - ms" in line
    assert "control p99 err - us overruns - - |" in line


def test_status_line_with_a_bad_stage_and_a_fault():
    procs = (view("control", stats={"stage": 9.0}),)
    line = status_line(Snapshot(1.0, None, procs, (), None, (), "fault: planning: stalled"))
    assert "overruns - - |" in line
    assert line.endswith("watchdog fault: planning: stalled")


def test_render_shows_the_run():
    out = text_of(render(snapshot()))
    assert ("juggle run   t = 12.3 s / 60 s   throws 6   caught 0   returned 5 (83 %)   "
            "streak 3 (best 3)") \
        in out
    assert "flight_to_robot <- selected" in out
    assert "held_by_robot <- selected" not in out
    assert "8.2" in out and "31.0" in out and "14.0" in out
    assert "watchdog: ok" in out
    for name in PROCESSES:
        assert name in out
    assert "1004" in out  # control's pid
    assert "Foxglove messages / dropped / slow viewers" in out and "1234 / 0 / 1" in out
    assert "x" * 60 in out and "x" * 61 not in out  # long messages are cut
    assert max(len(line) for line in out.splitlines()) <= 120


def test_render_of_an_empty_snapshot():
    s = Snapshot(0.0, None, (view("sim", state="starting", beat_age=math.nan),), (), None, (),
                 "ok")
    out = text_of(render(s))
    assert "throws 0   caught 0   returned 0   streak 0 (best 0)" in out
    assert "/ " not in out.splitlines()[0]  # no duration
    assert "(" not in out.splitlines()[0].replace("(best 0)", "")  # no success rate
    assert "starting" in out
    assert "solve p50 [ms]" in out


def test_render_with_a_fault():
    out = text_of(render(snapshot(watchdog="fault: control: overruns")))
    assert "watchdog: fault: control: overruns" in out


def test_render_keeps_the_units_in_brackets():
    out = text_of(render(snapshot()))
    for label in ("solve p50 [ms]", "solve p99 [ms]", "mocap to plan p50 [ms]",
                  "period error p99 [us]", "frame to tracker p99 [us]",
                  "plan to control p50 [us]", "beat age [ms]"):
        assert label in out


def test_render_shows_brackets_in_messages_as_they_are():
    """Process messages and faults are plain text, not rich markup (a "[/x]" in a message
    must neither vanish nor crash the dashboard)."""
    procs = (view("sim", message="cannot pin to CPU 7: [Errno 22] Invalid [/b]"),)
    s = Snapshot(3.0, None, procs, ((1, "held_by_human"),), None, (),
                 "fault: sim: [bold]stalled[/]")
    out = text_of(render(s))
    assert "cannot pin to CPU 7: [Errno 22] Invalid [/b]" in out
    assert "watchdog: fault: sim: [bold]stalled[/]" in out


# -- taking snapshots from a supervisor's channels -------------------------------------------


class _Reader:
    def __init__(self, *values):
        self.values = list(values)

    def read(self):
        return self.values.pop(0) if len(self.values) > 1 else self.values[0]


class _Clock:
    def __init__(self):
        self.t = 0.0

    def now(self):
        return self.t


def status_record(name, seq, state, stats):
    rec = np.zeros(1, STATUS)
    rec["seq"], rec["beat"], rec["state"], rec["pid"] = seq, seq, state, 4000 + seq
    rec["message"] = text(f"{name} says hi")
    for k, v in stats.items():
        rec["stats"][0][STATS[name].index(k)] = v
    return rec[0]


def throws(*outcomes):
    recs = np.zeros(len(outcomes), THROW)
    for i, o in enumerate(outcomes):
        recs[i]["index"], recs[i]["outcome"] = i, text(o, 24)
        recs[i]["caught"] = o in (SUCCESS, "throw_missed")
    return recs


class FakeSupervisor:
    def __init__(self):
        self.clock = _Clock()
        self.duration = 30.0
        self.notes_written = [("start", "supervisor", "run")]
        self.throws = _Reader(throws(SUCCESS, "missed_catch"), throws("throw_missed", SUCCESS),
                              throws())
        self.status = {name: _Reader(None) for name in PROCESSES}
        self.status["control"] = _Reader(
            status_record("control", 5, STATE_NAMES.index("running"), {"overruns": 2.0}))
        balls = np.zeros(1, BALLS)
        balls["n"], balls["selected"] = 2, 8
        balls["id"][0][:2] = 7, 8
        balls["phase"][0][:2] = codec.phase_code(Phase.HELD_BY_HUMAN), -1
        self.balls = _Reader(balls[0])


def test_snapshot_taker_reads_the_channels():
    sup = FakeSupervisor()
    taker = SnapshotTaker()
    sup.clock.t = 1.0
    s = taker.take(sup)
    assert s.t == 1.0 and s.duration == 30.0
    assert s.outcomes == (True, False)
    assert s.watchdog == "ok"  # the start note is no fault
    assert [p.name for p in s.processes] == list(PROCESSES)
    sim = s.process("sim")
    assert sim is not None and sim.state == "starting" and math.isnan(sim.beat_age)
    ctl = s.process("control")
    assert ctl is not None and ctl.state == "running" and ctl.pid == 4005
    assert ctl.message == "control says hi" and ctl.beat_age == 0.0
    assert s.stat("control", "overruns") == 2.0
    assert set(ctl.stats) == set(STATS["control"])
    assert s.balls == ((7, "held_by_human"), (8, "?")) and s.selected == 8
    # later: the same heartbeat ages, throws accumulate, a fault shows
    sup.clock.t = 1.5
    sup.notes_written.append(("fault", "planning", "heartbeat stalled"))
    s = taker.take(sup)
    ctl = s.process("control")
    assert ctl is not None and ctl.beat_age == 0.5
    assert s.outcomes == (True, False, False, True)
    assert s.catches == 3  # the robot caught the missed throw too
    assert s.watchdog == "fault: planning: heartbeat stalled"
    assert "caught 3 returned 2 (50%) streak 1/1" in status_line(s)
    text_of(render(s))


def test_snapshot_taker_without_balls_or_selection():
    sup = FakeSupervisor()
    sup.balls = _Reader(None)
    s = SnapshotTaker().take(sup)
    assert s.balls == () and s.selected is None
    balls = np.zeros(1, BALLS)
    balls["selected"] = -1
    sup.balls = _Reader(balls[0])
    assert SnapshotTaker().take(sup).selected is None


def test_render_shows_what_the_mocap_process_and_the_can_driver_rejected():
    procs = list(snapshot().processes)
    procs[1] = view("mocap", stats={"bad_packets": 5.0, "oversized": 3.0, "unsolicited": 2.0,
                                    "foreign": 0.0, "implausible_outside": 4.0,
                                    "implausible_jump": 1.0})
    procs[4] = view("control", stats={"can_unsolicited": 7.0, "can_malformed": 1.0})
    out = text_of(render(snapshot(processes=tuple(procs))))
    assert "mocap datagrams rejected" in out and "5 (oversized 3, unsolicited 2)" in out
    row = {ln.split("│")[1].strip(): ln.split("│")[2].strip() for ln in out.splitlines()
           if ln.count("│") >= 3}
    assert row["mocap markers implausible"] == "5"
    assert row["CAN frames unsolicited / malformed"] == "7 / 1"
    assert "foreign" not in out  # reasons with nothing to say are left out


def test_the_watchdog_shows_the_process_closest_to_its_limit():
    sup = FakeSupervisor()
    sup.beats = Heartbeats({"tracking": 0.01, "planning": 0.05}, count=50, floor=0.25)
    assert SnapshotTaker().take(sup).watchdog == "ok"  # no silence yet
    sup.beats.observe("tracking", 1, 0.0)
    sup.beats.observe("tracking", 1, 0.1)  # 0.1 s of 0.5 s
    sup.beats.observe("planning", 1, 0.0)
    sup.beats.observe("planning", 1, 1.5)  # 1.5 s of 2.5 s
    s = SnapshotTaker().take(sup)
    assert s.watchdog == "ok (closest: planning at 60% of its limit)"
    assert status_line(s).endswith("watchdog ok (closest: planning at 60% of its limit)")

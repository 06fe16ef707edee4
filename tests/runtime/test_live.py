"""`juggle run` end to end: a clean session, and one injected fault per failure the live system
must survive (kill -9 of each process, a stalled planner, NaN from the mocap, an exception in
the planner). Each must end in a safe stop, with no command outside the limits, an exit status
and message that name the cause, and a log that loads.

Time bounds here are generous on purpose (the 2-core CI machine stalls): the tests assert what
happens, not how fast.
"""

from __future__ import annotations

import json
import os
import signal

import numpy as np
import pytest

from juggle.config import load_config
from juggle.config.loader import REPO_ROOT
from juggle.runtime import realtime
from juggle.runtime.logfiles import load_run
from juggle.runtime.processes import process_names, schedule
from juggle.runtime.records import PROCESSES
from tests.runtime.conftest import run_dir_of, run_live, start_live, wait_live, wait_running

CFG = load_config(REPO_ROOT / "config/sim.yaml")
TAU_MAX = np.asarray(CFG.robot.limits.tau_max)


def _commands_within_limits(run) -> None:
    tau = run.channels["control"]["tau"]
    assert len(tau) > 0
    assert np.isfinite(tau).all()
    assert (np.abs(tau) <= TAU_MAX * (1 + 1e-9)).all()


def _stages(run) -> list[str]:
    """The control log's stages, consecutive repeats collapsed."""
    out: list[str] = []
    for s in run.channels["control"]["stage"]:
        name = bytes(s).decode()
        if not out or out[-1] != name:
            out.append(name)
    return out


def test_clean_run_catches_and_exits_zero(live_run):
    assert live_run.code == 0, live_run.stderr
    assert "stopped: --duration 12 s elapsed" in live_run.stdout
    d = live_run.run_dir
    for name in ("config.yaml", "processes.json", "channels.json", "summary.json",
                 "events.jsonl", "frames.bin", "control.bin"):
        assert (d / name).is_file(), name
    table = json.loads((d / "processes.json").read_text())
    assert [p["name"] for p in table][-1] == "supervisor"
    assert sorted(p["name"] for p in table) == sorted(set(PROCESSES) - {"foxglove"}
                                                      | {"supervisor"})
    assert all(p["pid"] > 0 and p["realtime"] is not None for p in table)
    # the scheduling plan (juggle.runtime.priority): with SCHED_FIFO every process of the
    # pipeline in its tier, without it every one at its niceness; each got what it was given
    sched = schedule(CFG, process_names(CFG), realtime.grant(99))
    assert f"juggle run: {sched.messages[0]}" in live_run.stdout + live_run.stderr
    for row in table:
        place = sched.placements[row["name"]]
        assert row["realtime"]["fifo"] == place.fifo, row
        assert row["realtime"]["nice"] == (None if place.fifo else place.nice), row
    run = load_run(d)
    assert not run.truncated
    summary = run.summary
    assert summary["exit"] == {"reason": "--duration 12 s elapsed", "process": None,
                               "requested": True}
    # the longest silence each watchdog saw, against its limit (a clean run: below it)
    assert set(summary["watchdog"]) == set(process_names(CFG))
    assert all(0 <= d["longest_silence_s"] <= d["limit_s"] for d in summary["watchdog"].values())
    assert summary["tracked"]["robot_catches"] >= 1  # the live system catches balls
    assert summary["robot"]["catches"] >= 1
    assert summary["control"]["commands_outside_limits"] == 0
    _commands_within_limits(run)
    assert _stages(run)[-3:] == ["damp", "hold", "idle"]  # the safe stop at the end
    kinds = [n["kind"] for n in run.notes()]
    assert kinds[0] == "start" and "stop" in kinds and "safe_stop" in kinds
    frames = run.channels["frames"]
    assert np.all(np.diff(frames["seq"].astype(np.int64)) == 1)  # nothing lost on disk
    cols = run.table("control")  # pandas-friendly flat columns
    assert {"t", "q_0", "q_3", "tau_0", "stage"} <= set(cols)
    assert len({len(v) for v in cols.values()}) == 1


def _start_and_wait(tmp_path, *extra):
    proc = start_live(tmp_path, *extra, duration=None)
    wait_running(proc, tmp_path)
    return proc


def _pid(tmp_path, name: str) -> int:
    d = run_dir_of((tmp_path / "stdout.txt").read_text())
    table = json.loads((d / "processes.json").read_text())
    return next(p["pid"] for p in table if p["name"] == name)


def _faulted(result, process: str, words: str):
    assert result.code == 1, (result.stdout, result.stderr)
    last = result.stderr.strip().splitlines()[-1]
    assert last.startswith(f"juggle run: fault: {process}: "), last
    assert words in last, last
    run = load_run(result.run_dir)
    assert run.summary["exit"]["process"] == process
    _commands_within_limits(run)
    return run


@pytest.mark.parametrize("victim", ["mocap", "tracking", "planning", "sim"])
def test_kill_9_of_a_process_stops_the_arm_safely(tmp_path, victim):
    proc = _start_and_wait(tmp_path)
    os.kill(_pid(tmp_path, victim), signal.SIGKILL)
    run = _faulted(wait_live(proc, tmp_path), victim, "died (killed by SIGKILL)")
    assert _stages(run)[-1] == "idle"
    assert "damp" in _stages(run)
    assert any(n["kind"] == "safe_stop" for n in run.notes())


def test_kill_9_of_control_leaves_the_robot_watchdog_to_idle_the_arm(tmp_path):
    proc = _start_and_wait(tmp_path)
    os.kill(_pid(tmp_path, "control"), signal.SIGKILL)
    run = _faulted(wait_live(proc, tmp_path), "control", "died (killed by SIGKILL)")
    notes = [n["kind"] for n in run.notes()]
    assert "robot_watchdog" in notes  # the simulated WAM idled the arm by itself


def test_stalled_planner_is_detected_and_the_arm_stops(tmp_path):
    proc = _start_and_wait(tmp_path)
    os.kill(_pid(tmp_path, "planning"), signal.SIGSTOP)
    run = _faulted(wait_live(proc, tmp_path), "planning", "stalled: no heartbeat")
    assert _stages(run)[-1] == "idle"


def test_nan_from_the_mocap_is_rejected_then_a_fault(tmp_path):
    proc = start_live(tmp_path, "runtime.inject=mocap_nan", "runtime.inject_at=3.0",
                      "runtime.invalid_frames=50", duration=None)
    run = _faulted(wait_live(proc, tmp_path), "tracking", "mocap stream invalid")
    assert _stages(run)[-1] == "idle"
    frames = run.channels["frames"]
    poisoned = frames["t"] >= 3.0
    assert poisoned.any() and not np.isfinite(frames["markers"][poisoned][:, 0]).any()
    # the bad frames were rejected by the tracker, not taken for balls
    tracks = run.channels["tracks"]
    late = tracks["t_frame"] >= frames["t_frame"][poisoned][0]
    assert np.all(np.isfinite(tracks["pos"][late][:, :, 0]) | (tracks["id"][late] < 0))


def test_exception_in_the_planner_stops_the_arm(tmp_path):
    proc = start_live(tmp_path, "runtime.inject=planner_error", "runtime.inject_at=3.0",
                      duration=None)
    run = _faulted(wait_live(proc, tmp_path), "planning", "InjectedFaultError")
    assert _stages(run)[-1] == "idle"


def test_sigint_is_a_requested_stop(tmp_path):
    proc = _start_and_wait(tmp_path)
    proc.send_signal(signal.SIGINT)
    result = wait_live(proc, tmp_path)
    assert result.code == 0, result.stderr
    assert "stopped: SIGINT received" in result.stdout
    run = load_run(result.run_dir)
    assert _stages(run)[-1] == "idle"
    _commands_within_limits(run)


def test_a_condition_of_the_trial_protocol_ends_the_run_when_its_attempts_are_done(tmp_path):
    """`--condition 1` with a human-like partner: two one-ball attempts, then a requested
    stop (the sim process's ground truth says the protocol is done)."""
    live = run_live(tmp_path, "partner.model=human", "partner.participant=2",
                    "study.condition=1", "study.attempts=[2,20,50]", "study.pause=0.5",
                    "study.discard=0", duration=120)
    assert live.code == 0, live.stdout + live.stderr
    assert "stopped: condition 1 done: 2 attempts" in live.stdout
    run = load_run(live.run_dir)
    throws = run.channels["throws"]
    assert throws["attempt"].tolist() == [1, 2]  # one cycle per attempt with one ball
    assert run.summary["exit"]["requested"]
    from juggle.study.sessions import load_study_log

    log = load_study_log(live.run_dir)  # what `juggle report` reads of a live run
    assert (log.participant, log.condition) == (2, 1)
    assert len(log.truth.attempts) == 2 and len(log.tracked.attempts) == 2

"""The lockstep session's time series: the live run's channels in a juggle sim log."""

from __future__ import annotations

import numpy as np

from juggle.runtime.logfiles import load_run
from juggle.runtime.records import MODES
from juggle.sim.log import load_session_log
from tests.sim.session_logs import sim_session_log


def test_a_session_log_holds_the_run_channels_and_reads_back(sim_log):
    run = load_run(sim_log)
    ch = run.channels
    assert run.truncated == []
    summary = load_session_log(sim_log)["summary"]
    control = ch["control"]
    # one control tick per 2 ms of simulated time, each with the state after its step
    assert len(control) == len(ch["joints"])
    assert abs(len(control) * 0.002 - summary["sim_time"]) < 0.01
    np.testing.assert_allclose(ch["joints"]["t"] - control["t"], 0.001, atol=1e-9)
    # every delivered frame goes through the tracker, and every tracker output to the planner
    assert len(ch["frames"]) == len(ch["tracks"]) == len(ch["decisions"]) > 0
    np.testing.assert_array_equal(ch["tracks"]["frame_seq"], ch["frames"]["seq"])
    np.testing.assert_array_equal(ch["decisions"]["balls_seq"], ch["tracks"]["seq"])
    planner = summary["planner"]
    assert len(ch["plans"]) == planner["cold"] + planner["warm"] + planner["rethrown"]
    assert len(ch["throws"]) == summary["throws_to_robot"]
    assert len(ch["events"]) == len(load_session_log(sim_log)["events"])
    for c in ch.values():  # sequence numbers 1.. and times in order
        np.testing.assert_array_equal(c["seq"], np.arange(1, len(c) + 1))
        assert np.all(np.diff(c["t"]) >= 0)


def test_the_applied_torque_is_the_command_within_the_motor_limits(sim_log, mj_model):
    ch = load_run(sim_log).channels
    lo, hi = mj_model.actuator_ctrlrange[:4].T
    tracking = ch["control"]["mode"] == MODES.index("track")
    np.testing.assert_allclose(ch["joints"]["tau"][tracking],
                               np.clip(ch["control"]["tau"][tracking], lo, hi), atol=1e-9)


def test_a_plan_names_its_ball_and_the_ticks_the_plans_they_had(sim_log):
    ch = load_run(sim_log).channels
    plans, control = ch["plans"], ch["control"]
    np.testing.assert_array_equal(plans["plan_id"], plans["seq"])
    assert np.all(plans["ball"] >= 0)
    # a tick's plan is the newest one handed over by its time
    for k in np.linspace(0, len(control) - 1, 25).astype(int):
        newest = int(np.sum(plans["t"] <= control["t"][k] + 1e-9))
        assert int(control["plan_seq"][k]) == newest


def test_a_cut_batch_file_loses_only_its_last_record(tmp_path):
    log = sim_session_log(tmp_path, throws=1)
    with (log / "control.bin").open("ab") as f:
        f.write(b"\x01\x02\x03")  # a crash in the middle of a record
    run = load_run(log)
    assert run.truncated == ["control"]
    assert len(run.channels["control"]) > 0
    np.testing.assert_array_equal(run.channels["control"]["seq"],
                                  np.arange(1, len(run.channels["control"]) + 1))


def test_series_off_writes_events_and_throws_only(tmp_path):
    log = sim_session_log(tmp_path, throws=1, series=False)
    assert not (log / "channels.json").exists()
    assert not list(log.glob("*.bin"))
    assert load_session_log(log)["summary"] is not None


def test_juggle_replay_of_a_session_log_reproduces_it(sim_log):
    """The lockstep session records what the live processes would: its frames replayed
    through the tracker and the planner give back every recorded call and plan."""
    from juggle.runtime.replay import replay

    result = replay(load_run(sim_log))
    assert result.identical, result.as_dict()
    assert result.planner.plans_compared == len(load_run(sim_log).channels["plans"]) > 0

"""The lab (config/lab.yaml, ``runtime.world: lab``): no sim process, the real WAM over CAN
and Motive's NatNet. Unit tests of what decides and shows that, then one live run in which
this test plays the lab: a WAM emulator on the supervisor's shared-memory CAN bus and a
NatNet emitter with a few static markers."""

from __future__ import annotations

import contextlib
import itertools
import json
import os
import threading
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from rich.console import Console

from juggle.config import load_config
from juggle.config.loader import REPO_ROOT
from juggle.runtime.dashboard import ProcessView, Snapshot, SnapshotTaker, render, status_line
from juggle.runtime.logfiles import RunLog, load_run
from juggle.runtime.processes import (
    START_ORDER,
    periods,
    process_names,
    result_tail,
)
from juggle.runtime.records import PROCESSES, THROW, TRUTH
from juggle.runtime.summary import summarize
from tests.cli.test_main import juggle
from tests.runtime.conftest import start_live, wait_for, wait_live, wait_running

LAB_FILE = REPO_ROOT / "config" / "lab.yaml"
LAB = load_config(LAB_FILE)
SIM = load_config()
_names = itertools.count()


# -- the configuration --------------------------------------------------------------------
def test_config_check_of_the_lab_file_passes():
    proc = juggle("config", "check", "config/lab.yaml", check=True)
    assert "config/lab.yaml: OK" in proc.stdout


def test_the_lab_file_is_the_real_robot():
    rt, c, n = LAB.runtime, LAB.can, LAB.natnet
    assert (rt.world, rt.robot, rt.mocap_source) == ("lab", "can", "natnet")
    assert c.bus_settings() == {"interface": "socketcan", "channel": "can0",
                                "bitrate": 1_000_000}
    assert LAB.mocap.rate_hz == 125.0  # the lab's OptiTrack (paper, section IV)
    assert LAB.control.stale_after == 0.006  # the strict default, not the simulation's
    assert c.velocity_limit == SIM.can.velocity_limit and c.torque_limit == 8000
    assert n.server != "127.0.0.1" and n.local != "127.0.0.1"  # the placeholders to set
    assert rt.control_cpu not in (rt.planning_cpu, rt.mocap_cpu, rt.tracking_cpu,
                                  rt.logger_cpu)  # the control loop has its core alone
    assert "PLACEHOLDER" in LAB_FILE.read_text()


# -- the supervisor's processes ------------------------------------------------------------
def test_the_lab_runs_no_sim_process():
    assert process_names(LAB) == ("logger", "control", "mocap", "tracking", "planning")
    assert process_names(SIM) == START_ORDER[:-1] and "sim" in START_ORDER
    assert START_ORDER[-1] == "foxglove"  # only with foxglove.enabled (juggle run --foxglove)
    streamed = replace(SIM, foxglove=replace(SIM.foxglove, enabled=True))
    assert process_names(streamed) == START_ORDER
    assert set(periods(LAB)) == set(process_names(LAB))
    assert set(periods(streamed)) == set(PROCESSES)
    assert periods(LAB)["mocap"] == pytest.approx(1 / 125)


def test_the_final_line_has_no_ground_truth_in_the_lab():
    summary = {"robot": {"successes": 2, "throws": 3},
               "tracked": {"robot_catches": 4, "throws_to_robot": 5}}
    assert result_tail(summary, "sim") == "; 2/3 throws returned"
    assert result_tail(summary, "lab") == "; 4/5 catches tracked"
    assert result_tail({"error": "x"}, "lab") == "; 0/0 catches tracked"


# -- summary.json --------------------------------------------------------------------------
def test_the_lab_summary_leaves_the_ground_truth_out():
    empty = {"throws": np.zeros(0, THROW), "truth": np.zeros(0, TRUTH)}
    run = RunLog(Path("run"), {}, [], empty, [], None)
    lab = summarize(run, LAB)
    assert lab["world"] == "lab"
    assert "robot" not in lab  # absent, not zero
    assert "throws" not in lab["channels"] and "truth" not in lab["channels"]
    assert lab["tracked"]["throws_to_robot"] == 0
    sim = summarize(run, SIM)
    assert sim["world"] == "sim" and sim["robot"]["throws"] == 0
    assert sim["channels"]["throws"] == {"records": 0}
    json.dumps(lab, allow_nan=False)


# -- the dashboard and the status line -----------------------------------------------------
def _lab_snapshot() -> Snapshot:
    procs = tuple(ProcessView(n, "running", 100 + i, 0.004, {}, "")
                  for i, n in enumerate(process_names(LAB)))
    return Snapshot(3.0, 4.0, procs, ((7, "held_by_human"), (9, "held_by_human")), None, (),
                    "ok", truth=False)


def test_the_lab_status_line_has_no_sim_fields():
    line = status_line(_lab_snapshot())
    assert line.startswith("t=   3.0s lab: balls tracked 2 selected - | plan p50")
    assert "throws" not in line and "returned" not in line and "streak" not in line


def test_the_lab_dashboard_has_no_sim_row():
    console = Console(record=True, width=120)
    with console.capture() as cap:
        console.print(render(_lab_snapshot()))
    out = cap.get()
    assert "lab (no ground truth)   balls tracked 2" in out
    assert "throws" not in out.splitlines()[0]
    rows = [line.split()[1] for line in out.splitlines() if line.startswith("│ ")]
    assert "sim" not in rows and "control" in rows


class _Reader:
    def __init__(self, value=None):
        self.value = value

    def read(self):
        return self.value


class _LabSupervisor:
    """What SnapshotTaker reads: the status readers are those of the processes that run."""

    def __init__(self):
        self.clock = type("C", (), {"now": staticmethod(lambda: 1.0)})()
        self.duration = None
        self.notes_written = []
        self.throws = _Reader(np.zeros(0, THROW))
        self.balls = _Reader(None)
        self.status = {n: _Reader(None) for n in process_names(LAB)}


def test_the_snapshot_of_a_lab_run_has_no_sim_process():
    s = SnapshotTaker().take(_LabSupervisor())
    assert [p.name for p in s.processes] == [n for n in PROCESSES if n not in ("sim", "foxglove")]
    assert s.truth is False and s.process("sim") is None


# -- live: this test plays the lab ---------------------------------------------------------
def _capture_markers(cfg) -> np.ndarray:
    """Two balls in the partner's hands (world frame), in Motive's frame."""
    from juggle.hardware.natnet.settings import capture_transform

    world = np.array([[1.30, 0.70, 1.00], [1.30, 0.80, 1.00]])
    to_capture = np.linalg.inv(capture_transform(cfg))
    return world @ to_capture[:3, :3].T + to_capture[:3, 3]


@contextlib.contextmanager
def _play_lab(tmp_path, duration: float | None):
    """`juggle run config/lab.yaml` while this test plays the lab: Motive (a NatNet emitter
    with static markers) and the WAM (an emulator on the supervisor's shared-memory bus,
    Shift-activated once the driver has connected). Yields (the run's process, the emulator,
    the configuration)."""
    from juggle.hardware.canbus.segments import read_table
    from juggle.hardware.natnet.emitter import NatNetEmitter
    from juggle.hardware.wam import EmulatorConfig, WamEmulator, open_bus
    from juggle.hardware.wam.arm import RigidArm

    channel = f"juggle-lab-test-{os.getpid()}-{next(_names)}"
    cfg = load_config(LAB_FILE, ["can.interface=juggle_shm", f"can.channel={channel}"])
    stop = threading.Event()
    emitter = NatNetEmitter(host="127.0.0.1", command_port=0, rate_hz=LAB.mocap.rate_hz)
    markers = _capture_markers(cfg)

    # the lab this test plays (Motive, the WAM) runs where the sim process would: in its
    # SCHED_FIFO tier where permitted (juggle.runtime.priority), so that a busy machine
    # starves neither the cameras nor the arm of the run under test
    tier = LAB.runtime.sim_priority

    def motive():  # the static markers at about 125 Hz, and the command port served
        with contextlib.suppress(OSError):  # this thread only
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(tier))
        while not stop.is_set():
            emitter.serve(0.008)
            emitter.send_markers(markers)

    cameras = threading.Thread(target=motive, daemon=True)
    cameras.start()
    proc = start_live(
        tmp_path, "natnet.server=127.0.0.1", "natnet.local=127.0.0.1",
        f"natnet.command_port={emitter.command_address[1]}", "natnet.data_port=0",
        "natnet.multicast=false", "can.interface=juggle_shm", f"can.channel={channel}",
        # this 2-core machine: the default pinning, no CPU 2 or 3
        "runtime.control_cpu=1", "runtime.planning_cpu=1", "runtime.mocap_cpu=0",
        "runtime.tracking_cpu=0", "runtime.logger_cpu=0",
        duration=duration, config="config/lab.yaml")
    emu = bus = None
    try:
        wait_for(lambda: read_table(channel) is not None or proc.poll() is not None, 120,
                 "the supervisor to create the CAN bus")
        assert proc.poll() is None, (tmp_path / "stderr.txt").read_text()
        bus = open_bus(cfg.can.bus_settings(cfg.can.emulator_node))
        # the arm at rest without gravity (the controller's gravity feedforward at rest is
        # small: 2.6 N m at most, 17 mrad of PD offset), advanced by the wall clock; the
        # emulator's heartbeat is generous: this VM stalls the control process at times
        arm = RigidArm(q0=cfg.robot.rest_q)
        emu = WamEmulator(bus, arm, EmulatorConfig(zeroed=True, heartbeat_timeout=2.0)
                          ).start(realtime_step=0.001, priority=tier)
        wait_for(lambda: (all(p.ready for p in emu.pucks) and emu.safety.ifault > 0)
                 or proc.poll() is not None, 200, "the driver to connect")
        assert emu.shift_activate(), "the operator's Shift-activate"  # on the pendant
        yield proc, emu, cfg
    finally:
        stop.set()
        cameras.join(2.0)
        emitter.close()
        if emu is not None:
            emu.stop()
            if emu.error is not None:  # its traceback's frames hold views of the bus
                emu.error = emu.error.with_traceback(None)
        if bus is not None:
            # detaching must not hide the test's own failure (a view still held somewhere)
            with contextlib.suppress(BufferError):
                bus.shutdown()
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_a_lab_run_drives_the_wam_and_reads_motive(tmp_path):
    from juggle.hardware.wam.safety import SafetyMode

    with _play_lab(tmp_path, 4.0) as (proc, emu, cfg):
        run = wait_live(proc, tmp_path)
        assert run.code == 0, run.stdout + run.stderr
        assert "catches tracked" in run.stdout
        wait_for(lambda: emu.mode == SafetyMode.IDLE and all(m == 0 for m in emu.puck_modes()),
                 5.0, "the driver's shutdown to idle the WAM")
        # the service thread ends when the supervisor closes the bus at the run's end
        assert emu.error is None or "closed by its owner" in str(emu.error), emu.error
    log = load_run(run.run_dir)
    assert [p["name"] for p in log.processes] == [*process_names(cfg), "supervisor"]  # no sim
    stages = {bytes(s).decode() for s in log.channels["control"]["stage"]}
    assert "run" in stages and "idle" in stages  # it ran, then the safe stop idled it
    assert len(log.channels["frames"]) > 100  # Motive's frames reached the log
    assert len(log.channels["throws"]) == 0 and len(log.channels["status.sim"]) == 0
    summary = log.summary
    assert summary is not None and summary["world"] == "lab" and "robot" not in summary
    assert summary["exit"]["requested"] is True
    assert not log.notes("robot_watchdog")


def test_the_supervisors_death_in_the_lab_safe_stops_the_wam(tmp_path):
    """kill -9 of `juggle run` itself: the processes end themselves, but the real WAM stays;
    the control process first damps, holds and idles it, and shuts the driver down (no
    heartbeat fault: it kept requesting positions to the end)."""
    from juggle.hardware.wam.safety import SafetyMode

    with _play_lab(tmp_path, None) as (proc, emu, _cfg):
        wait_running(proc, tmp_path)
        assert proc.poll() is None and emu.mode == SafetyMode.ACTIVE
        proc.kill()  # SIGKILL: no stop order, no cleanup
        proc.wait()
        at_kill = emu.frames
        wait_for(lambda: emu.mode == SafetyMode.IDLE and all(m == 0 for m in emu.puck_modes()),
                 15.0, "the control process to safe-stop and idle the WAM")
        assert not emu.safety.faults_seen, emu.safety.faults_seen  # idled by the host
        # the safe stop's cycles (damp until still, hold control.hold_time = 0.5 s: 250 cycles
        # of a position request and torques), not a shutdown at once (a dozen frames)
        assert emu.frames - at_kill > 200, emu.frames - at_kill
    run_dir = next(p for p in tmp_path.iterdir() if p.is_dir())
    log = load_run(run_dir)
    stages = [bytes(s).decode() for s in log.channels["control"]["stage"]]
    assert stages[0] == "run"


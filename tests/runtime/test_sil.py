"""Software in the loop: the control process drives the sim process's WAM emulator over the
shared-memory CAN bus (config/sil.yaml). Unit tests of the pieces first (one process, the
emulator on python-can's virtual bus), then two live runs (a clean one, kill -9 of control).
"""

from __future__ import annotations

import itertools
import os
import signal
import threading

import can
import numpy as np
import pytest

from juggle.config import load_config
from juggle.config.loader import REPO_ROOT
from juggle.control.command import Command, Mode
from juggle.hardware.wam import DriverConfig, EmulatorConfig, WamEmulator
from juggle.model.robot import load_robot
from juggle.runtime.logfiles import load_run
from juggle.runtime.robot_link import CanRobotLink
from juggle.sim.wam_arm import WorldArm
from juggle.sim.world import World
from tests.runtime.conftest import run_live, start_live, wait_for, wait_live, wait_running
from tests.runtime.test_live import _faulted, _pid

SIL = load_config(REPO_ROOT / "config/sil.yaml")
_names = itertools.count()


def test_sil_config_selects_the_can_backend():
    assert SIL.runtime.robot == "can" and SIL.runtime.mocap_source == "natnet"
    assert SIL.can.bus_settings() == {"interface": "juggle_shm", "channel": "juggle-sil",
                                      "bitrate": 1_000_000, "node": 0, "spin": 0.0}
    assert SIL.can.bus_settings(SIL.can.emulator_node)["node"] == 1
    assert SIL.can.velocity_limit > 1.5


def test_world_arm_applies_torques_and_reads_the_world():
    world = World(SIL, load_robot(None), 1, False, np.random.default_rng(0), throws=0)
    arm = WorldArm(world)
    q0, qd0 = arm.joint_state()
    np.testing.assert_allclose(q0, SIL.robot.rest_q)
    tau = np.array([1.0, -2.0, 0.5, 0.25])
    arm.apply(tau)
    np.testing.assert_array_equal(world.data.ctrl[:4], tau)
    t = world.time
    arm.step(0.01)  # stepping stays the world owner's
    assert world.time == t
    for _ in range(5):
        world.physics_step()
    q, qd = arm.joint_state()
    np.testing.assert_array_equal(q, world.joint_state()[0])
    assert not np.allclose(qd, qd0)
    arm.set_state(np.array(SIL.robot.rest_q), None)
    np.testing.assert_allclose(arm.joint_state()[1], 0.0)


def test_world_arm_reads_the_encoders_when_the_request_was_sent():
    """A request served late is answered with the joints at its send time: the world's state
    extrapolated by the clock's lead minus the request's age (at most max_lead)."""
    world = World(SIL, load_robot(SIL.robot.model or None), 0, False, np.random.default_rng(0))
    arm = WorldArm(world)
    qd = np.array([1.0, -2.0, 0.5, 3.0])
    arm.set_state(np.array(SIL.robot.rest_q), qd)
    now = {"t": world.time + 0.004}  # the world is 4 ms behind the clock
    arm.clock = lambda: now["t"]
    q0 = np.array(SIL.robot.rest_q)
    np.testing.assert_allclose(arm.joint_state()[0], q0 + 0.004 * qd)
    np.testing.assert_allclose(arm.joint_state_ago(0.003)[0], q0 + 0.001 * qd)
    np.testing.assert_allclose(arm.joint_state_ago(0.01)[0], q0)  # never before the world
    now["t"] = world.time + 0.02  # a stall: extrapolated by max_lead at most
    np.testing.assert_allclose(arm.joint_state()[0], q0 + arm.max_lead * qd)


class _Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def _pair(heartbeat_timeout: float, realtime_step: float | None):
    channel = f"sil-{os.getpid()}-{next(_names)}"
    emu_bus = can.Bus(interface="virtual", channel=channel)
    host_bus = can.Bus(interface="virtual", channel=channel)
    emu = WamEmulator(emu_bus, config=EmulatorConfig(zeroed=True,
                                                     heartbeat_timeout=heartbeat_timeout))
    emu.start(realtime_step)
    pressed = {"n": 0}
    stop = threading.Event()

    def operator():
        while not stop.is_set() and not pressed["n"]:
            if all(p.ready for p in emu.pucks) and emu.safety.ifault > 0:
                pressed["n"] += emu.shift_activate()
            stop.wait(0.005)

    th = threading.Thread(target=operator, daemon=True)
    th.start()
    reports: list[tuple[str, bool]] = []
    clock = _Clock()
    cfg = SIL.can
    # positions within 50 ms, not the driver's 4 ms: the emulator is a thread of this process
    # on a loaded machine, and a spurious missed cycle is not what these tests are about
    link = CanRobotLink(cfg, clock, lambda m, f: reports.append((m, f)), bus=host_bus,
                        driver_config=DriverConfig(position_timeout=0.05))

    def close():
        stop.set()
        th.join(1.0)
        emu.stop()
        emu_bus.shutdown()
        host_bus.shutdown()

    return emu, link, clock, reports, close


@pytest.fixture
def sil_pair():
    """An emulator (zeroed, serving in a thread, active once the driver connected) and a
    CanRobotLink on one virtual bus; the emulator's clock stands still (no heartbeat)."""
    *pair, close = _pair(10.0, None)
    yield pair
    close()


def test_can_link_keeps_the_heartbeat_from_activation_to_the_run():
    """The lab's startup: the safety module's heartbeat runs from the Shift-activate on (here
    on the wall clock, 1 s here, for a loaded machine); the link requests positions while it
    waits for the operator, and keep_alive() (the control process, until the run starts)
    holds the WAM active."""
    emu, link, _clock, _reports, close = _pair(1.0, 0.002)
    try:
        for _ in range(200):  # 2 s: the supervisor waits for the other processes
            link.keep_alive()
            threading.Event().wait(0.01)
        assert emu.safety.mode.name == "ACTIVE" and not emu.safety.faults_seen
        threading.Event().wait(2.5)  # a control process that stopped requesting positions
        assert emu.safety.mode.name == "IDLE" and "heartbeat" in emu.safety.faults_seen
    finally:
        close()


def test_can_link_sets_limits_starts_and_reads(sil_pair):
    emu, link, clock, reports = sil_pair
    assert link.driver.armed
    state = emu.safety
    assert state.vl2 > 1.5 * 0x1000  # the juggling limit, not the 1.5 m/s default
    assert state.tl2 == SIL.can.torque_limit
    clock.t = 1.25
    t, q, _ = link.read()
    assert t == 1.25
    np.testing.assert_allclose(q, emu.arm.joint_state()[0], atol=2e-3)
    link.send(Command(t=1.25, tau=np.array([2.0, 0.0, 0.0, 0.0]), mode=Mode.TRACK, reason=""))
    link.read()  # the torque frame is handled before the next request's reply
    assert abs(emu.applied_torque()[0] - 2.0) < 0.05
    assert reports == []
    link.send_idle(2.0)
    assert not link.driver.armed
    wait_for(lambda: all(m == 0 for m in emu.puck_modes()) and emu.mode == 1, 2.0,
             "the pucks and the safety module to idle")  # SETs have no reply


def test_can_link_returns_the_last_state_on_a_timeout_and_reports(sil_pair):
    emu, link, clock, reports = sil_pair
    clock.t = 0.5
    first = link.read()
    assert first is not None
    emu.silence(3)  # puck 3 stops answering
    clock.t = 0.6
    again = link.read()
    assert again is first  # stale: the controller's stale-state check takes over
    assert link.errors == 1 and reports and reports[-1][1] is False
    assert "3" in reports[-1][0]
    emu.silence(3, False)
    clock.t = 0.7
    assert link.read()[0] == 0.7


@pytest.mark.parametrize("failure", ["missing reply", "bus error"])
def test_a_missing_reply_or_a_bus_error_leads_the_controller_to_a_safe_stop(sil_pair, failure):
    """The control process's loop body over CAN: the link hands the controller its last good
    state, whose age passes control.stale_after, and the controller stops safely."""
    from juggle.control import Controller, ControllerSettings

    emu, link, clock, reports = sil_pair
    controller = Controller(load_robot(None), ControllerSettings.from_config(SIL))
    period = 1.0 / SIL.control.rate_hz

    def tick(k: int):
        clock.t = 1.0 + k * period
        t_state, q, qd = link.read()
        link.send(controller.step(clock.t, q, qd, t_state, None))

    for k in range(5):
        tick(k)
    assert not controller.stopping
    if failure == "missing reply":
        emu.silence(2)
    else:
        link.bus.shutdown()  # the adapter is gone: every send and receive fails
    k = 5
    while not controller.stopping and k < 5 + 200:
        tick(k)
        k += 1
    assert controller.stopping and "stale" in controller.stats.last_stop
    assert (k - 5) * period <= SIL.control.stale_after + 2 * period
    assert reports and all(not fatal for _, fatal in reports)  # counted, not fatal


def _fatal(reports: list[tuple[str, bool]]) -> list[str]:
    return [m for m, fatal in reports if fatal]


def test_can_link_reports_a_safety_stop_as_fatal(sil_pair):
    emu, link, clock, reports = sil_pair
    assert link.read() is not None
    emu.shift_idle()  # the operator: the safety module idles, positions still come
    for k in range(200):  # the driver polls the safety module every 50 cycles
        clock.t = 0.01 * k
        assert link.read() is not None
        if _fatal(reports):
            break  # (a loaded machine may also report a missed cycle: not fatal)
    assert _fatal(reports) and "safety" in _fatal(reports)[-1].lower()
    assert not link.driver.armed
    link.send(Command(t=1.0, tau=np.ones(4), mode=Mode.TRACK, reason=""))  # ignored: disarmed


def test_can_link_names_the_latched_fault_of_a_safety_stop(sil_pair):
    emu, link, clock, reports = sil_pair
    assert link.read() is not None
    with emu._lock:  # the velocity check of the next advance, as the module would see it
        emu.safety.fault("velocity")
    for k in range(200):
        clock.t = 0.01 * k
        link.read()
        if _fatal(reports):
            break
    assert _fatal(reports) and _fatal(reports)[-1].endswith("; fault: velocity"), reports


def test_can_link_before_the_first_state_is_none_and_idles_without_shutdown(sil_pair):
    emu, link, _, _ = sil_pair
    emu.silence(1)
    assert link.read() is None  # FIRST_STATE_TIMEOUT of the control process applies
    link.send_idle(0.0)
    assert link.driver.armed  # not shut down before the first state


# --- live -------------------------------------------------------------------------------------
def _channel() -> str:
    return f"can.channel=juggle-sil-test-{os.getpid()}-{next(_names)}"


def test_a_sil_session_catches_and_throws_balls(tmp_path):
    """`juggle run config/sil.yaml --headless --duration`: the whole chain over NatNet and
    CAN juggles. The bar is behaviour, not a success rate: on a loaded 2-core machine the
    live planner withdraws many new catches as late."""
    live = run_live(tmp_path, _channel(), duration=25, config="config/sil.yaml")
    assert live.code == 0, live.stdout + live.stderr
    assert "stopped: --duration 25 s elapsed" in live.stdout
    run = load_run(live.run_dir)
    robot = run.summary["robot"]
    assert robot["catches"] >= 1  # balls caught in the funnel (ground truth) ...
    thrown = robot["successes"] + robot["failures"].get("throw_missed", 0)
    assert thrown >= 1  # ... and thrown back toward the partner
    assert run.summary["tracked"]["robot_catches"] >= 1  # as the tracker saw it over NatNet
    assert run.summary["control"]["commands_outside_limits"] == 0
    kinds = [n["kind"] for n in run.notes()]
    assert "fault" not in kinds and "safe_stop" in kinds  # ended by the requested safe stop
    frames = run.channels["frames"]
    assert len(frames) > 100 * 20  # the NatNet stream at mocap.rate_hz reached the tracker
    mocap = run.summary["mocap"]  # the mocap process's counters: a clean stream, all of it
    assert mocap["frames"] > 100 * 20 and mocap["bad_packets"] == 0 and mocap["resets"] == 0
    assert mocap["implausible_outside"] == 0 and mocap["unsolicited"] == 0


def test_sil_kill_9_of_control_leaves_the_emulator_heartbeat_to_idle_the_arm(tmp_path):
    proc = start_live(tmp_path, _channel(), duration=None, config="config/sil.yaml")
    wait_running(proc, tmp_path)
    os.kill(_pid(tmp_path, "control"), signal.SIGKILL)
    run = _faulted(wait_live(proc, tmp_path), "control", "died (killed by SIGKILL)")
    assert "robot_watchdog" in [n["kind"] for n in run.notes()]

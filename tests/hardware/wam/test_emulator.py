"""The emulated pucks and safety module, frame by frame (no driver; one test starts its
service thread)."""

import os
import time

import can
import numpy as np
import pytest

from juggle.hardware.wam import EmulatorConfig, RigidArm, WamEmulator, ids
from juggle.hardware.wam import protocol as pr
from juggle.hardware.wam.properties import MotorMode, Prop, PuckType, Stat, property_map
from juggle.hardware.wam.safety import Level, SafetyMode, decode_pen
from juggle.hardware.wam.transmission import Transmission
from juggle.model import wam4
from juggle.runtime import realtime

MOTOR = property_map(PuckType.MOTOR, 200)
SAFETY = property_map(PuckType.SAFETY, 200)
Q = np.array([0.4, -1.2, 0.7, 1.9])


@pytest.fixture
def bus(channel):
    b = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    yield b
    b.shutdown()


@pytest.fixture
def make_emu(bus):
    def make(arm=None, **cfg):
        return WamEmulator(bus, arm or RigidArm(q0=Q), EmulatorConfig(**cfg))
    return make


def ask(emu, frame):
    return [pr.Frame.from_message(m) for m in emu.handle(frame.to_message())]


def get(emu, node, prop):
    table = SAFETY if node == ids.SAFETY_MODULE else MOTOR
    (reply,) = ask(emu, pr.encode_get(node, table.number(prop)))
    return pr.decode_property_reply(reply, table.number(prop)).value


def put(emu, to, prop, value):
    table = SAFETY if to == ids.SAFETY_MODULE else MOTOR
    assert ask(emu, pr.encode_set(to, table.number(prop), value)) == []


def positions(emu):
    replies = ask(emu, pr.position_request(MOTOR.number(Prop.P)))
    return [pr.decode_position_reply(f) for f in replies]


def torques(emu, counts):
    assert ask(emu, pr.encode_packed_torques(counts, MOTOR.number(Prop.T))) == []


def test_pucks_in_reset_answer_the_common_properties_only(make_emu):
    emu = make_emu()
    assert [get(emu, n, Prop.STAT) for n in ids.WAM_PUCKS] == [Stat.RESET] * 4
    assert get(emu, 2, Prop.VERS) == 8  # the monitor firmware's version
    assert ask(emu, pr.encode_get(2, MOTOR.number(Prop.MODE))) == []  # no such property yet
    assert positions(emu) == []  # asleep pucks ignore the group
    assert get(emu, ids.SAFETY_MODULE, Prop.STAT) == Stat.READY
    assert get(emu, ids.SAFETY_MODULE, Prop.ROLE) == 2


def test_wake_up_switches_to_the_main_firmware(make_emu):
    emu = make_emu()
    put(emu, 3, Prop.STAT, Stat.READY)
    assert get(emu, 3, Prop.STAT) == Stat.READY and get(emu, 3, Prop.VERS) == 200
    assert get(emu, 3, Prop.MODE) == MotorMode.IDLE
    assert [r.node for r in positions(emu)] == [3]


def test_positions_of_a_zeroed_arm_are_the_transmissions_counts(make_emu):
    emu = make_emu(awake=True, zeroed=True)
    replies = positions(emu)
    assert [r.node for r in replies] == [1, 2, 3, 4]  # in arbitration (id) order
    assert [r.counts for r in replies] == Transmission.for_wam4().joint_to_counts(Q).tolist()
    (direct,) = ask(emu, pr.encode_get(2, MOTOR.number(Prop.P)))  # a single puck: same format
    assert pr.decode_position_reply(direct).counts == replies[1].counts


def test_unzeroed_counts_start_at_zero_and_set_p_moves_them(make_emu):
    emu = make_emu(awake=True)
    assert [r.counts for r in positions(emu)] == [0, 0, 0, 0]
    put(emu, 2, Prop.P, 12345)
    assert [r.counts for r in positions(emu)] == [0, 12345, 0, 0]
    assert get(emu, ids.SAFETY_MODULE, Prop.ZERO) == 0


def test_property_set_and_get(make_emu):
    emu = make_emu(awake=True)
    put(emu, 1, Prop.GRPC, 4)
    put(emu, 1, Prop.TEMP, 41)
    assert get(emu, 1, Prop.TEMP) == 41 and get(emu, 1, Prop.ID) == 1
    put(emu, 1, Prop.VERS, 1)  # read-only
    assert get(emu, 1, Prop.VERS) == 200
    assert ask(emu, pr.encode_get(1, 127)) == []  # unknown property: no answer
    assert get(emu, 1, Prop.CTS) == 4096 and get(emu, 1, Prop.IPNM) == 2700


def test_other_frames_are_ignored(make_emu):
    emu = make_emu(awake=True)
    assert ask(emu, pr.Frame(ids.bus_id(5, 1), bytes([5]))) == []  # not from the host
    assert ask(emu, pr.Frame(1, bytes([5, 0, 0]))) == [] and emu.malformed == 1
    assert emu.handle(can.Message(is_error_frame=True)) == []


def test_torques_apply_only_while_active_and_by_pidx(make_emu):
    emu = make_emu(awake=True, pidx=(2, 1, 4, 3))
    torques(emu, [100, 200, 300, 400])
    assert emu.puck_torques().tolist() == [200, 100, 400, 300]
    assert np.all(emu.applied_torque() == 0)  # idle
    assert emu.shift_activate() and emu.puck_modes() == (MotorMode.TORQUE,) * 4
    torques(emu, [100, 200, 300, 400])
    expected = wam4.J2MP.T @ (np.array([200, 100, 400, 300]) / 2700)
    np.testing.assert_allclose(emu.applied_torque(), expected)
    np.testing.assert_allclose(emu.arm.tau, expected)


def test_host_may_only_lower_the_safety_mode(make_emu):
    emu = make_emu(awake=True)
    put(emu, ids.SAFETY_MODULE, Prop.MODE, SafetyMode.ACTIVE)
    assert emu.mode is SafetyMode.IDLE
    assert emu.shift_activate()
    torques(emu, [500, 0, 0, 0])
    put(emu, ids.SAFETY_MODULE, Prop.MODE, SafetyMode.IDLE)
    assert emu.mode is SafetyMode.IDLE and emu.puck_modes() == (MotorMode.IDLE,) * 4
    assert np.all(emu.applied_torque() == 0) and np.all(emu.puck_torques() == 0)


def test_torque_warning_and_fault(make_emu):
    emu = make_emu(awake=True, torque_warning=1000, torque_fault=2000)
    assert emu.shift_activate()
    torques(emu, [0, 1500, 0, 0])
    assert emu.mode is SafetyMode.ACTIVE and emu.pendant().level("torque") is Level.WARNING
    torques(emu, [0, 0, -2500, 0])
    assert emu.mode is SafetyMode.IDLE and emu.pendant().faults == ("torque",)
    assert not emu.shift_activate()  # latched until Shift-idle
    emu.shift_idle()
    assert emu.pendant().all_safe and emu.shift_activate()


def test_torque_limits_are_properties(make_emu):
    emu = make_emu(awake=True)
    put(emu, ids.SAFETY_MODULE, Prop.TL2, 300)
    assert get(emu, ids.SAFETY_MODULE, Prop.TL2) == 300
    assert emu.shift_activate()
    torques(emu, [301, 0, 0, 0])
    assert emu.mode is SafetyMode.IDLE


def test_velocity_fault_ignored_by_ifault_and_off_at_zero(make_emu):
    arm = RigidArm(q0=Q)
    emu = make_emu(arm=arm, awake=True)
    put(emu, ids.SAFETY_MODULE, Prop.VL2, int(1.0 * 0x1000))
    put(emu, ids.SAFETY_MODULE, Prop.IFAULT, 2)
    assert emu.shift_activate()
    emu.set_joint_state(Q, np.array([0.0, 0.0, 0.0, 8.0]))  # forearm at ~3 m/s
    for _ in range(2):
        emu.advance(1e-4)
        assert emu.mode is SafetyMode.ACTIVE  # two ignored
        positions(emu)
    emu.advance(1e-4)
    assert emu.mode is SafetyMode.IDLE and "velocity" in emu.pendant().faults
    emu.shift_idle()
    put(emu, ids.SAFETY_MODULE, Prop.VL2, 0)  # 0: never
    assert emu.shift_activate()
    emu.advance(1e-4)
    assert emu.mode is SafetyMode.ACTIVE


def test_heartbeat_fault_when_positions_stop(make_emu):
    emu = make_emu(awake=True, heartbeat_timeout=0.1)
    assert emu.shift_activate()
    for _ in range(100):  # 0.2 s with positions every 2 ms
        assert positions(emu)
        emu.advance(0.002)
    assert emu.mode is SafetyMode.ACTIVE
    emu.advance(0.05)
    emu.advance(0.06)
    assert emu.mode is SafetyMode.IDLE and emu.pendant().faults == ("heartbeat",)
    pen = decode_pen(get(emu, ids.SAFETY_MODULE, Prop.PEN))
    assert pen.level("heartbeat") is Level.FAULT and pen.idle_light


def test_heartbeat_on_an_external_clock_ignores_the_arms_time(bus):
    """The sim process's emulator: the heartbeat runs on the run clock; a burst of simulated
    time (the world catching up after a stall) is no gap in the host's requests."""
    now = {"t": 50.0}
    emu = WamEmulator(bus, RigidArm(q0=Q), EmulatorConfig(awake=True, heartbeat_timeout=0.1),
                      clock=lambda: now["t"])
    assert emu.shift_activate()
    assert positions(emu)
    for _ in range(100):  # 0.2 s of the arm's time in one instant of the clock
        emu.advance(0.002)
    assert emu.mode is SafetyMode.ACTIVE
    now["t"] += 0.15  # the clock moves on without requests
    emu.advance(0.0)
    assert emu.mode is SafetyMode.IDLE and emu.pendant().faults == ("heartbeat",)


def test_serve_without_replies_still_counts_the_request(bus, channel):
    host = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    try:
        now = {"t": 0.0}
        emu = WamEmulator(bus, RigidArm(q0=Q), EmulatorConfig(awake=True), clock=lambda: now["t"])
        assert emu.shift_activate()
        now["t"] = 0.05
        host.send(pr.position_request(MOTOR.number(Prop.P)).to_message())
        assert emu.serve(1.0, reply=False)
        assert emu.frames == 1 and emu.safety.last_positions == 0.05
        assert host.recv(0.05) is None  # the stale positions were not sent
        host.send(pr.position_request(MOTOR.number(Prop.P)).to_message())
        assert emu.serve(1.0)
        assert host.recv(1.0) is not None
    finally:
        host.shutdown()


def test_estop_cuts_the_pucks_and_the_zero_flag(make_emu):
    emu = make_emu(awake=True, zeroed=True)
    assert emu.shift_activate()
    emu.press_estop()
    assert emu.mode is SafetyMode.ESTOP and positions(emu) == []
    assert get(emu, ids.SAFETY_MODULE, Prop.MODE) == SafetyMode.ESTOP
    assert get(emu, ids.SAFETY_MODULE, Prop.ZERO) == 0
    assert not emu.shift_activate()
    emu.reset_estop()
    assert emu.mode is SafetyMode.IDLE
    assert [get(emu, n, Prop.STAT) for n in ids.WAM_PUCKS] == [Stat.RESET] * 4


def test_pendant_lights_follow_the_mode(make_emu):
    emu = make_emu(awake=True)
    pen = decode_pen(get(emu, ids.SAFETY_MODULE, Prop.PEN))
    assert pen.idle_light and not pen.activate_light and pen.all_safe
    emu.shift_activate()
    pen = decode_pen(get(emu, ids.SAFETY_MODULE, Prop.PEN))
    assert pen.activate_light and not pen.idle_light


def test_serve_and_the_realtime_thread(make_emu, bus, channel):
    emu = make_emu(awake=True, zeroed=True)
    host = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    try:
        host.send(pr.position_request(48).to_message())
        assert emu.serve(1.0)
        got = [host.recv(1.0) for _ in range(4)]
        assert [m.arbitration_id for m in got] == [0x423, 0x443, 0x463, 0x483]
        assert not emu.serve(0.0)
        with emu.start(realtime_step=0.002):
            for _ in range(1000):  # the thread advances the arm by the wall clock
                if emu.t > 0:
                    break
                host.recv(0.005)
        assert emu.t > 0 and emu.error is None
    finally:
        host.shutdown()


# --- hostile input: SETs a puck cannot hold, failures inside --------------------------------

def test_a_zero_ipnm_is_refused_and_the_torques_stay_scaled(make_emu):
    """SET IPNM=0 from the host killed the emulator thread (ZeroDivisionError) on 592ef20."""
    emu = make_emu(awake=True)
    assert emu.shift_activate()
    put(emu, 1, Prop.IPNM, 0)
    put(emu, 2, Prop.IPNM, -5)
    assert get(emu, 1, Prop.IPNM) == 2700 and get(emu, 2, Prop.IPNM) == 2700
    torques(emu, [270, 0, 0, 0])
    np.testing.assert_allclose(emu.applied_torque(), wam4.J2MP.T @ np.array([0.1, 0, 0, 0]))
    assert emu.refused_sets()[1] == 1 and emu.refused_sets()[2] == 1
    assert emu.error is None


def test_a_pidx_outside_the_torque_frame_is_refused(make_emu):
    """SET PIDX=9, then packed torques: IndexError on 592ef20, with the last torques applied."""
    emu = make_emu(awake=True)
    assert emu.shift_activate()
    put(emu, 1, Prop.PIDX, 9)
    put(emu, 1, Prop.PIDX, 0)
    torques(emu, [100, 200, 300, 400])
    assert emu.puck_torques().tolist() == [100, 200, 300, 400]  # PIDX still 1
    assert emu.refused_sets()[1] == 2 and emu.error is None


@pytest.mark.parametrize("prop, value", [(Prop.MODE, 77), (Prop.MODE, -1), (Prop.STAT, 5),
                                         (Prop.GRPA, 40), (Prop.CTS, 0)])
def test_values_a_puck_cannot_hold_are_ignored_and_counted(make_emu, prop, value):
    emu = make_emu(awake=True)
    before = get(emu, 3, prop)
    put(emu, 3, prop, value)
    assert get(emu, 3, prop) == before
    assert emu.refused_sets() == {1: 0, 2: 0, 3: 1, 4: 0, ids.SAFETY_MODULE: 0}


def test_the_safety_module_refuses_negative_limits(make_emu):
    emu = make_emu(awake=True)
    put(emu, ids.SAFETY_MODULE, Prop.VL2, -5)
    put(emu, ids.SAFETY_MODULE, Prop.ZERO, 7)
    assert get(emu, ids.SAFETY_MODULE, Prop.VL2) == int(1.5 * 0x1000)
    assert emu.refused_sets()[ids.SAFETY_MODULE] == 2
    put(emu, ids.SAFETY_MODULE, Prop.VL2, 0)  # zero: the check off, as libbarrett allows
    assert get(emu, ids.SAFETY_MODULE, Prop.VL2) == 0


class _InjectedError(RuntimeError):
    pass


def test_a_failure_inside_handling_idles_the_arm_and_is_reported(make_emu, monkeypatch):
    emu = make_emu(awake=True)
    assert emu.shift_activate()
    torques(emu, [500, 500, 500, 500])
    assert np.any(emu.arm.tau != 0)

    def broken(frame):
        raise _InjectedError("a bug")

    monkeypatch.setattr(emu.pucks[2], "take_torque", broken)
    assert ask(emu, pr.encode_packed_torques([900] * 4, MOTOR.number(Prop.T))) == []
    assert isinstance(emu.error, _InjectedError) and emu.internal_errors == 1
    assert emu.mode is SafetyMode.IDLE and "other" in emu.safety.faults_seen
    assert np.all(emu.arm.tau == 0) and np.all(emu.applied_torque() == 0)
    assert emu.puck_modes() == (MotorMode.IDLE,) * 4
    assert "WAM emulator failed, arm idled" in emu.failure() and "a bug" in emu.failure()
    assert get(emu, 1, Prop.ID) == 1  # it still answers, idle
    assert not emu.shift_activate()  # the fault is latched until the operator's Shift-idle


def test_a_broken_arm_backend_fails_safe_in_advance(make_emu):
    class BrokenArm(RigidArm):
        def step(self, dt):
            raise _InjectedError("the backend")

    emu = make_emu(arm=BrokenArm(q0=Q), awake=True)
    assert emu.shift_activate()
    torques(emu, [500, 0, 0, 0])
    emu.advance(0.002)
    assert isinstance(emu.error, _InjectedError) and emu.mode is SafetyMode.IDLE
    assert np.all(emu.arm.tau == 0)
    assert emu.failure() is not None


def test_the_service_thread_idles_the_arm_when_its_bus_dies(make_emu, bus):
    emu = make_emu(awake=True)
    assert emu.shift_activate()
    torques(emu, [500, 0, 0, 0])
    emu.start()
    bus.shutdown()  # recv raises in the thread
    for _ in range(500):
        if emu.error is not None:
            break
        emu._stop.wait(0.01)
    emu.stop()
    assert emu.error is not None and np.all(emu.arm.tau == 0)
    assert emu.mode is SafetyMode.IDLE


def _thread_policy(emu):
    return os.sched_getscheduler(emu._thread.native_id)


def test_the_service_thread_takes_the_priority_it_is_given_where_permitted(make_emu):
    emu = make_emu().start(priority=1)
    try:
        wait = time.monotonic() + 10.0
        while time.monotonic() < wait and _thread_policy(emu) != os.SCHED_FIFO:
            time.sleep(0.01)
        if realtime.grant(1).fifo_max >= 1:
            assert _thread_policy(emu) == os.SCHED_FIFO
            assert os.sched_getparam(emu._thread.native_id).sched_priority == 1
        else:  # without the privilege it serves as it is
            assert _thread_policy(emu) == os.SCHED_OTHER
        assert os.sched_getscheduler(0) != os.SCHED_FIFO  # the thread only, not this one
    finally:
        emu.stop()
    other = make_emu().start()  # none asked: the normal scheduler
    try:
        assert _thread_policy(other) == os.SCHED_OTHER
    finally:
        other.stop()

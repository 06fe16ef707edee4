"""The driver against the emulated WAM on python-can's virtual bus (emulator in a thread).

No timing assertions: the emulated arm only moves when a test advances it, and the driver's
clock is the test's."""

import dataclasses

import numpy as np
import pytest

from juggle.hardware.wam import (
    CanBusError,
    FirmwareError,
    NotActiveError,
    NotArmedError,
    NotZeroedError,
    PuckNotFoundError,
    ReplyTimeoutError,
    SafetyMode,
    SafetyStopError,
    WamError,
    ids,
    open_bus,
)
from juggle.hardware.wam.driver import TORQUE_FAULT_MARGIN
from juggle.hardware.wam.properties import MotorMode, Prop, Stat
from juggle.hardware.wam.safety import Level
from juggle.model import wam4

from .conftest import FAST

SHORT_POSITIONS = dataclasses.replace(FAST, position_timeout=0.05)  # where a timeout is expected
SHORT_REPLIES = dataclasses.replace(FAST, reply_timeout=0.05)


def test_connect_enumerates_and_wakes_the_pucks(make_rig):
    rig = make_rig()  # pucks in reset, as after power-up
    found = rig.drv.connect()
    assert sorted(found) == [1, 2, 3, 4, 10]
    assert all(found[n].stat == Stat.READY and found[n].vers == 200 for n in found)  # not 8
    assert [p.stat for p in rig.emu.pucks] == [Stat.READY] * 4
    assert rig.drv.safety_mode() is SafetyMode.IDLE  # a round trip: the SETs were consumed
    assert rig.emu.puck_modes() == (MotorMode.IDLE,) * 4
    assert rig.emu.safety.ifault == 5  # libbarrett: ignore the startup's velocity faults
    assert rig.drv.transmission.cts.tolist() == [4096] * 4


def test_enumeration_names_the_missing_puck(make_rig):
    rig = make_rig()
    rig.emu.silence(3)
    with pytest.raises(PuckNotFoundError, match=r"\[3\].*found: \[1, 2, 4, 10\]"):
        rig.drv.connect()


def test_property_numbers_follow_each_pucks_firmware(make_rig):
    rig = make_rig(zeroed=True, motor_vers=(200, 64, 62, 120), safety_vers=61,
                   cts=(4096, 8192, 4096, 2048), ipnm=(2700, 2500, 2600, 3000))
    found = rig.drv.connect()
    assert [found[n].vers for n in (1, 2, 3, 4, 10)] == [200, 64, 62, 120, 61]
    assert rig.drv.setup.number(2, "CTS") == 66 and rig.drv.setup.number(3, "CTS") == 65
    assert rig.drv.transmission.cts.tolist() == [4096, 8192, 4096, 2048]
    assert rig.drv.transmission.ipnm.tolist() == [2700, 2500, 2600, 3000]
    q = np.array([0.2, -1.0, 0.4, 1.5])
    rig.emu.set_joint_state(q)
    assert np.all(np.abs(rig.drv.read_state().q - q) <= rig.drv.transmission.position_quantum())


def test_unsupported_firmware_is_refused_naming_the_puck(make_rig):
    rig = make_rig(motor_vers=(200, 200, 40, 200))
    with pytest.raises(FirmwareError, match=r"puck 3.*VERS 40"):
        rig.drv.connect()


def test_positions_read_back_within_the_22_bit_quantisation(rig, rng):
    quantum = rig.drv.transmission.position_quantum()
    for _ in range(20):
        q = rng.uniform(wam4.Q_MIN, wam4.Q_MAX)
        rig.emu.set_joint_state(q)
        state = rig.drv.read_state()
        assert np.all(np.abs(state.q - q) <= quantum + 1e-12)
        np.testing.assert_array_equal(state.counts, rig.drv.transmission.joint_to_counts(q))


def test_velocity_unfiltered_is_the_finite_difference_of_positions(make_rig):
    rig = make_rig(dataclasses.replace(FAST, velocity_cutoff=0.0))
    rig.drv.connect()
    q0, qd = np.array(wam4.HOME_Q), np.array([0.5, -1.0, 2.0, -3.0])
    rig.emu.set_joint_state(q0)
    assert np.all(rig.drv.read_state().qd == 0)  # the first read has no previous one
    rig.clock.t += 0.002
    rig.emu.set_joint_state(q0 + 0.002 * qd)
    state = rig.drv.read_state()
    bound = 2 * rig.drv.transmission.position_quantum() / 0.002
    assert np.all(np.abs(state.qd - qd) <= bound) and state.t == rig.clock.t


def _ramp(rig, q0, qd, steps, dt=0.002, glitch_at=-1):
    """Read ``steps`` states of the ramp ``q0 + qd t``; at ``glitch_at`` the clock runs a
    period late (a late read: the positions are a period older than the clock says)."""
    out = []
    for k in range(1, steps + 1):
        rig.clock.t += dt
        late = dt if k == glitch_at else 0.0
        rig.emu.set_joint_state(q0 + qd * (k * dt - late))
        out.append(rig.drv.read_state().qd)
    return np.array(out)


def _ramped_rig(make_rig, q0, qd, cutoff=None):
    """A connected rig whose driver has read 30 states of the ramp and its speeds."""
    cfg = FAST if cutoff is None else dataclasses.replace(FAST, velocity_cutoff=cutoff)
    rig = make_rig(cfg)
    rig.drv.connect()
    rig.emu.set_joint_state(q0)
    rig.drv.read_state()
    return rig, _ramp(rig, q0, qd, 30)


def test_velocity_filter_converges_on_a_ramp_and_damps_a_late_read(make_rig):
    q0, qd = np.array(wam4.HOME_Q), np.array([0.5, -1.0, 2.0, -3.0])
    rig, v = _ramped_rig(make_rig, q0, qd)  # libbarrett's 180 rad/s low-pass
    w, dt = rig.drv.cfg.velocity_cutoff, 0.002
    quantum = 2 * rig.drv.transmission.position_quantum() / dt
    # a first-order lag from rest: qd (1 - exp(-w t)) at t = k dt
    expected = qd * (1 - np.exp(-w * dt * np.arange(1, 31)))[:, None]
    assert np.all(np.abs(v - expected) <= quantum + 1e-9)
    assert np.all(np.abs(v[-1] - qd) <= 0.01 * np.abs(qd) + quantum)

    raw, _ = _ramped_rig(make_rig, q0, qd, cutoff=0.0)
    spikes = [np.abs(_ramp(r, q0 + 30 * dt * qd, qd, 5, glitch_at=2) - qd).max()
              for r in (rig, raw)]
    assert spikes[1] >= 0.9 * np.abs(qd).max()  # a late read zeroes, then doubles, a step
    assert spikes[0] < 0.4 * spikes[1]


def test_driver_config_rejects_a_negative_velocity_cutoff():
    from juggle.hardware.wam import DriverConfig

    with pytest.raises(ValueError, match="velocity_cutoff"):
        DriverConfig(velocity_cutoff=-1.0)


def test_start_refuses_while_the_safety_module_is_idle(rig):
    with pytest.raises(NotActiveError, match=r"IDLE.*Shift-activate"):
        rig.drv.start()
    assert not rig.drv.armed
    with pytest.raises(NotArmedError):
        rig.drv.send_torques(np.zeros(4))


def test_start_refuses_an_unzeroed_arm_until_zeroed(make_rig):
    rig = make_rig()
    rig.drv.connect()
    assert rig.emu.shift_activate()
    with pytest.raises(NotZeroedError):
        rig.drv.start()
    rig.emu.shift_idle()
    rig.drv.zero(np.array(wam4.HOME_Q))  # the arm is at home (RigidArm's default)
    assert rig.emu.safety.zeroed
    np.testing.assert_allclose(rig.drv.read_state().q, wam4.HOME_Q,
                               atol=rig.drv.transmission.position_quantum().max())
    rig.activate_and_start()
    assert rig.drv.armed


def test_torques_reach_the_arm_within_the_14_bit_quantisation(rig, rng):
    rig.activate_and_start()
    tr = rig.drv.transmission
    for _ in range(20):
        tau = rng.uniform(-0.9, 0.9) * tr.torque_saturation() / 2 * rng.choice([-1, 1], 4)
        sent = rig.drv.send_torques(tau)
        rig.drv.read_state()  # the emulator answers in order: the torque frame was consumed
        applied = rig.emu.applied_torque()
        np.testing.assert_allclose(applied, sent, atol=1e-12)
        assert np.all(np.abs(applied - tau) <= tr.torque_quantum() + 1e-9)


def test_torques_saturate_per_motor(rig):
    rig.drv.set_torque_limit(8191)  # the emulator's default fault is at 8000 counts
    rig.activate_and_start()
    sent = rig.drv.send_torques(np.array([1000.0, 0.0, 0.0, 0.0]))
    rig.drv.read_state()
    # the pucks' 8191 counts are 127.4 N m at J1; the command stops 2 % below the fault
    assert sent[0] == pytest.approx(127.4 * (1 - TORQUE_FAULT_MARGIN), abs=0.1)
    np.testing.assert_allclose(rig.emu.applied_torque(), sent)


def test_a_command_beyond_the_torque_fault_saturates_below_it(rig):
    """The joint torque limits allow 150 N m at J1 (9600 counts at its motor) and the
    differential's motors carry J2 and J3 together: the driver holds every motor below the
    safety module's torque fault instead of letting it trip, and counts it."""
    rig.drv.set_torque_limit(8000)  # the emulator's fault
    rig.activate_and_start()
    tr = rig.drv.transmission
    for tau in (np.array([150.0, 0.0, 0.0, 0.0]), np.array([0.0, 125.0, 40.0, 0.0]),
                np.array([0.0, 0.0, 0.0, 60.0])):
        rig.drv.send_torques(tau)
        rig.drv.read_state()
        assert np.abs(tr.joint_torque_to_counts(rig.emu.applied_torque())).max() <= 7840
    assert rig.drv.stats.torque_clipped == 3
    assert rig.drv.safety_mode() == SafetyMode.ACTIVE
    small = rig.drv.send_torques(np.array([10.0, -5.0, 3.0, 1.0]))
    np.testing.assert_allclose(small, [10.0, -5.0, 3.0, 1.0],
                               atol=float(tr.torque_quantum().max()))
    assert rig.drv.stats.torque_clipped == 3


@pytest.mark.parametrize("joint", range(4))
def test_a_positive_torque_turns_its_joint_positive(rig, joint):
    rig.activate_and_start()
    before = rig.drv.read_state().q
    tau = np.zeros(4)
    tau[joint] = 5.0
    _, sent = rig.drv.cycle(lambda s: tau)
    assert sent[joint] == pytest.approx(5.0, abs=rig.drv.transmission.torque_quantum()[joint])
    rig.drv.read_state()
    rig.emu.advance(0.05)
    moved = rig.drv.read_state().q - before
    assert moved[joint] > 1e-3
    assert np.all(np.abs(np.delete(moved, joint)) < 1e-4)


def test_heartbeat_fault_when_the_driver_stops_its_cycle(make_rig):
    rig = make_rig(zeroed=True, heartbeat_timeout=0.1)
    rig.drv.connect()
    rig.activate_and_start()
    for _ in range(100):  # 0.2 s of 500 Hz cycles: no fault
        rig.drv.cycle(lambda s: np.zeros(4))
        rig.emu.advance(0.002)
    assert rig.emu.mode is SafetyMode.ACTIVE
    rig.emu.advance(0.15)  # the driver stops cycling
    state = rig.drv.safety_state()
    assert state.mode is SafetyMode.IDLE and state.pendant.level("heartbeat") is Level.FAULT
    with pytest.raises(SafetyStopError, match="IDLE"):  # the cycle's safety poll sees it
        for _ in range(2 * FAST.safety_poll_every + 2):
            rig.drv.read_state()
    assert not rig.drv.armed and rig.drv.safety_mode_seen is SafetyMode.IDLE
    with pytest.raises(NotArmedError):
        rig.drv.send_torques(np.zeros(4))
    rig.drv.read_state()  # positions are still readable (for the caller's stop)


def test_torque_fault_from_the_configured_limit(rig):
    rig.drv.set_torque_limit(1000)
    assert rig.drv.safety_state().torque_fault == 1000
    # the driver holds its commands below the fault it set (980 counts here); a lower fault
    # set behind its back (another program, the pendant) still trips the safety module
    rig.drv.set_property(ids.SAFETY_MODULE, Prop.TL2, 500, verify=True)
    rig.activate_and_start()
    rig.drv.send_torques(np.array([0.0, 0.0, 0.0, 10.0]))  # 1500 counts at motor 4: 980
    with pytest.raises(SafetyStopError):
        for _ in range(2 * FAST.safety_poll_every + 2):
            rig.drv.read_state()
    assert rig.drv.safety_state().pendant.faults == ("torque",)


def test_velocity_limits_are_set_and_read_in_m_per_s(rig):
    rig.drv.set_velocity_limit(8.0)  # 32768 units: more than 16 bits
    state = rig.drv.safety_state()
    assert state.velocity_fault == 8.0 and state.velocity_warning == pytest.approx(7.2, abs=1e-3)


def test_a_silent_puck_raises_a_named_timeout_and_the_driver_recovers(make_rig):
    rig = make_rig(zeroed=True, driver=SHORT_POSITIONS)
    rig.drv.connect()
    rig.emu.silence(3)
    with pytest.raises(ReplyTimeoutError, match=r"puck 3 did not answer the position request "
                                                r"within 50\.0 ms") as err:
        rig.drv.read_state()
    assert err.value.nodes == (3,) and rig.drv.stats.missed == 1
    rig.emu.silence(3, False)
    rig.drv.read_state()  # late replies are dropped, the next cycle is whole


def test_a_property_timeout_names_the_puck_the_property_and_the_wait(make_rig):
    rig = make_rig(zeroed=True, driver=SHORT_REPLIES)
    rig.drv.connect()
    rig.emu.silence(10)
    with pytest.raises(ReplyTimeoutError, match=r"puck 10 did not answer GET MODE of puck 10 "
                                                r"\(property 8\) within 50\.0 ms"):
        rig.drv.safety_mode()


def test_an_error_frame_is_a_bus_error(rig):
    rig.emu.send_error_frame()
    with pytest.raises(CanBusError, match="bus error"):
        rig.drv.read_state()
    rig.drv.read_state()


def test_a_closed_bus_is_a_bus_error(rig):
    rig.drv_bus.shutdown()
    with pytest.raises(CanBusError):
        rig.drv.read_state()


def test_estop_silences_the_pucks_and_needs_a_new_setup(make_rig):
    rig = make_rig(zeroed=True, driver=SHORT_POSITIONS)
    rig.drv.connect()
    rig.activate_and_start()
    rig.emu.press_estop()
    with pytest.raises(ReplyTimeoutError, match="pucks 1, 2, 3, 4"):
        rig.drv.read_state()
    assert rig.drv.safety_mode() is SafetyMode.ESTOP
    rig.emu.reset_estop()
    rig.drv.connect()  # the pucks came back in reset: wake them again
    rig.emu.shift_activate()
    with pytest.raises(NotZeroedError):
        rig.drv.start()


def test_shutdown_zeroes_the_torques_and_idles(rig):
    rig.activate_and_start()
    rig.drv.send_torques(np.array([5.0, 5.0, 5.0, 5.0]))
    rig.drv.shutdown()
    rig.drv.read_state()
    assert not rig.drv.armed and rig.emu.mode is SafetyMode.IDLE
    assert np.all(rig.emu.applied_torque() == 0) and np.all(rig.emu.puck_torques() == 0)
    assert rig.emu.puck_modes() == (MotorMode.IDLE,) * 4


def test_zero_is_refused_while_armed(rig):
    rig.activate_and_start()
    with pytest.raises(WamError, match="armed"):
        rig.drv.zero(np.zeros(4))


def test_non_finite_torques_are_refused(rig):
    rig.activate_and_start()
    with pytest.raises(WamError, match="finite"):
        rig.drv.send_torques(np.array([0.0, np.nan, 0.0, 0.0]))


def test_open_bus_from_settings(channel):
    bus = open_bus({"interface": "virtual", "channel": channel})
    bus.shutdown()
    with pytest.raises(CanBusError, match="interface"):
        open_bus({"channel": "can0"})
    with pytest.raises(CanBusError, match="cannot open"):
        open_bus({"interface": "no-such-interface", "channel": "x"})


# --- hostile traffic: frames nobody asked for ---------------------------------------------

def _intruder(rig):
    import can
    return can.Bus(interface="virtual", channel=rig.channel, receive_own_messages=False)


def test_a_malformed_unsolicited_frame_from_the_safety_module_is_counted_not_raised(make_rig):
    """On 592ef20 one unparsable property reply from the safety module's id raised
    CanProtocolError out of read_state and stopped the cycle."""
    from juggle.hardware.wam import protocol as pr

    rig = make_rig(zeroed=True)
    rig.drv.connect()
    rig.activate_and_start()
    bad = pr.Frame(ids.bus_id(ids.SAFETY_MODULE, ids.PROPERTY_REPLY), bytes([0x88]))
    intruder = _intruder(rig)
    try:
        for _ in range(3):
            intruder.send(bad.to_message())
        for _ in range(10):  # safety polls every 5 cycles: their replies still count
            state = rig.drv.read_state()
            rig.drv.send_torques(np.zeros(4))
    finally:
        intruder.shutdown()
    assert np.all(np.isfinite(state.q))
    st = rig.drv.stats
    assert st.unsolicited[("malformed", ids.SAFETY_MODULE)] == 3 and st.malformed == 3
    assert rig.drv.safety_mode_seen is SafetyMode.ACTIVE and rig.drv.armed


def test_unsolicited_frames_from_any_node_are_counted_by_node(make_rig):
    import can

    from juggle.hardware.wam import protocol as pr

    rig = make_rig(zeroed=True)
    rig.drv.connect()
    intruder = _intruder(rig)
    try:
        intruder.send(pr.encode_property_reply(7, 5, 123).to_message())  # a puck not on a WAM4
        intruder.send(pr.Frame(ids.bus_id(20, 3), bytes(8)).to_message())  # anything at all
        intruder.send(pr.Frame(ids.bus_id(2, ids.MOTOR_POSITION), bytes([1])).to_message())
        intruder.send(can.Message(arbitration_id=0x1ABCDEF, is_extended_id=True, data=b"x"))
        intruder.send(can.Message(arbitration_id=0x423, is_remote_frame=True))
        rig.drv.read_state()  # the drain before the request takes them
    finally:
        intruder.shutdown()
    u = rig.drv.stats.unsolicited
    assert u[("stray", 7)] == 1 and u[("stray", 20)] == 1 and u[("stray", 2)] == 1
    assert rig.drv.link.ignored == {"extended": 1, "remote": 1}


def test_a_malformed_reply_to_the_awaited_request_stays_a_fault(make_rig):
    from juggle.hardware.wam import CanProtocolError
    from juggle.hardware.wam import protocol as pr

    rig = make_rig(zeroed=True)
    rig.drv.connect()
    intruder = _intruder(rig)
    try:  # queued before the GET: the first frame from the safety module to the reply group
        intruder.send(pr.Frame(ids.bus_id(ids.SAFETY_MODULE, ids.PROPERTY_REPLY),
                               bytes([0x88, 0x00, 0x01])).to_message())
        with pytest.raises(CanProtocolError, match="dlc 4 or 6"):
            rig.drv.safety_mode()
    finally:
        intruder.shutdown()
    assert rig.drv.safety_mode() is SafetyMode.IDLE  # and the driver goes on

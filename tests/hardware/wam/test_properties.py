"""Property numbers by puck type and firmware version, and the safety module's values."""

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from juggle.hardware.wam.errors import CanProtocolError, FirmwareError
from juggle.hardware.wam.properties import (
    MONITOR,
    Prop,
    PuckType,
    Stat,
    property_map,
    puck_type,
)
from juggle.hardware.wam.safety import (
    Button,
    Level,
    PendantState,
    decode_pen,
    encode_pen,
    units_to_velocity,
    velocity_to_units,
)

# shared/reference/wam-can.md: motor VERS >= 175, safety VERS >= 61.
REFERENCE_COMMON = {"VERS": 0, "ROLE": 1, "SN": 2, "ID": 3, "ERROR": 4, "STAT": 5, "ADDR": 6,
                    "VALUE": 7, "MODE": 8, "TEMP": 9, "GRPA": 26, "GRPB": 27, "GRPC": 28}
REFERENCE_MOTOR = {"T": 42, "P": 48, "CTS": 68, "PIDX": 70, "IPNM": 86}
REFERENCE_SAFETY = {"ZERO": 42, "PEN": 43, "SAFE": 44, "VL1": 45, "VL2": 46, "TL1": 47,
                    "TL2": 48, "IFAULT": 55}


@pytest.mark.parametrize("vers", [175, 200, 65, 120])
def test_motor_numbers_of_the_reference(vers):
    table = property_map(PuckType.MOTOR, vers)
    for name, n in {**REFERENCE_COMMON, **REFERENCE_MOTOR}.items():
        assert table.number(name) == n


def test_safety_numbers_of_the_reference():
    table = property_map(PuckType.SAFETY, 61)
    for name, n in {**REFERENCE_COMMON, **REFERENCE_SAFETY}.items():
        assert table.number(name) == n
    with pytest.raises(FirmwareError, match="no property T"):
        table.number(Prop.T)


@pytest.mark.parametrize("vers, cts, pidx, ipnm", [(64, 66, 68, 83), (63, 65, 67, 83),
                                                   (61, 65, 67, 83)])
def test_older_motor_firmware_moves_cts_pidx_ipnm(vers, cts, pidx, ipnm):
    # libbarrett property_list.cpp, PL_Motor[8..10]
    table = property_map(PuckType.MOTOR, vers)
    assert (table.number("CTS"), table.number("PIDX"), table.number("IPNM")) == (cts, pidx, ipnm)
    assert (table.number("T"), table.number("P"), table.number("MODE")) == (42, 48, 8)


def test_firmware_before_61_is_refused_naming_the_puck():
    with pytest.raises(FirmwareError, match=r"puck 3 .*VERS 60"):
        property_map(PuckType.MOTOR, 60, node=3)


def test_monitor_firmware_answers_only_the_common_properties():
    assert property_map(PuckType.MONITOR, 8).numbers == MONITOR.numbers
    assert set(MONITOR.numbers) == {Prop(n) for n in list(REFERENCE_COMMON)[:8]}
    with pytest.raises(FirmwareError):
        MONITOR.number(Prop.MODE)


def test_type_from_role_and_stat():
    assert puck_type(0, Stat.READY) is PuckType.MOTOR
    assert puck_type(0x100, Stat.READY) is PuckType.MOTOR  # ROLE option bits above 0x1F
    assert puck_type(2, Stat.READY) is PuckType.SAFETY
    assert puck_type(2, Stat.RESET) is PuckType.MONITOR
    assert puck_type(31, Stat.READY) is PuckType.UNKNOWN


def test_reverse_lookup():
    table = property_map(PuckType.MOTOR, 200)
    assert table.name(48) is Prop.P and table.name(127) is None


levels = st.sampled_from(list(Level))


@settings(max_examples=200, deadline=None)
@given(st.sampled_from(list(Button)), st.booleans(), st.booleans(), st.integers(0, 255),
       st.tuples(levels, levels, levels, levels, levels))
def test_pen_round_trip(button, idle, active, display, lv):
    state = PendantState(button, idle, active, display, lv)
    value = encode_pen(state)
    assert 0 <= value < (1 << 28)
    assert decode_pen(value) == state


def test_pen_bits_of_libbarrett():
    all_safe_no_button = (1 << 27) | (1 << 26) | sum(1 << (3 * i) for i in range(5))
    state = decode_pen(all_safe_no_button)
    assert state.button is Button.NONE and state.all_safe and state.faults == ()
    hb_fault = all_safe_no_button & ~(0x7 << 9) | (0x4 << 9) | (1 << 24)
    state = decode_pen(hb_fault)
    assert state.level("heartbeat") is Level.FAULT and state.faults == ("heartbeat",)
    assert state.idle_light and not state.activate_light
    assert decode_pen((0x79 << 16) | 0x1249).display_char == "E"
    with pytest.raises(CanProtocolError, match="velocity"):
        decode_pen(0)  # no bit set in a field
    with pytest.raises(CanProtocolError, match="torque"):
        decode_pen(0x1 | (0x3 << 3))


def test_velocity_limit_units():
    assert velocity_to_units(1.5) == 6144  # m/s * 0x1000
    assert units_to_velocity(6144) == 1.5
    with pytest.raises(ValueError):
        velocity_to_units(-1.0)

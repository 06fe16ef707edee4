"""Encode/decode round trips of every frame type, and the decoders' rejections."""

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from juggle.hardware.wam import ids
from juggle.hardware.wam import protocol as pr
from juggle.hardware.wam.errors import CanProtocolError

nodes = st.integers(0, 31)
props = st.integers(0, 127)
int32 = st.integers(-(1 << 31), (1 << 31) - 1)
counts22 = st.integers(-(1 << 21), (1 << 21) - 1)
torque14 = st.integers(-8191, 8191)
groups = st.integers(0, 31).map(lambda g: ids.GROUP_BIT | g)
EXAMPLES = settings(max_examples=200, deadline=None)


@EXAMPLES
@given(nodes, st.one_of(nodes, groups))
def test_bus_id_round_trip(sender, to):
    can_id = ids.bus_id(sender, to)
    assert 0 <= can_id <= 0x7FF
    assert ids.split_bus_id(can_id) == (sender, to)
    assert ids.is_group(to) == (to >= 0x400)


def test_bus_ids_of_the_reference():
    assert ids.bus_id(ids.HOST, 3) == 3  # host -> puck 3
    assert ids.bus_id(3, ids.PROPERTY_REPLY) == (3 << 5) | 0x406
    assert ids.bus_id(1, ids.MOTOR_POSITION) == 0x423
    assert ids.SAFETY_BROADCAST_ID == 1344  # libbarrett bus_manager.cpp drops it
    with pytest.raises(ValueError):
        ids.bus_id(32, 1)
    with pytest.raises(ValueError):
        ids.bus_id(0, 0x20)


@EXAMPLES
@given(st.one_of(nodes, groups), props)
def test_get_request_round_trip(to, prop):
    frame = pr.encode_get(to, prop)
    assert frame.data == bytes([prop]) and frame.sender == ids.HOST
    assert pr.decode_request(pr.Frame.from_message(frame.to_message())) == pr.GetRequest(to, prop)


@EXAMPLES
@given(st.one_of(nodes, groups), props, int32)
def test_set_request_round_trip(to, prop, value):
    frame = pr.encode_set(to, prop, value)
    assert len(frame.data) == 6 and frame.data[0] == prop | 0x80 and frame.data[1] == 0
    assert pr.decode_request(frame) == pr.SetRequest(to, prop, value)


@EXAMPLES
@given(st.integers(1, 31), props, int32, st.sampled_from([None, True, False]))
def test_property_reply_round_trip(node, prop, value, wide):
    fits16 = -(1 << 15) <= value < (1 << 15)
    if wide is False and not fits16:
        with pytest.raises(ValueError):
            pr.encode_property_reply(node, prop, value, wide)
        return
    frame = pr.encode_property_reply(node, prop, value, wide)
    assert len(frame.data) == (4 if (wide is False or (wide is None and fits16)) else 6)
    assert frame.can_id == (node << 5) | 0x406
    assert pr.decode_property_reply(frame, prop) == pr.PropertyReply(node, prop, value)
    assert pr.decode_reply(frame) == pr.PropertyReply(node, prop, value)


def test_property_reply_is_sign_extended_from_its_last_byte():
    frame = pr.Frame(ids.bus_id(2, ids.PROPERTY_REPLY), bytes([0x85, 0, 0xFF, 0xFF]))
    assert pr.decode_property_reply(frame).value == -1
    frame = pr.Frame(ids.bus_id(2, ids.PROPERTY_REPLY), bytes([0x85, 0, 0xFF, 0x7F]))
    assert pr.decode_property_reply(frame).value == 0x7FFF


@pytest.mark.parametrize("data, rule", [
    (bytes([0x85, 0, 1]), "dlc 4 or 6"),
    (bytes([0x85, 0, 1, 0, 0]), "dlc 4 or 6"),
    (bytes([0x05, 0, 1, 0]), "SET bit"),
    (bytes([0x85, 1, 1, 0]), "second byte"),
    (bytes([0x86, 0, 1, 0]), "expected property 5"),
])
def test_property_reply_rejections(data, rule):
    with pytest.raises(CanProtocolError, match=rule):
        pr.decode_property_reply(pr.Frame(ids.bus_id(3, ids.PROPERTY_REPLY), data), 5)


def test_property_reply_to_another_group_is_rejected():
    with pytest.raises(CanProtocolError, match="group 6"):
        pr.decode_property_reply(pr.Frame(ids.bus_id(3, ids.MOTOR_POSITION), bytes(4)))


def test_position_request_is_a_get_of_p_to_the_wam_group():
    frame = pr.position_request(48)
    assert frame.can_id == 0x404 and frame.data == bytes([48])


@EXAMPLES
@given(st.integers(1, 31), counts22, st.one_of(st.none(), counts22))
def test_position_reply_round_trip(node, counts, secondary):
    frame = pr.encode_position_reply(node, counts, secondary)
    assert frame.can_id == (node << 5) | 0x403
    assert len(frame.data) == (3 if secondary is None else 6)
    assert frame.data[0] & 0xC0 == 0
    assert pr.decode_position_reply(frame) == pr.PositionReply(node, counts, secondary)
    assert pr.decode_reply(frame) == pr.PositionReply(node, counts, secondary)


def test_position_reply_sign_extends_bit_21_and_wraps_beyond():
    node = ids.bus_id(1, ids.MOTOR_POSITION)
    assert pr.decode_position_reply(pr.Frame(node, bytes([0x3F, 0xFF, 0xFF]))).counts == -1
    assert pr.decode_position_reply(pr.Frame(node, bytes([0x20, 0, 0]))).counts == -(1 << 21)
    assert pr.decode_position_reply(pr.Frame(node, bytes([0x1F, 0xFF, 0xFF]))).counts == \
        (1 << 21) - 1
    assert pr.decode_position_reply(pr.Frame(node, bytes([0xC0, 0, 5]))).counts == 5  # b0 & 0x3F
    assert pr.decode_position_reply(pr.encode_position_reply(1, 1 << 21)).counts == -(1 << 21)
    with pytest.raises(CanProtocolError, match="dlc 3 or 6"):
        pr.decode_position_reply(pr.Frame(node, bytes(4)))


@EXAMPLES
@given(st.lists(torque14, min_size=4, max_size=4), props)
def test_packed_torques_round_trip(counts, prop):
    frame = pr.encode_packed_torques(counts, prop)
    assert frame.can_id == 0x401 and len(frame.data) == 8 and frame.data[0] == prop | 0x80
    decoded = pr.decode_request(frame)
    assert decoded == pr.PackedTorques(ids.LOWER_WAM, prop, tuple(counts))


@EXAMPLES
@given(st.lists(st.integers(-100_000, 100_000), min_size=0, max_size=4))
def test_packed_torques_saturate_and_fill_missing_slots_with_zero(counts):
    decoded = pr.decode_packed_torques(pr.encode_packed_torques(counts, 42))
    want = [max(-8191, min(8191, c)) for c in counts] + [0] * (4 - len(counts))
    assert decoded.counts == tuple(want)


def test_packed_torques_bit_layout_of_the_reference():
    # t0 = 1, t1 = -1, t2 = 0x1555, t3 = -8191 through the reference's byte formulas
    d = pr.encode_packed_torques([1, -1, 0x1555, -8191], 42).data
    assert d[0] == 0xAA
    assert d[1] == 0x00 and d[2] == 0x07 and d[3] == 0xFF
    assert d[4] == 0xF5 and d[5] == 0x55 and d[6] == 0x60 and d[7] == 0x01


def test_request_rejections():
    with pytest.raises(CanProtocolError):
        pr.decode_request(pr.Frame(3, bytes([0x85])))  # dlc 1 with the SET bit
    with pytest.raises(CanProtocolError):
        pr.decode_request(pr.Frame(3, bytes([0x85, 0, 1])))  # dlc 3
    with pytest.raises(CanProtocolError, match="second byte"):
        pr.decode_request(pr.Frame(3, bytes([0x85, 7, 0, 0, 0, 0])))
    with pytest.raises(ValueError):
        pr.encode_set(3, 128, 0)
    with pytest.raises(ValueError):
        pr.encode_set(3, 5, 1 << 31)


def test_other_traffic_is_no_reply():
    assert pr.decode_reply(pr.Frame(ids.SAFETY_BROADCAST_ID, bytes(8))) is None
    assert pr.decode_reply(pr.encode_get(3, 5)) is None

"""The frame record: encode then decode gives the message back; frames CAN cannot carry are
refused with a message naming the field."""

import can
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from juggle.hardware.canbus.frame import (
    ERROR,
    EXTENDED,
    FRAME,
    RECORD,
    REMOTE,
    FrameError,
    decode,
    encode,
    pack,
    unpack,
)


@st.composite
def messages(draw):
    extended = draw(st.booleans())
    arb = draw(st.integers(0, 0x1FFF_FFFF if extended else 0x7FF))
    kind = draw(st.sampled_from(["data", "remote", "error"]))
    dlc = draw(st.integers(0, 8))
    data = None if kind == "remote" else draw(st.binary(min_size=dlc, max_size=dlc))
    t = draw(st.floats(0, 4e9, allow_nan=False))
    return can.Message(timestamp=t, arbitration_id=arb, is_extended_id=extended,
                       is_remote_frame=kind == "remote", is_error_frame=kind == "error",
                       dlc=dlc, data=data, check=True)


def test_layout_is_fixed():
    assert FRAME.itemsize == 40
    assert FRAME.names == ("seq", "t", "mono", "arbitration_id", "dlc", "flags", "node", "data")
    assert all(FRAME.fields[n][1] % 8 == 0 for n in ("seq", "t", "mono", "data"))


@settings(max_examples=300, deadline=None, derandomize=True)  # a fixed set: deterministic
@given(messages(), st.integers(0, 63), st.integers(0, 2**63 - 1))
def test_encode_then_decode_round_trips(msg, node, mono):
    rec = np.zeros(1, FRAME)
    encode(msg, rec, node, mono)
    rec["t"] = msg.timestamp
    back = decode(rec[0], channel="c")
    assert back.equals(msg, timestamp_delta=0.0, check_channel=False, check_direction=False)
    assert back.channel == "c" and back.is_rx
    assert int(rec["node"][0]) == node and int(rec["mono"][0]) == mono
    flags = int(rec["flags"][0])
    assert bool(flags & EXTENDED) == msg.is_extended_id
    assert bool(flags & REMOTE) == msg.is_remote_frame
    assert bool(flags & ERROR) == msg.is_error_frame
    # the bus's path: the same bytes through struct, not numpy
    arb, dlc, fl, data = pack(msg)
    rec["seq"] = 1
    raw = RECORD.pack(1, msg.timestamp, mono, arb, dlc, fl, node, data)
    assert raw == rec.tobytes()
    _, t, _, arb, dlc, fl, _, data = RECORD.unpack(raw)
    assert unpack(arb, dlc, fl, data, t, "c").equals(back)


@settings(deadline=None, derandomize=True)
@given(st.binary(min_size=0, max_size=8))
def test_data_bytes_are_little_endian_in_one_word(data):
    _, dlc, _, word = pack(can.Message(arbitration_id=1, is_extended_id=False, data=data))
    assert dlc == len(data) and word.to_bytes(8, "little") == data.ljust(8, b"\0")


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"arbitration_id": 0x800, "is_extended_id": False}, "0x800 out of range for a standard"),
    ({"arbitration_id": 0x2000_0000}, "0x20000000 out of range for an extended"),
    ({"arbitration_id": -1, "is_extended_id": False}, "out of range"),
    ({"is_fd": True, "data": b"x" * 12}, "CAN FD"),
    ({"dlc": 9, "data": b"x" * 9}, "dlc 9 out of range"),
    ({"dlc": 3, "data": b"xy"}, "dlc 3 but 2 data bytes"),
    ({"is_remote_frame": True, "dlc": 1, "data_after": b"x"}, "remote frame carries no data"),
    ({"is_remote_frame": True, "is_error_frame": True}, "both a remote and an error"),
])
def test_frames_can_cannot_carry_are_refused(kwargs, match):
    data_after = kwargs.pop("data_after", None)
    msg = can.Message(**kwargs)
    if data_after is not None:  # python-can's constructor drops a remote frame's data
        msg.data = bytearray(data_after)
    with pytest.raises(FrameError, match=match):
        encode(msg, np.zeros(1, FRAME), 0, 0)
    assert issubclass(FrameError, ValueError)

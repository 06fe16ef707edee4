"""Encode and decode every frame the host and the pucks exchange (pure functions).

Frame formats, from libbarrett (``puck.h``, ``puck.cpp``, ``motor_puck.cpp``,
``motor_puck-inl.h``) as collected in ``shared/reference/wam-can.md``; ids in :mod:`.ids`:

==========================  ==============  ====  ===============================================
frame                       to              dlc   data
==========================  ==============  ====  ===============================================
GET request                 node or group   1     ``[prop & 0x7F]``
SET request                 node or group   6     ``[prop | 0x80, 0, int32 little-endian]``
property reply              group 6         4, 6  ``[prop | 0x80, 0, int16 or int32 LE]``
position reply              group 3         3, 6  22-bit signed counts (and a secondary 22-bit)
packed torques              group 1         8     ``[T | 0x80, four 14-bit signed values]``
==========================  ==============  ====  ===============================================

A position request is a GET of ``P`` (to the WAM group); the pucks answer it with a position
reply, never with a property reply (libbarrett reads P through its MotorPositionParser, also
from a single puck: ``sandbox/can_timing.cpp``). Decoders raise :class:`CanProtocolError`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import can

from juggle.hardware.wam import ids
from juggle.hardware.wam.errors import CanProtocolError

SET_BIT = 0x80  # libbarrett Puck::SET_MASK
PROP_MASK = 0x7F  # libbarrett Puck::PROPERTY_MASK
MAX_TORQUE_COUNTS = 8191  # libbarrett MotorPuck::MAX_PUCK_TORQUE (14-bit signed, saturated)
POSITION_BITS = 22  # libbarrett MotorPuck::twentyTwoBit2
INT16 = (-(1 << 15), (1 << 15) - 1)
INT32 = (-(1 << 31), (1 << 31) - 1)


@dataclass(frozen=True)
class Frame:
    """One classic CAN frame: 11-bit ``can_id`` and up to 8 ``data`` bytes."""

    can_id: int
    data: bytes

    @property
    def sender(self) -> int:
        return ids.split_bus_id(self.can_id)[0]

    @property
    def to(self) -> int:
        return ids.split_bus_id(self.can_id)[1]

    def to_message(self) -> can.Message:
        """The python-can message of this frame (standard id, data frame)."""
        return can.Message(arbitration_id=self.can_id, data=self.data, is_extended_id=False)

    @classmethod
    def from_message(cls, msg: can.Message) -> Frame:
        """The frame of a received message; error, remote, extended and FD frames are refused."""
        if msg.is_error_frame or msg.is_remote_frame or msg.is_extended_id or msg.is_fd:
            raise CanProtocolError(f"not a classic standard data frame: {msg}")
        return cls(int(msg.arbitration_id), bytes(msg.data[: msg.dlc]))


@dataclass(frozen=True)
class GetRequest:
    to: int
    prop: int


@dataclass(frozen=True)
class SetRequest:
    to: int
    prop: int
    value: int


@dataclass(frozen=True)
class PackedTorques:
    """Torque counts of the four slots (slot i is the puck with PIDX i + 1)."""

    to: int
    prop: int
    counts: tuple[int, int, int, int]


@dataclass(frozen=True)
class PropertyReply:
    node: int
    prop: int
    value: int


@dataclass(frozen=True)
class PositionReply:
    """A motor position [counts]; ``secondary`` the joint encoder's, None without one."""

    node: int
    counts: int
    secondary: int | None = None


def _signed(value: int, bits: int) -> int:
    value &= (1 << bits) - 1
    return value - (1 << bits) if value & (1 << (bits - 1)) else value


def _check_prop(prop: int) -> None:
    if not 0 <= prop <= PROP_MASK:
        raise ValueError(f"property number {prop} is not in 0..127")


def _check_int(value: int, lo_hi: tuple[int, int], what: str) -> None:
    if not lo_hi[0] <= value <= lo_hi[1]:
        raise ValueError(f"{what} {value} does not fit in [{lo_hi[0]}, {lo_hi[1]}]")


# --- requests (host -> pucks) ---------------------------------------------------------------

def encode_get(to: int, prop: int) -> Frame:
    """GET ``prop`` from node or group ``to``."""
    _check_prop(prop)
    return Frame(ids.bus_id(ids.HOST, to), bytes([prop]))


def encode_set(to: int, prop: int, value: int) -> Frame:
    """SET ``prop`` of node or group ``to`` to the int32 ``value``."""
    _check_prop(prop)
    _check_int(value, INT32, "value")
    return Frame(ids.bus_id(ids.HOST, to),
                 bytes([prop | SET_BIT, 0]) + value.to_bytes(4, "little", signed=True))


def position_request(prop_p: int, to: int = ids.WAM) -> Frame:
    """The cycle's position request: GET P (its number ``prop_p``) to the WAM group."""
    return encode_get(to, prop_p)


def saturate_torque(counts: int) -> int:
    """Clamp to the packed frame's ±8191."""
    return max(-MAX_TORQUE_COUNTS, min(MAX_TORQUE_COUNTS, int(counts)))


def encode_packed_torques(counts: Sequence[int], prop_t: int, to: int = ids.LOWER_WAM) -> Frame:
    """Four torque counts (slots 0-3, missing slots 0) packed into one 8-byte frame.

    Each value is saturated to ±8191 and packed as 14-bit two's complement, most significant
    bits first (libbarrett MotorPuck::sendPackedTorques): ``ATPPPPPP AAAAAAaa aaaaaaBB ...``.
    """
    _check_prop(prop_t)
    if len(counts) > 4:
        raise ValueError(f"a packed torque frame holds 4 values, got {len(counts)}")
    t0, t1, t2, t3 = (saturate_torque(c) for c in (*counts, 0, 0, 0, 0)[:4])
    data = (
        prop_t | SET_BIT,
        t0 >> 6,
        ((t0 << 2) & 0xFC) | ((t1 >> 12) & 0x03),
        t1 >> 4,
        ((t1 << 4) & 0xF0) | ((t2 >> 10) & 0x0F),
        t2 >> 2,
        ((t2 << 6) & 0xC0) | ((t3 >> 8) & 0x3F),
        t3,
    )
    return Frame(ids.bus_id(ids.HOST, to), bytes(b & 0xFF for b in data))


def decode_packed_torques(frame: Frame) -> PackedTorques:
    """The inverse of :func:`encode_packed_torques`."""
    d = frame.data
    if len(d) != 8 or not d[0] & SET_BIT:
        raise CanProtocolError(f"packed torques need dlc 8 and the SET bit: {d.hex()}")
    raw = (
        (d[1] << 6) | (d[2] >> 2),
        ((d[2] & 0x03) << 12) | (d[3] << 4) | (d[4] >> 4),
        ((d[4] & 0x0F) << 10) | (d[5] << 2) | (d[6] >> 6),
        ((d[6] & 0x3F) << 8) | d[7],
    )
    t0, t1, t2, t3 = (_signed(v, 14) for v in raw)
    return PackedTorques(frame.to, d[0] & PROP_MASK, (t0, t1, t2, t3))


def decode_request(frame: Frame) -> GetRequest | SetRequest | PackedTorques:
    """A frame from the host, as a puck reads it (dlc 1 GET, 6 SET, 8 packed torques)."""
    d = frame.data
    if len(d) == 1 and not d[0] & SET_BIT:
        return GetRequest(frame.to, d[0])
    if len(d) == 6 and d[0] & SET_BIT:
        if d[1] != 0:
            raise CanProtocolError(f"SET with a non-zero second byte: {d.hex()}")
        return SetRequest(frame.to, d[0] & PROP_MASK, int.from_bytes(d[2:6], "little", signed=True))
    if len(d) == 8 and d[0] & SET_BIT:
        return decode_packed_torques(frame)
    raise CanProtocolError(f"not a GET (dlc 1), SET (dlc 6) or packed-torque (dlc 8) frame: "
                           f"id {frame.can_id:#x} data {d.hex()}")


# --- replies (pucks -> host) ----------------------------------------------------------------

def encode_property_reply(node: int, prop: int, value: int, wide: bool | None = None) -> Frame:
    """Puck ``node``'s reply with ``value`` of ``prop``, to the property-reply group.

    ``wide``: True sends 4 value bytes (dlc 6), False 2 (dlc 4); None picks 2 when the value
    fits in int16. The receiver sign-extends from the last byte (libbarrett StandardParser).
    """
    _check_prop(prop)
    _check_int(value, INT32, "value")
    if wide is None:
        wide = not INT16[0] <= value <= INT16[1]
    if not wide:
        _check_int(value, INT16, "a 16-bit reply's value")
    n = 4 if wide else 2
    return Frame(ids.bus_id(node, ids.PROPERTY_REPLY),
                 bytes([prop | SET_BIT, 0]) + value.to_bytes(n, "little", signed=True))


def decode_property_reply(frame: Frame, expected_prop: int | None = None) -> PropertyReply:
    """Check and decode a property reply (libbarrett Puck::StandardParser's rules)."""
    d = frame.data
    if frame.to != ids.PROPERTY_REPLY:
        raise CanProtocolError(f"id {frame.can_id:#x} is not addressed to the reply group 6")
    if len(d) not in (4, 6):
        raise CanProtocolError(f"a property reply has dlc 4 or 6, got {len(d)}: {d.hex()}")
    if not d[0] & SET_BIT:
        raise CanProtocolError(f"a property reply has the SET bit, got {d.hex()}")
    if d[1] != 0:
        raise CanProtocolError(f"a property reply's second byte is 0, got {d.hex()}")
    prop = d[0] & PROP_MASK
    if expected_prop is not None and prop != expected_prop:
        raise CanProtocolError(f"expected property {expected_prop}, got {prop}")
    return PropertyReply(frame.sender, prop, int.from_bytes(d[2:], "little", signed=True))


def _pack22(counts: int) -> bytes:
    v = counts & ((1 << POSITION_BITS) - 1)  # the puck sends the low 22 bits
    return bytes([(v >> 16) & 0x3F, (v >> 8) & 0xFF, v & 0xFF])


def _unpack22(b: bytes) -> int:
    return _signed(((b[0] & 0x3F) << 16) | (b[1] << 8) | b[2], POSITION_BITS)


def encode_position_reply(node: int, counts: int, secondary: int | None = None) -> Frame:
    """Puck ``node``'s position reply (dlc 3, or 6 with a secondary encoder).

    Counts outside ±2^21 wrap (the puck sends its position's low 22 bits).
    """
    data = _pack22(counts) + (b"" if secondary is None else _pack22(secondary))
    return Frame(ids.bus_id(node, ids.MOTOR_POSITION), data)


def decode_position_reply(frame: Frame) -> PositionReply:
    """Check and decode a position reply (libbarrett MotorPuck::CombinedPositionParser)."""
    d = frame.data
    if frame.to != ids.MOTOR_POSITION:
        raise CanProtocolError(f"id {frame.can_id:#x} is not addressed to the position group 3")
    if len(d) not in (3, 6):
        raise CanProtocolError(f"a position reply has dlc 3 or 6, got {len(d)}: {d.hex()}")
    secondary = _unpack22(d[3:6]) if len(d) == 6 else None
    return PositionReply(frame.sender, _unpack22(d[:3]), secondary)


def decode_reply(frame: Frame) -> PropertyReply | PositionReply | None:
    """A reply to the host, or None for any other frame (another node's traffic, broadcasts)."""
    if frame.to == ids.MOTOR_POSITION:
        return decode_position_reply(frame)
    if frame.to == ids.PROPERTY_REPLY:
        return decode_property_reply(frame)
    return None


__all__ = [
    "MAX_TORQUE_COUNTS",
    "Frame",
    "GetRequest",
    "PackedTorques",
    "PositionReply",
    "PropertyReply",
    "SetRequest",
    "decode_packed_torques",
    "decode_position_reply",
    "decode_property_reply",
    "decode_reply",
    "decode_request",
    "encode_get",
    "encode_packed_torques",
    "encode_position_reply",
    "encode_property_reply",
    "encode_set",
    "position_request",
    "saturate_torque",
]

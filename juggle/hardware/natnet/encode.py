"""Build NatNet messages: frames of data (NatNet 2.x to 4.1 layouts), server info, requests.

The inverse of :mod:`~juggle.hardware.natnet.decode` and
:mod:`~juggle.hardware.natnet.messages`, for the simulated Motive
(:mod:`~juggle.hardware.natnet.emitter`) and the codec's round-trip tests. Positions are packed
as float32, so a round trip is exact only for float32 values.
"""

from __future__ import annotations

import dataclasses
import socket
import struct

import numpy as np

from juggle.hardware.natnet.frame import (
    LABELED_DTYPE,
    LABELED_PC_SOLVED,
    LABELED_UNLABELED,
    Analog,
    Asset,
    FrameTiming,
    MarkerSet,
    MocapFrame,
    RigidBody,
)
from juggle.hardware.natnet.messages import NAME_BYTES, ServerInfo
from juggle.hardware.natnet.modeldef import MARKER_SET, RIGID_BODY
from juggle.hardware.natnet.protocol import (
    NATNET_3,
    MessageId,
    NatNetError,
    Version,
    pack_message,
)

UNLABELED_BASE_ID = 50000  # Motive numbers unlabeled markers from here (model id 0)
_I32, _I16 = struct.Struct("<i"), struct.Struct("<h")


def encode_frame(frame: MocapFrame, version: Version = NATNET_3) -> bytes:
    """A FRAMEOFDATA message of ``frame`` as a server of ``version`` streams it."""
    sized = version >= (4, 1)
    out = [_I32.pack(frame.frame_number)]
    out += _section([_cstr(s.name) + _I32.pack(len(s.positions)) + _f32(s.positions)
                     for s in frame.marker_sets], sized)
    out += _section([_f32(p) for p in np.asarray(frame.other_markers).reshape(-1, 3)], sized)
    out += _section([_rigid_body(b, version) for b in frame.rigid_bodies], sized)
    if version >= (2, 1):
        out += _section([_I32.pack(s.id) + _I32.pack(len(s.rigid_bodies)) +
                         b"".join(_rigid_body(b, version) for b in s.rigid_bodies)
                         for s in frame.skeletons], sized)
    if sized:
        out += _section([_asset(a) for a in frame.assets], sized)
    if version >= (2, 3):
        out += _section(_labeled(frame.labeled, version), sized)
    if version >= (2, 9):
        out += _section([_analog(a) for a in frame.force_plates], sized)
    if version >= (2, 11):
        out += _section([_analog(a) for a in frame.devices], sized)
    out.append(_timing(frame.timing, version))
    out.append(_I32.pack(0))  # end-of-data tag
    return pack_message(MessageId.FRAMEOFDATA, b"".join(out))


def marker_frame(frame_number: int, markers: np.ndarray, timestamp: float,
                 ticks: tuple[int, int, int] | None = None) -> MocapFrame:
    """A frame whose markers ``markers`` (M, 3) [m] are unlabeled, as Motive streams loose
    markers (balls): in the labeled list with model id 0 (ids 50000, 50001, ...; point cloud
    solved, unlabeled) and in the legacy "other" list. ``ticks``: (mid-exposure, data received,
    transmit) server clock ticks."""
    m = np.asarray(markers, dtype=float).reshape(-1, 3)
    labeled = np.zeros(len(m), dtype=LABELED_DTYPE)
    labeled["id"] = UNLABELED_BASE_ID + np.arange(len(m))
    labeled["pos"] = m
    labeled["size"] = 0.02
    labeled["params"] = LABELED_PC_SOLVED | LABELED_UNLABELED
    mid, received, transmit = ticks if ticks is not None else (None, None, None)
    timing = FrameTiming(0, 0, float(timestamp), mid, received, transmit, None, None, 0)
    return MocapFrame(frame_number, (), m.astype(np.float32).astype(float), (), (), (),
                      labeled, (), (), timing)


def marker_set_flood(frame_number: int, size: int = 65_400,
                     version: Version = NATNET_3) -> bytes:
    """A valid FRAMEOFDATA of about ``size`` bytes that is nothing but empty, unnamed marker
    sets (5 bytes each: 13,080 in 64 KB), the cheapest frame to send and, without frame
    limits, the dearest to decode; for flood tests and ``tools/bench.py natnet_flood``."""
    empty = MarkerSet("", np.zeros((0, 3)))
    n = max(0, (size - 64) // 5)
    base = marker_frame(frame_number, np.zeros((0, 3)), 0.0)
    return encode_frame(dataclasses.replace(base, marker_sets=(empty,) * n), version)


def encode_server_info(info: ServerInfo) -> bytes:
    """A SERVERINFO message (with the NatNet 3.0+ clock and connection fields if the info
    has a clock frequency)."""
    payload = _fixed_name(info.app_name) + bytes(info.app_version) + bytes(info.natnet_version)
    if info.clock_hz is not None:
        group = socket.inet_aton(info.multicast_group or "0.0.0.0")
        payload += struct.pack("<QH?", info.clock_hz, info.data_port or 0,
                               bool(info.multicast)) + group
    return pack_message(MessageId.SERVERINFO, payload)


def encode_sender(mid: MessageId, name: str, app_version: Version, natnet_version: Version,
                  requested: Version | None = None) -> bytes:
    """A CONNECT or DISCOVERY message; ``requested``: the bitstream version (NatNet 4)."""
    payload = _fixed_name(name) + bytes(app_version) + bytes(natnet_version)
    if requested is not None:
        payload += b"\0" + bytes(requested)
    return pack_message(mid, payload)


def encode_text(mid: MessageId, text: str = "") -> bytes:
    """A REQUEST or MESSAGESTRING (``text`` + NUL), or an empty request if ``text`` is ""."""
    return pack_message(mid, text.encode() + b"\0" if text else b"")


def encode_echo(stamp: int, server_ticks: int | None = None) -> bytes:
    """ECHOREQUEST (no ``server_ticks``) or ECHORESPONSE."""
    if server_ticks is None:
        return pack_message(MessageId.ECHOREQUEST, struct.pack("<Q", stamp))
    return pack_message(MessageId.ECHORESPONSE, struct.pack("<QQ", stamp, server_ticks))


def encode_modeldef(marker_sets: dict[str, list[str]], version: Version = NATNET_3,
                    rigid_bodies: tuple[tuple[str, int], ...] = ()) -> bytes:
    """A MODELDEF message with marker sets (name -> marker names) and bare rigid bodies
    ((name, id), no markers): enough for a simulated Motive."""
    sized = version >= (4, 1)
    items = []
    for name, markers in marker_sets.items():
        body = _cstr(name) + _I32.pack(len(markers)) + b"".join(_cstr(m) for m in markers)
        items.append((MARKER_SET, body))
    for name, rb_id in rigid_bodies:
        body = (_cstr(name) if version >= (2, 0) else b"") + struct.pack("<ii3f", rb_id, -1,
                                                                         0, 0, 0)
        if version >= (4, 2):
            body += struct.pack("<4f", 0, 0, 0, 1)
        if version >= (3, 0):
            body += _I32.pack(0)
        items.append((RIGID_BODY, body))
    out = [_I32.pack(len(items))]
    for kind, body in items:
        out.append(_I32.pack(kind) + (_I32.pack(len(body)) if sized else b"") + body)
    return pack_message(MessageId.MODELDEF, b"".join(out))


def _section(items: list[bytes], sized: bool) -> list[bytes]:
    body = b"".join(items)
    return [_I32.pack(len(items)) + (_I32.pack(len(body)) if sized else b""), body]


def _f32(a: np.ndarray | list[float]) -> bytes:
    return np.asarray(a, dtype="<f4").tobytes()


def _cstr(text: str) -> bytes:
    raw = text.encode()
    if b"\0" in raw:
        raise NatNetError(f"name {text!r} contains a NUL byte")
    return raw + b"\0"


def _fixed_name(name: str) -> bytes:
    raw = name.encode()[:NAME_BYTES - 1]
    return raw + bytes(NAME_BYTES - len(raw))


def _rigid_body(b: RigidBody, version: Version) -> bytes:
    out = _I32.pack(b.id) + _f32(b.position) + _f32(b.orientation)
    if version < (3, 0):
        n = len(b.markers)
        out += _I32.pack(n) + _f32(b.markers)
        if version >= (2, 0):
            out += bytes(8 * n)  # marker ids and sizes: zeros
    if version >= (2, 0):
        out += _f32([b.mean_error])
    if version >= (2, 6):
        out += _I16.pack(1 if b.valid else 0)
    return out


def _asset(a: Asset) -> bytes:
    rbs = b"".join(_I32.pack(b.id) + _f32(b.position) + _f32(b.orientation) +
                   _f32([b.mean_error]) + _I16.pack(1 if b.valid else 0)
                   for b in a.rigid_bodies)
    markers = np.asarray(a.markers, dtype=LABELED_DTYPE)
    return (_I32.pack(a.id) + _I32.pack(len(a.rigid_bodies)) + rbs + _I32.pack(len(markers)) +
            markers.tobytes())


def _labeled(rec: np.ndarray, version: Version) -> list[bytes]:
    rec = np.asarray(rec, dtype=LABELED_DTYPE)
    names = ["id", "pos", "size"] + (["params"] if version >= (2, 6) else []) + \
        (["residual"] if version >= (3, 0) else [])
    dtype = np.dtype([(n, LABELED_DTYPE.fields[n][0]) for n in names])  # type: ignore[index]
    out = np.zeros(rec.size, dtype=dtype)
    for n in names:
        out[n] = rec[n]
    return [r.tobytes() for r in out]


def _analog(a: Analog) -> bytes:
    return _I32.pack(a.id) + _I32.pack(len(a.channels)) + b"".join(
        _I32.pack(len(c)) + _f32(c) for c in a.channels)


def _timing(t: FrameTiming, version: Version) -> bytes:
    out = struct.pack("<II", t.timecode, t.timecode_sub)
    out += struct.pack("<d" if version >= (2, 7) else "<f", t.timestamp)
    if version >= (3, 0):
        out += struct.pack("<QQQ", t.mid_exposure or 0, t.data_received or 0, t.transmit or 0)
    if version >= (4, 1):
        out += struct.pack("<II", t.precision_s or 0, t.precision_frac or 0)
    return out + struct.pack("<H", t.params & 0xFFFF)

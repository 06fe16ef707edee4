"""Mutated real packets (bit flips, cuts, garbage, huge counts and lengths) through the
receiver's packet handler: it never raises, never hangs on a corrupted count, and counts every
datagram under one outcome."""

import struct

import numpy as np
import pytest

from juggle.hardware.natnet.decode import decode_frame
from juggle.hardware.natnet.encode import encode_frame, encode_modeldef, marker_frame
from juggle.hardware.natnet.frame import LABELED_DTYPE, Analog, Asset, MocapFrame, RigidBody
from juggle.hardware.natnet.protocol import NATNET_3, PacketError, Version
from juggle.hardware.natnet.receiver import Receiver

from .conftest import packet

N_MUTANTS = 12_000
HUGE = [0x7FFFFFFF, 0xFFFFFFFF, 0x80000000, 0x00FFFFFF, 0x10000, 65535]
V41 = Version(4, 1, 0, 0)


def _rich_frame_41() -> bytes:
    """A NatNet 4.1 frame with every section filled (assets, force plates, devices)."""
    base = marker_frame(7, np.arange(12.0).reshape(4, 3) / 10, 1.5, (10, 20, 30))
    rb = RigidBody(3, np.ones(3), np.array([0, 0, 0, 1.0]), 0.001, True, np.zeros((0, 3)))
    asset_markers = np.zeros(2, dtype=LABELED_DTYPE)
    frame = MocapFrame(7, base.marker_sets, base.other_markers, (rb,), (), (
        Asset(1, (rb,), asset_markers),), base.labeled, (Analog(1, (np.ones(3),)),),
        (Analog(2, (np.ones(2), np.zeros(1))),), base.timing)
    return encode_frame(frame, V41)


def _bases() -> list[tuple[bytes, Version]]:
    real = [packet(n) for n in ["mocapframe_packet_v3.bin", "mocapframe_packet_occluded_v3.bin",
                                "serverinfo_packet_v3.bin", "modeldef_packet_v3.bin",
                                "connect_packet_v3.bin", "echoresponse_packet_v3.bin"]]
    return [(p, NATNET_3) for p in real] + [(_rich_frame_41(), V41),
                                            (encode_modeldef({"a": ["x"]}, V41), V41)]


def _mutate(rng: np.random.Generator, raw: bytes) -> bytes:
    d = bytearray(raw)
    kind = rng.integers(6)
    if kind == 0:  # bit flips
        for _ in range(rng.integers(1, 9)):
            k = rng.integers(len(d))
            d[k] ^= 1 << int(rng.integers(8))
    elif kind == 1:  # cut short (the header then says more than there is) or cut and re-sized
        d = d[:rng.integers(len(d))]
        if rng.random() < 0.5 and len(d) >= 4:
            d[2:4] = struct.pack("<H", len(d) - 4)
    elif kind == 2:  # garbage, half of it behind a plausible header
        d = bytearray(rng.bytes(int(rng.integers(0, 600))))
        if rng.random() < 0.5 and len(d) >= 4:
            d[0:4] = struct.pack("<HH", int(rng.choice([1, 5, 7, 13])), len(d) - 4)
    elif kind == 3:  # a count or length field set huge (any aligned int32 of the payload)
        for _ in range(rng.integers(1, 3)):
            k = 4 + 4 * int(rng.integers(max(1, (len(d) - 8) // 4)))
            d[k:k + 4] = struct.pack("<I", int(rng.choice(HUGE)))
    elif kind == 4:  # the header's size field set huge or wrong
        d[2:4] = struct.pack("<H", int(rng.choice([0, 65535, len(d), len(d) - 5])) & 0xFFFF)
    else:  # random bytes overwritten in the middle, the size kept consistent
        k = int(rng.integers(4, len(d)))
        d[k:] = rng.bytes(int(rng.integers(0, 40)))
        d[2:4] = struct.pack("<H", max(0, len(d) - 4) & 0xFFFF)
    return bytes(d)


def test_mutants_never_raise_and_are_counted():
    rng = np.random.default_rng(20261213)
    bases = _bases()
    receivers = {NATNET_3: Receiver(NATNET_3), V41: Receiver(V41)}
    for i in range(N_MUTANTS):
        raw, version = bases[i % len(bases)]
        receivers[version].handle(_mutate(rng, raw), t_received=i * 1e-3)
    total = 0
    for rx in receivers.values():
        c = rx.counts
        total += c.datagrams
        assert c.internal == 0, rx.last_error  # only PacketError, the decoder's own, was seen
        assert c.frames + c.other + c.dropped == c.datagrams
        assert c.truncated > 100 and c.malformed > 100 and c.foreign > 10
    assert total == N_MUTANTS


@pytest.mark.parametrize("which", ["real 3.0", "rich 4.1"])
def test_every_cut_of_a_frame_is_a_packet_error(which):
    raw, version = ((packet("mocapframe_packet_v3.bin"), NATNET_3) if which == "real 3.0"
                    else (_rich_frame_41(), V41))
    payload = raw[4:]
    decode_frame(payload, version)
    for n in range(len(payload) - 4):  # the end-of-data tag is optional: cut before it
        with pytest.raises(PacketError):
            decode_frame(payload[:n], version)


def test_a_huge_count_is_rejected_before_it_is_looped_over():
    payload = bytearray(packet("mocapframe_packet_v3.bin")[4:])
    payload[8:12] = struct.pack("<i", 2**31 - 1)  # the other-markers count
    with pytest.raises(PacketError, match=r"count|need") as info:
        decode_frame(bytes(payload), NATNET_3)
    assert info.value.kind in ("truncated", "malformed")

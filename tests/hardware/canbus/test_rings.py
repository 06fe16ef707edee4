"""The frame ring ends are the ring's protocol: they interoperate with the plain ends and
count overruns as they do."""

import numpy as np
import pytest

from juggle.hardware.canbus.frame import FRAME, RECORD
from juggle.hardware.canbus.rings import FrameReader, FrameRing
from juggle.ipc import Ring, RingReader, Segment
from juggle.ipc.layout import HEADER_BYTES
from juggle.ipc.ring import ring_bytes

CAP = 8


@pytest.fixture
def ring(channel):
    """(segment name, owner's Segment) of an 8-frame ring."""
    seg = Segment.create(f"{channel}-ring", ring_bytes(FRAME, CAP), "ring")
    yield seg.name
    seg.unlink()


def fields(k):
    """Frame k's fields after seq: t, mono, id, dlc, flags, node, data."""
    return (k / 4, 1000 + k, 0x100 + k, k % 9, k % 8, k % 64, (2**64 - 1) // (k + 1))


def test_record_struct_is_the_dtype():
    raw = bytearray(RECORD.pack(7, *fields(5)))
    rec = np.frombuffer(bytes(raw), FRAME)[0]
    assert rec.item() == (7, *fields(5))
    assert RECORD.size == FRAME.itemsize


def test_frame_ring_to_plain_reader(ring):
    w, r = FrameRing(Segment.attach(ring), CAP), RingReader(Segment.attach(ring), FRAME, CAP)
    for k in range(5):
        assert w.publish_frame(*fields(k)) == k + 1
    assert r.read().tolist() == [(k + 1, *fields(k)) for k in range(5)]
    w.close()
    r.close()


def test_plain_ring_to_frame_reader(ring):
    w, r = Ring(Segment.attach(ring), FRAME, CAP), FrameReader(Segment.attach(ring), CAP)
    assert not r.waiting and r.frames() == []
    for k in range(3):
        w.staging[0] = (0, 0.0, *fields(k)[1:])
        w.publish(fields(k)[0])
    assert r.waiting
    assert r.frames() == [(k + 1, *fields(k)) for k in range(3)]
    assert not r.waiting and (r.received, r.dropped) == (3, 0)
    w.close()
    r.close()


@pytest.mark.parametrize("count", [3, 20])  # the struct path and numpy's batch path
def test_overruns_count_as_the_plain_reader_does(ring, count):
    w = FrameRing(Segment.attach(ring), CAP)
    fast, plain = FrameReader(Segment.attach(ring), CAP), RingReader(Segment.attach(ring),
                                                                      FRAME, CAP)
    for k in range(count):
        w.publish_frame(*fields(k))
    tamper = Segment.attach(ring)
    stamps = tamper.array(np.uint64, CAP, HEADER_BYTES)
    stamps[(count - 2) % CAP] += 1  # the writer "is rewriting" the second newest
    got = fast.frames()
    want = plain.read().tolist()
    assert got == want == [(count, *fields(count - 1))]
    assert (fast.received, fast.dropped) == (plain.received, plain.dropped) == (1, count - 1)
    del stamps
    for end in (w, fast, plain, tamper):
        end.close()

"""The single-writer ring, in one process: cursors, overruns, and stamps set by hand."""

import numpy as np
import pytest

from juggle.ipc import ChannelError, Ring, RingReader, Segment, record_dtype
from juggle.ipc.channels import new_prefix
from juggle.ipc.ring import ring_bytes

DT = record_dtype([("x", np.float64, (3,)), ("n", np.int64)])
CAP = 8


@pytest.fixture
def owner():
    seg = Segment.create(f"{new_prefix()}-ring", ring_bytes(DT, CAP), "frames")
    yield seg
    seg.unlink()


def _attach(owner):
    return Segment.attach(owner.name, "frames")


@pytest.fixture
def ring(owner):
    end = Ring(_attach(owner), DT, CAP)
    yield end
    end.close()


@pytest.fixture
def readers(owner):
    """make(**kwargs): a new reader of the ring; all closed at the end."""
    made = []

    def make(**kwargs):
        made.append(RingReader(_attach(owner), DT, CAP, **kwargs))
        return made[-1]

    yield make
    for r in made:
        r.close()


def _publish(ring, count):
    for _ in range(count):
        k = ring.seq + 1
        ring.staging["x"] = k
        ring.staging["n"] = k
        assert ring.publish(0.1 * k) == k


def _check(records):
    """Every record whole: all fields follow from its seq."""
    k = records["seq"].astype(np.int64)
    assert (records["n"] == k).all()
    assert (records["x"] == k[:, None]).all()
    np.testing.assert_allclose(records["t"], 0.1 * k)
    return k.tolist()


def test_in_order_delivery(ring, readers):
    reader = readers()
    assert reader.read().shape == (0,) and reader.latest() is None
    _publish(ring, 3)
    assert reader.pending == 3 and reader.head == 3
    assert _check(reader.read()) == [1, 2, 3]
    assert reader.pending == 0 and reader.read().size == 0
    _publish(ring, 5)
    assert _check(reader.read()) == [4, 5, 6, 7, 8]
    assert reader.received == 8 and reader.dropped == 0


def test_read_returns_a_copy(ring, readers):
    reader = readers()
    _publish(ring, 1)
    got = reader.read()
    _publish(ring, CAP)  # reuses the cell
    assert _check(got) == [1]


def test_overrun_keeps_the_newest_and_counts_the_rest(ring, readers):
    reader = readers()
    total = 3 * CAP
    _publish(ring, total)
    got = _check(reader.read())
    assert got == list(range(total - CAP + 1, total + 1))
    assert reader.dropped == total - reader.received == total - CAP
    _publish(ring, 2)
    assert _check(reader.read()) == [total + 1, total + 2]
    assert reader.received + reader.dropped == ring.seq


def test_limit(ring, readers):
    reader = readers()
    _publish(ring, 7)
    assert _check(reader.read(limit=3)) == [1, 2, 3]
    assert reader.pending == 4
    assert _check(reader.read(limit=3)) == [4, 5, 6]
    assert _check(reader.read(limit=3)) == [7]
    assert reader.read(limit=3).size == 0


def test_limit_after_an_overrun(ring, readers):
    reader = readers()
    _publish(ring, 2 * CAP)
    assert _check(reader.read(limit=2)) == [CAP + 1, CAP + 2]
    assert reader.dropped == CAP
    assert _check(reader.read()) == list(range(CAP + 3, 2 * CAP + 1))


def test_latest_does_not_move_the_cursor(ring, readers):
    reader = readers()
    _publish(ring, 5)
    rec = reader.latest()
    assert rec["seq"] == 5 and rec["n"] == 5
    assert reader.pending == 5
    assert _check(reader.read()) == [1, 2, 3, 4, 5]
    _publish(ring, 1)
    assert rec["seq"] == 5  # a copy


def test_from_start_false_skips_what_was_published(ring, readers):
    _publish(ring, 5)
    reader = readers(from_start=False)
    assert reader.read().size == 0 and reader.pending == 0
    _publish(ring, 2)
    assert _check(reader.read()) == [6, 7]
    assert reader.dropped == 0


def test_two_readers_have_their_own_cursors(ring, readers):
    a, b = readers(), readers()
    _publish(ring, 4)
    assert _check(a.read()) == [1, 2, 3, 4]
    _publish(ring, 2)
    assert _check(b.read(limit=1)) == [1]
    assert _check(a.read()) == [5, 6]
    assert _check(b.read()) == [2, 3, 4, 5, 6]
    _publish(ring, CAP + 1)  # b does not read: only a keeps up
    assert len(a.read()) == CAP + 1 - 1 and a.dropped == 1
    assert b.pending == CAP + 1


def test_capacity_mismatch_raises(owner, ring):
    seg = _attach(owner)
    try:
        with pytest.raises(ChannelError, match=r"channel frames: capacity 16, the segment says 8"):
            RingReader(seg, DT, 2 * CAP)
        with pytest.raises(ChannelError, match=r"channel frames: capacity 4, the segment says 8"):
            Ring(seg, DT, CAP // 2)
    finally:
        seg.close()


def test_capacity_below_two_raises(owner):
    with pytest.raises(ChannelError, match="capacity 1"):
        Ring(owner, DT, 1)


def test_reader_before_the_writer_accepts_the_capacity(owner, readers):
    reader = readers()  # the header's capacity is still 0
    ring = Ring(_attach(owner), DT, CAP)
    try:
        _publish(ring, 2)
        assert _check(reader.read()) == [1, 2]
    finally:
        ring.close()


def test_writer_reattaching_continues_the_sequence(owner, ring, readers):
    reader = readers()
    _publish(ring, 3)
    ring.close()
    again = Ring(_attach(owner), DT, CAP)
    try:
        assert again.seq == 3
        _publish(again, 2)
        assert _check(reader.read()) == [1, 2, 3, 4, 5]
    finally:
        again.close()


class _Overwriting:
    """Stands in for a reader's cell view: while the reader copies, the writer publishes
    ``count`` more records (over the oldest cells of that read)."""

    def __init__(self, cells, ring, count):
        self.cells, self.ring, self.count = cells, ring, count

    def __getitem__(self, idx):
        _publish(self.ring, self.count)
        self.count = 0
        return self.cells[idx]


def test_record_overwritten_during_the_copy_is_dropped(ring, readers):
    reader = readers()
    _publish(ring, CAP)
    reader._cells = _Overwriting(reader._cells, ring, 3)
    got = _check(reader.read())
    assert got == list(range(4, CAP + 1))  # cells of 1-3 held 9-11 when copied: dropped
    assert reader.dropped == 3 and reader.received == CAP - 3
    assert _check(reader.read()) == [CAP + 1, CAP + 2, CAP + 3]
    assert reader.received + reader.dropped == ring.seq


def test_cell_being_written_drops_it_and_the_older_ones(owner, ring, readers):
    reader = readers()
    _publish(ring, 5)
    stamps = owner.array(np.uint64, CAP, 64)
    stamps[2] = 2 * (3 + CAP) - 1  # the writer is writing record 11 into the cell of record 3
    assert _check(reader.read()) == [4, 5]
    assert reader.dropped == 3 and reader.received == 2


def test_latest_skips_a_cell_being_written(owner, ring, readers):
    reader = readers()
    _publish(ring, 2)
    stamps = owner.array(np.uint64, CAP, 64)
    stamps[1] = 3  # the newest cell is being rewritten
    assert reader.latest() is None
    stamps[1] = 4
    assert reader.latest()["seq"] == 2


def test_closed_ends_raise_channel_error(ring, readers):
    reader = readers()
    _publish(ring, 1)
    reader.close()
    for use in (reader.read, reader.latest, lambda: reader.head, lambda: reader.pending):
        with pytest.raises(ChannelError, match="channel frames: closed"):
            use()
    reader.close()  # idempotent
    ring.close()
    with pytest.raises(ChannelError, match="channel frames: closed"):
        ring.publish(0.0)
    assert ring.seq == 1 and ring.name == "frames"

"""The latest-value slot (a seqlock), in one process: the stamps are set by hand."""

import numpy as np
import pytest

from juggle.ipc import ChannelError, Segment, Slot, record_dtype
from juggle.ipc.channels import new_prefix
from juggle.ipc.slot import READ_TRIES, slot_bytes

DT = record_dtype([("q", np.float64, (4,)), ("n", np.int64)])


@pytest.fixture
def owner():
    seg = Segment.create(f"{new_prefix()}-slot", slot_bytes(DT), "state")
    yield seg
    seg.unlink()


def _end(owner, writer):
    return Slot(Segment.attach(owner.name, "state"), DT, writer=writer)


@pytest.fixture
def writer(owner):
    end = _end(owner, True)
    yield end
    end.close()


@pytest.fixture
def reader(owner):
    end = _end(owner, False)
    yield end
    end.close()


def _publish(writer, k):
    writer.staging["q"] = k
    writer.staging["n"] = k
    return writer.publish(0.5 * k)


def test_nothing_before_the_first_publish(writer, reader):
    assert reader.seq == 0 and writer.seq == 0
    assert reader.read() is None
    assert reader.read_new(0) is None


def test_latest_value(writer, reader):
    for k in (1, 2, 3):
        assert _publish(writer, 10 * k) == k
    rec = reader.read()
    assert rec["seq"] == 3 and reader.seq == 3
    assert rec["t"] == 15.0 and rec["n"] == 30 and (rec["q"] == 30).all()


def test_read_is_a_copy(writer, reader):
    _publish(writer, 1)
    rec = reader.read()
    _publish(writer, 2)
    assert rec["seq"] == 1 and rec["n"] == 1 and (rec["q"] == 1).all()


def test_publish_of_a_given_record(writer, reader):
    rec = np.zeros(1, DT)
    rec["n"] = 5
    assert writer.publish(1.25, rec) == 1
    assert rec["seq"] == 1 and rec["t"] == 1.25  # stamped in place
    assert reader.read()["n"] == 5
    assert writer.publish(2.0, rec[0]) == 2  # a single record (np.void) too
    assert reader.read()["t"] == 2.0


def test_read_new_only_when_changed(writer, reader):
    _publish(writer, 1)
    rec = reader.read_new(0)
    assert rec is not None and rec["seq"] == 1
    assert reader.read_new(1) is None
    _publish(writer, 2)
    assert reader.read_new(1)["seq"] == 2
    assert reader.read_new(2) is None


def test_reader_cannot_publish(reader):
    with pytest.raises(ChannelError, match="channel state: this end only reads"):
        reader.publish(0.0)
    assert reader.seq == 0


def test_odd_stamp_retries_then_falls_back_to_the_previous_copy(owner, writer, reader):
    _publish(writer, 1)
    stamp = owner.array(np.uint64, 1, 0)
    stamp[0] = 3  # a writer in the middle of record 2 (preempted there)
    assert reader.read() is None  # nothing read before: nothing to fall back to
    assert reader.torn_retries == READ_TRIES and reader.busy == 1
    stamp[0] = 2  # (record 1 after all)
    first = reader.read()
    assert first["seq"] == 1 and reader.busy == 1
    stamp[0] = 3
    again = reader.read()  # stale: the previous copy, its old seq and t tell so
    assert again is not None and again["seq"] == 1 and again["n"] == 1
    assert reader.torn_retries == 2 * READ_TRIES and reader.busy == 2
    assert reader.read_new(1) is None  # seq 1 is still the latest complete one


class _Interfering:
    """Stands in for a reader's copy of the record bytes: the first ``times`` copies overlap
    a write.

    Each such copy returns torn bytes (the new ``q``, the old ``n``: what a copy that
    overlapped the write could hold) and lets the writer finish, so the stamp has changed by
    the time the reader checks it again."""

    def __init__(self, copy, writer, times):
        self.copy_bytes, self.writer, self.times = copy, writer, times

    def __call__(self):
        if not self.times:
            return self.copy_bytes()
        self.times -= 1
        torn = self.copy_bytes()
        rec = np.frombuffer(torn, dtype=self.writer.dtype)
        k = int(rec["n"][0]) + 1
        rec["q"] = k
        rec["seq"] = k
        _publish(self.writer, k)
        return torn


def test_changed_stamp_is_retried(writer, reader):
    _publish(writer, 1)
    reader._copy = _Interfering(reader._copy, writer, times=2)
    rec = reader.read()
    assert reader.torn_retries == 2
    assert rec["seq"] == 3 and rec["n"] == 3 and (rec["q"] == 3).all()  # whole, not torn


def test_writer_reattaching_continues_the_sequence(owner, writer, reader):
    for k in (1, 2):
        _publish(writer, k)
    writer.close()
    again = _end(owner, True)
    try:
        assert again.seq == 2
        assert _publish(again, 7) == 3
        assert reader.read()["seq"] == 3 and reader.read()["n"] == 7
    finally:
        again.close()


def test_writer_reattaching_after_a_crash_mid_write_rewrites_that_record(owner, writer, reader):
    _publish(writer, 1)
    owner.array(np.uint64, 1, 0)[0] = 3  # died while writing record 2
    writer.close()
    again = _end(owner, True)
    try:
        assert _publish(again, 9) == 2
        assert reader.read()["n"] == 9
    finally:
        again.close()


def test_closed_end_raises_channel_error(owner, writer, reader):
    _publish(writer, 1)
    reader.close()
    for use in (reader.read, lambda: reader.read_new(0), lambda: reader.seq):
        with pytest.raises(ChannelError, match="channel state: closed"):
            use()
    writer.close()
    with pytest.raises(ChannelError, match="channel state: closed"):
        _publish(writer, 2)
    reader.close()  # idempotent
    again = _end(owner, True)
    try:
        assert _publish(again, 2) == 2  # the failed publish took no seq
    finally:
        again.close()
    with pytest.raises(AttributeError):
        reader.no_such_attribute  # noqa: B018 (other missing attributes stay AttributeError)


def test_read_new_never_returns_an_old_record(owner, writer, reader):
    _publish(writer, 1)
    assert reader.read()["seq"] == 1
    _publish(writer, 2)
    owner.array(np.uint64, 1, 0)[0] = 5  # record 2 complete, the writer stuck inside record 3
    rec = reader.read_new(1)  # every try overlaps: read() falls back to record 1
    assert rec is None or rec["seq"] > 1

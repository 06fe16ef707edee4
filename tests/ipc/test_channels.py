"""The channel table, and the channels between processes: a flat-out writer in a spawned
process, and a reader here that must never see a torn record."""

import multiprocessing
import pickle
import time

import numpy as np
import pytest

from juggle.ipc import ChannelError, Ring, RingReader, Segment, Slot, record_dtype
from juggle.ipc.channels import (
    ChannelSpec,
    create_all,
    new_prefix,
    open_reader,
    open_writer,
    unlink_all,
)
from juggle.ipc.ring import ring_bytes
from juggle.ipc.slot import slot_bytes
from tests.ipc import writer_proc
from tests.ipc.writer_proc import CHECK_DTYPE, inconsistent

DT = record_dtype([("q", np.float64, (4,))])
SPECS = (ChannelSpec("state", DT), ChannelSpec("frames", DT, capacity=16))


def _exists(name):
    try:
        Segment.attach(name).close()
    except ChannelError:
        return False
    return True


@pytest.fixture
def table():
    """(prefix, segments) of SPECS, unlinked at the end."""
    prefix = new_prefix()
    segments = create_all(SPECS, prefix)
    yield prefix, segments
    unlink_all(segments)


def test_spec_is_a_picklable_value():
    slot, ring = SPECS
    assert not slot.is_ring and ring.is_ring
    assert slot.nbytes == slot_bytes(DT) and ring.nbytes == ring_bytes(DT, 16)
    assert slot.segment_name("juggle-1-abc") == "juggle-1-abc-state"
    assert pickle.loads(pickle.dumps(ring)) == ring


def test_new_prefix_is_unique_and_names_the_process():
    a, b = new_prefix(), new_prefix()
    assert a != b and a.startswith("juggle-") and a.split("-")[1].isdigit()


def test_create_all_and_open_the_ends(table):
    prefix, segments = table
    assert set(segments) == {"state", "frames"}
    assert all(seg.owner and _exists(seg.name) for seg in segments.values())
    slot, ring = SPECS
    w, r = open_writer(slot, prefix), open_reader(slot, prefix)
    rw, rr = open_writer(ring, prefix), open_reader(ring, prefix)
    try:
        assert isinstance(w, Slot) and w.writer and isinstance(r, Slot) and not r.writer
        assert isinstance(rw, Ring) and isinstance(rr, RingReader) and rr.capacity == 16
        w.publish(1.0)
        rw.publish(2.0)
        assert r.read()["t"] == 1.0 and rr.read()["t"].tolist() == [2.0]
        late = open_reader(ring, prefix, from_start=False)
        assert late.read().size == 0
        late.close()
    finally:
        for end in (w, r, rw, rr):
            end.close()


def test_unlink_all_removes_every_segment_idempotently(table):
    _, segments = table
    unlink_all(segments)
    unlink_all(segments)
    assert not any(_exists(seg.name) for seg in segments.values())


def test_open_without_the_table_names_the_channel():
    with pytest.raises(ChannelError, match="channel frames: no shared memory"):
        open_reader(SPECS[1], new_prefix())


def test_create_all_leaves_nothing_behind_on_failure():
    prefix = new_prefix()
    with pytest.raises(ChannelError, match="channel state: declared twice"):
        create_all([*SPECS, ChannelSpec("state", DT)], prefix)
    assert not any(_exists(spec.segment_name(prefix)) for spec in SPECS)


def test_create_all_refuses_a_table_that_exists(table):
    prefix, _ = table
    with pytest.raises(ChannelError, match="exists already"):
        create_all(SPECS, prefix)
    assert _exists(SPECS[0].segment_name(prefix))  # the existing table is untouched


# -- a writer in another process ---------------------------------------------------------------

SLOT_READS = 20_000  # the reader stops after at least these reads and SLOT_DISTINCT
SLOT_DISTINCT = 200  # distinct records (the writer really ran beside it) ...
SLOT_SECONDS = 60.0  # ... or after this long (a machine so loaded fails the distinct count)
RING_RECORDS = 100_000
RING_CAPACITY = 64


def _start_writer(spec, prefix, count):
    ctx = multiprocessing.get_context("spawn")
    stop, ready, done = ctx.Event(), ctx.Event(), ctx.Value("q", -1)
    proc = ctx.Process(target=writer_proc.publish_flat_out,
                       args=(spec, prefix, count, stop, ready, done), daemon=True)
    proc.start()
    assert ready.wait(30), "the writer process did not start"
    return proc, stop, done


def _stop(proc, stop):
    stop.set()
    proc.join(30)
    assert proc.exitcode == 0


def test_slot_between_processes_is_never_torn():
    spec = ChannelSpec("state", CHECK_DTYPE)
    prefix = new_prefix()
    segments = create_all([spec], prefix)
    reader = open_reader(spec, prefix)
    proc, stop, done = _start_writer(spec, prefix, 10**9)
    try:
        got = []
        nones_after_first = 0
        deadline = time.monotonic() + SLOT_SECONDS
        reads, distinct, last = 0, 0, -1
        while reads < SLOT_READS or distinct < SLOT_DISTINCT:
            reads += 1
            rec = reader.read()  # the previous copy again when every try overlapped a write
            if rec is not None:
                new = int(rec["seq"]) != last
                if reads <= SLOT_READS or new:  # past SLOT_READS only new ones (memory)
                    got.append(rec)
                if new:
                    distinct, last = distinct + 1, int(rec["seq"])
            elif got:
                nones_after_first += 1  # a torn stamp read as 0 (struct writes byte-wise)
            if time.monotonic() > deadline:
                break
    finally:
        _stop(proc, stop)
        final = reader.seq
        reader.close()
        unlink_all(segments)
    records = np.array(got, dtype=CHECK_DTYPE)
    assert inconsistent(records).size == 0
    assert nones_after_first == 0  # once there is a record, a read always gives one
    seqs = records["seq"].astype(np.int64)
    assert (np.diff(seqs) >= 0).all()  # never backwards
    assert len(np.unique(seqs)) >= SLOT_DISTINCT
    assert final == done.value and seqs[-1] <= final


def test_ring_between_processes_delivers_whole_records_in_order():
    spec = ChannelSpec("frames", CHECK_DTYPE, capacity=RING_CAPACITY)
    prefix = new_prefix()
    segments = create_all([spec], prefix)
    reader = open_reader(spec, prefix)
    proc, stop, done = _start_writer(spec, prefix, RING_RECORDS)
    try:
        while reader.head < 10 * RING_CAPACITY and proc.is_alive():
            time.sleep(0.001)  # let the writer lap the reader: overruns for sure
        parts = []
        while True:
            finished = not proc.is_alive()  # checked before the read: nothing comes after it
            parts.append(reader.read())
            if finished and reader.pending == 0:
                break
    finally:
        _stop(proc, stop)
        reader.close()
        unlink_all(segments)
    assert done.value == RING_RECORDS
    records = np.concatenate(parts)
    assert inconsistent(records).size == 0
    seqs = records["seq"].astype(np.int64)
    assert (np.diff(seqs) > 0).all()  # strictly increasing
    assert seqs[-1] == RING_RECORDS  # the last one always arrives
    assert reader.received == len(records)
    assert reader.received + reader.dropped == RING_RECORDS
    assert reader.dropped >= 9 * RING_CAPACITY

"""A single-writer latest-value slot (a seqlock): the channel for states.

Layout: a 64-byte header whose first word is the stamp, then one record. The writer makes the
stamp odd, copies the record in, and makes it even again (``stamp = 2 seq``). A reader reads
the stamp, copies the record and reads the stamp again; an odd or changed stamp means a write
overlapped the copy, and it tries again. The writer never waits for anyone.
"""

from __future__ import annotations

from struct import pack_into

import numpy as np

from juggle.ipc.end import ChannelEnd
from juggle.ipc.layout import HEADER_BYTES, ChannelError
from juggle.ipc.segment import Segment

READ_TRIES = 200  # overlapped copies before a read falls back to the previous one
_HEAD = "<Qd"  # a record's seq and t (packed into the writer's private staging bytes)


def slot_bytes(dtype: np.dtype) -> int:
    """Segment size [bytes] of a slot of records of ``dtype``."""
    return HEADER_BYTES + dtype.itemsize


class Slot(ChannelEnd):
    """The latest record of one writer. ``writer=True`` for the one process that writes.

    The stamp is read and written through a memoryview cast to ``Q`` (native uint64): one
    aligned 8-byte load or store, as a numpy uint64 view would be, at a third of the cost
    (``struct``'s ``<Q`` would move it byte by byte: a reader saw a half-written stamp, even
    0; tests/ipc/test_channels.py checks for that). The record's bytes move as one memoryview
    slice copy, cheaper than numpy's structured copy (a publish right after the writer's sleep
    costs about 9 us instead of 20); a torn copy of them is what the stamps catch."""

    _views = ("_buf", "_hdr", "_stamp")  # the views of the segment, dropped by close()

    def __init__(self, segment: Segment, dtype: np.dtype, writer: bool) -> None:
        self.segment = segment
        self.dtype = dtype
        self.writer = writer
        self._size = dtype.itemsize
        self._hdr = segment.array(np.uint64, 1, 0)  # the stamp, for tests and tools
        self._stamp = segment.bytes_view(0, 8).cast("Q")  # the stamp: single 8-byte accesses
        self._buf = segment.bytes_view(HEADER_BYTES, dtype.itemsize)  # the record's bytes
        self._seq = self._stamp[0] // 2  # a writer continues the count
        self.staging = np.zeros(1, dtype=dtype)  # the writer fills this, then publishes
        self._staging_mv = memoryview(self.staging.view(np.uint8))  # type: ignore[arg-type]
        self.torn_retries = 0  # reader: copies that overlapped a write
        self.busy = 0  # reads that fell back to the previous copy (writer preempted mid-write)
        self._last: np.void | None = None
        self._last_seq = 0

    @property
    def seq(self) -> int:
        """The sequence number of the latest complete record (0: none yet)."""
        return int(self._stamp[0]) // 2

    def publish(self, t: float, record: np.ndarray | None = None) -> int:
        """Write ``record`` (default: :attr:`staging`) with time ``t`` [s]; returns its seq."""
        if not self.writer:
            raise ChannelError(f"channel {self.name}: this end only reads")
        n = self._seq + 1
        if record is None:
            data = self._staging_mv
        else:
            arr = np.asarray(record).reshape(1)
            if arr.dtype != self.dtype:
                raise ChannelError(f"channel {self.name}: a record of another layout")
            data = memoryview(arr.view(np.uint8))  # type: ignore[arg-type]
        pack_into(_HEAD, data, 0, n, t)  # seq, t: the record's first two words (private)
        stamp = self._stamp
        stamp[0] = 2 * n - 1  # odd: writing
        self._buf[:] = data
        stamp[0] = 2 * n  # even: complete
        self._seq = n  # counted once written: a publish that failed (closed end) is not
        return n

    def _copy(self) -> bytearray:
        """The record's bytes, copied out of the segment."""
        return bytearray(self._buf)

    def read(self) -> np.void | None:
        """A copy of the latest complete record, or None if nothing was published yet.

        Never blocks: if every one of :data:`READ_TRIES` copies overlapped a write (the
        writer was preempted in the middle of one), it returns the previous consistent copy
        this end read (None if there is none) and counts it in :attr:`busy`; the caller sees
        the old ``seq`` and ``t``, i.e. a stale value."""
        return self._read()[0]

    def _read(self) -> tuple[np.void | None, int]:
        """(record, its seq): the newest consistent copy, or the fallback (see :meth:`read`)."""
        stamp = self._stamp
        for _ in range(READ_TRIES):
            s1 = stamp[0]
            if s1 == 0:
                return None, 0
            if s1 & 1:
                self.torn_retries += 1
                continue
            raw = self._copy()
            if stamp[0] == s1:
                out = np.frombuffer(raw, dtype=self.dtype)[0]
                self._last, self._last_seq = out, s1 // 2
                return out, s1 // 2
            self.torn_retries += 1
        self.busy += 1
        return (None, 0) if self._last is None else (self._last.copy(), self._last_seq)

    def read_new(self, after: int) -> np.void | None:
        """The latest record if its seq is above ``after``, else None (cheap when unchanged)."""
        if self._stamp[0] // 2 <= after:
            return None
        rec, seq = self._read()
        return rec if seq > after else None

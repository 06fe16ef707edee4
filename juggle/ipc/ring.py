"""A single-writer ring of records with sequence numbers: the channel for streams.

Layout: a 64-byte header (``head``: the seq of the latest complete record; ``capacity``), a
stamp per cell, then the cells. Record ``n`` (1, 2, ...) goes to cell ``(n - 1) % capacity``;
the writer sets the cell's stamp to ``2n - 1``, copies the record, sets the stamp to ``2n`` and
then ``head = n``. It never waits: a slow reader is overtaken.

Each :class:`RingReader` keeps its own cursor in its own process. A read copies the cells from
its cursor to ``head`` and checks every stamp before and after the copy: a cell the writer has
since reused is an **overrun**, dropped and counted (:attr:`RingReader.dropped`), never
returned torn. Cells are reused oldest first, so the lost records are the oldest of a read.
"""

from __future__ import annotations

import numpy as np

from juggle.ipc.end import ChannelEnd
from juggle.ipc.layout import HEADER_BYTES, ChannelError
from juggle.ipc.segment import Segment


class _End(ChannelEnd):
    _views = ("_hdr", "_stamps", "_cells")  # the views of the segment, deleted by close()


def _cells_offset(capacity: int) -> int:
    return HEADER_BYTES + -(-8 * capacity // 64) * 64


def ring_bytes(dtype: np.dtype, capacity: int) -> int:
    """Segment size [bytes] of a ring of ``capacity`` records of ``dtype``."""
    return _cells_offset(capacity) + dtype.itemsize * capacity


class Ring(_End):
    """The writing end of a ring (one per ring, in one process)."""

    def __init__(self, segment: Segment, dtype: np.dtype, capacity: int) -> None:
        if capacity < 2:
            raise ChannelError(f"channel {segment.label}: capacity {capacity} (at least 2)")
        self.segment = segment
        self.dtype = dtype
        self.capacity = capacity
        self._hdr = segment.array(np.uint64, 8, 0)
        if int(self._hdr[1]) not in (0, capacity):
            raise ChannelError(f"channel {segment.label}: capacity {capacity}, the segment "
                               f"says {int(self._hdr[1])}")
        self._hdr[1] = capacity
        self._stamps = segment.array(np.uint64, capacity, HEADER_BYTES)
        self._cells = segment.array(dtype, capacity, _cells_offset(capacity))
        self._seq = int(self._hdr[0])
        self.staging = np.zeros(1, dtype=dtype)  # fill this, then publish

    @property
    def seq(self) -> int:
        """The seq of the latest record written (0: none yet)."""
        return self._seq

    def publish(self, t: float, record: np.ndarray | None = None) -> int:
        """Append ``record`` (default: :attr:`staging`) stamped ``t`` [s]; returns its seq."""
        rec = self.staging if record is None else record
        n = self._seq + 1
        rec["seq"] = n
        rec["t"] = t
        i = (n - 1) % self.capacity
        self._stamps[i] = 2 * n - 1
        self._cells[i] = rec[0] if rec.ndim else rec
        self._stamps[i] = 2 * n
        self._hdr[0] = n
        self._seq = n  # counted once written: a publish that failed (closed end) is not
        return n


class RingReader(_End):
    """One reader's end of a ring: its cursor and its overrun count, private to its process.

    ``from_start=False`` starts at the records published after attaching."""

    def __init__(self, segment: Segment, dtype: np.dtype, capacity: int,
                 from_start: bool = True) -> None:
        self.segment = segment
        self.dtype = dtype
        self._hdr = segment.array(np.uint64, 8, 0)
        cap = int(self._hdr[1])
        if cap not in (0, capacity):
            raise ChannelError(f"channel {segment.label}: capacity {capacity}, the segment "
                               f"says {cap}")
        self.capacity = capacity
        self._stamps = segment.array(np.uint64, capacity, HEADER_BYTES)
        self._cells = segment.array(dtype, capacity, _cells_offset(capacity))
        self.next = 1 if from_start else int(self._hdr[0]) + 1  # the seq wanted next
        self.received = 0
        self.dropped = 0

    @property
    def head(self) -> int:
        """The seq of the latest complete record in the ring."""
        return int(self._hdr[0])

    @property
    def pending(self) -> int:
        """Records published and not yet read (some may be lost already)."""
        return max(0, int(self._hdr[0]) - self.next + 1)

    def read(self, limit: int | None = None) -> np.ndarray:
        """The records from the cursor on (oldest first, at most ``limit``), as an array copy
        of shape (K,); the cursor moves past them. Overwritten ones are counted as dropped."""
        head = int(self._hdr[0])
        first = self.next
        if head < first or (limit is not None and limit <= 0):
            return self._cells[:0].copy()
        if head - first + 1 > self.capacity:  # lapped: the oldest are gone for sure
            lost = head - self.capacity + 1 - first
            self.dropped += lost
            first += lost
        last = head if limit is None else min(head, first + limit - 1)
        seqs = np.arange(first, last + 1, dtype=np.uint64)
        idx = ((seqs - 1) % np.uint64(self.capacity)).astype(np.intp)
        want = 2 * seqs
        before = self._stamps[idx]  # fancy indexing copies
        data = self._cells[idx]
        after = self._stamps[idx]
        ok = (before == want) & (after == want)
        self.next = last + 1
        if ok.all():
            self.received += len(data)
            return data
        bad = np.flatnonzero(~ok)
        keep = int(bad[-1]) + 1  # overruns hit the oldest: keep the intact newest
        self.dropped += keep
        self.received += len(data) - keep
        return data[keep:]

    def latest(self) -> np.void | None:
        """A copy of the newest record (the cursor does not move), or None."""
        for _ in range(100):
            head = int(self._hdr[0])
            if head == 0:
                return None
            i = (head - 1) % self.capacity
            want = 2 * head
            if int(self._stamps[i]) != want:
                continue
            out = self._cells[i].copy()
            if int(self._stamps[i]) == want:
                return out
        return None

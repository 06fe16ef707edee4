"""The ends of a node's ring, specialised for frames: the same ring, cheaper per frame.

:class:`FrameRing` and :class:`FrameReader` are a :class:`~juggle.ipc.Ring` and a
:class:`~juggle.ipc.RingReader` of :data:`~juggle.hardware.canbus.frame.FRAME` records
with one more path each, for the few frames a CAN exchange moves at a time: the stamps and
the head are read and written through memoryviews cast to ``Q`` (single aligned 8-byte
accesses, as :class:`~juggle.ipc.Slot` does) and a frame's fields move with one
``struct`` call, instead of numpy's fancy indexing (about 3 us instead of 15 per read
here). The protocol is the ring's, unchanged (see :mod:`juggle.ipc.ring`): the writer sets
the cell's stamp to ``2n - 1``, writes record ``n``, sets the stamp to ``2n``, then
``head = n``; a reader keeps a record only if the stamp is ``2n`` before and after its
copy. Both paths interoperate with the plain ends (tests/hardware/canbus/test_rings.py).
"""

from __future__ import annotations

from juggle.hardware.canbus.frame import FRAME, RECORD
from juggle.ipc import Ring, RingReader, Segment
from juggle.ipc.layout import HEADER_BYTES
from juggle.ipc.ring import ring_bytes

FEW = 8  # frames pending up to which a reader takes the struct path (else numpy's batch read)
Frame = tuple[int, float, int, int, int, int, int, int]  # FRAME's fields, in order
_FAST = ("_head_q", "_stamp_q", "_raw")
_SIZE = FRAME.itemsize


def _views(segment: Segment, capacity: int) -> tuple[memoryview, memoryview, memoryview]:
    """The head and the stamps (cast to ``Q``) and the cells' bytes of a frame ring."""
    cells = ring_bytes(FRAME, capacity) - _SIZE * capacity
    return (segment.bytes_view(0, 8).cast("Q"),
            segment.bytes_view(HEADER_BYTES, 8 * capacity).cast("Q"),
            segment.bytes_view(cells, _SIZE * capacity))


class FrameRing(Ring):
    """The writing end of a node's ring (its node only)."""

    def __init__(self, segment: Segment, capacity: int) -> None:
        super().__init__(segment, FRAME, capacity)
        self._head_q, self._stamp_q, self._raw = _views(segment, capacity)

    def publish_frame(self, t: float, mono: int, arbitration_id: int, dlc: int, flags: int,
                      node: int, data: int) -> int:
        """Append one frame (the fields of :data:`FRAME` after ``seq``); returns its seq."""
        n = self._seq + 1
        i = (n - 1) % self.capacity
        stamps = self._stamp_q
        stamps[i] = 2 * n - 1
        RECORD.pack_into(self._raw, i * _SIZE, n, t, mono, arbitration_id, dlc, flags, node,
                         data)
        stamps[i] = 2 * n
        self._head_q[0] = n
        self._seq = n
        return n

    def close(self) -> None:
        for view in _FAST:  # the casts first: they pin the mapping
            vars(self).pop(view, None)
        super().close()


class FrameReader(RingReader):
    """One node's reading end of another node's ring."""

    def __init__(self, segment: Segment, capacity: int, from_start: bool = True) -> None:
        super().__init__(segment, FRAME, capacity, from_start=from_start)
        self._head_q, self._stamp_q, self._raw = _views(segment, capacity)
        self._few = min(FEW, capacity)

    @property
    def waiting(self) -> bool:
        """Whether frames were published past the cursor (one 8-byte load)."""
        return self._head_q[0] >= self.next

    def frames(self) -> list[Frame]:
        """The frames from the cursor on, oldest first, as tuples of :data:`FRAME`'s fields;
        the cursor moves past them. Overwritten ones are dropped and counted in
        :attr:`dropped`, as :meth:`read` does (the lost ones are the oldest)."""
        head = self._head_q[0]
        first = self.next
        if head < first:
            return []
        if head - first + 1 > self._few:
            return self.read().tolist()
        out: list[Frame] = []
        stamps, raw, cap = self._stamp_q, self._raw, self.capacity
        for n in range(first, head + 1):
            i = (n - 1) % cap
            want = 2 * n
            before = stamps[i]
            rec = RECORD.unpack_from(raw, i * _SIZE)
            if before != want or stamps[i] != want:  # overwritten: it and all before it
                self.dropped += len(out) + 1
                out.clear()
            else:
                out.append(rec)
        self.next = head + 1
        self.received += len(out)
        return out

    def close(self) -> None:
        for view in _FAST:
            vars(self).pop(view, None)
        super().close()

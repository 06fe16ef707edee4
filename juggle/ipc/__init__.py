"""Lock-free channels over shared memory: latest-value slots and streaming rings.

- :class:`~juggle.ipc.slot.Slot`: one writer, any readers, the latest record (a seqlock).
- :class:`~juggle.ipc.ring.Ring`: one writer, readers with their own cursors; a reader that
  falls more than the capacity behind loses the oldest records and counts them.
- :class:`~juggle.ipc.segment.Segment`: one ``multiprocessing.shared_memory`` block; the
  supervisor creates and unlinks every one, the processes attach.

Every record carries a sequence number ``seq`` (1, 2, ... per channel) and a timestamp ``t``
[s] (see :func:`~juggle.ipc.layout.record_dtype`). Readers never write to shared memory, so
they cannot block or slow the writer.

**Memory ordering.** The writers use plain stores in program order and the readers check a
sequence stamp before and after copying. That is correct on x86-64 (total store order: stores
are seen in order, loads are not reordered with other loads), the only architecture this
module accepts without a warning. On weakly ordered CPUs (ARM, POWER, RISC-V) a reader could
see a torn record that passes the stamp check, because Python has no memory fences; see
:func:`~juggle.ipc.segment.memory_ordering_ok`.
"""

from juggle.ipc.layout import ChannelError, record_dtype
from juggle.ipc.ring import Ring, RingReader
from juggle.ipc.segment import Segment, memory_ordering_ok
from juggle.ipc.slot import Slot

__all__ = ["ChannelError", "Ring", "RingReader", "Segment", "Slot", "memory_ordering_ok",
           "record_dtype"]

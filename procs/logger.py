"""The logger process: every logged ring to disk, as it happens.

Each ring of :data:`juggle.runtime.records.LOGGED` is appended to ``<run>/<channel>.bin`` (raw
records, layout in ``channels.json``), whole; each slot of
:data:`~juggle.runtime.records.SAMPLED` is sampled every cycle (its newest record when it
changed). Writes are unbuffered, so after a ``kill -9`` of any
process the log up to that moment is on disk; ``events.jsonl`` gets the phase events, the
decided throws and the supervisor's notes as JSON lines. It drains the rings every 20 ms and
once more after the others have stopped (the supervisor's ``flush``).
"""

from __future__ import annotations

import numpy as np

from juggle.runtime.clock import LoopClock
from juggle.runtime.logfiles import LogWriter
from juggle.runtime.node import Node
from juggle.runtime.records import FLUSH, LOGGED, SAMPLED

PERIOD = 0.02  # [s]


def run(node: Node) -> None:
    rt = node.cfg.runtime
    readers = {name: node.reader(name) for name in LOGGED}
    slots = {name: node.reader(name) for name in SAMPLED}
    seen = dict.fromkeys(SAMPLED, 0)
    writer = LogWriter(node.ctx.run_dir, (*LOGGED, *SAMPLED))
    if not node.ready(rt.start_timeout):
        writer.close()
        return
    clock = LoopClock(node.clock, PERIOD, spin=0.0)
    try:
        while node.command() != FLUSH and node.parent_alive:
            clock.wait()
            _drain(node, readers, writer)
            _sample(slots, seen, writer)
        _drain(node, readers, writer)
        _sample(slots, seen, writer)
    finally:
        writer.close()


def _drain(node: Node, readers: dict, writer: LogWriter) -> None:
    for name, reader in readers.items():
        recs = reader.read()
        if len(recs):
            writer.write(name, recs)
    node.set(records=writer.records, dropped=sum(r.dropped for r in readers.values()),
             bytes=writer.bytes, files=len(readers))
    node.beat()


def _sample(slots: dict, seen: dict[str, int], writer: LogWriter) -> None:
    for name, slot in slots.items():
        rec = slot.read_new(seen[name])
        if rec is not None:
            seen[name] = int(rec["seq"])
            writer.write(name, np.asarray(rec).reshape(1))

"""The foxglove process: the run's channels, live, to Foxglove viewers (``juggle run
--foxglove``).

It reads the rings the export reads (:data:`juggle.foxglove.topics.CHANNELS`) and samples the
``truth`` and ``joints`` slots, as the logger does, and hands the records to
:class:`juggle.foxglove.live.LiveStream` every 20 ms. It writes no channel but its status:
nothing on the control path waits for it, and the supervisor notes its death or stall and
goes on without it.
"""

from __future__ import annotations

import numpy as np

from juggle.foxglove.live import LiveStream
from juggle.foxglove.topics import CHANNELS
from juggle.runtime.clock import LoopClock
from juggle.runtime.node import Node

PERIOD = 0.02  # [s]
SLOTS = ("truth", "joints")


def run(node: Node) -> None:
    rt = node.cfg.runtime
    rings = {c: node.reader(c) for c in CHANNELS if c not in SLOTS}
    slots = {c: node.reader(c) for c in SLOTS}
    seen = dict.fromkeys(SLOTS, 0)
    stream = LiveStream(node.cfg)  # a port in use: a fault before ready
    node.set(port=stream.port)
    try:
        if not node.ready(rt.start_timeout):
            return
        clock = LoopClock(node.clock, PERIOD, spin=0.0)
        while node.running:
            clock.wait()
            stream.static(node.clock.now())
            for name in CHANNELS:
                if name in slots:
                    rec = slots[name].read_new(seen[name])
                    if rec is not None:
                        seen[name] = int(rec["seq"])
                        stream.publish(name, np.asarray(rec).reshape(1))
                    continue
                recs = rings[name].read()
                if len(recs):
                    stream.publish(name, recs)
            node.set(port=stream.port, messages=stream.messages, thinned=stream.thinned,
                     dropped=sum(r.dropped for r in rings.values()),
                     slow_viewers=stream.slow_viewers)
            node.beat()
    finally:
        stream.close()

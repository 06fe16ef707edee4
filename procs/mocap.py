"""The mocap process: frames of unlabeled markers into the ``frames`` ring.

Source ``sim``: the simulated cameras. At ``mocap.rate_hz`` it exposes the true ball positions
that the sim process publishes (``truth``) through :class:`juggle.sim.mocap.SimMocap` (noise,
dropout, latency) and publishes each frame when its delivery time comes. The fault injection
``runtime.inject: mocap_nan`` turns every marker to NaN from ``runtime.inject_at`` on.
"""

from __future__ import annotations

import numpy as np

from juggle.runtime.clock import LoopClock
from juggle.runtime.codec import encode_frame
from juggle.runtime.node import Node
from juggle.sim.mocap import SimMocap


def run(node: Node) -> None:
    cfg, rt = node.cfg, node.cfg.runtime
    mocap = SimMocap(cfg, np.random.default_rng([cfg.sim.seed, 0x6D6F636170]))
    truth = node.reader("truth")
    frames = node.writer("frames")
    if not node.ready(rt.start_timeout):
        return
    clock = LoopClock(node.clock, mocap.period, spin=0.0)
    stale = 0
    poison = rt.inject == "mocap_nan"
    while node.running:
        clock.wait()
        rec = truth.read()
        now = node.clock.now()
        if rec is None:
            stale += 1
        else:
            n = int(rec["n"])
            mocap.expose(float(rec["t_sim"]), np.array(rec["pos"][:n]))
        for frame in mocap.delivered(now):
            markers = frame.markers
            if poison and now >= rt.inject_at:
                markers = np.full((max(1, len(markers)), 3), np.nan)
            encode_frame(frames.staging, frame.t, markers)
            frames.publish(node.clock.now())
        node.set(frames=mocap.frames, delivered=frames.seq, truth_stale=stale)
        node.beat()

"""The mocap process: frames of unlabeled markers into the ``frames`` ring.

Source ``sim``: the simulated cameras. It watches the true ball positions that the sim process
publishes (``truth``, every physics step) and, each time the simulated time passes the next
frame time of ``mocap.rate_hz``, exposes them through :class:`juggle.sim.mocap.SimMocap`
(noise, dropout, latency); a frame is published when its delivery time (simulated) comes.
The fault injection ``runtime.inject: mocap_nan`` turns every marker to NaN from
``runtime.inject_at`` on.

Either source's markers pass the plausibility gate (:class:`juggle.tracking.gate.MarkerGate`:
finite, inside the tracking volume, within reach of a recent frame) before they are published;
the gate's and the NatNet receiver's rejection counters are this process's status.
"""

from __future__ import annotations

import time

import numpy as np

from juggle.runtime.clock import LoopClock
from juggle.runtime.codec import encode_frame
from juggle.runtime.node import Node
from juggle.sim.mocap import SimMocap
from juggle.tracking.gate import MarkerGate

POLL = 0.001  # [s] how often the simulated cameras look at the sim's newest state
NATNET_POLL = 0.002  # [s] the longest wait for a datagram (then the heartbeat)


def run(node: Node) -> None:
    if node.cfg.runtime.mocap_source == "natnet":
        _run_natnet(node)
        return
    cfg, rt = node.cfg, node.cfg.runtime
    mocap = SimMocap(cfg, np.random.default_rng([cfg.sim.seed, 0x6D6F636170]))
    truth = node.reader("truth")
    frames = node.writer("frames")
    gate = MarkerGate.from_config(cfg)
    if not node.ready(rt.start_timeout):
        return
    clock = LoopClock(node.clock, POLL, spin=0.0)
    stale = 0
    poison = rt.inject == "mocap_nan"
    t_sim = 0.0
    while node.running:
        clock.wait()
        rec = truth.read()
        now = node.clock.now()
        if rec is None:
            stale += 1
        elif float(rec["t_sim"]) > t_sim:
            t_sim = float(rec["t_sim"])
            if mocap.due(t_sim):  # the shutter opens on simulated time
                n = int(rec["n"])
                mocap.expose(t_sim, np.array(rec["pos"][:n]))
        for frame in mocap.delivered(t_sim):
            markers = frame.markers
            if poison and now >= rt.inject_at:
                markers = np.full((max(1, len(markers)), 3), np.nan)
            encode_frame(frames.staging, frame.t, gate.filter(frame.t, markers))
            frames.publish(node.clock.now())
        node.set(frames=mocap.frames, delivered=frames.seq, truth_stale=stale,
                 **gate_stats(gate))
        node.beat()


def gate_stats(gate: MarkerGate) -> dict[str, float]:
    g = gate.counts
    return {"implausible_outside": g.outside, "implausible_jump": g.jump}


def _run_natnet(node: Node) -> None:
    """Source ``natnet``: frames from a NatNet server (Motive, or the sim process's cameras),
    through the capture-to-world transform, stamped with their exposure time."""
    from juggle.hardware.natnet.client import NatNetClient
    from juggle.hardware.natnet.errors import ConnectTimeoutError
    from juggle.hardware.natnet.receiver import REJECT_REASONS
    from juggle.hardware.natnet.settings import capture_transform, client_config

    cfg, rt, n = node.cfg, node.cfg.runtime, node.cfg.natnet
    transform = capture_transform(cfg)
    frames = node.writer("frames")
    gate = MarkerGate.from_config(cfg)
    client_cfg = client_config(cfg)
    if not node.ready(rt.start_timeout):
        return
    with NatNetClient(client_cfg, clock=node.clock.now) as client:
        try:
            client.connect(n.connect_timeout)
        except ConnectTimeoutError as exc:
            node.fault(f"NatNet: {exc}"[:150])
            while node.running:  # keep beating: the supervisor stops the run
                node.beat()
                time.sleep(0.01)
            return
        poison = rt.inject == "mocap_nan"
        while node.running:
            for f in client.poll(NATNET_POLL):
                markers = f.in_world(transform)
                if poison and node.clock.now() >= rt.inject_at:
                    markers = np.full((max(1, len(markers)), 3), np.nan)
                encode_frame(frames.staging, f.t_exposure,
                             gate.filter(f.t_exposure, markers))
                frames.publish(node.clock.now())
            c = client.counts
            node.set(frames=c.frames, delivered=frames.seq, bad_packets=c.dropped,
                     missed=c.missed, resets=c.resets, **gate_stats(gate),
                     **{k: getattr(c, k) for k in REJECT_REASONS})
            node.beat()

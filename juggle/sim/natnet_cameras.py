"""The simulated cameras as a NatNet server: what `runtime.mocap_source: natnet` streams.

The sim process exposes the visible balls at ``mocap.rate_hz`` through
:class:`~juggle.sim.mocap.SimMocap` (noise, dropout, latency, on simulated time), turns each
delivered frame from the world into Motive's frame (the inverse of the configured
capture-to-world transform, :func:`juggle.io.takes.world_transform`) and sends it with a
:class:`~juggle.hardware.natnet.emitter.NatNetEmitter` to the clients that connected, exposure
time included; the mocap process then takes the lab's path (client, decoder, transform).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from juggle.config.schema import Config
from juggle.hardware.natnet.emitter import NatNetEmitter
from juggle.hardware.natnet.protocol import Version
from juggle.hardware.natnet.settings import capture_transform
from juggle.sim.mocap import SimMocap


class NatNetCameras:
    """Simulated cameras serving NatNet. Call :meth:`step` every physics step, :meth:`flush`
    after a batch of steps (sends the frames whose delivery time has come, serves requests)."""

    def __init__(self, cfg: Config, rng: np.random.Generator, clock: Callable[[], float]
                 ) -> None:
        n = cfg.natnet
        self.mocap = SimMocap(cfg, rng)
        self.to_capture = np.linalg.inv(capture_transform(cfg))
        self.emitter = NatNetEmitter(host=n.server, command_port=n.command_port,
                                     version=Version.parse(n.version),
                                     rate_hz=cfg.mocap.rate_hz, clock=clock)
        self.sent = 0

    def step(self, t: float, positions: Callable[[], np.ndarray]) -> None:
        """At simulated time ``t`` [s]: expose the balls (``positions()``: (B, 3) [m], world)
        if a frame is due."""
        if self.mocap.due(t):
            self.mocap.expose(t, positions())

    def flush(self, t: float) -> None:
        """Send the frames delivered by ``t`` [s] in Motive's frame; answer the clients."""
        for frame in self.mocap.delivered(t):
            m = frame.markers
            capture = m @ self.to_capture[:3, :3].T + self.to_capture[:3, 3]
            self.sent += self.emitter.send_markers(capture, t_exposure=frame.t)
        self.emitter.serve()

    def close(self) -> None:
        self.emitter.close()

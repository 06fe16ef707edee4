"""Simulated motion capture: the balls as unlabeled, noisy markers at a fixed frame rate.

Each frame holds one marker per visible ball (in play and not dropped out), in a random order,
with zero-mean Gaussian noise of standard deviation ``mocap.noise_std`` per axis (the paper:
diag(0.002^2, 0.002^2, 0.004^2) m^2). A frame is exposed at its timestamp and delivered
``mocap.latency`` later; each ball's marker is missing with probability ``mocap.dropout``.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from juggle.config.schema import Config


@dataclass(frozen=True)
class MocapFrame:
    """A frame: exposure time ``t`` [s] and unlabeled markers (M, 3) [m]."""

    t: float
    markers: np.ndarray


class SimMocap:
    """Frames of the simulated balls; call :meth:`expose` at every frame time."""

    def __init__(self, cfg: Config, rng: np.random.Generator) -> None:
        m = cfg.mocap
        self.period = 1.0 / m.rate_hz
        self.std = np.array(m.noise_std, dtype=float)
        self.latency = m.latency
        self.dropout = m.dropout
        self.rng = rng
        self.next_time = 0.0
        self._queue: deque[tuple[float, MocapFrame]] = deque()
        self.frames = 0

    def due(self, t: float) -> bool:
        """True when a frame should be exposed at time ``t`` [s]."""
        return t >= self.next_time - 1e-9

    def expose(self, t: float, positions: np.ndarray) -> None:
        """Expose a frame at ``t`` [s] of the true ball positions (B, 3) [m] that are visible."""
        n = positions.shape[0]
        keep: np.ndarray = np.ones(n, dtype=bool)
        if self.dropout > 0.0:
            keep = np.asarray(self.rng.random(n) >= self.dropout)
        pts = positions[keep] + self.rng.normal(0.0, 1.0, (int(keep.sum()), 3)) * self.std
        pts = pts[self.rng.permutation(pts.shape[0])]
        self._queue.append((t + self.latency, MocapFrame(t, pts)))
        self.frames += 1
        self.next_time += self.period

    def delivered(self, t: float) -> list[MocapFrame]:
        """Frames whose delivery time has come by ``t`` [s], oldest first."""
        out = []
        while self._queue and self._queue[0][0] <= t + 1e-9:
            out.append(self._queue.popleft()[1])
        return out

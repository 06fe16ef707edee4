"""The plausibility gate: markers no ball can have produced never reach the tracker.

A finite marker passes when it is inside the tracking volume (``tracking.volume_min/max``)
and reachable: within ``max_speed * dt + margin`` of a marker of one of the last few frames
(``dt`` the time between the two frames). A marker that appears out of nowhere (a reflection, a
corrupt coordinate inside the volume) is held back; if it is still there in the next frame it
is reachable from itself and passes, so a ball that comes out of an occlusion is delayed one
frame, a one-frame ghost never passes. After a gap longer than ``memory_s`` (the stream's start,
an outage) there is nothing to compare with and every marker inside the volume passes.
Non-finite rows are passed on as they are: the tracker rejects them and the tracking process
counts frames of them, a run of which stops the run (``runtime.invalid_frames``).

Used by the mocap process on every frame it publishes (Motive's or the simulated cameras'), by
the lockstep simulation on every frame it tracks and by ``juggle mocap listen``; the counts
are in the mocap process's status and the run summary.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from juggle.config.schema import Config

MEMORY_FRAMES = 3  # frames of markers a new marker is compared with


@dataclass(frozen=True)
class GateCounts:
    """Markers seen and rejected, by reason: ``outside`` (outside the tracking volume,
    e.g. 1e30 m), ``jump`` (inside it but out of reach of every marker of the recent frames).
    ``nonfinite``: NaN or infinite rows, passed on to the tracker (not rejected here).
    ``frames``: frames filtered; ``bad_frames``: frames whose time was not finite or not after
    the previous one (only the volume is checked; the tracker rejects such frames)."""

    frames: int = 0
    markers: int = 0
    nonfinite: int = 0
    outside: int = 0
    jump: int = 0
    bad_frames: int = 0

    @property
    def implausible(self) -> int:
        """Finite markers rejected (outside the volume or out of reach)."""
        return self.outside + self.jump


class MarkerGate:
    """Filters each frame's markers; see the module documentation.

    Args:
        volume_min, volume_max: (3,) [m] corners of the tracking volume (world frame).
        max_speed: the fastest a ball moves [m/s]. margin: [m] added to the reach (noise,
            marker jitter). memory_s: [s] how far back frames are compared with.
    """

    def __init__(self, volume_min: object, volume_max: object, max_speed: float,
                 margin: float = 0.03, memory_s: float = 0.1) -> None:
        lo = np.asarray(volume_min, dtype=float).reshape(3)
        hi = np.asarray(volume_max, dtype=float).reshape(3)
        self._lo, self._hi = lo.tolist(), hi.tolist()
        self.max_speed, self.margin, self.memory_s = float(max_speed), float(margin), memory_s
        self._recent: list[tuple[float, list[list[float]]]] = []  # (t, in-volume markers)
        self._t: float | None = None
        self._c = {f.name: 0 for f in fields(GateCounts)}

    @classmethod
    def from_config(cls, cfg: Config) -> MarkerGate:
        tr = cfg.tracking
        return cls(tr.volume_min, tr.volume_max, tr.max_speed, tr.gate_margin)

    @property
    def counts(self) -> GateCounts:
        return GateCounts(**self._c)

    def filter(self, t: float, markers: np.ndarray) -> np.ndarray:
        """The plausible and the non-finite rows of ``markers`` (M, 3) [m] of the frame at
        ``t`` [s], in their order (a new array when some were rejected)."""
        c = self._c
        c["frames"] += 1
        m = np.asarray(markers, dtype=float).reshape(-1, 3)
        c["markers"] += len(m)
        (x0, y0, z0), (x1, y1, z1) = self._lo, self._hi
        inside: list[int] = []
        nonfinite: list[int] = []
        rows = m.tolist()
        for i, (x, y, z) in enumerate(rows):
            if x0 <= x <= x1 and y0 <= y <= y1 and z0 <= z <= z1:  # NaN compares False
                inside.append(i)
            elif math.isfinite(x) and math.isfinite(y) and math.isfinite(z):
                c["outside"] += 1
            else:
                nonfinite.append(i)
        c["nonfinite"] += len(nonfinite)
        keep = inside
        if not (math.isfinite(t) and (self._t is None or t > self._t)):
            c["bad_frames"] += 1
        else:
            recent = [(tk, pk) for tk, pk in self._recent if t - tk <= self.memory_s]
            if recent:
                keep = [i for i in inside if self._reachable(rows[i], t, recent)]
                c["jump"] += len(inside) - len(keep)
            recent.append((t, [rows[i] for i in inside]))
            self._recent = recent[-MEMORY_FRAMES:]
            self._t = t
        if len(keep) + len(nonfinite) == len(m):
            return m
        return m[sorted(keep + nonfinite)] if nonfinite else m[keep]

    def _reachable(self, p: list[float], t: float,
                   recent: list[tuple[float, list[list[float]]]]) -> bool:
        x, y, z = p
        for tk, pk in recent:
            r = self.max_speed * (t - tk) + self.margin
            r2 = r * r
            for qx, qy, qz in pk:
                dx, dy, dz = x - qx, y - qy, z - qz
                if dx * dx + dy * dy + dz * dz <= r2:
                    return True
        return False

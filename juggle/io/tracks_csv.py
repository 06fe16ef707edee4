"""The per-frame track table that ``juggle track`` writes.

One row per frame and confirmed ball: ``t,track_id,phase,x,y,z,vx,vy,vz,td_t,td_x,td_y`` with the
filtered position [m] and velocity [m/s] and, while the ball is in flight and will cross the
catch plane descending, the predicted crossing time [s] and point [m] (empty otherwise).
"""

from __future__ import annotations

import csv
from collections.abc import Iterable
from pathlib import Path

from juggle.tracking.events import TrackerOutput

COLUMNS = ("t", "track_id", "phase", "x", "y", "z", "vx", "vy", "vz", "td_t", "td_x", "td_y")


def write_tracks_csv(path: str | Path, outputs: Iterable[TrackerOutput]) -> int:
    """Write the table of accepted frames; returns the number of rows written."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    rows = 0
    with p.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(COLUMNS)
        for out in outputs:
            if not out.accepted:
                continue
            for b in out.balls:
                td = b.touchdown
                tail = ([f"{td.t:.4f}", f"{td.position[0]:.4f}", f"{td.position[1]:.4f}"]
                        if td is not None else ["", "", ""])
                w.writerow([f"{out.t:.4f}", b.id, b.phase.value,
                            *(f"{v:.4f}" for v in b.position), *(f"{v:.4f}" for v in b.velocity),
                            *tail])
                rows += 1
    return rows

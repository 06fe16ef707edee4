"""Which ball to catch (paper III-C): the one flying to the robot the longest, if reachable."""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from juggle.tracking.ballistics import Touchdown
from juggle.tracking.events import BallState
from juggle.tracking.phases import Phase


def point_in_polygon(x: float, y: float, polygon: np.ndarray) -> bool:
    """True if (x, y) [m] is inside the simple polygon (V, 2) (boundary counts as inside)."""
    inside = False
    pts = polygon.tolist() if isinstance(polygon, np.ndarray) else polygon
    n = len(pts)
    for i in range(n):
        x0, y0 = pts[i]
        x1, y1 = pts[(i + 1) % n]
        if (y0 > y) != (y1 > y):
            xc = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
            if xc == x:
                return True
            if xc > x:
                inside = not inside
        elif y0 == y1 == y and min(x0, x1) <= x <= max(x0, x1):
            return True
    return inside


def select_ball(balls: Iterable[BallState], now: float,
                workspace: np.ndarray) -> tuple[int, Touchdown] | None:
    """The ball labelled Flight to Robot the longest whose predicted touchdown (still ahead at
    ``now`` [s]) lies in the ``workspace`` polygon (V, 2) on the catch plane; else None."""
    best: BallState | None = None
    for ball in balls:
        td = ball.touchdown
        if ball.phase is not Phase.FLIGHT_TO_ROBOT or td is None or td.t <= now:
            continue
        if not point_in_polygon(float(td.position[0]), float(td.position[1]), workspace):
            continue
        if best is None or ball.phase_since < best.phase_since:
            best = ball
    if best is None:
        return None
    assert best.touchdown is not None
    return best.id, best.touchdown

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


class Workspace:
    """The reachable region on the catch plane: a simple polygon (V, 2) [m].

    A convex counter-clockwise polygon is tested with its edge half-planes (one cross product
    per edge), any other with :func:`point_in_polygon`.
    """

    def __init__(self, polygon: np.ndarray) -> None:
        self.polygon = np.asarray(polygon, dtype=float)
        pts = self.polygon.tolist()
        n = len(pts)
        self._edges = [(x0, y0, x1 - x0, y1 - y0)
                       for (x0, y0), (x1, y1) in zip(pts, pts[1:] + pts[:1], strict=True)]
        self._convex = all(
            ex * fy - ey * fx >= 0.0
            for (_, _, ex, ey), (_, _, fx, fy) in zip(self._edges, self._edges[1:]
                                                      + self._edges[:1], strict=True)
        ) and n >= 3

    def contains(self, x: float, y: float) -> bool:
        """True if (x, y) [m] lies inside or on the boundary."""
        if not self._convex:
            return point_in_polygon(x, y, self.polygon)
        return all(ex * (y - y0) - ey * (x - x0) >= 0.0 for x0, y0, ex, ey in self._edges)


def share_inside(points: np.ndarray, polygon: np.ndarray | Workspace) -> float:
    """Fraction of ``points`` (N, 2) [m] inside the convex ``polygon`` (V, 2) [m] (NaN for no
    points)."""
    ws = polygon if isinstance(polygon, Workspace) else Workspace(np.asarray(polygon, float))
    if len(points) == 0:
        return float("nan")
    return float(np.mean([ws.contains(float(x), float(y)) for x, y in points]))


def select_ball(balls: Iterable[BallState], now: float,
                workspace: np.ndarray | Workspace) -> tuple[int, Touchdown] | None:
    """The ball labelled Flight to Robot the longest whose predicted touchdown (still ahead at
    ``now`` [s]) lies in the ``workspace`` polygon (V, 2) on the catch plane; else None."""
    ws = workspace if isinstance(workspace, Workspace) else Workspace(workspace)
    best: BallState | None = None
    for ball in balls:
        td = ball.touchdown
        if ball.phase is not Phase.FLIGHT_TO_ROBOT or td is None or td.t <= now:
            continue
        if not ws.contains(float(td.position[0]), float(td.position[1])):
            continue
        if best is None or ball.phase_since < best.phase_since:
            best = ball
    if best is None:
        return None
    assert best.touchdown is not None
    return best.id, best.touchdown

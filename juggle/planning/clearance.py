"""How close two balls in flight come: the clearance model of collision-aware throwing (issue 17).

The paper names ball-ball collisions as the failure that shapes its results (section IV-B: at
0.5 Hz "robot and partner throw simultaneously, causing opposing ballistic trajectories to cross
the workspace center at the same time") and leaves them. Planning around them starts with the
distance between the robot's thrown ball and every other ball's predicted path.

Two balls in free flight under the same gravity have a relative motion that is a straight line
at constant velocity: in ``p_a(t) - p_b(t)`` the ``g t^2 / 2`` terms leave only a part linear in
``t``. Their closest approach over the time both are in flight is therefore the distance of a
line from the origin, in closed form (:func:`closest_approach`). Air drag bends that line by a
few millimetres over a flight of a second (balls.drag_k ~ 0.01 1/m), well inside the margins of
:func:`required_clearance`.

The funnel is the other thing a ball in flight can meet: while the arm catches one ball, carries
and throws it, the balls it is not catching must stay clear of the funnel. Its path is known at
sample times only (the planned joint trajectory through the forward kinematics), so
:func:`moving_approaches` takes the least distance over samples; the funnel counts as a sphere
(:data:`FUNNEL_REACH` about :data:`FUNNEL_CENTRE` up its axis) that holds its walls.

Positions [m], velocities [m/s], times [s]; gravity along -z.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from juggle.tracking.ballistics import GRAVITY

# The funnel as a sphere: its walls (juggle/model/assets/wam4_funnel.xml, boxes 0.03-0.085 m
# from the axis up to 0.09 m above the funnel origin) lie within FUNNEL_REACH of the point
# FUNNEL_CENTRE up the axis from the origin.
FUNNEL_CENTRE = 0.04  # [m]
FUNNEL_REACH = 0.1  # [m]


@dataclass(frozen=True)
class BallPath:
    """A ball in free flight: at time ``t0`` at ``p0`` (3,) with velocity ``v0`` (3,), until
    ``t_end`` (it is caught, lands or leaves the scene then); ``std``: the standard deviation
    of the predicted position [m] (what :func:`required_clearance` adds for it);
    ``predicted``: a throw not made yet (the partner's next, from its rhythm), not a ball the
    tracker sees."""

    t0: float
    p0: np.ndarray
    v0: np.ndarray
    t_end: float
    std: float = 0.0
    predicted: bool = False

    def position(self, t: float) -> np.ndarray:
        """(3,) position at time ``t`` (extrapolated outside [t0, t_end])."""
        dt = t - self.t0
        return self.p0 + self.v0 * dt + 0.5 * GRAVITY * dt * dt

    def _linear(self) -> tuple[np.ndarray, np.ndarray]:
        """(c0, c1) with ``position(t) = c0 + c1 t + g t^2 / 2`` (3,) each."""
        t0 = self.t0
        c1 = self.v0 - GRAVITY * t0
        c0 = self.p0 - self.v0 * t0 + 0.5 * GRAVITY * t0 * t0
        return c0, c1


def closest_approach(a: BallPath, b: BallPath) -> tuple[float, float]:
    """The least centre distance [m] of ``a`` and ``b`` while both fly, and when [s]; (inf,
    nan) if their flight times do not overlap."""
    ts, te = max(a.t0, b.t0), min(a.t_end, b.t_end)
    if not te >= ts:
        return math.inf, math.nan
    (a0, a1), (b0, b1) = a._linear(), b._linear()
    r0, r1 = a0 - b0, a1 - b1  # relative position r0 + r1 t: gravity cancels
    speed2 = float(r1 @ r1)
    t = ts if speed2 == 0.0 else min(max(-float(r0 @ r1) / speed2, ts), te)
    return float(np.linalg.norm(r0 + r1 * t)), float(t)


def closest_approaches(a: list[BallPath], b: list[BallPath]) -> np.ndarray:
    """(len(a), len(b)) least centre distances [m] of every pair while both fly
    (:func:`closest_approach` for all pairs at once; inf where the flights do not overlap)."""
    if not a or not b:
        return np.full((len(a), len(b)), math.inf)
    return approaches(*coefficients(a), *coefficients(b))


Coefficients = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def coefficients(paths: list[BallPath]) -> Coefficients:
    """(c0 (n, 3), c1 (n, 3), t0 (n,), t_end (n,)) of ``paths``: ``position(t) = c0 + c1 t +
    g t^2 / 2`` while ``t0 <= t <= t_end``."""
    lin = [p._linear() for p in paths]
    return (np.array([c[0] for c in lin]), np.array([c[1] for c in lin]),
            np.array([p.t0 for p in paths]), np.array([p.t_end for p in paths]))


def approaches(a0: np.ndarray, a1: np.ndarray, ta: np.ndarray, ea: np.ndarray,
               b0: np.ndarray, b1: np.ndarray, tb: np.ndarray, eb: np.ndarray) -> np.ndarray:
    """(n, m) least centre distances [m] between the paths of :func:`coefficients` ``a`` (n)
    and ``b`` (m) while both fly (inf where their flights do not overlap)."""
    ts = np.maximum(ta[:, None], tb[None])
    te = np.minimum(ea[:, None], eb[None])
    r0 = a0[:, None, :] - b0[None, :, :]
    r1 = a1[:, None, :] - b1[None, :, :]
    speed2 = np.einsum("ijk,ijk->ij", r1, r1)
    dot = np.einsum("ijk,ijk->ij", r0, r1)
    moving = speed2 > 0.0
    t = np.where(moving, -dot / np.where(moving, speed2, 1.0), ts)
    t = np.minimum(np.maximum(t, ts), te)
    d = np.linalg.norm(r0 + r1 * t[..., None], axis=2)
    return np.where(te >= ts, d, math.inf)


def clearance(path: BallPath, others: Iterable[BallPath]) -> tuple[float, float]:
    """The closest approach [m] of ``path`` to any of ``others``, and when [s] ((inf, nan)
    without an overlap)."""
    best = (math.inf, math.nan)
    for other in others:
        d = closest_approach(path, other)
        if d[0] < best[0]:
            best = d
    return best


def required_clearance(radius: float, std_a: float | np.ndarray, std_b: float | np.ndarray,
                       margin: float, k: float = 2.0) -> float | np.ndarray:
    """The centre distance [m] two balls of ``radius`` [m] must keep: touching at ``2 radius``,
    plus ``k`` standard deviations of their predictions' combined position uncertainty
    (``std_a``, ``std_b`` [m]; arrays give an array), plus a ``margin`` [m]."""
    need = 2.0 * radius + k * np.hypot(std_a, std_b) + margin
    return float(need) if np.ndim(need) == 0 else need


def moving_approaches(times: np.ndarray, points: np.ndarray,
                      others: list[BallPath]) -> np.ndarray:
    """(len(others),) the least centre distance [m] of a point at ``points`` (n, 3) at
    ``times`` (n,) [s] from each of ``others``, over the samples where that one flies (inf
    where none does). Sampled: between two samples it can come closer by up to half the
    sample step times the relative speed."""
    times = np.asarray(times, dtype=float)
    if not others or times.size == 0:
        return np.full(len(others), math.inf)
    c0, c1, t0, te = coefficients(others)
    t = times[:, None, None]
    pos = c0[None] + c1[None] * t + 0.5 * GRAVITY * t * t  # (n, m, 3)
    d = np.linalg.norm(np.asarray(points, dtype=float)[:, None, :] - pos, axis=2)
    d = np.where((times[:, None] >= t0[None]) & (times[:, None] <= te[None]), d, math.inf)
    return d.min(axis=0)

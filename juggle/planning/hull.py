"""Limits between the knots: Bernstein control points of the joint polynomials.

With piecewise-constant jerk, each joint's position is a cubic and its speed a quadratic on
every interval. A polynomial on an interval lies in the convex hull of its Bernstein control
points, so bounding the control points bounds the whole interval, not only its knots. On
interval k of length h_k (from knot k to knot k + 1):

    position (cubic):  q_k,  q_k + h_k qd_k / 3,  q_{k+1} - h_k qd_{k+1} / 3,  q_{k+1}
    speed (quadratic): qd_k, qd_k + h_k qdd_k / 2, qd_{k+1}

The knot values are box rows already; the inner points are linear in the state of one knot.
For knots 1 .. N - 1 (the start is given, the end is at rest) this module lists, per joint:

    ``q+``  q_k + h_k qd_k / 3         (the second position point of interval k)
    ``q-``  q_k - h_{k-1} qd_k / 3     (the third position point of interval k - 1)
    ``v``   qd_k + h_k qdd_k / 2       (the middle speed point of interval k)

Shapes: N intervals, 4 joints; points come as (N - 1, 12): ``[q+ (4), q- (4), v (4)]``.
"""

from __future__ import annotations

import numpy as np

from juggle.model.limits import JointLimits
from juggle.planning.trajectory import NJ

N_POINTS = 3  # q+, q-, v per joint and inner knot


def weights(h: np.ndarray) -> np.ndarray:
    """(N - 1, 3, 3): for inner knot k (row k - 1), point p (q+, q-, v), the weight of that
    knot's (q, qd, qdd); ``h``: (N,) interval lengths [s]."""
    n = h.size
    w = np.zeros((n - 1, N_POINTS, 3))
    w[:, 0, 0] = 1.0
    w[:, 0, 1] = h[1:] / 3.0
    w[:, 1, 0] = 1.0
    w[:, 1, 1] = -h[:-1] / 3.0
    w[:, 2, 1] = 1.0
    w[:, 2, 2] = h[1:] / 2.0
    return w


def points(states: np.ndarray, h: np.ndarray) -> np.ndarray:
    """The control points (N - 1, 12) [rad, rad, rad/s] at the inner knots of ``states``
    (N + 1, 12)."""
    q, qd, qdd = states[1:-1, :NJ], states[1:-1, NJ:2 * NJ], states[1:-1, 2 * NJ:]
    out = np.empty((q.shape[0], N_POINTS * NJ))
    after, before = h[1:, None], h[:-1, None]
    out[:, :NJ] = q + after * qd / 3.0  # the same as weights(h) applied to the knot states
    out[:, NJ:2 * NJ] = q - before * qd / 3.0
    out[:, 2 * NJ:] = qd + after * qdd / 2.0
    return out


def bounds(limits: JointLimits, speed_margin: float) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi), each (12,): the full position limits, and the speed limit times
    ``speed_margin`` (the same fraction as at the knots)."""
    v = speed_margin * limits.qd_max
    return (np.concatenate([limits.q_min, limits.q_min, -v]),
            np.concatenate([limits.q_max, limits.q_max, v]))


def scale(limits: JointLimits) -> np.ndarray:
    """(12,) typical magnitudes of the points [rad, rad, rad/s]: 1 rad, the speed limit."""
    return np.concatenate([np.ones(2 * NJ), limits.qd_max])


__all__ = ["N_POINTS", "bounds", "points", "scale", "weights"]

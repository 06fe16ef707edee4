"""The switching Kalman filter of one tracked ball (paper III-A).

Both motion models act on each axis separately and the marker noise is diagonal, so a ball's
6-state filter is exactly three independent 2-state filters [p, v], one per axis, with the
covariance entries P00 = var p, P01 = cov(p, v), P11 = var v. The arithmetic is on plain floats:
for a handful of balls that is several times faster than numpy on 3-vectors.

- **Flight** (ballistic): ``p' = p + v dt + g dt^2 / 2``, ``v' = v + g dt``, plus white
  acceleration noise of density ``flight_q`` [m^2/s^3]:
  ``Q = flight_q [[dt^3/3, dt^2/2], [dt^2/2, dt]]``.
- **Carry** (random walk): ``p' = p + w`` with ``var w = carry_q dt`` [m^2/s], ``v' = 0``. The
  walk can ride on a known carrier displacement (the robot's funnel).
- **Landing**: a ball flying into a hold keeps the flight model until a measurement contradicts
  it (the catch). Meanwhile each measurement is compared with both models, the ballistic
  prediction and a random walk from the last estimate, and the first one that the flight cannot
  explain (squared distance above ``LANDING_SWITCH``) switches the filter to the carry model
  from there. A ball landing in a hand that holds another ball thus never jumps to the other.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TypeAlias

import numpy as np

from juggle.tracking.ballistics import G

Vec3: TypeAlias = Sequence[float] | np.ndarray  # three floats, a list or an array
CARRY_VAR_V = 1e-4  # [m^2/s^2] variance of the (zero) velocity in the carry model
LANDING_SWITCH = 16.0  # squared distance beyond which a landing ball counts as caught


class BallFilter:
    """Kalman filter of one ball; ``flight`` selects the motion model."""

    __slots__ = ("anchor", "anchor_var", "flight", "landing", "p", "p00", "p01", "p11", "v")

    def __init__(self, p: Vec3, v: Vec3, var_p: Vec3,
                 var_v: Vec3, cov_pv: Vec3, flight: bool) -> None:
        """State (p, v) [m, m/s] and per-axis variances and covariance."""
        self.p = [float(a) for a in p]
        self.v = [float(a) for a in v]
        self.p00 = [float(a) for a in var_p]
        self.p01 = [float(a) for a in cov_pv]
        self.p11 = [float(a) for a in var_v]
        self.flight = flight
        self.landing = False
        self.anchor: list[float] = []
        self.anchor_var: list[float] = []

    def set_flight(self, p: Vec3, v: Vec3, var_p: Vec3,
                   var_v: Vec3, cov_pv: Vec3) -> None:
        """Switch to the flight model with a fresh state (from a fit of the ball's samples)."""
        self.__init__(p, v, var_p, var_v, cov_pv, True)  # type: ignore[misc]

    def set_carry(self) -> None:
        """Switch to the carry model: velocity zero, position kept."""
        self.v = [0.0, 0.0, 0.0]
        self.p01 = [0.0, 0.0, 0.0]
        self.p11 = [CARRY_VAR_V] * 3
        self.flight = False
        self.landing = False

    def set_landing(self) -> None:
        """Keep flying until a measurement says the ball was caught (see the module doc)."""
        if not self.flight:
            return
        self.landing = True
        self.anchor = list(self.p)
        self.anchor_var = list(self.p00)

    def settle(self) -> None:
        """End a landing in the hand: carry on from the last measured estimate (the
        anchor). For a ball that the flying hypothesis would carry out of the hand while no
        marker is seen (the hand hides a ball it caught)."""
        if self.landing:
            self.p, self.p00 = list(self.anchor), list(self.anchor_var)
            self.set_carry()

    def predict(self, dt: float, carry_q: float, flight_q: float,
                shift: Vec3 | None = None) -> None:
        """Advance by ``dt`` [s]; ``shift`` (3,) [m] moves a carried ball with its carrier."""
        if dt <= 0.0:
            return
        if self.landing:
            q = carry_q * dt
            a = self.anchor_var
            self.anchor_var = [a[0] + q, a[1] + q, a[2] + q]
        (px, py, pz), (c0, c1, c2) = self.p, self.p00
        if self.flight:
            (vx, vy, vz), (x0, x1, x2), (w0, w1, w2) = self.v, self.p01, self.p11
            dt2 = dt * dt
            q3, q2, q1 = flight_q * dt2 * dt / 3.0, flight_q * dt2 / 2.0, flight_q * dt
            self.p = [px + vx * dt, py + vy * dt, pz + vz * dt - 0.5 * G * dt2]
            self.v = [vx, vy, vz - G * dt]
            self.p00 = [c0 + 2.0 * dt * x0 + dt2 * w0 + q3, c1 + 2.0 * dt * x1 + dt2 * w1 + q3,
                        c2 + 2.0 * dt * x2 + dt2 * w2 + q3]
            self.p01 = [x0 + dt * w0 + q2, x1 + dt * w1 + q2, x2 + dt * w2 + q2]
            self.p11 = [w0 + q1, w1 + q1, w2 + q1]
        else:
            q = carry_q * dt
            self.p00 = [c0 + q, c1 + q, c2 + q]
            if shift is not None:
                self.p = [px + shift[0], py + shift[1], pz + shift[2]]

    def distance2(self, z: Vec3, r: Vec3) -> float:
        """Squared Mahalanobis distance of a measurement ``z`` (3,) with noise variance ``r``
        (for a landing ball: to the likelier of its two models)."""
        return self.score(z, r)[0]

    def score(self, z: Vec3, r: Vec3) -> tuple[float, float]:
        """(squared Mahalanobis distance, assignment cost) of a measurement ``z`` (3,).

        The cost is the normalised distance ``d^2 + ln det S``, twice the negative
        log-likelihood of ``z`` up to a constant: among balls equally far in their own
        uncertainty it prefers the one that predicted more sharply, so a vague prediction (a
        held ball, a landing one) cannot take a marker that a flying ball predicted to within
        millimetres. For a landing ball the likelier of its two models counts.
        """
        d = _d2(z, self.p, self.p00, r)
        if not self.landing:
            return d, d + _logdet(self.p00, r)
        best = (d, d + _logdet(self.p00, r))
        if self.landing:
            da = _d2(z, self.anchor, self.anchor_var, r)
            alt = (da, da + _logdet(self.anchor_var, r))
            if alt[1] < best[1]:
                best = alt
        return best

    def update(self, z: Vec3, r: Vec3) -> None:
        """Measurement update with a position ``z`` (3,) [m] of noise variance ``r`` (3,)."""
        if self.landing and _d2(z, self.p, self.p00, r) > LANDING_SWITCH:
            self.p, self.p00 = list(self.anchor), list(self.anchor_var)
            self.set_carry()  # caught: carry on from the last estimate
        (px, py, pz), (vx, vy, vz) = self.p, self.v
        (c0, c1, c2), (x0, x1, x2), (w0, w1, w2) = self.p00, self.p01, self.p11
        r0, r1, r2 = r
        s0, s1, s2 = c0 + r0, c1 + r1, c2 + r2
        n0, n1, n2 = z[0] - px, z[1] - py, z[2] - pz
        a0, a1, a2 = r0 / s0, r1 / s1, r2 / s2  # 1 - position gain
        self.p = [px + c0 / s0 * n0, py + c1 / s1 * n1, pz + c2 / s2 * n2]
        self.v = [vx + x0 / s0 * n0, vy + x1 / s1 * n1, vz + x2 / s2 * n2]
        self.p11 = [w0 - x0 * x0 / s0, w1 - x1 * x1 / s1, w2 - x2 * x2 / s2]
        self.p00 = [c0 * a0, c1 * a1, c2 * a2]
        self.p01 = [x0 * a0, x1 * a1, x2 * a2]
        if self.landing:
            self.anchor, self.anchor_var = list(self.p), list(self.p00)

    def position(self) -> np.ndarray:
        """Estimated position (3,) [m]."""
        return np.array(self.p)

    def velocity(self) -> np.ndarray:
        """Estimated velocity (3,) [m/s]."""
        return np.array(self.v)

    def position_std(self) -> np.ndarray:
        """Standard deviation of the position estimate (3,) [m]."""
        return np.sqrt(self.p00)


def _d2(z: Vec3, p: Vec3, var: Vec3, r: Vec3) -> float:
    d0, d1, d2 = z[0] - p[0], z[1] - p[1], z[2] - p[2]
    return d0 * d0 / (var[0] + r[0]) + d1 * d1 / (var[1] + r[1]) + d2 * d2 / (var[2] + r[2])


def _logdet(var: Vec3, r: Vec3) -> float:
    return math.log((var[0] + r[0]) * (var[1] + r[1]) * (var[2] + r[2]))

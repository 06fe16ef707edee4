"""Gravity-informed least-squares fits of ball flights and their extrapolation (paper III-A).

A flight is fitted as ``p(tau) = p0 + v0 tau + g tau^2 / 2`` over its measurements, with
``tau = t - t0`` the time since the flight's first sample and gravity known: a linear
least-squares problem in (p0, v0) with the same 2x2 normal equations for every axis.

With quadratic air drag (``dv/dt = g - k |v| v``, k > 0) the model gains a drag deviation
``c(tau)`` from the drag-free flight, and the same linear problem is solved on the measurements
minus ``c``. ``c`` is one Picard step of the drag equation along the current estimate;
alternating it with the linear solve converges to the drag model's least-squares fit (the
contraction factor is about k |v| T, a few percent). With k = 0 this is exactly the paper's fit.
:func:`fit_ballistic` fits a batch of samples; :class:`juggle.tracking.flightfit.FlightFit`
does the same incrementally, frame by frame.

Units: [m], [s], [m/s]. World frame, z up.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

G = 9.81  # [m/s^2], the value MuJoCo's default gravity uses
GRAVITY = np.array([0.0, 0.0, -G])
GRAVITY.setflags(write=False)
GRID_STEP = 0.01  # [s] integration step of the drag deviation beyond the samples
HORIZON = 2.5  # [s] how far past the last sample the drag model reaches by default


def velocity_to(p0: np.ndarray, target: np.ndarray, flight_time: np.ndarray | float
                ) -> np.ndarray:
    """The drag-free launch velocity [m/s] that takes a ball from ``p0`` to ``target`` [m] in
    ``flight_time`` [s] (arrays broadcast: (3,) or (n, 3) positions, a time or (n, 1))."""
    return (target - p0 - 0.5 * GRAVITY * flight_time**2) / flight_time


class Touchdown(NamedTuple):
    """Where and when a flight crosses the horizontal catch plane, descending (an immutable
    value; a NamedTuple because the tracker makes one per ball in flight per frame).

    Attributes:
        t: crossing time [s]. position: (3,) crossing point [m] (z = the plane).
        velocity: (3,) ball velocity at the crossing [m/s].
        std_xy: (2,) standard deviation of the crossing point [m]; std_t: of the time [s].
    """

    t: float
    position: np.ndarray
    velocity: np.ndarray
    std_xy: np.ndarray
    std_t: float


@dataclass(frozen=True)
class DragTable:
    """Drag deviation from the drag-free flight on a grid: tau (G,) [s], dp, dv (G, 3)."""

    tau: np.ndarray
    dp: np.ndarray
    dv: np.ndarray

    def __post_init__(self) -> None:
        # list mirrors for the scalar lookups done every frame
        object.__setattr__(self, "_tl", self.tau.tolist())
        object.__setattr__(self, "_dpl", self.dp.tolist())
        object.__setattr__(self, "_dvl", self.dv.tolist())
        g = self._tl  # type: ignore[attr-defined]
        uniform = False
        if len(g) > 1:  # a regular grid (the flight fit's): spacing equal to rounding
            h0 = g[1] - g[0]
            h = np.diff(self.tau)
            uniform = h0 > 0.0 and float(h.max() - h.min()) <= 1e-9 * h0 + 1e-12
        object.__setattr__(self, "_inv_step", 1.0 / (g[1] - g[0]) if uniform else 0.0)

    def _locate(self, tau: float) -> tuple[int, float]:
        g = self._tl  # type: ignore[attr-defined]
        inv = self._inv_step  # type: ignore[attr-defined]
        last = len(g) - 2
        if inv:  # a regular grid: the cell is one division away
            f = (tau - g[0]) * inv
            i = min(max(int(f), 0), last)
            return i, min(max(f - i, 0.0), 1.0)
        i = min(max(bisect.bisect_left(g, tau) - 1, 0), last)
        return i, min(max((tau - g[i]) / (g[i + 1] - g[i]), 0.0), 1.0)

    def dp_list(self, tau: float) -> list[float]:
        """Position deviation at one time ``tau`` [s], as three floats."""
        i, w = self._locate(tau)
        a, b = self._dpl[i], self._dpl[i + 1]  # type: ignore[attr-defined]
        return [a[0] + w * (b[0] - a[0]), a[1] + w * (b[1] - a[1]), a[2] + w * (b[2] - a[2])]

    def deviations(self, tau: float) -> tuple[list[float], list[float]]:
        """Position and velocity deviations at one time ``tau`` [s], three floats each."""
        i, w = self._locate(tau)
        a, b = self._dpl[i], self._dpl[i + 1]  # type: ignore[attr-defined]
        c, d = self._dvl[i], self._dvl[i + 1]  # type: ignore[attr-defined]
        return ([a[0] + w * (b[0] - a[0]), a[1] + w * (b[1] - a[1]), a[2] + w * (b[2] - a[2])],
                [c[0] + w * (d[0] - c[0]), c[1] + w * (d[1] - c[1]), c[2] + w * (d[2] - c[2])])

    def at(self, tau: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Deviations (dp, dv) at ``tau`` by linear interpolation (clamped at the grid's ends):
        (3,) or (N, 3) each."""
        g = self.tau
        i = np.minimum(np.maximum(np.searchsorted(g, tau) - 1, 0), g.size - 2)
        w = (np.asarray(tau) - g[i]) / (g[i + 1] - g[i])
        w = np.minimum(np.maximum(w, 0.0), 1.0)[..., None]
        dp = self.dp[i] + w * (self.dp[i + 1] - self.dp[i])
        dv = self.dv[i] + w * (self.dv[i + 1] - self.dv[i])
        return dp, dv


@dataclass(frozen=True)
class BallisticFit:
    """A fitted flight: ``p(t) = p0 + v0 (t - t0) + g (t - t0)^2 / 2 [+ drag deviation]``.

    Attributes:
        t0: reference time, the flight's first sample [s]. p0, v0: (3,) state at t0.
        cov: (3, 2, 2) covariance of (p0, v0) per axis. n: samples used.
        t_last: time of the last sample [s]. drag: the drag deviation, None without drag.
    """

    t0: float
    p0: np.ndarray
    v0: np.ndarray
    cov: np.ndarray
    n: int
    t_last: float
    drag: DragTable | None = None

    def position(self, t: float | np.ndarray) -> np.ndarray:
        """Predicted position at time(s) ``t`` [s]: shape (3,) or (N, 3)."""
        tau = np.asarray(t, dtype=float) - self.t0
        out = self.p0 + self.v0 * tau[..., None] + 0.5 * GRAVITY * tau[..., None] ** 2
        return out if self.drag is None else out + self.drag.at(tau)[0]

    def velocity(self, t: float | np.ndarray) -> np.ndarray:
        """Predicted velocity at time(s) ``t`` [s]: shape (3,) or (N, 3)."""
        tau = np.asarray(t, dtype=float) - self.t0
        out = self.v0 + GRAVITY * tau[..., None]
        return out if self.drag is None else out + self.drag.at(tau)[1]

    def residuals(self, t: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Measurement minus model at samples ``t`` (N,), ``x`` (N, 3)."""
        return x - self.position(t)

    def apex(self) -> tuple[float, np.ndarray]:
        """Time [s] and position (3,) [m] of the highest point of the fitted flight."""
        if self.drag is None:
            tau = max(float(self.v0[2]) / G, 0.0)
        else:
            g = self.drag.tau
            vz = self.v0[2] - G * g + self.drag.dv[:, 2]
            down = np.flatnonzero(vz <= 0.0)
            if down.size == 0:
                tau = float(g[-1])
            elif down[0] == 0:
                tau = 0.0
            else:
                i = int(down[0])
                tau = float(g[i - 1] + (g[i] - g[i - 1]) * vz[i - 1] / (vz[i - 1] - vz[i]))
        t = self.t0 + tau
        return t, self.position(t)

    def crossing(self, plane_z: float) -> Touchdown | None:
        """The descending crossing of the plane z = ``plane_z``, or None if there is none."""
        c = self.cov
        return crossing(self.t0, self.p0.tolist(), self.v0.tolist(),
                        [c[0, 0, 0], c[0, 0, 1], c[0, 1, 1]], [c[1, 0, 0], c[1, 0, 1], c[1, 1, 1]],
                        [c[2, 0, 0], c[2, 0, 1], c[2, 1, 1]], self.drag, plane_z)


def crossing(t0: float, p0: list[float], v0: list[float], cx: list[float], cy: list[float],
             cz: list[float], drag: DragTable | None, plane_z: float,
             shift: float | None = None) -> Touchdown | None:
    """Descending crossing of z = ``plane_z`` by the flight (t0, p0, v0) [s, m, m/s] with the
    per-axis parameter covariances (var p0, cov(p0, v0), var v0) and an optional drag table.

    Drag-free, the crossing is the larger root of a quadratic. With drag, the deviation
    ``dp_z`` at the crossing lowers the flight, which is the same as raising the plane by it:
    the quadratic is solved again for the shifted plane until the shift settles (it changes by
    millimetres per step). ``shift`` is a starting guess of ``dp_z`` (the last frame's), which
    saves those steps when the flight is tracked frame by frame: from one frame to the next the
    deviation at the crossing moves by a fraction of a millimetre, so one solve suffices.
    """
    dp: list[float] = [0.0, 0.0, 0.0]
    dv: list[float] = [0.0, 0.0, 0.0]
    tau = 0.0
    target = plane_z if shift is None else plane_z - shift
    for _ in range(1 if drag is None else (2 if shift is not None else 3)):
        disc = v0[2] * v0[2] + 2.0 * G * (p0[2] - target)
        if disc < 0.0:
            return None
        tau = (v0[2] + math.sqrt(disc)) / G
        if drag is not None:
            dp, dv = drag.deviations(tau)
            target = plane_z - dp[2]
    vel = [v0[0] + dv[0], v0[1] + dv[1], v0[2] - G * tau + dv[2]]
    if vel[2] >= 0.0:
        return None
    x, y = p0[0] + v0[0] * tau + dp[0], p0[1] + v0[1] * tau + dp[1]
    # Linearised uncertainty: the time moves with the z fit, x and y with theirs too.
    tt = tau * tau
    var_t = (cz[0] + 2.0 * tau * cz[1] + tt * cz[2]) / (vel[2] * vel[2])
    var_x = cx[0] + 2.0 * tau * cx[1] + tt * cx[2] + vel[0] * vel[0] * var_t
    var_y = cy[0] + 2.0 * tau * cy[1] + tt * cy[2] + vel[1] * vel[1] * var_t
    return Touchdown(t0 + tau, np.array([x, y, plane_z]), np.array(vel),
                     np.array([math.sqrt(var_x), math.sqrt(var_y)]), math.sqrt(var_t))


def drag_step(tau: np.ndarray, v0: np.ndarray, dv: np.ndarray, k: float
              ) -> tuple[np.ndarray, np.ndarray]:
    """One Picard step of the drag deviation on the grid ``tau`` (G,), starting at 0.

    Given the previous velocity deviation ``dv`` (G, 3), evaluates the drag of
    ``v = v0 + g tau + dv`` and integrates ``dv' = -k |v| v``, ``dp' = dv'`` with the trapezoid
    rule (the grid may be uneven). Returns the new (dp, dv), each (G, 3).
    """
    h = np.diff(tau)[:, None]
    v = v0 + tau[:, None] * GRAVITY + dv
    a = -k * np.sqrt((v * v).sum(axis=1))[:, None] * v
    new = np.zeros_like(v)
    new[1:] = np.cumsum(0.5 * h * (a[1:] + a[:-1]), axis=0)
    dp = np.zeros_like(v)
    dp[1:] = np.cumsum(0.5 * h * (new[1:] + new[:-1]), axis=0)
    return dp, new


def drag_horizon(last: float, v0z: float, p0z: float, plane_z: float | None) -> float:
    """How far past the last sample time ``last`` [s] the drag model must reach [s]: to
    shortly after the flight crosses ``plane_z``, or ``HORIZON`` if it never does or no plane
    is given."""
    if plane_z is not None:
        disc = v0z * v0z + 2.0 * G * (p0z - plane_z)
        if disc > 0.0:
            return max((v0z + math.sqrt(disc)) / G - last, 0.0) + 0.1
    return HORIZON


def drag_grid(tau: np.ndarray, v0z: float, p0z: float, plane_z: float | None) -> np.ndarray:
    """Sample times ``tau`` followed by a regular grid up to :func:`drag_horizon`."""
    horizon = drag_horizon(float(tau[-1]), v0z, p0z, plane_z)
    extra = float(tau[-1]) + GRID_STEP * np.arange(1, math.ceil(horizon / GRID_STEP) + 1)
    return np.concatenate([tau, extra])


def normal_inverse(tau: np.ndarray) -> np.ndarray:
    """(A^T A)^-1 of the design matrix A = [1, tau], (2, 2)."""
    n, s1, s2 = tau.size, float(tau.sum()), float(tau @ tau)
    det = n * s2 - s1 * s1
    return np.array([[s2, -s1], [-s1, n]]) / det


def fit_ballistic(t: np.ndarray, x: np.ndarray, sigma: np.ndarray, k: float = 0.0,
                  plane_z: float | None = None, rounds: int = 3) -> BallisticFit:
    """Fit a flight to samples ``t`` (N,) [s], ``x`` (N, 3) [m] with noise std ``sigma`` (3,).

    ``k`` is the quadratic drag constant [1/m] (0: the paper's gravity-only fit); with drag the
    model reaches up to the crossing of ``plane_z`` if given (see :func:`drag_grid`) and
    ``rounds`` alternations of drag step and linear solve are made. Needs N >= 2 distinct times.
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    t0 = float(t[0])
    tau = t - t0
    n = tau.size
    inv = normal_inverse(tau)
    y = x - (0.5 * tau * tau)[:, None] * GRAVITY  # measurements minus the known gravity part

    def solve(y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        theta = inv @ np.array([y.sum(axis=0), tau @ y])  # (2, 3): p0, v0
        return theta[0], theta[1]

    p0, v0 = solve(y)
    table = None
    if k > 0.0:
        grid = drag_grid(tau, float(v0[2]), float(p0[2]), plane_z)
        dp, dv = np.zeros((grid.size, 3)), np.zeros((grid.size, 3))
        for _ in range(rounds):
            dp, dv = drag_step(grid, v0, dv, k)
            p0, v0 = solve(y - dp[:n])
        dp, dv = drag_step(grid, v0, dv, k)
        table = DragTable(grid, dp, dv)
    cov = inv[None] * (np.asarray(sigma, dtype=float) ** 2)[:, None, None]
    return BallisticFit(t0, p0, v0, cov, n, float(t[-1]), table)


class BallisticRun(NamedTuple):
    """The newest samples that one free flight explains, and that flight at the newest sample.

    Attributes:
        n: number of samples in the run (0: fewer than 3 samples, or no run).
        position, velocity: fitted state at the newest sample [m], [m/s] (3 floats each).
        var_p, var_v, cov_pv: its per-axis variances and covariance (3 floats each).
    """

    n: int
    position: tuple[float, float, float]
    velocity: tuple[float, float, float]
    var_p: tuple[float, float, float]
    var_v: tuple[float, float, float]
    cov_pv: tuple[float, float, float]


_NO_RUN = BallisticRun(0, (0.0,) * 3, (0.0,) * 3, (0.0,) * 3, (0.0,) * 3, (0.0,) * 3)


def ballistic_run(t: Sequence[float], x: Sequence[Sequence[float]],
                  sigma: Sequence[float] | np.ndarray,
                  threshold: float = 3.5) -> BallisticRun:
    """The newest samples (times ``t`` [s], positions ``x`` [m]) that form one free flight.

    Starting from the newest three, older samples are added one at a time while the fit of the
    newer ones predicts each within ``threshold`` standard deviations of the prediction error
    (noise plus the fit's extrapolation uncertainty) on every axis. The prediction test catches
    the sample before a release (or after a catch): a fit that includes it would bend to absorb
    the kink, a prediction cannot. Running sums keep each step O(1); plain floats throughout.
    """
    n = len(t)
    if n < 3:
        return _NO_RUN
    tl = float(t[-1])
    taus = [float(v) - tl for v in t]  # <= 0, relative to the newest sample
    ys = [[float(a), float(b), float(c) + 0.5 * G * tau * tau]
          for (a, b, c), tau in zip(x, taus, strict=True)]
    sig = [float(s) for s in sigma]
    lim = [threshold * s for s in sig]
    s0 = s1 = s2 = 0.0
    sy, sty = [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]

    def include(j: int) -> None:
        nonlocal s0, s1, s2
        tau, y = taus[j], ys[j]
        s0 += 1.0
        s1 += tau
        s2 += tau * tau
        for a in range(3):
            sy[a] += y[a]
            sty[a] += tau * y[a]

    def misses(j: int, own: bool = False) -> bool:
        """Does the current fit fail to predict sample j? (``own``: j is part of the fit.)"""
        det = s0 * s2 - s1 * s1
        tau, y = taus[j], ys[j]
        q = (s2 - 2.0 * s1 * tau + s0 * tau * tau) / det  # extrapolation variance / sigma^2
        scale = math.sqrt(max(1.0 - q, 1e-9) if own else 1.0 + q)
        for a in range(3):
            p0 = (s2 * sy[a] - s1 * sty[a]) / det
            v0 = (s0 * sty[a] - s1 * sy[a]) / det
            if abs(y[a] - p0 - v0 * tau) > lim[a] * scale:
                return True
        return False

    for j in (n - 1, n - 2, n - 3):
        include(j)
    if any(misses(j, own=True) for j in (n - 1, n - 2, n - 3)):
        return _NO_RUN
    run = 3
    while run < n:
        j = n - run - 1
        if misses(j):
            break
        include(j)
        run += 1
    det = s0 * s2 - s1 * s1
    # tau = 0 at the newest sample: the fit's intercept and slope are the state there
    p = tuple((s2 * sy[a] - s1 * sty[a]) / det for a in range(3))
    v = tuple((s0 * sty[a] - s1 * sy[a]) / det for a in range(3))
    var = [s * s for s in sig]
    return BallisticRun(run, p, v, tuple(w * s2 / det for w in var),  # type: ignore[arg-type]
                        tuple(w * s0 / det for w in var),  # type: ignore[arg-type]
                        tuple(-w * s1 / det for w in var))  # type: ignore[arg-type]

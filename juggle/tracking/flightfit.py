"""The flight fit of :mod:`juggle.tracking.ballistics`, updated one measurement at a time.

The tracker calls :meth:`FlightFit.add` once per frame for each ball in flight and asks for the
current fit: running sums of the normal equations make that O(1), in plain floats. With drag,
the drag deviation of every sample is refreshed from the current estimate every
``refresh_every`` samples (an O(N) array pass); between refreshes a new sample takes the
deviation predicted at the last refresh. The result equals :func:`fit_ballistic` on the same
samples to well below the measurement noise (tested).
"""

from __future__ import annotations

import math

import numpy as np

from juggle.tracking.ballistics import (
    GRID_STEP,
    BallisticFit,
    DragTable,
    G,
    Touchdown,
    crossing,
    drag_horizon,
    drag_step,
)


class FlightFit:
    """Incremental gravity-informed (and drag-aware) least squares over the newest ``window``
    samples of one flight."""

    def __init__(self, sigma: np.ndarray, k: float, plane_z: float, window: int,
                 refresh_every: int = 25) -> None:
        self._varl = [float(s) ** 2 for s in sigma]
        self._var = np.array(self._varl)
        self.k = k
        self.plane_z = plane_z
        self.window = window
        self.refresh_every = refresh_every
        self._tau: list[float] = []
        self._x: list[list[float]] = []
        self._y: list[list[float]] = []  # x minus gravity minus drag deviation, as summed
        self._start = 0
        self._sums = [0.0] * 9  # n, s1, s2, sy(3), sty(3)
        self.t0: float | None = None
        self._table: DragTable | None = None
        self._since = 0
        self._fit: BallisticFit | None = None
        self.added = 0  # samples ever added (changes whenever the fit does)
        self._shift: float | None = None  # drag deviation dp_z at the last crossing [m]

    def __len__(self) -> int:
        return len(self._tau) - self._start

    def add(self, t: float, x: np.ndarray | list[float]) -> None:
        """Add the measurement ``x`` (3,) [m] taken at time ``t`` [s] (times increase)."""
        if self.t0 is None:
            self.t0 = t
        tau = t - self.t0
        xl = x.tolist() if isinstance(x, np.ndarray) else list(x)
        y0, y1, y2 = xl[0], xl[1], xl[2] + 0.5 * G * tau * tau
        if self._table is not None:
            d = self._table.dp_list(tau)
            y0, y1, y2 = y0 - d[0], y1 - d[1], y2 - d[2]
        self._tau.append(tau)
        self._x.append(xl)
        self._y.append([y0, y1, y2])
        s = self._sums
        s[0] += 1.0
        s[1] += tau
        s[2] += tau * tau
        s[3] += y0
        s[4] += y1
        s[5] += y2
        s[6] += tau * y0
        s[7] += tau * y1
        s[8] += tau * y2
        if len(self._tau) - self._start > self.window:
            j = self._start
            self._accumulate(self._tau[j], self._y[j], -1.0)
            self._start += 1
            if self._start > self.window:  # drop the forgotten prefix now and then
                del self._tau[: self._start], self._x[: self._start], self._y[: self._start]
                self._start = 0
        self._since += 1
        self.added += 1
        self._fit = None
        if self.k > 0.0 and s[0] >= 3.0 and (self._table is None
                                              or self._since >= self.refresh_every):
            self._refresh()

    def fit(self) -> BallisticFit | None:
        """The current fit, or None with fewer than 3 samples."""
        if len(self) < 3:
            return None
        if self._fit is None:
            n, s1, s2, y0, y1, y2, ty0, ty1, ty2 = self._sums
            det = n * s2 - s1 * s1
            p0 = np.array([(s2 * y0 - s1 * ty0) / det, (s2 * y1 - s1 * ty1) / det,
                           (s2 * y2 - s1 * ty2) / det])
            v0 = np.array([(n * ty0 - s1 * y0) / det, (n * ty1 - s1 * y1) / det,
                           (n * ty2 - s1 * y2) / det])
            inv = np.array([[s2, -s1], [-s1, n]]) / det
            cov = inv[None] * self._var[:, None, None]
            assert self.t0 is not None
            self._fit = BallisticFit(self.t0, p0, v0, cov, int(n), self.t0 + self._tau[-1],
                                     self._table)
        return self._fit

    def crossing(self) -> Touchdown | None:
        """The current fit's descending crossing of the catch plane (no fit object built)."""
        if len(self) < 3:
            return None
        n, s1, s2, y0, y1, y2, ty0, ty1, ty2 = self._sums
        det = n * s2 - s1 * s1
        p0 = [(s2 * y0 - s1 * ty0) / det, (s2 * y1 - s1 * ty1) / det, (s2 * y2 - s1 * ty2) / det]
        v0 = [(n * ty0 - s1 * y0) / det, (n * ty1 - s1 * y1) / det, (n * ty2 - s1 * y2) / det]
        a, b, c = s2 / det, -s1 / det, n / det
        v = self._varl
        assert self.t0 is not None
        td = crossing(self.t0, p0, v0, [a * v[0], b * v[0], c * v[0]],
                      [a * v[1], b * v[1], c * v[1]], [a * v[2], b * v[2], c * v[2]],
                      self._table, self.plane_z, self._shift)
        if self._table is not None and td is not None:
            # remember how far drag lowered this crossing: next frame's first guess
            self._shift = float(p0[2] + v0[2] * (td.t - self.t0)
                                - 0.5 * G * (td.t - self.t0) ** 2 - self.plane_z) * -1.0
        return td

    def samples(self) -> tuple[np.ndarray, np.ndarray]:
        """The samples in the window: times (N,) [s] and positions (N, 3) [m]."""
        t0 = self.t0 or 0.0
        tau = np.array(self._tau[self._start:], dtype=float).reshape(-1)
        return tau + t0, np.array(self._x[self._start:], dtype=float).reshape(-1, 3)

    def _accumulate(self, tau: float, y: list[float], sign: float) -> None:
        s = self._sums
        s[0] += sign
        s[1] += sign * tau
        s[2] += sign * tau * tau
        s[3] += sign * y[0]
        s[4] += sign * y[1]
        s[5] += sign * y[2]
        s[6] += sign * tau * y[0]
        s[7] += sign * tau * y[1]
        s[8] += sign * tau * y[2]

    def _refresh(self) -> None:
        """Re-evaluate the drag deviation of every sample along the current estimate.

        The deviation lives on a regular grid from the flight's start to shortly after its
        predicted crossing of the catch plane; it is kept from refresh to refresh, so each
        refresh is one more Picard step from the last (two on a new grid) and the samples read
        their deviation off the grid by linear interpolation.
        """
        fit = self.fit()
        assert fit is not None
        tau = np.array(self._tau[self._start:])
        n = tau.size
        last = self._tau[-1]
        need = last + GRID_STEP * math.ceil(
            drag_horizon(last, float(fit.v0[2]), float(fit.p0[2]), self.plane_z) / GRID_STEP)
        table = self._table
        if table is None or table.tau[-1] < need - 0.5 * GRID_STEP or table.tau[0] > tau[0]:
            # a regular grid from a step at or before the first sample (O(1) lookups)
            grid = GRID_STEP * np.arange(math.floor(tau[0] / GRID_STEP),
                                         math.ceil(need / GRID_STEP) + 1)
            dv = np.zeros((grid.size, 3))
            steps = 2
        else:
            grid, dv, steps = table.tau, table.dv, 1
        v0 = fit.v0
        for _ in range(steps):
            dp, dv = drag_step(grid, v0, dv, self.k)
        self._table = DragTable(grid, dp, dv)
        base = np.array(self._x[self._start:])
        base[:, 2] += 0.5 * G * tau * tau
        # the grid is regular: each sample's cell and weight at once, for all three axes
        f = np.clip((tau - grid[0]) / (grid[1] - grid[0]), 0.0, grid.size - 1.0)
        i = np.minimum(f.astype(int), grid.size - 2)
        w = (f - i)[:, None]
        y = base - (dp[i] + w * (dp[i + 1] - dp[i]))
        self._y[self._start:] = y.tolist()
        sy, sty = y.sum(axis=0).tolist(), (tau @ y).tolist()
        self._sums = [float(n), float(tau.sum()), float(tau @ tau), *sy, *sty]
        self._since = 0
        self._fit = None

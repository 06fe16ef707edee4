"""Synthetic juggling worlds for the tracker's tests and benchmarks (no physics engine).

Balls fly along exact flights (ballistic, or with quadratic drag integrated by RK4 with fine
steps), the partner's hand holds them still (with a slight sway), the robot's funnel carries
them along a smooth path and releases them. :func:`cascade` builds an N-ball shared cascade
with the ground-truth phases; :func:`frames` turns a scene into noisy, shuffled mocap frames with
optional dropouts, ghost markers and NaN rows. Everything is seeded through the caller's
``numpy.random.Generator``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from juggle.config.schema import Config
from juggle.tracking.ballistics import GRAVITY, G
from juggle.tracking.phases import Phase


def integrate_flight(p0: np.ndarray, v0: np.ndarray, k: float, taus: np.ndarray,
                     rtol: float = 1e-11) -> tuple[np.ndarray, np.ndarray]:
    """Positions and velocities (N, 3) at times ``taus`` (N,) >= 0 [s] after (p0, v0).

    ``dv/dt = g - k |v| v``, integrated by scipy's adaptive Runge-Kutta (DOP853) to the
    relative tolerance ``rtol`` (absolute: a tenth of it); k = 0 is exact ballistics.
    """
    from scipy.integrate import solve_ivp

    taus = np.asarray(taus, dtype=float)
    if k == 0.0 or taus.size == 0:
        tt = taus[:, None]
        return p0 + v0 * tt + 0.5 * GRAVITY * tt * tt, v0 + GRAVITY * tt

    def rhs(_t: float, y: np.ndarray) -> np.ndarray:
        v = y[3:]
        return np.concatenate([v, GRAVITY - k * np.sqrt(v @ v) * v])

    order = np.argsort(taus)
    sol = solve_ivp(rhs, (0.0, float(taus[order[-1]])), np.concatenate([p0, v0]),
                    method="DOP853", t_eval=taus[order], rtol=rtol, atol=0.1 * rtol)
    pos, vel = np.empty((taus.size, 3)), np.empty((taus.size, 3))
    pos[order], vel[order] = sol.y[:3].T, sol.y[3:].T
    return pos, vel


AIM_TOLERANCE = 1e-6  # [m] the shooting stops once the miss is below this
AIM_STEPS = 50  # RK4 steps of the aim's integrations: 4e-10 m off the rtol 1e-12 solution of a
# 0.9 s throw (k = 0.009), in a fifth of the time of DOP853 at rtol 1e-8


def flight_end(p0: np.ndarray, v0: np.ndarray, k: float, t: float,
               steps: int = AIM_STEPS) -> np.ndarray:
    """Position (3,) [m] at ``t`` [s] after (p0, v0) under ``dv/dt = g - k |v| v``: classical
    fixed-step Runge-Kutta on plain floats (the scripted partner aims inside the sim
    process's real-time loop: this takes about 0.5 ms, scipy's DOP853 about 2.5 ms)."""
    x, y, z = (float(c) for c in p0)
    vx, vy, vz = (float(c) for c in v0)
    gz = float(GRAVITY[2])
    h = float(t) / steps
    h2, h6 = 0.5 * h, h / 6.0
    for _ in range(steps):
        s1 = k * math.sqrt(vx * vx + vy * vy + vz * vz)
        ax1, ay1, az1 = -s1 * vx, -s1 * vy, gz - s1 * vz
        ux, uy, uz = vx + h2 * ax1, vy + h2 * ay1, vz + h2 * az1
        s2 = k * math.sqrt(ux * ux + uy * uy + uz * uz)
        ax2, ay2, az2 = -s2 * ux, -s2 * uy, gz - s2 * uz
        wx, wy, wz = vx + h2 * ax2, vy + h2 * ay2, vz + h2 * az2
        s3 = k * math.sqrt(wx * wx + wy * wy + wz * wz)
        ax3, ay3, az3 = -s3 * wx, -s3 * wy, gz - s3 * wz
        ex, ey, ez = vx + h * ax3, vy + h * ay3, vz + h * az3
        s4 = k * math.sqrt(ex * ex + ey * ey + ez * ez)
        ax4, ay4, az4 = -s4 * ex, -s4 * ey, gz - s4 * ez
        x += h6 * (vx + 2.0 * (ux + wx) + ex)
        y += h6 * (vy + 2.0 * (uy + wy) + ey)
        z += h6 * (vz + 2.0 * (uz + wz) + ez)
        vx += h6 * (ax1 + 2.0 * (ax2 + ax3) + ax4)
        vy += h6 * (ay1 + 2.0 * (ay2 + ay3) + ay4)
        vz += h6 * (az1 + 2.0 * (az2 + az3) + az4)
    return np.array([x, y, z])


def aim(p0: np.ndarray, target: np.ndarray, flight_time: float, k: float = 0.0) -> np.ndarray:
    """Launch velocity [m/s] that carries a ball from ``p0`` to ``target`` in ``flight_time``
    (with drag ``k``: shooting with :func:`flight_end` until the miss is below
    :data:`AIM_TOLERANCE`; the scripted partner aims in the sim process's real-time loop, where
    six rounds of scipy's integrations at rtol 1e-11 stalled the simulated WAM for 15-45 ms)."""
    v = (target - p0 - 0.5 * GRAVITY * flight_time**2) / flight_time
    for _ in range(6 if k > 0.0 else 0):  # shooting; the miss shrinks ~k T per round
        miss = target - flight_end(p0, v, k, flight_time)
        v = v + miss / flight_time
        if np.abs(miss).max() < AIM_TOLERANCE:  # after this correction: ~k T of it
            break
    return v


def flight_time_for_apex(origin_z: float, apex_z: float, plane_z: float) -> float:
    """Drag-free time [s] from ``origin_z`` up to ``apex_z`` and down to ``plane_z``."""
    return float(np.sqrt(2.0 * (apex_z - origin_z) / G) + np.sqrt(2.0 * (apex_z - plane_z) / G))


def point_in_workspace(rng: np.random.Generator, polygon: np.ndarray) -> np.ndarray:
    """A point (2,) drawn uniformly from a convex polygon (V, 2) by rejection."""
    from juggle.tracking.selection import point_in_polygon

    lo, hi = polygon.min(axis=0), polygon.max(axis=0)
    while True:
        x, y = rng.uniform(lo, hi)
        if point_in_polygon(x, y, polygon):
            return np.array([x, y])


@dataclass(frozen=True)
class Flight:
    """One partner throw: start time [s], origin (3,), launch velocity (3,), drag k, and where
    (3,) and when [s] it crosses the catch plane descending."""

    t0: float
    origin: np.ndarray
    velocity: np.ndarray
    k: float
    touchdown: np.ndarray
    t_touchdown: float


def partner_throw(rng: np.random.Generator, cfg: Config, t0: float, k: float = 0.0,
                  apex: tuple[float, float] = (1.8, 2.4)) -> Flight:
    """A throw from near the partner's hand into the workspace with an apex drawn from ``apex``
    [m] above the floor."""
    origin = np.array(cfg.throw.target) + rng.uniform(-0.08, 0.08, 3) * (1.0, 1.0, 0.5)
    xy = point_in_workspace(rng, np.array(cfg.partner.targets))
    target = np.array([xy[0], xy[1], cfg.catch.plane_z])
    t_f = flight_time_for_apex(origin[2], rng.uniform(*apex), cfg.catch.plane_z)
    v0 = aim(origin, target, t_f, k)
    return Flight(t0, origin, v0, k, target, t0 + t_f)


@dataclass(frozen=True)
class Scene:
    """Ground truth of a synthetic session at the mocap frame times.

    Attributes:
        times: (F,) frame times [s]. balls: (B, F, 3) positions [m], NaN while a ball is absent.
        funnel: (F, 3) funnel origin [m]. phases: per ball, the true (time, phase) transitions.
        flights: the partner's throws toward the robot, in time order, with the ball's index.
    """

    times: np.ndarray
    balls: np.ndarray
    funnel: np.ndarray
    phases: tuple[tuple[tuple[float, Phase], ...], ...]
    flights: tuple[tuple[int, Flight], ...]


class _Path:
    """Piecewise cubic Hermite path through keyframes (t, position, velocity)."""

    def __init__(self, keys: list[tuple[float, np.ndarray, np.ndarray]]) -> None:
        self.keys = sorted(keys, key=lambda k: k[0])

    def __call__(self, t: np.ndarray) -> np.ndarray:
        out = np.empty((t.size, 3))
        ts = np.array([k[0] for k in self.keys])
        for i, ti in enumerate(t):
            j = int(np.searchsorted(ts, ti, side="right")) - 1
            if j < 0:
                out[i] = self.keys[0][1]
                continue
            if j >= len(self.keys) - 1:
                out[i] = self.keys[-1][1]
                continue
            (t0, p0, v0), (t1, p1, v1) = self.keys[j], self.keys[j + 1]
            h = t1 - t0
            s = (ti - t0) / h
            h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
            h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
            out[i] = h00 * p0 + h10 * h * v0 + h01 * p1 + h11 * h * v1
        return out


def cascade(cfg: Config, rng: np.random.Generator, balls: int, cycles: int, rate_hz: float,
            k: float = 0.0, period: float = 2.95, carry: float = 0.45) -> Scene:
    """A shared cascade: every ``period`` [s] each ball goes partner -> robot -> partner.

    The partner holds each ball at its own spot near the throw target, throws it into the
    workspace (apex 1.8-2.4 m), the funnel waits at the touchdown point, carries the ball for
    ``carry`` [s] and throws it back to the partner's spot (apex about 2 m).
    """
    plane = cfg.catch.plane_z
    hand = np.array(cfg.throw.target)
    spots = [hand + np.array([0.0, 0.075 * (i - (balls - 1) / 2), 0.0]) for i in range(balls)]
    rest = np.array([0.41, 0.0, plane - 0.035])
    end = 0.6 + cycles * period + period
    times = np.arange(0.0, end, 1.0 / rate_hz)
    pos = np.full((balls, times.size, 3), np.nan)
    phases: list[list[tuple[float, Phase]]] = [[(0.0, Phase.HELD_BY_HUMAN)] for _ in range(balls)]
    flights: list[tuple[int, Flight]] = []
    keys: list[tuple[float, np.ndarray, np.ndarray]] = [(0.0, rest, np.zeros(3))]
    # ball, start, end, and the flight (p0, v0, launch time), or None while the funnel carries it
    segments: list[tuple[int, float, float, tuple[np.ndarray, np.ndarray, float] | None]] = []
    for c in range(cycles):
        for b in range(balls):
            t_throw = 0.6 + c * period + b * period / balls
            f = partner_throw(rng, cfg, t_throw, k)
            f = _from_spot(f, spots[b], k)
            flights.append((b, f))
            t_catch = f.t_touchdown
            release_at = f.touchdown + np.array([0.02, 0.0, 0.12])
            t_back = flight_time_for_apex(release_at[2], 2.0, spots[b][2])
            v_back = aim(release_at, spots[b], t_back, k)
            t_release = t_catch + carry
            keys += [(t_catch - 0.12, f.touchdown, np.zeros(3)),
                     (t_catch, f.touchdown, np.zeros(3)),
                     (t_release, release_at, v_back),  # release, then a short follow-through
                     (t_release + 0.1, release_at + 0.05 * v_back, np.zeros(3))]
            segments.append((b, t_throw, t_catch, (f.origin, f.velocity, t_throw)))
            segments.append((b, t_catch, t_release, None))
            segments.append((b, t_release, t_release + t_back, (release_at, v_back, t_release)))
            phases[b] += [(t_throw, Phase.FLIGHT_TO_ROBOT), (t_catch, Phase.HELD_BY_ROBOT),
                          (t_release, Phase.FLIGHT_TO_HUMAN),
                          (t_release + t_back, Phase.HELD_BY_HUMAN)]
    funnel = _Path(keys)(times)
    for b in range(balls):
        sway = 0.01 * np.stack([np.sin(2.1 * times + b), np.cos(1.7 * times + 2 * b),
                                0.5 * np.sin(1.3 * times)], axis=1)
        pos[b] = spots[b] + sway  # held by the partner unless a segment says otherwise
    for b, t0, t1, how in segments:
        m = (times >= t0) & (times < t1)
        if how is None:
            pos[b, m] = funnel[m]
        else:
            p0, v0, ts = how
            pos[b, m], _ = integrate_flight(p0, v0, k, times[m] - ts)
    return Scene(times, pos, funnel, tuple(tuple(p) for p in phases), tuple(flights))


def _from_spot(f: Flight, spot: np.ndarray, k: float) -> Flight:
    """The same throw, launched from the ball's own spot in the partner's hand."""
    t_f = f.t_touchdown - f.t0
    return Flight(f.t0, spot.copy(), aim(spot, f.touchdown, t_f, k), k, f.touchdown,
                  f.t_touchdown)


def frames(scene: Scene, rng: np.random.Generator, noise_std: tuple[float, ...],
           dropout: float = 0.0, ghosts: float = 0.0, nan_rows: float = 0.0
           ) -> list[tuple[float, np.ndarray]]:
    """Mocap frames (t, markers (M, 3)) of a scene: Gaussian noise, shuffled order, each ball
    missing with probability ``dropout``, a ghost marker (uniform in the room) with probability
    ``ghosts`` and a NaN row with probability ``nan_rows`` per frame."""
    out = []
    std = np.asarray(noise_std, dtype=float)
    for i, t in enumerate(scene.times):
        pts = scene.balls[:, i]
        pts = pts[np.isfinite(pts).all(axis=1)]
        if dropout > 0.0:
            pts = pts[rng.random(len(pts)) >= dropout]
        pts = pts + rng.normal(size=pts.shape) * std
        extra = []
        if rng.random() < ghosts:
            extra.append(rng.uniform([-0.5, -1.0, 0.2], [2.0, 1.5, 2.5]))
        if rng.random() < nan_rows:
            extra.append(np.full(3, np.nan))
        if extra:
            pts = np.vstack([pts, *extra])
        out.append((float(t), pts[rng.permutation(len(pts))]))
    return out

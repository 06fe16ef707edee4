"""Human-like synthetic takes: what a Motive recording of a real partner looks like.

:func:`~juggle.tracking.synthetic.cascade` moves the balls as a machine would: a held ball
rests at its spot, leaves it at the throw's launch velocity and stops dead when it comes back.
A person's hand does neither, and Motive does not see a held ball all the time. This module
turns a cascade into what the lab records:

- **windup**: before each throw the hand scoops the ball down and back (``dip`` [m] below
  and ``back`` [m] away from the robot), then accelerates it up and forward along a smooth
  path into the launch position and velocity (``windup`` [s]);
- **give**: a ball caught by the partner moves on with the hand, which decelerates it to
  rest ``give_depth`` [m] lower within ``give`` [s] and lifts it back to its spot;
- **occlusion**: while the partner holds a ball, the hand hides it in bursts (a burst starts
  in a frame with probability ``occlusion``, its length is geometric with mean
  ``occlusion_frames``); in flight a single frame is lost with probability ``dropout``;
- **re-labelling**: Motive gives a marker that comes back after it was lost a new name
  (``Unlabeled 1001``, ``Unlabeled 1002``, ...): :func:`marker_columns` splits each ball's
  visible runs into such columns, as a Motive CSV export has them.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from juggle.tracking.phases import Phase
from juggle.tracking.synthetic import Scene

FIRST_LABEL = 1001  # Motive's numbering of unlabeled markers in an export


def _hermite(t: np.ndarray, keys: list[tuple[float, np.ndarray, np.ndarray]]) -> np.ndarray:
    """Positions (N, 3) at ``t`` on the cubic Hermite path through (time, position, velocity)
    keys (sorted, t within their span)."""
    out = np.empty((t.size, 3))
    ts = np.array([k[0] for k in keys])
    for i, ti in enumerate(t):
        j = min(max(int(np.searchsorted(ts, ti, side="right")) - 1, 0), len(keys) - 2)
        (t0, p0, v0), (t1, p1, v1) = keys[j], keys[j + 1]
        h = t1 - t0
        s = (ti - t0) / h
        out[i] = ((2 * s**3 - 3 * s**2 + 1) * p0 + (s**3 - 2 * s**2 + s) * h * v0
                  + (-2 * s**3 + 3 * s**2) * p1 + (s**3 - s**2) * h * v1)
    return out


def _held_intervals(scene: Scene, b: int) -> list[tuple[float, float]]:
    """[start, end) of each Held by Human phase of ball ``b`` (end: inf for the last)."""
    ph = scene.phases[b]
    out = []
    for i, (t, p) in enumerate(ph):
        if p is Phase.HELD_BY_HUMAN:
            out.append((t, ph[i + 1][0] if i + 1 < len(ph) else np.inf))
    return out


def humanlike(scene: Scene, windup: float = 0.25, dip: float = 0.12, back: float = 0.06,
              give: float = 0.12, give_depth: float = 0.08) -> Scene:
    """The same scene (phases, flights, touchdowns) with the partner's hand moving the held
    balls: a windup into every throw and a give at every catch (see the module)."""
    pos = scene.balls.copy()
    times = scene.times
    launches = {(b, round(f.t0, 9)): f for b, f in scene.flights}
    dt = float(times[1] - times[0]) if times.size > 1 else 0.01
    away = np.array([1.0, 0.0, 0.0])  # the partner stands at +x of the robot
    for b in range(pos.shape[0]):
        for t_a, t_b in _held_intervals(scene, b):
            hold = (t_b if np.isfinite(t_b) else times[-1]) - t_a
            inside = (times >= t_a) & (times < t_b)
            idx = np.flatnonzero(inside)
            if idx.size < 4:
                continue
            rest = pos[b, idx[0]].copy()
            if t_a > 0.0 and idx[0] >= 2:  # a catch: give, from the arrival velocity
                v_in = (pos[b, idx[0] - 1] - pos[b, idx[0] - 2]) / dt
                g = min(give, 0.25 * hold)
                low = rest - np.array([0.0, 0.0, give_depth])
                keys = [(t_a, rest, v_in), (t_a + g, low, np.zeros(3)),
                        (t_a + 2 * g, rest, np.zeros(3))]
                m = idx[times[idx] < t_a + 2 * g]
                pos[b, m] = _hermite(times[m], keys)
            f = launches.get((b, round(t_b, 9))) if np.isfinite(t_b) else None
            if f is not None:  # a throw: scoop down and back, then up and out into the launch
                w = min(windup, 0.45 * hold)
                m = idx[times[idx] >= t_b - w]
                if m.size < 2:
                    continue
                scoop = f.origin - np.array([0.0, 0.0, dip]) + back * away
                keys = [(float(times[m[0]]), pos[b, m[0]].copy(), np.zeros(3)),
                        (t_b - 0.5 * w, scoop, np.zeros(3)), (t_b, f.origin, f.velocity)]
                pos[b, m] = _hermite(times[m], keys)
    return dataclasses.replace(scene, balls=pos)


def visibility(scene: Scene, rng: np.random.Generator, occlusion: float = 0.04,
               occlusion_frames: float = 12.0, dropout: float = 0.01) -> np.ndarray:
    """(B, F) True where Motive sees the ball: hand occlusions in bursts while the partner
    holds it, single lost frames otherwise (see the module)."""
    n_b, n_f = scene.balls.shape[:2]
    seen = np.isfinite(scene.balls).all(axis=2)
    for b in range(n_b):
        held = np.zeros(n_f, dtype=bool)
        for t_a, t_b in _held_intervals(scene, b):
            held |= (scene.times >= t_a) & (scene.times < t_b)
        i = 0
        while i < n_f:
            if held[i] and rng.random() < occlusion:
                n = int(rng.geometric(1.0 / max(occlusion_frames, 1.0)))
                stop = i + n
                while stop > i and stop <= n_f and not held[min(stop, n_f) - 1]:
                    stop -= 1  # a burst ends when the hand lets go
                seen[b, i:stop] = False
                i = max(stop, i + 1)
                continue
            if not held[i] and rng.random() < dropout:
                seen[b, i] = False
            i += 1
    return seen


def marker_columns(scene: Scene, seen: np.ndarray, rng: np.random.Generator,
                   noise_std: tuple[float, ...] | np.ndarray) -> dict[str, np.ndarray]:
    """Motive's unlabeled marker columns: each visible run of each ball under a new name,
    (F, 3) [m] world positions with noise, NaN outside its run. Names in order of appearance."""
    std = np.asarray(noise_std, dtype=float)
    runs = []
    for b in range(seen.shape[0]):
        s = np.concatenate([[False], seen[b], [False]])
        edges = np.flatnonzero(s[1:] != s[:-1])
        runs += [(int(a), int(e), b) for a, e in zip(edges[::2], edges[1::2], strict=True)]
    runs.sort()
    cols: dict[str, np.ndarray] = {}
    for k, (a, e, b) in enumerate(runs):
        col = np.full((seen.shape[1], 3), np.nan)
        col[a:e] = scene.balls[b, a:e] + rng.normal(size=(e - a, 3)) * std
        cols[f"Unlabeled {FIRST_LABEL + k}"] = col
    return cols

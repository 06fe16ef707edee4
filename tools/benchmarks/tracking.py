"""Touchdown prediction accuracy and the cost of one tracker frame update.

Accuracy: seeded partner throws (apex 1.8-2.4 m, from near the partner's hand into the
workspace) observed with the paper's noise at 100 and 125 Hz; each throw runs through a fresh
tracker (held, released, flying; no robot), and the predicted catch-plane crossing is compared
with the true one when the ball is 0.1, 0.2, 0.3 and 0.5 s from touchdown. Throws are drawn with
and without quadratic air drag (k from the ball settings); the tracker models drag with the same
k. Cost: the wall time of Tracker.step over a 3- and a 5-ball cascade at 100 Hz with drag on
(the median of five passes, as the machine's speed drifts between passes).
"""

from __future__ import annotations

import os
import time

import numpy as np

from juggle.config import load_config
from juggle.tracking import Tracker
from juggle.tracking.synthetic import cascade, frames, integrate_flight, partner_throw

HORIZONS = (0.1, 0.2, 0.3, 0.5)
RATES = (100, 125)
THROWS = int(os.environ.get("JUGGLE_BENCH_THROWS", "1000"))

DESCRIPTION = {
    "td_err_p50_mm_200ms_100hz": "median touchdown error 0.2 s before touchdown, 100 Hz [mm] "
                                 "(target <= 2)",
    "td_err_p90_mm_200ms_100hz": "p90 of the same [mm] (target <= 5)",
    "update_us_p50_3balls": "Tracker.step, 3-ball cascade, median [us] (target <= 100)",
    "update_us_p90_3balls": "Tracker.step, 3-ball cascade, p90 [us]",
    "update_us_p50_5balls": "Tracker.step, 5-ball cascade, median [us]",
    "update_us_p90_5balls": "Tracker.step, 5-ball cascade, p90 [us]",
    "throws": "throws per rate and drag setting",
}
for _r in RATES:
    for _h in HORIZONS:
        for _q in ("p50", "p90"):
            for _d in ("", "_drag"):
                DESCRIPTION.setdefault(
                    f"td_err_{_q}_mm_{int(_h * 1000)}ms_{_r}hz{_d}",
                    f"{_q} touchdown error {_h:.1f} s before touchdown, {_r} Hz"
                    f"{', with air drag' if _d else ', no drag'} [mm]")


def _errors(rate: int, drag: bool, seed: int) -> dict[float, list[float]]:
    cfg = load_config()
    k = cfg.balls.drag_k if drag else 0.0
    if not drag:
        cfg = load_config(None, ["balls.drag_coefficient=0"])
    rng = np.random.default_rng(seed)
    std = np.array(cfg.mocap.noise_std)
    errs: dict[float, list[float]] = {h: [] for h in HORIZONS}
    dt = 1.0 / rate
    for _ in range(THROWS):
        f = partner_throw(rng, cfg, 0.3, k)
        t_end = f.t_touchdown + 0.02
        times = np.arange(0.0, t_end, dt) + rng.uniform(0, dt)
        held = times < f.t0
        pos = np.empty((times.size, 3))
        pos[held] = f.origin
        pos[~held], _ = integrate_flight(f.origin, f.velocity, k, times[~held] - f.t0)
        noisy = pos + rng.normal(size=pos.shape) * std
        tracker = Tracker.from_config(cfg)
        preds = []
        for t, z in zip(times, noisy, strict=True):
            out = tracker.step(float(t), z[None])
            td = next((b.touchdown for b in out.balls if b.touchdown is not None), None)
            preds.append(td)
        for h in HORIZONS:
            i = int(np.argmin(np.abs(times - (f.t_touchdown - h))))
            td = preds[i]
            if td is None:
                errs[h].append(np.inf)  # no prediction at all counts as a miss
            else:
                errs[h].append(float(np.hypot(*(td.position[:2] - f.touchdown[:2]))) * 1e3)
    return errs


def _update_cost(balls: int) -> np.ndarray:
    cfg = load_config()
    rng = np.random.default_rng(7)
    period = max(2.95, 0.75 * balls)
    scene = cascade(cfg, rng, balls, 3, 100.0, k=cfg.balls.drag_k, period=period)
    fr = frames(scene, rng, cfg.mocap.noise_std)
    tracker = Tracker.from_config(cfg)
    cost = np.empty(len(fr))
    for i, (t, z) in enumerate(fr):
        start = time.perf_counter_ns()
        tracker.step(t, z, scene.funnel[i])
        cost[i] = (time.perf_counter_ns() - start) / 1e3
    return cost[len(cost) // 10:]  # skip the start-up (track births)


def run() -> dict[str, float]:
    out: dict[str, float] = {}
    for rate in RATES:
        for drag in (False, True):
            errs = _errors(rate, drag, seed=rate + (1000 if drag else 0))
            for h, e in errs.items():
                suffix = f"{int(h * 1000)}ms_{rate}hz{'_drag' if drag else ''}"
                out[f"td_err_p50_mm_{suffix}"] = float(np.percentile(e, 50))
                out[f"td_err_p90_mm_{suffix}"] = float(np.percentile(e, 90))
    for n in (3, 5):
        # five passes; this shared VM has slow phases: report the median pass
        passes = [_update_cost(n) for _ in range(5)]
        order = np.argsort([np.median(c) for c in passes])
        c = passes[order[2]]
        out[f"update_us_p50_{n}balls"] = float(np.median(c))
        out[f"update_us_p90_{n}balls"] = float(np.percentile(c, 90))
    out["throws"] = float(THROWS)
    head = ["td_err_p50_mm_200ms_100hz", "td_err_p90_mm_200ms_100hz", "update_us_p50_3balls"]
    return {k: out[k] for k in head} | {k: v for k, v in out.items() if k not in head}

"""Figures of the ablation sweep: the paper's Fig. 5 (success and streaks against frequency) and
Fig. 6 (top-down maps of the partner's target touchdown points, coloured by success); of a
grid sweep (``juggle sweep --grid``): Fig. 5 with a curve per value of the other axes when the
grid has a frequency axis, and the success of each point as a bar."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from juggle.config import Config
from juggle.sim.sweep import MAX_BALLS, PointResult, condition_label, format_value

STYLES = {(False, True): "s--", (False, False): "s:", (True, False): "o-", (True, True): "D-"}
MARKERS = "osD^v<>ph*"  # the curves of a grid's other axes


def _conditions(results: list[PointResult]) -> list[tuple[bool, bool]]:
    """The (collisions, avoid) conditions in ``results``: collisions off first."""
    return sorted({r.point.condition for r in results}, key=lambda c: (c[0], c[1]))


def _curves(results: list[PointResult]) -> list[tuple[str, str, list[PointResult]]]:
    """(label, style, points) of each curve over frequency: a condition's of the default sweep;
    of a grid, one per combination of the values of its other axes than ``frequency``."""
    if not any(r.point.overrides for r in results):
        return [(condition_label(*c), STYLES[c], [r for r in results if r.point.condition == c])
                for c in _conditions(results)]
    groups: dict[tuple[tuple[str, Any], ...], list[PointResult]] = {}
    for r in results:
        groups.setdefault(tuple((k, v) for k, v in r.point.overrides if k != "frequency"),
                          []).append(r)
    return [(", ".join(f"{k}={format_value(v)}" for k, v in key) or "every point",
             f"{MARKERS[i % len(MARKERS)]}-", rs) for i, (key, rs) in enumerate(groups.items())]


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_success_over_frequency(results: list[PointResult], cfg: Config, out: Path) -> Path:
    """Robot-side success rate per throw and expected streak length against throw frequency,
    one curve per condition: collisions off, on without and on with collision-aware throwing
    (paper Fig. 5, which has the first two); of a grid, one per combination of its other
    axes' values."""
    plt = _plt()
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(6.4, 6.0), sharex=True)
    curves = _curves(results)
    for label, style, points in curves:
        rows = sorted(((r.point.frequency, r.summary) for r in points), key=lambda x: x[0])
        if not rows:
            continue
        f = np.array([x for x, _ in rows])
        rate = np.array([np.nan if s["robot_success_rate"] is None
                         else 100.0 * s["robot_success_rate"] for _, s in rows])
        streak = np.array([np.nan if s["expected_streak"] is None else s["expected_streak"]
                           for _, s in rows])
        ax1.plot(f, rate, style, label=label)
        ax2.plot(f, streak, style, label=label)
    cycle = cfg.partner.cycle_time
    for n in range(1, MAX_BALLS + 1):
        for ax in (ax1, ax2):
            ax.axvline(n / cycle, color="0.8", lw=0.8, zorder=0)
        ax1.text(n / cycle, 101, f"{n} ball{'s' if n > 1 else ''}", ha="center", va="bottom",
                 fontsize=8, color="0.4")
    ax1.set_ylabel("robot-side success per throw [%]")
    ax1.set_ylim(0, 108)
    ax1.legend(loc="lower left", fontsize=10 if len(curves) <= 4 else 7)
    ax1.grid(alpha=0.3)
    ax2.set_ylabel("expected success streak [throws]")
    ax2.set_xlabel("partner throw frequency toward the robot [Hz]")
    ax2.set_yscale("log")
    ax2.grid(alpha=0.3, which="both")
    throws = max(r.summary["throws_to_robot"] for r in results)
    fig.suptitle(f"Simulated success against throw frequency ({throws} throws per point)")
    return _save(fig, out)


def plot_success_maps(results: list[PointResult], cfg: Config, out: Path,
                      balls: int | None = 3) -> Path:
    """Top-down maps of the partner's target touchdown points, green for a robot-side success
    and red for a failure, one map per condition (collisions off, on without and on with
    avoidance), pooled over the points of the
    ``balls``-ball regime (the paper pools the 3-ball frequencies; every point when None or
    when the sweep has none of that regime), with the workspace polygon and the robot's base
    (paper Fig. 6)."""
    if balls is not None and not any(r.point.balls == balls for r in results):
        balls = None
    plt = _plt()
    conds = _conditions(results)
    fig, axes = plt.subplots(1, len(conds), figsize=(4.2 * len(conds), 5.4), sharex=True,
                             sharey=True, squeeze=False)
    axes = axes[0]
    poly = np.array(cfg.catch.workspace)
    for ax, cond in zip(axes, conds, strict=True):
        pts, ok = [], []
        for r in results:
            p = r.point
            if p.condition != cond:
                continue
            if balls is not None and p.balls != balls:
                continue
            for t in r.throws:
                if t["outcome"] is None:
                    continue
                pts.append(t["target"][:2])
                ok.append(t["outcome"] == "success")
        closed = np.vstack([poly, poly[:1]])
        ax.plot(closed[:, 0], closed[:, 1], "k-", lw=1, label="reachable workspace")
        ax.plot(0.0, 0.0, "k^", ms=9, label="robot base")
        if pts:
            a, k = np.array(pts), np.array(ok)
            ax.scatter(a[k, 0], a[k, 1], s=10, c="tab:green", label=f"success ({k.sum()})")
            ax.scatter(a[~k, 0], a[~k, 1], s=14, c="tab:red", marker="x",
                       label=f"failure ({(~k).sum()})")
            rate = 100.0 * k.mean()
            ax.set_title(f"{condition_label(*cond)}: {rate:.1f} % of {k.size}", fontsize=10)
        else:
            ax.set_title(f"{condition_label(*cond)}: no throws", fontsize=10)
        ax.set_xlabel("x [m] (forward)")
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2, fontsize=8)
    axes[0].set_ylabel("y [m] (left)")
    pooled = [r.point.frequency for r in results if balls is None or r.point.balls == balls]
    span = (f", {balls}-ball regime" if balls is not None else ", all points") + \
        f" ({min(pooled):.2f}-{max(pooled):.2f} Hz)"
    fig.suptitle(f"Partner target touchdown points on the catch plane{span}")
    return _save(fig, out)


def plot_success_per_point(results: list[PointResult], out: Path) -> Path:
    """Robot-side success rate per throw of each point of a grid, a bar each, top to bottom in
    the grid's order, labelled with the point's values and its number of throws."""
    plt = _plt()
    n = len(results)
    fig, ax = plt.subplots(figsize=(8.0, min(60.0, 1.4 + 0.3 * n)))
    y = np.arange(n)
    rate = np.array([np.nan if r.summary["robot_success_rate"] is None
                     else 100.0 * r.summary["robot_success_rate"] for r in results])
    ax.barh(y, np.nan_to_num(rate), color="tab:green", height=0.7)
    for i, r in enumerate(results):
        text = "-" if np.isnan(rate[i]) else f"{rate[i]:.1f} %"
        ax.text(1.0, i, f"{text} of {r.summary['throws_to_robot']}", va="center", fontsize=7,
                color="white" if rate[i] > 25 else "black")
    ax.set_yticks(y, [r.point.describe() for r in results], fontsize=7 if n > 12 else 9)
    ax.invert_yaxis()
    ax.set_xlim(0, 100)
    ax.set_xlabel("robot-side success per throw [%]")
    ax.grid(alpha=0.3, axis="x")
    fig.suptitle(f"Simulated success per grid point ({n} points)")
    return _save(fig, out)


def _save(fig: Any, out: Path) -> Path:
    """Lay ``fig`` out, write it to ``out`` (its directory made) and close it."""
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=130)
    _plt().close(fig)
    return out

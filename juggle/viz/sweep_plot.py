"""Figures of the ablation sweep: the paper's Fig. 5 (success and streaks against frequency) and
Fig. 6 (top-down maps of the partner's target touchdown points, coloured by success)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from juggle.config import Config
from juggle.sim.sweep import MAX_BALLS, PointResult, condition_label

STYLES = {(False, True): "s--", (False, False): "s:", (True, False): "o-", (True, True): "D-"}


def _conditions(results: list[PointResult]) -> list[tuple[bool, bool]]:
    """The (collisions, avoid) conditions in ``results``: collisions off first."""
    return sorted({r.point.condition for r in results}, key=lambda c: (c[0], c[1]))


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_success_over_frequency(results: list[PointResult], cfg: Config, out: Path) -> Path:
    """Robot-side success rate per throw and expected streak length against throw frequency,
    one curve per condition: collisions off, on without and on with collision-aware throwing
    (paper Fig. 5, which has the first two)."""
    plt = _plt()
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(6.4, 6.0), sharex=True)
    for cond in _conditions(results):
        style = STYLES[cond]
        rows = sorted((r.point.frequency, r.summary) for r in results
                      if r.point.condition == cond)
        if not rows:
            continue
        f = np.array([x for x, _ in rows])
        rate = np.array([np.nan if s["robot_success_rate"] is None
                         else 100.0 * s["robot_success_rate"] for _, s in rows])
        streak = np.array([np.nan if s["expected_streak"] is None else s["expected_streak"]
                           for _, s in rows])
        label = condition_label(*cond)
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
    ax1.legend(loc="lower left")
    ax1.grid(alpha=0.3)
    ax2.set_ylabel("expected success streak [throws]")
    ax2.set_xlabel("partner throw frequency toward the robot [Hz]")
    ax2.set_yscale("log")
    ax2.grid(alpha=0.3, which="both")
    throws = max(r.summary["throws_to_robot"] for r in results)
    fig.suptitle(f"Simulated success against throw frequency ({throws} throws per point)")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=130)
    plt.close(fig)
    return out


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
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=130)
    plt.close(fig)
    return out

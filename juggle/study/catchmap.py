"""The paper's Fig. 7: a top-down map of the catch locations, coloured by success, with the
success rate estimated on a grid, one panel per condition."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from juggle.study.tables import SessionThrows

CELL = 0.1  # [m] the grid on which the success rate is estimated
MIN_PER_CELL = 3  # throws a cell needs before it shows a rate


def success_grid(points: np.ndarray, ok: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                 cell: float = CELL) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(x edges, y edges, rate (nx, ny)) of the throws at ``points`` (N, 2) [m] with success
    ``ok`` (N,): NaN where a cell has fewer than :data:`MIN_PER_CELL` throws."""
    xe = np.arange(lo[0], hi[0] + cell, cell)
    ye = np.arange(lo[1], hi[1] + cell, cell)
    n, _, _ = np.histogram2d(points[:, 0], points[:, 1], [xe, ye])
    k, _, _ = np.histogram2d(points[ok, 0], points[ok, 1], [xe, ye])
    with np.errstate(invalid="ignore", divide="ignore"):
        rate = np.where(n >= MIN_PER_CELL, k / n, np.nan)
    return xe, ye, rate


def plot_catch_map(sessions: Sequence[SessionThrows], workspace: np.ndarray, out: Path,
                   title: str = "catch locations") -> Path:
    """Write the map to ``out`` (PNG): per condition the touchdown point of every scored throw
    (green returned, red dropped), the estimated success rate per cell and the workspace
    polygon ``workspace`` (V, 2) [m]."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    conds = sorted({s.condition for s in sessions})
    fig, axes = plt.subplots(1, max(1, len(conds)), figsize=(4.2 * max(1, len(conds)), 4.4),
                             squeeze=False)
    poly = np.vstack([workspace, workspace[:1]])
    lo = np.minimum(workspace.min(axis=0), -0.1) - 0.3
    hi = workspace.max(axis=0) + 0.3
    image = None
    for ax, cond in zip(axes[0], conds, strict=False):
        throws = [t for s in sessions if s.condition == cond for t in s.throws]
        pts = np.array([t.touchdown for t in throws], dtype=float).reshape(-1, 2)
        ok = np.array([t.success for t in throws], dtype=bool)
        seen = np.isfinite(pts).all(axis=1)
        pts, ok = pts[seen], ok[seen]
        if len(pts):
            xe, ye, rate = success_grid(pts, ok, lo, hi)
            image = ax.pcolormesh(xe, ye, rate.T, cmap="RdYlGn", vmin=0.0, vmax=1.0,
                                  alpha=0.45, shading="flat")
            ax.scatter(pts[ok, 0], pts[ok, 1], s=7, c="tab:green", label="returned")
            ax.scatter(pts[~ok, 0], pts[~ok, 1], s=9, c="tab:red", marker="x",
                       label="dropped")
        ax.plot(poly[:, 0], poly[:, 1], "k-", lw=1.2, label="reachable workspace")
        rate_txt = f"{100 * ok.mean():.1f} %" if len(ok) else "-"
        ax.set_title(f"{cond} ball{'s' if cond > 1 else ''}: {len(pts)} throws, {rate_txt}")
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.grid(alpha=0.3)
    axes[0][0].legend(loc="lower left", fontsize=7)
    if image is not None:
        fig.colorbar(image, ax=axes[0].tolist(), shrink=0.8, label="estimated success rate")
    fig.suptitle(title)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out

"""The paper's simulation ablation (IV-B): sessions over throw frequencies, collisions on and off.

Every point (frequency, collisions) is one long session of ``sweep.throws`` partner throws with
as many balls as the frequency's juggling pattern holds (``round(f * partner.cycle_time)``,
1 to 4). Points run in parallel worker processes; each returns its summary and its throws'
ground truth (target touchdown point, outcome), from which :func:`write_csv` writes the tables
and :mod:`juggle.viz.sweep_plot` draws the paper's Fig. 5 and Fig. 6.
"""

from __future__ import annotations

import csv
import multiprocessing as mp
import os
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from juggle.config import Config
from juggle.errors import JuggleError


class SweepError(JuggleError):
    """Saved sweep points cannot be read."""


@dataclass(frozen=True)
class SweepPoint:
    """One session of the sweep: frequency [Hz], collisions, balls, throws, seed."""

    frequency: float
    collisions: bool
    balls: int
    throws: int
    seed: int


@dataclass(frozen=True)
class PointResult:
    """A finished point: its summary (``juggle sim --json``'s keys) and its throws
    (:meth:`juggle.sim.truth.ThrowRecord.as_dict`)."""

    point: SweepPoint
    summary: dict[str, Any]
    throws: list[dict[str, Any]]


def balls_for(frequency: float, cycle_time: float) -> int:
    """Balls in a partner pattern thrown at ``frequency`` [Hz]: f * cycle time, 1 to 4."""
    return int(min(4, max(1, round(frequency * cycle_time))))


def sweep_points(cfg: Config, quick: bool = False) -> list[SweepPoint]:
    """The points of a sweep (or of ``--quick``), collisions on and off for each frequency."""
    sw = cfg.sweep
    freqs = sw.quick_frequencies if quick else sw.frequencies
    throws = sw.quick_throws if quick else sw.throws
    return [SweepPoint(f, on, balls_for(f, cfg.partner.cycle_time), throws, cfg.sim.seed + i)
            for i, f in enumerate(freqs) for on in (True, False)]


def run_point(job: tuple[Config, SweepPoint]) -> PointResult:
    """Run one point (in a worker): its summary and its throws as plain values."""
    from juggle.model.robot import load_robot
    from juggle.sim.session import Session, SessionSettings

    cfg, point = job
    robot = load_robot(cfg.robot.model or None)
    settings = SessionSettings(point.balls, point.throws, point.frequency, point.seed,
                               point.collisions)
    result = Session(cfg, robot, settings).run()
    return PointResult(point, result.summary(), [r.as_dict() for r in result.records])


def run_sweep(cfg: Config, points: list[SweepPoint], workers: int = 0,
              done: Callable[[PointResult], None] | None = None) -> list[PointResult]:
    """Run every point, ``workers`` processes at a time (0: one per CPU); ``done`` is called
    with each finished point. Results come back in the order of ``points``."""
    n = workers or os.cpu_count() or 1
    if cfg.planner.library and n > 1 and len(points) > 1:
        # built once here, loaded by every worker (not built by two at once)
        from juggle.model.robot import load_robot
        from juggle.planning.library import ensure_library

        ensure_library(cfg, load_robot(cfg.robot.model or None))
    jobs = [(cfg, p) for p in points]
    out: dict[SweepPoint, PointResult] = {}
    if n == 1 or len(jobs) == 1:
        results: Iterator[PointResult] = map(run_point, jobs)
        for r in results:
            out[r.point] = r
            if done is not None:
                done(r)
    else:
        ctx = mp.get_context("spawn")  # no inherited MuJoCo or OSQP state
        with ctx.Pool(min(n, len(jobs))) as pool:
            for r in pool.imap_unordered(run_point, jobs):
                out[r.point] = r
                if done is not None:
                    done(r)
    return [out[p] for p in points]


def save_point(result: PointResult, out_dir: Path) -> Path:
    """One finished point as ``<out_dir>/<frequency>Hz-collisions-<on|off>.json``."""
    import json

    p = result.point
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / f"{p.frequency:.3f}Hz-collisions-{'on' if p.collisions else 'off'}.json"
    with path.open("w") as f:
        json.dump({"point": {"frequency": p.frequency, "collisions": p.collisions,
                             "balls": p.balls, "throws": p.throws, "seed": p.seed},
                   "summary": result.summary, "throws": result.throws}, f)
    return path


def load_points(points_dir: Path) -> list[PointResult]:
    """The points saved by :func:`save_point` in ``points_dir``, by frequency, collisions on
    first; a file that cannot be read raises :class:`SweepError` naming it."""
    import json

    out = []
    for path in sorted(Path(points_dir).glob("*.json")):
        try:
            d = json.loads(path.read_text())
            p = d["point"]
            point = SweepPoint(float(p["frequency"]), bool(p["collisions"]), int(p["balls"]),
                               int(p["throws"]), int(p["seed"]))
            out.append(PointResult(point, d["summary"], d["throws"]))
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise SweepError(f"{path}: not a sweep point ({exc})") from None
    if not out:
        raise SweepError(f"{points_dir}: no sweep points (*.json)")
    return sorted(out, key=lambda r: (r.point.frequency, not r.point.collisions))


POINT_COLUMNS = ("frequency", "collisions", "balls", "throws_to_robot", "robot_catches",
                 "robot_success_rate", "expected_streak", "max_streak", "speed_factor",
                 "wall_time")
THROW_COLUMNS = ("frequency", "collisions", "index", "t", "target_x", "target_y", "outcome",
                 "success")


def write_csv(results: list[PointResult], out_dir: Path) -> tuple[Path, Path]:
    """``sweep.csv`` (one row per point, with failures by cause) and ``throws.csv`` (one row
    per throw: target and outcome) in ``out_dir``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    causes = sorted({c for r in results for c in r.summary["failures"]})
    points = out_dir / "sweep.csv"
    with points.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow([*POINT_COLUMNS, *(f"failed_{c}" for c in causes)])
        for r in results:
            s, p = r.summary, r.point
            w.writerow([p.frequency, p.collisions, p.balls, *(s[k] for k in POINT_COLUMNS[3:]),
                        *(s["failures"].get(c, 0) for c in causes)])
    throws = out_dir / "throws.csv"
    with throws.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(THROW_COLUMNS)
        for r in results:
            for t in r.throws:
                if t["outcome"] is None:
                    continue
                w.writerow([r.point.frequency, r.point.collisions, t["index"], t["t"],
                            t["target"][0], t["target"][1], t["outcome"],
                            t["outcome"] == "success"])
    return points, throws

"""The paper's simulation ablation (IV-B): sessions over throw frequencies, collisions on and off,
and collision-aware throwing (issue 17) on and off.

Every point (frequency, collisions, avoidance) is one long session of ``sweep.throws`` partner
throws with as many balls as the frequency's juggling pattern holds (``round(f *
partner.cycle_time)``, 1 to 5). Each frequency has the three conditions of :data:`CONDITIONS`,
all three on the same partner script (seed): collisions off (the paper's upper curve),
collisions on without avoidance (the paper's system), collisions on with it. Points run in
parallel worker processes; each returns its summary and its throws' ground truth (target
touchdown point, outcome), from which :func:`write_csv` writes the tables and
:mod:`juggle.viz.sweep_plot` draws the paper's Fig. 5 and Fig. 6.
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
    """One session of the sweep: frequency [Hz], collisions, balls, throws, seed, and
    collision-aware throwing (``planner.avoid_collisions``)."""

    frequency: float
    collisions: bool
    balls: int
    throws: int
    seed: int
    avoid: bool = True

    @property
    def condition(self) -> tuple[bool, bool]:
        """(collisions, avoid): the point's curve."""
        return self.collisions, self.avoid


# (collisions, avoid) of each frequency's points, and their names in tables and figures
CONDITIONS = ((False, True), (True, False), (True, True))


def condition_label(collisions: bool, avoid: bool) -> str:
    """``collisions off``, ``collisions on, no avoidance`` or ``collisions on, avoidance``
    (collisions off with avoidance off, from a sweep of before issue 17: ``collisions off,
    no avoidance``)."""
    if not collisions:
        return "collisions off" + ("" if avoid else ", no avoidance")
    return "collisions on, " + ("avoidance" if avoid else "no avoidance")


@dataclass(frozen=True)
class PointResult:
    """A finished point: its summary (``juggle sim --json``'s keys) and its throws
    (:meth:`juggle.sim.truth.ThrowRecord.as_dict`)."""

    point: SweepPoint
    summary: dict[str, Any]
    throws: list[dict[str, Any]]


MAX_BALLS = 5


def balls_for(frequency: float, cycle_time: float) -> int:
    """Balls in a partner pattern thrown at ``frequency`` [Hz]: f * cycle time, 1 to 5."""
    return int(min(MAX_BALLS, max(1, round(frequency * cycle_time))))


def sweep_points(cfg: Config, quick: bool = False) -> list[SweepPoint]:
    """The points of a sweep (or of ``--quick``): the :data:`CONDITIONS` of each frequency,
    on one seed per frequency."""
    sw = cfg.sweep
    freqs = sw.quick_frequencies if quick else sw.frequencies
    throws = sw.quick_throws if quick else sw.throws
    return [SweepPoint(f, on, balls_for(f, cfg.partner.cycle_time), throws, cfg.sim.seed + i,
                       avoid)
            for i, f in enumerate(freqs) for on, avoid in CONDITIONS]


def run_point(job: tuple[Config, SweepPoint]) -> PointResult:
    """Run one point (in a worker): its summary and its throws as plain values."""
    from dataclasses import replace

    from juggle.model.robot import load_robot
    from juggle.sim.session import Session, SessionSettings

    cfg, point = job
    cfg = replace(cfg, planner=replace(cfg.planner, avoid_collisions=point.avoid))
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
    """One finished point as
    ``<out_dir>/<frequency>Hz-collisions-<on|off>-avoid-<on|off>.json``."""
    import json

    p = result.point
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / (f"{p.frequency:.3f}Hz-collisions-{'on' if p.collisions else 'off'}"
                      f"-avoid-{'on' if p.avoid else 'off'}.json")
    with path.open("w") as f:
        json.dump({"point": {"frequency": p.frequency, "collisions": p.collisions,
                             "balls": p.balls, "throws": p.throws, "seed": p.seed,
                             "avoid": p.avoid},
                   "summary": result.summary, "throws": result.throws}, f)
    return path


def load_points(points_dir: Path) -> list[PointResult]:
    """The points saved by :func:`save_point` in ``points_dir``, by frequency and condition
    (:data:`CONDITIONS`'s order, as :func:`sweep_points` makes them); a file that cannot be
    read raises :class:`SweepError` naming it. A point saved before collision-aware throwing
    existed has no ``avoid``: it ran without."""
    import json

    out = []
    for path in sorted(Path(points_dir).glob("*.json")):
        try:
            d = json.loads(path.read_text())
            p = d["point"]
            point = SweepPoint(float(p["frequency"]), bool(p["collisions"]), int(p["balls"]),
                               int(p["throws"]), int(p["seed"]), bool(p.get("avoid", False)))
            out.append(PointResult(point, d["summary"], d["throws"]))
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise SweepError(f"{path}: not a sweep point ({exc})") from None
    if not out:
        raise SweepError(f"{points_dir}: no sweep points (*.json)")
    return sorted(out, key=lambda r: (r.point.frequency, _order(r.point.condition)))


def _order(condition: tuple[bool, bool]) -> int:
    """Where a condition's points go: in the order of :data:`CONDITIONS` (a sweep's own), an
    older sweep's collisions off without avoidance first."""
    return CONDITIONS.index(condition) if condition in CONDITIONS else -1


POINT_COLUMNS = ("frequency", "collisions", "avoid", "balls", "throws_to_robot", "robot_catches",
                 "robot_success_rate", "expected_streak", "max_streak", "speed_factor",
                 "wall_time")
THROW_COLUMNS = ("frequency", "collisions", "avoid", "index", "t", "target_x", "target_y",
                 "outcome", "success", "collided", "moved", "slack", "funnel_slack")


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
            w.writerow([p.frequency, p.collisions, p.avoid, p.balls,
                        *(s[k] for k in POINT_COLUMNS[4:]),
                        *(s["failures"].get(c, 0) for c in causes)])
    throws = out_dir / "throws.csv"
    with throws.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(THROW_COLUMNS)
        for r in results:
            for t in r.throws:
                if t["outcome"] is None:
                    continue
                w.writerow([r.point.frequency, r.point.collisions, r.point.avoid, t["index"],
                            t["t"], t["target"][0], t["target"][1], t["outcome"],
                            t["outcome"] == "success", t.get("collided"), t.get("moved"),
                            t.get("slack"), t.get("funnel_slack")])
    return points, throws

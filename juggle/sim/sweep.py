"""The paper's simulation ablation (IV-B): sessions over throw frequencies, collisions on and off,
and collision-aware throwing (issue 17) on and off; and sweeps over any settings (a grid).

Every point (frequency, collisions, avoidance) of the default sweep is one long session of
``sweep.throws`` partner throws with as many balls as the frequency's juggling pattern holds
(``round(f * partner.cycle_time)``, 1 to 5). Each frequency has the three conditions of
:data:`CONDITIONS`, all three on the same partner script (seed): collisions off (the paper's
upper curve), collisions on without avoidance (the paper's system), collisions on with it. A
grid (``juggle sweep --grid``, :mod:`juggle.sim.sweep_grid`) replaces these axes by any
settings; its points carry their (key, value) ``overrides``. Points run in parallel worker
processes (:func:`run_sweep`) or as Ray tasks (:mod:`juggle.sim.sweep_ray`); each returns its
summary and its throws' ground truth (target touchdown point, outcome), from which
:func:`write_csv` writes the tables and :mod:`juggle.viz.sweep_plot` draws the paper's Fig. 5
and Fig. 6. The tables hold only what the seeds decide (the same on any executor); the timing
of each point is in ``timing.csv`` (:func:`write_timing`).
"""

from __future__ import annotations

import csv
import json
import multiprocessing as mp
import os
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from juggle.config import Config, plain
from juggle.errors import JuggleError


class SweepError(JuggleError):
    """Saved sweep points cannot be read."""


@dataclass(frozen=True)
class SweepPoint:
    """One session of the sweep: frequency [Hz], collisions, balls, throws, seed, and
    collision-aware throwing (``planner.avoid_collisions``). A grid point
    (:mod:`juggle.sim.sweep_grid`) also carries its ``overrides``, the (key, value) pairs of
    its axes in their order (session keys such as ``frequency`` are in the fields above too,
    settings are applied to the configuration by :func:`run_point`), and its ``index`` in the
    grid (None for the default sweep's points)."""

    frequency: float
    collisions: bool
    balls: int
    throws: int
    seed: int
    avoid: bool = True
    overrides: tuple[tuple[str, Any], ...] = ()
    index: int | None = None

    @property
    def condition(self) -> tuple[bool, bool]:
        """(collisions, avoid): the point's curve."""
        return self.collisions, self.avoid

    @property
    def settings(self) -> tuple[tuple[str, Any], ...]:
        """The overrides that are configuration settings (dotted keys)."""
        return tuple((k, v) for k, v in self.overrides if "." in k)

    def describe(self) -> str:
        """``0.82 Hz, collisions on, avoidance``; a grid point: ``control.kp=[...],
        frequency=0.82``."""
        if not self.overrides:
            return f"{self.frequency:.2f} Hz, {condition_label(*self.condition)}"
        return ", ".join(f"{k}={format_value(v)}" for k, v in self.overrides)


def format_value(value: Any) -> str:
    """A grid value as it is written on the command line: ``0.82``, ``true``, ``[1.0,2.0]``,
    ``null``, a string as it is."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if value is None:
        return "null"
    if isinstance(value, list | tuple):
        return "[" + ",".join(format_value(v) for v in value) + "]"
    return str(value)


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


@dataclass(frozen=True)
class PointFailure:
    """A point whose session raised: the point and the error (``Type: message``)."""

    point: SweepPoint
    error: str


class PointsFailedError(SweepError):
    """Some points of a sweep raised; ``results`` are the others (finished, in the order of
    the points), ``failures`` the failed ones."""

    def __init__(self, results: list[PointResult], failures: list[PointFailure]) -> None:
        self.results = results
        self.failures = failures
        listed = "; ".join(f"{f.point.describe()}: {f.error}" for f in failures[:3])
        more = f"; and {len(failures) - 3} more" if len(failures) > 3 else ""
        super().__init__(f"{len(failures)} of {len(results) + len(failures)} sweep points "
                         f"failed: {listed}{more}")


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


def point_config(cfg: Config, point: SweepPoint) -> Config:
    """The configuration a point runs: its settings applied, and its collision-aware
    throwing."""
    if point.settings:
        from juggle.sim.sweep_grid import with_settings

        cfg = with_settings(cfg, point.settings)
    return replace(cfg, planner=replace(cfg.planner, avoid_collisions=point.avoid))


def run_point(job: tuple[Config, SweepPoint]) -> PointResult:
    """Run one point (in a worker): its summary and its throws as plain values."""
    from juggle.model.robot import load_robot
    from juggle.sim.session import Session, SessionSettings

    cfg, point = job
    cfg = point_config(cfg, point)
    robot = load_robot(cfg.robot.model or None)
    settings = SessionSettings(point.balls, point.throws, point.frequency, point.seed,
                               point.collisions)
    result = Session(cfg, robot, settings).run()
    return PointResult(point, result.summary(), [r.as_dict() for r in result.records])


def error_text(exc: BaseException) -> str:
    """``Type: message`` of an exception, on one line."""
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def run_guarded(job: tuple[Config, SweepPoint]) -> PointResult | PointFailure:
    """:func:`run_point`, a raised exception returned as the point's :class:`PointFailure`
    (the other points go on)."""
    try:
        return run_point(job)
    except Exception as exc:
        return PointFailure(job[1], error_text(exc))


def library_configs(cfg: Config, points: Iterable[SweepPoint]) -> list[Config]:
    """The distinct configurations of ``points`` that ask for a plan library, one per library
    (collision-aware throwing does not change it)."""
    seen: set[tuple[tuple[str, Any], ...]] = set()
    keys = set()
    out = []
    for p in points:
        if p.settings in seen:
            continue
        seen.add(p.settings)
        c = point_config(cfg, p)
        key = (c.robot, replace(c.planner, avoid_collisions=True), c.throw, c.catch)
        if c.planner.library and key not in keys:
            keys.add(key)
            out.append(c)
    return out


def ensure_libraries(cfg: Config, points: Iterable[SweepPoint]) -> None:
    """Build (or find cached) the plan library of every distinct point configuration that
    asks for one, here and one at a time, before workers start: they then load it from the
    cache instead of building it at the same time."""
    from juggle.model.robot import load_robot
    from juggle.planning.library import ensure_library

    for c in library_configs(cfg, points):
        ensure_library(c, load_robot(c.robot.model or None))


def collect(points: list[SweepPoint], outcomes: Iterable[PointResult | PointFailure],
            done: Callable[[PointResult], None] | None = None,
            failed: Callable[[PointFailure], None] | None = None) -> list[PointResult]:
    """Gather the ``outcomes`` of ``points`` as they come (``done`` or ``failed`` with each):
    the results in the order of ``points``, or :class:`PointsFailedError` with the finished
    ones if a point failed."""
    out: dict[SweepPoint, PointResult] = {}
    bad: dict[SweepPoint, PointFailure] = {}
    for o in outcomes:
        if isinstance(o, PointFailure):
            bad[o.point] = o
            if failed is not None:
                failed(o)
            continue
        out[o.point] = o
        if done is not None:
            done(o)
    results = [out[p] for p in points if p in out]
    if bad:
        raise PointsFailedError(results, [bad[p] for p in points if p in bad])
    return results


def run_sweep(cfg: Config, points: list[SweepPoint], workers: int = 0,
              done: Callable[[PointResult], None] | None = None,
              failed: Callable[[PointFailure], None] | None = None) -> list[PointResult]:
    """Run every point, ``workers`` processes at a time (0: one per CPU); ``done`` is called
    with each finished point, ``failed`` with each that raised. Results come back in the
    order of ``points``; :class:`PointsFailedError` (with the others' results) if a point
    raised."""
    n = workers or os.cpu_count() or 1
    if n > 1 and len(points) > 1:
        ensure_libraries(cfg, points)  # built once here, loaded by every worker
    jobs = [(cfg, p) for p in points]
    if n == 1 or len(jobs) == 1:
        return collect(points, map(run_guarded, jobs), done, failed)
    ctx = mp.get_context("spawn")  # no inherited MuJoCo or OSQP state
    with ctx.Pool(min(n, len(jobs))) as pool:
        outcomes: Iterator[PointResult | PointFailure] = pool.imap_unordered(run_guarded, jobs)
        return collect(points, outcomes, done, failed)


def point_file(point: SweepPoint) -> str:
    """A point's file name: ``<frequency>Hz-collisions-<on|off>-avoid-<on|off>.json``, a grid
    point's ``<index>-<key=value,...>.json``."""
    if point.overrides:
        from juggle.sim.sweep_grid import slug

        return f"{point.index or 0:04d}-{slug(point)}.json"
    return (f"{point.frequency:.3f}Hz-collisions-{'on' if point.collisions else 'off'}"
            f"-avoid-{'on' if point.avoid else 'off'}.json")


def save_point(result: PointResult, out_dir: Path) -> Path:
    """One finished point as ``<out_dir>/<point_file(point)>``."""
    p = result.point
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / point_file(p)
    saved: dict[str, Any] = {"frequency": p.frequency, "collisions": p.collisions,
                             "balls": p.balls, "throws": p.throws, "seed": p.seed,
                             "avoid": p.avoid}
    if p.overrides:
        saved |= {"overrides": [[k, plain(v)] for k, v in p.overrides], "index": p.index}
    with path.open("w") as f:
        json.dump({"point": saved, "summary": result.summary, "throws": result.throws}, f)
    return path


def _tuples(value: Any) -> Any:
    return tuple(_tuples(v) for v in value) if isinstance(value, list) else value


def load_points(points_dir: Path) -> list[PointResult]:
    """The points saved by :func:`save_point` in ``points_dir``, by frequency and condition
    (:data:`CONDITIONS`'s order, as :func:`sweep_points` makes them), grid points by their
    index; a file that cannot be read raises :class:`SweepError` naming it. A point saved
    before collision-aware throwing existed has no ``avoid``: it ran without."""
    out = []
    for path in sorted(Path(points_dir).glob("*.json")):
        try:
            d = json.loads(path.read_text())
            p = d["point"]
            overrides = tuple((str(k), _tuples(v)) for k, v in p.get("overrides", ()))
            index = p.get("index")
            point = SweepPoint(float(p["frequency"]), bool(p["collisions"]), int(p["balls"]),
                               int(p["throws"]), int(p["seed"]), bool(p.get("avoid", False)),
                               overrides, None if index is None else int(index))
            out.append(PointResult(point, d["summary"], d["throws"]))
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise SweepError(f"{path}: not a sweep point ({exc})") from None
    if not out:
        raise SweepError(f"{points_dir}: no sweep points (*.json)")
    return sorted(out, key=lambda r: _order(r.point))


def _order(p: SweepPoint) -> tuple[int, float, int]:
    """Where a point goes: the default sweep's by frequency, then condition in the order of
    :data:`CONDITIONS` (an older sweep's collisions off without avoidance first); then grid
    points by index."""
    if p.overrides:
        return 1, 0.0, p.index or 0
    return 0, p.frequency, CONDITIONS.index(p.condition) if p.condition in CONDITIONS else -1


KEY_COLUMNS = ("frequency", "collisions", "avoid", "balls")  # a point's, in the default sweep
STAT_COLUMNS = ("throws_to_robot", "robot_catches", "robot_success_rate", "expected_streak",
                "max_streak")
POINT_COLUMNS = (*KEY_COLUMNS, *STAT_COLUMNS)
TIMING_COLUMNS = ("sim_time", "wall_time", "speed_factor")  # not the same from run to run
THROW_COLUMNS = ("frequency", "collisions", "avoid", "index", "t", "target_x", "target_y",
                 "outcome", "success", "collided", "moved", "slack", "funnel_slack")


def key_columns(results: list[PointResult]) -> tuple[str, ...]:
    """The columns that name a point: :data:`KEY_COLUMNS` for the default sweep; for a grid
    every swept key in the order of its axes, then those of :data:`KEY_COLUMNS` it does not
    sweep (``avoid`` is ``planner.avoid_collisions``)."""
    swept: list[str] = []
    for r in results:
        swept += [k for k, _ in r.point.overrides if k not in swept]
    if not swept:
        return KEY_COLUMNS
    same = {"avoid": "planner.avoid_collisions"}
    return (*swept, *(k for k in KEY_COLUMNS if k not in swept and same.get(k) not in swept))


def key_values(point: SweepPoint, columns: Iterable[str]) -> list[Any]:
    """The point's value in each of ``columns`` (None for a key the point does not have)."""
    own = {"frequency": point.frequency, "collisions": point.collisions,
           "avoid": point.avoid, "balls": point.balls}
    given = dict(point.overrides)
    return [plain(given[c]) if c in given else own.get(c) for c in columns]


def write_csv(results: list[PointResult], out_dir: Path) -> tuple[Path, Path]:
    """``sweep.csv`` (one row per point: its :func:`key_columns`, statistics and failures by
    cause) and ``throws.csv`` (one row per throw: its point's key columns but ``balls``, its
    target and outcome) in ``out_dir``; nothing in them depends on the run's timing or the
    executor (timing: :func:`write_timing`)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    keys = key_columns(results)
    swept = {k for r in results for k, _ in r.point.overrides}
    throw_keys = tuple(k for k in keys if k != "balls" or k in swept)
    causes = sorted({c for r in results for c in r.summary["failures"]})
    points = out_dir / "sweep.csv"
    with points.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow([*keys, *STAT_COLUMNS, *(f"failed_{c}" for c in causes)])
        for r in results:
            s = r.summary
            w.writerow([*key_values(r.point, keys), *(s[k] for k in STAT_COLUMNS),
                        *(s["failures"].get(c, 0) for c in causes)])
    throws = out_dir / "throws.csv"
    with throws.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow([*throw_keys, *THROW_COLUMNS[3:]])
        for r in results:
            point = key_values(r.point, throw_keys)
            for t in r.throws:
                if t["outcome"] is None:
                    continue
                w.writerow([*point, t["index"], t["t"], t["target"][0], t["target"][1],
                            t["outcome"], t["outcome"] == "success", t.get("collided"),
                            t.get("moved"), t.get("slack"), t.get("funnel_slack")])
    return points, throws


def write_timing(results: list[PointResult], out_dir: Path) -> Path:
    """``timing.csv``: each point's key columns, simulated and wall time [s] and speed factor
    (simulated / wall time), which differ from run to run and machine to machine."""
    keys = key_columns(results)
    path = out_dir / "timing.csv"
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow([*keys, *TIMING_COLUMNS])
        for r in results:
            w.writerow([*key_values(r.point, keys), *(r.summary.get(k) for k in TIMING_COLUMNS)])
    return path

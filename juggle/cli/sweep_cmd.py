"""``juggle sweep``: the paper's ablation, throw frequency x ball-ball collisions, with the
collision-aware throwing of issue 17 as a third condition (juggle.sim.sweep.CONDITIONS), or a
grid over any settings (``--grid KEY=V1,V2,...``, juggle.sim.sweep_grid); in parallel worker
processes or as Ray tasks (``--ray [ADDRESS]``, juggle.sim.sweep_ray).

Writes ``points/*.json`` (each point as soon as it finishes, so an interrupted sweep keeps
what it ran), ``sweep.csv`` (one row per point), ``throws.csv`` (one row per throw), both the
same for the same seeds whichever executor runs them, ``timing.csv`` (each point's wall time
and speed), ``results.json`` and the figures ``success_over_frequency.png`` (paper Fig. 5) and
``success_maps.png`` (Fig. 6) to ``--out`` (default ``<logging.dir>/sweep-<UTC time>``). A
grid has ``success_per_point.png`` instead, and Fig. 5 (a curve per combination of the other
axes) when it has a frequency axis.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from juggle.cli.common import add_config_args, config_from_args, prepare_library
from juggle.config import Config, plain
from juggle.errors import JuggleError
from juggle.sim.sweep import PointFailure, PointResult, PointsFailedError, SweepError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sweep", help="run the frequency x collisions x avoidance ablation, or "
                       "a grid over any settings, and plot it")
    add_config_args(p)
    p.add_argument("--quick", action="store_true",
                   help="a small smoke run (sweep.quick_frequencies, sweep.quick_throws; with "
                        "--grid: sweep.quick_throws)")
    p.add_argument("--grid", action="append", default=[], metavar="KEY=V1,V2,...",
                   help="sweep KEY over the values instead of the default frequency x "
                        "condition axes (repeatable: the product of the axes). KEY: a "
                        "setting as for --set (e.g. planner.jerk_weight=0.005,0.01,0.02), or "
                        "frequency [Hz], collisions, balls")
    p.add_argument("--throws", type=int, metavar="K", help="throws per point (sweep.throws)")
    p.add_argument("--workers", type=int, metavar="N",
                   help="worker processes, or the CPUs of a local Ray (sweep.workers; 0: one "
                        "per CPU)")
    p.add_argument("--ray", nargs="?", const="", default=None, metavar="ADDRESS",
                   help="run each point as a Ray task: on the cluster at ADDRESS (HOST:PORT of "
                        "its head, `ray start --head`), or a local Ray without ADDRESS (needs "
                        "pip install -e '.[cluster]')")
    p.add_argument("--out", type=Path, metavar="DIR", help="output directory")
    p.add_argument("--replot", type=Path, metavar="DIR",
                   help="run nothing: write the CSV files and figures again from the points "
                        "saved in DIR/points (e.g. of an interrupted sweep)")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from juggle.sim.sweep import library_configs, load_points, sweep_points
    from juggle.sim.sweep_grid import grid_points, parse_grid

    if args.throws is not None and args.throws < 1:
        raise JuggleError(f"--throws {args.throws}: must be at least 1")
    if args.workers is not None and args.workers < 0:
        raise JuggleError(f"--workers {args.workers}: must be >= 0")
    cfg = config_from_args(args)
    if args.replot is not None:
        if args.grid or args.ray is not None:
            raise JuggleError("--replot runs nothing: it takes no --grid or --ray")
        results = load_points(args.replot / "points")
        _write(results, cfg, args.out or args.replot, None)
        return 0
    axes = parse_grid(args.grid, cfg)  # every value validated before anything runs
    points = grid_points(cfg, axes, args.quick) if axes else sweep_points(cfg, args.quick)
    if args.throws is not None:
        points = [replace(p, throws=args.throws) for p in points]
    if args.ray is not None:
        from juggle.sim.sweep_ray import check_reachable, import_ray

        if args.ray.endswith((".yaml", ".yml")) and args.config is None:
            raise JuggleError(f"--ray {args.ray}: a configuration file, not a Ray address; "
                              f"give CONFIG before --ray (juggle sweep {args.ray} --ray)")

        import_ray()  # a missing Ray or head is said before the plan library is built
        if args.ray:
            check_reachable(args.ray)
    for c in library_configs(cfg, points):
        prepare_library(c)
    workers = cfg.sweep.workers if args.workers is None else args.workers
    out = args.out or Path(cfg.logging.dir) / time.strftime("sweep-%Y%m%d-%H%M%S", time.gmtime())
    out.mkdir(parents=True, exist_ok=True)
    console = Console(stderr=True)
    start = time.perf_counter()
    progress = Progress(TextColumn("[bold]sweep[/]"), BarColumn(), MofNCompleteColumn(),
                        TextColumn("points"), TimeElapsedColumn(), console=console)
    with progress:
        task = progress.add_task("points", total=len(points))

        def say(text: str) -> None:
            """One progress line (not cut at the terminal's width: logs keep it whole)."""
            progress.console.print(text, highlight=False, soft_wrap=True)

        say(escape(f"{len(points)} points {_where(args.ray, workers)}, saved in "
                   f"{out / 'points'} as they finish"))

        def done(r: PointResult) -> None:
            from juggle.sim.sweep import save_point

            s = r.summary
            save_point(r, out / "points")  # each point on disk as it finishes
            rate = s["robot_success_rate"]
            say(escape(f"{r.point.describe()}: {'-' if rate is None else f'{100 * rate:.1f} %'}"
                       f" of {s['throws_to_robot']} throws, speed {s['speed_factor']} x"))
            progress.advance(task)

        def failed(f: PointFailure) -> None:
            say(f"[red]failed[/] {escape(f.point.describe())}: {escape(f.error)}")
            progress.advance(task)

        failure: PointsFailedError | None = None
        try:
            if args.ray is not None:
                from juggle.sim.sweep_ray import run_sweep_ray

                results = run_sweep_ray(cfg, points, args.ray or None, workers, done, failed)
            else:
                from juggle.sim.sweep import run_sweep

                results = run_sweep(cfg, points, workers, done, failed)
        except PointsFailedError as exc:
            failure = exc
    if failure is None:
        _write(results, cfg, out, time.perf_counter() - start)
        return 0
    if not failure.results:
        raise SweepError(f"{failure}; none finished")
    _write(failure.results, cfg, out, time.perf_counter() - start)
    raise SweepError(f"{failure}; {len(failure.results)} finished: saved in "
                     f"{out / 'points'} and written to {out}")


def _where(ray: str | None, workers: int) -> str:
    """Where the points run, for the first progress line."""
    import os

    n = workers or os.cpu_count() or 1
    if ray is None:
        return f"in {n} worker process{'es' if n > 1 else ''}"
    return f"on the Ray cluster at {ray}" if ray else f"on a local Ray of {n} CPUs"


def _write(results: list[PointResult], cfg: Config, out: Path, wall: float | None) -> None:
    """CSV files, results.json, the figures and the table of a finished (or replotted) sweep."""
    from juggle.sim.sweep import write_csv, write_timing
    from juggle.viz.sweep_plot import (
        plot_success_maps,
        plot_success_over_frequency,
        plot_success_per_point,
    )

    points_csv, throws_csv = write_csv(results, out)
    timing_csv = write_timing(results, out)
    grid = [k for r in results for k, _ in r.point.overrides]
    figures = []
    if not grid or "frequency" in grid:
        figures.append(plot_success_over_frequency(results, cfg,
                                                   out / "success_over_frequency.png"))
    if grid:
        figures.append(plot_success_per_point(results, out / "success_per_point.png"))
    else:
        figures.append(plot_success_maps(results, cfg, out / "success_maps.png"))
    with (out / "results.json").open("w") as f:
        json.dump({"wall_time": wall, "points": [_point_json(r) for r in results]}, f, indent=1)
    console = Console()
    if not console.is_terminal:  # piped or in a log: the table unwrapped, not at 80 columns
        console = Console(width=140)
    console.print(_table(results, wall))
    if grid:
        Console().print("a grid sweep: no success maps (Fig. 6, the default sweep's)"
                        + ("" if "frequency" in grid else ", no Fig. 5 without a frequency "
                           "axis"), highlight=False, soft_wrap=True)
    Console().print(f"wrote {points_csv}, {throws_csv}, {timing_csv}, "
                    f"{', '.join(map(str, figures))}")


def _point_json(r: PointResult) -> dict[str, object]:
    p = r.point
    d: dict[str, object] = {"frequency": p.frequency, "collisions": p.collisions,
                            "avoid": p.avoid, "balls": p.balls}
    if p.overrides:
        d |= {"overrides": {k: plain(v) for k, v in p.overrides}, "seed": p.seed}
    return d | {"summary": r.summary}


def _table(results: list[PointResult], wall: float | None) -> Table:
    """One row per point: frequency, balls and condition (a grid: its values), throws,
    success, expected streak and throws that met a ball."""
    from juggle.sim.sweep import condition_label, format_value

    keys: list[str] = []
    for r in results:
        keys += [k for k, _ in r.point.overrides if k not in keys]
    took = "" if wall is None else f" in {wall:.0f} s"
    table = Table(title=f"Sweep: {len(results)} points{took}", title_justify="left")
    heads = [*keys, *(() if "balls" in keys else ("balls",))] if keys else [
        "frequency [Hz]", "balls", "condition"]
    for col in (*heads, "throws", "success", "exp. streak", "met a ball"):
        table.add_column(col, justify="right")
    for r in results:
        p, s = r.point, r.summary
        given = dict(p.overrides)
        if keys:
            cells = [escape(format_value(given[k])) if k in given else "-" for k in keys]
            cells += [] if "balls" in keys else [str(p.balls)]
        else:
            cells = [f"{p.frequency:.2f}", str(p.balls), condition_label(*p.condition)]
        rate = s["robot_success_rate"]
        streak = s["expected_streak"]
        met = s.get("collisions")
        table.add_row(*cells, str(s["throws_to_robot"]),
                      "-" if rate is None else f"{100 * rate:.1f} %",
                      "-" if streak is None else f"{streak:.1f}",
                      "-" if not p.collisions or not isinstance(met, int) else str(met))
    return table

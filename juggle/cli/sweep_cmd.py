"""``juggle sweep``: the paper's ablation, throw frequency x ball-ball collisions, with the
collision-aware throwing of issue 17 as a third condition (juggle.sim.sweep.CONDITIONS), in
parallel.

Writes ``points/*.json`` (each point as soon as it finishes, so an interrupted sweep keeps
what it ran), ``sweep.csv`` (one row per point), ``throws.csv`` (one row per throw),
``results.json``
and the figures ``success_over_frequency.png`` (paper Fig. 5) and ``success_maps.png`` (Fig. 6)
to ``--out`` (default ``<logging.dir>/sweep-<UTC time>``).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from juggle.cli.common import add_config_args, config_from_args, prepare_library
from juggle.config import Config
from juggle.errors import JuggleError
from juggle.sim.sweep import PointResult, condition_label


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sweep", help="run the frequency x collisions x avoidance ablation and "
                       "plot it")
    add_config_args(p)
    p.add_argument("--quick", action="store_true",
                   help="a small smoke run (sweep.quick_frequencies, sweep.quick_throws)")
    p.add_argument("--throws", type=int, metavar="K", help="throws per point (sweep.throws)")
    p.add_argument("--workers", type=int, metavar="N",
                   help="worker processes (sweep.workers; 0: one per CPU)")
    p.add_argument("--out", type=Path, metavar="DIR", help="output directory")
    p.add_argument("--replot", type=Path, metavar="DIR",
                   help="run nothing: write the CSV files and figures again from the points "
                        "saved in DIR/points (e.g. of an interrupted sweep)")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from juggle.sim.sweep import load_points, run_sweep, save_point, sweep_points

    if args.throws is not None and args.throws < 1:
        raise JuggleError(f"--throws {args.throws}: must be at least 1")
    if args.workers is not None and args.workers < 0:
        raise JuggleError(f"--workers {args.workers}: must be >= 0")
    cfg = config_from_args(args)
    if args.replot is not None:
        results = load_points(args.replot / "points")
        _write(results, cfg, args.out or args.replot, None)
        return 0
    prepare_library(cfg)
    points = sweep_points(cfg, args.quick)
    if args.throws is not None:
        points = [replace(p, throws=args.throws) for p in points]
    workers = cfg.sweep.workers if args.workers is None else args.workers
    out = args.out or Path(cfg.logging.dir) / time.strftime("sweep-%Y%m%d-%H%M%S", time.gmtime())
    out.mkdir(parents=True, exist_ok=True)
    console = Console(stderr=True)
    start = time.perf_counter()
    progress = Progress(TextColumn("[bold]sweep[/]"), BarColumn(), MofNCompleteColumn(),
                        TextColumn("points"), TimeElapsedColumn(), console=console)
    with progress:
        task = progress.add_task("points", total=len(points))

        def done(r: PointResult) -> None:
            p, s = r.point, r.summary
            save_point(r, out / "points")  # each point on disk as it finishes
            rate = s["robot_success_rate"]
            progress.console.print(
                f"{p.frequency:.2f} Hz, {condition_label(*p.condition)}: "
                f"{'-' if rate is None else f'{100 * rate:.1f} %'} of {s['throws_to_robot']} "
                f"throws, speed {s['speed_factor']} x")
            progress.advance(task)

        results = run_sweep(cfg, points, workers, done)
    _write(results, cfg, out, time.perf_counter() - start)
    return 0


def _write(results: list[PointResult], cfg: Config, out: Path, wall: float | None) -> None:
    """CSV files, results.json, the figures and the table of a finished (or replotted) sweep."""
    from juggle.sim.sweep import write_csv
    from juggle.viz.sweep_plot import plot_success_maps, plot_success_over_frequency

    points_csv, throws_csv = write_csv(results, out)
    fig5 = plot_success_over_frequency(results, cfg, out / "success_over_frequency.png")
    fig6 = plot_success_maps(results, cfg, out / "success_maps.png")
    with (out / "results.json").open("w") as f:
        json.dump({"wall_time": wall, "points": [
            {"frequency": r.point.frequency, "collisions": r.point.collisions,
             "avoid": r.point.avoid, "balls": r.point.balls, "summary": r.summary}
            for r in results]}, f, indent=1)
    took = "" if wall is None else f" in {wall:.0f} s"
    table = Table(title=f"Sweep: {len(results)} points{took}", title_justify="left")
    for col in ("frequency [Hz]", "balls", "condition", "throws", "success", "exp. streak",
                "met a ball"):
        table.add_column(col, justify="right")
    for r in results:
        p, s = r.point, r.summary
        rate = s["robot_success_rate"]
        streak = s["expected_streak"]
        met = s.get("collisions")
        table.add_row(f"{p.frequency:.2f}", str(p.balls), condition_label(*p.condition),
                      str(s["throws_to_robot"]), "-" if rate is None else f"{100 * rate:.1f} %",
                      "-" if streak is None else f"{streak:.1f}",
                      "-" if not p.collisions or not isinstance(met, int) else str(met))
    Console().print(table)
    Console().print(f"wrote {points_csv}, {throws_csv}, {fig5}, {fig6}")

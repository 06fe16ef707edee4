"""``juggle track TAKE``: run the tracker and phase machines over a recorded take."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn
from rich.table import Table

from juggle.cli.common import add_config_args, config_from_args
from juggle.io.takes import read_take
from juggle.io.tracks_csv import write_tracks_csv
from juggle.tracking.offline import TrackedTake, track_take


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("track", help="track the balls of a recorded take (Motive CSV or .npz)")
    p.add_argument("take", type=Path, metavar="TAKE", help="Motive CSV export or juggle .npz take")
    p.add_argument("--out", type=Path, metavar="CSV", help="write the per-frame track table")
    p.add_argument("--up-axis", choices=("y", "z"), default=None,
                   help="the take's up axis (default: y for Motive CSV, z for .npz)")
    p.add_argument("--yaw", type=float, default=0.0, metavar="DEG",
                   help="rotate the take about the vertical by this angle [deg]")
    p.add_argument("--offset", type=float, nargs=3, default=(0.0, 0.0, 0.0),
                   metavar=("X", "Y", "Z"), help="then shift it by this offset [m]")
    p.add_argument("--catch-height", type=float, metavar="Z",
                   help="height of the catch plane in this take [m] (sets catch.plane_z)")
    add_config_args(p, positional=False)
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    if args.catch_height is not None:
        args.overrides = [*args.overrides, f"catch.plane_z={args.catch_height}"]
    cfg = config_from_args(args)
    take = read_take(args.take, args.up_axis, args.yaw, tuple(args.offset))
    err = Console(stderr=True)
    with Progress(TextColumn("tracking"), BarColumn(), TextColumn("{task.completed}/{task.total}"),
                  TimeRemainingColumn(), console=err, transient=True) as bar:
        task = bar.add_task("track", total=max(len(take), 1))
        result = track_take(take, cfg, lambda done, total: bar.update(task, completed=done))
    if args.out is not None:
        rows = write_tracks_csv(args.out, result.outputs)
        err.print(f"wrote {rows} rows to {escape(str(args.out))}")
    print_summary(Console(), result, f"{args.take} ({len(take)} frames)")
    return 0


def _f(x: float | None, unit: str = "", digits: int = 3) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return f"{x:.{digits}f}{unit}"


def print_summary(console: Console, result: TrackedTake, title: str) -> None:
    """The trial summary of a tracked take."""
    m, s = result.metrics, result.stats
    table = Table("", "", title=escape(title), show_header=False)
    table.add_row("ball tracks", str(len(result.track_ids)))
    table.add_row("throws toward the robot", str(m.throws_to_robot))
    table.add_row("robot catches", str(m.robot_catches))
    table.add_row("completed cycles", str(len(m.cycles)))
    table.add_row("cycle success rate", _f(m.cycle_success_rate * 100, " %", 1)
                  if m.cycles else "-")
    table.add_row("max streak / expected streak", f"{m.max_streak} / {_f(m.expected_streak)}")
    drops = ", ".join(f"{k} {v}" for k, v in m.failures.items()) or "none"
    table.add_row("drops by cause", drops)
    if m.throw is not None:
        tm = m.throw
        table.add_row("period between throws", f"{_f(tm.period_mean, ' s')} ± "
                      f"{_f(tm.period_std, ' s')}")
        table.add_row("touchdown variability", _f(tm.td_variability, " m"))
        table.add_row("apex height", f"{_f(tm.apex_mean, ' m')} ± {_f(tm.apex_std, ' m')}")
    table.add_row("frames rejected", f"{s.frames_rejected} of {s.frames}")
    table.add_row("markers rejected", f"{s.markers_nonfinite} not finite, {s.markers_outside} "
                  f"outside the volume, of {s.markers}")
    table.add_row("ghost candidates", str(s.ghosts))
    console.print(table)

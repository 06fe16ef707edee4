"""``juggle export LOGDIR``: a run log (``juggle run`` or ``juggle sim``) as an MCAP file.

Open the file in the Foxglove app (``File > Open local file``, then ``Import layout`` of
``docs/foxglove/juggle-layout.json``): the arm, the balls, predictions and plans in a 3D
panel, plots of the joints, torques, tracking errors and planner solves, and the run's events
in a log panel (:mod:`juggle.foxglove.topics`). Exit status 0; 2 for a directory that cannot be
exported (named in the message).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "export", help="write a run log as an MCAP file for Foxglove",
        description="Write a juggle run or juggle sim log as MCAP with Foxglove's schemas: a "
        "3D scene (arm, balls, touchdowns, plans), plot topics and the run's events, time "
        "stamped with the run's clock.",
    )
    p.add_argument("logdir", type=Path, metavar="LOGDIR",
                   help="a log directory of juggle run or juggle sim")
    p.add_argument("--out", type=Path, metavar="FILE.mcap",
                   help="the file to write (default LOGDIR/run.mcap)")
    p.add_argument("--force", action="store_true", help="overwrite the file if it exists")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from juggle.foxglove.export import export_log

    err = Console(stderr=True)
    progress = Progress(TextColumn("[bold]exporting[/]"), BarColumn(), MofNCompleteColumn(),
                        TextColumn("records"), TimeElapsedColumn(), console=err,
                        transient=True, disable=not err.is_terminal)
    with progress:
        task = progress.add_task("records", total=None)

        def step(done: int, total: int) -> None:
            progress.update(task, completed=done, total=total)

        result = export_log(args.logdir, args.out, overwrite=args.force, progress=step)
    a, b = result.span
    table = Table(title=f"{result.path}: {b - a:.1f} s of run time", title_justify="left")
    table.add_column("topic")
    table.add_column("messages", justify="right")
    for topic, n in sorted(result.counts.items()):
        table.add_row(topic, str(n))
    Console().print(table)
    return 0

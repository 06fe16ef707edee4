"""``juggle study`` (a simulated user study) and ``juggle report LOGDIR...`` (its tables).

``juggle report`` reads session logs (``juggle sim`` directories or ``juggle run`` logs),
prints the paper's Tables I and II from the tracker's view and, where a simulated world ran,
from the ground truth, each beside the paper's figures, and writes ``table.csv`` (one row per
participant, condition and view), ``catch_map.png`` (Fig. 7, the tracker's view) and
``report.json`` to ``--out`` (default: the first log's parent directory).

``juggle study --participants N`` runs participants 1..N of the human-like population through
the conditions (``--conditions``, default 1 2 3) as the protocol says, one lockstep session
each in worker processes, with progress, then reports on them (``--out``, default
``<logging.dir>/study-<UTC time>``; the sessions' logs under ``sessions/``).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

from rich.console import Console

from juggle.cli.common import add_config_args
from juggle.config import load_config
from juggle.errors import JuggleError


def register(sub: Any) -> None:
    r = sub.add_parser("report", help="Tables I and II and the catch map of study logs",
                       description="Tables I and II (paper section IV-A), the catch map "
                       "(Fig. 7) and a per-participant CSV from session logs.")
    r.add_argument("logs", nargs="+", type=Path, metavar="LOGDIR",
                   help="session logs (juggle sim directories or juggle run logs)")
    r.add_argument("--out", type=Path, metavar="DIR", help="where the CSV, PNG and JSON go")
    r.add_argument("--json", action="store_true", help="print the report as JSON only")
    r.set_defaults(func=_report)
    s = sub.add_parser("study", help="run a simulated user study and report it",
                       description="Participants 1..N of the human-like partner population "
                       "(partner.human) through the trial protocol's conditions, one lockstep "
                       "session each, then `juggle report` on them.")
    add_config_args(s)
    s.add_argument("--participants", type=int, default=8, metavar="N",
                   help="participants 1..N (default 8, as in the paper)")
    s.add_argument("--conditions", type=int, nargs="+", default=[1, 2, 3], choices=(1, 2, 3),
                   metavar="C", help="conditions (balls), default 1 2 3")
    s.add_argument("--workers", type=int, default=0, metavar="N",
                   help="worker processes (0: one per CPU)")
    s.add_argument("--out", type=Path, metavar="DIR", help="output directory")
    s.set_defaults(func=_study)


def _expand(paths: list[Path]) -> list[Path]:
    """Log directories: each path itself, or the session logs directly inside it."""
    out = []
    for p in paths:
        if (p / "config.yaml").is_file():
            out.append(p)
        elif p.is_dir():
            found = sorted(c for c in p.iterdir() if (c / "config.yaml").is_file())
            if not found:
                raise JuggleError(f"{p}: no session logs in it")
            out += found
        else:
            raise JuggleError(f"{p}: no such log directory")
    return out


def _report(args: argparse.Namespace) -> int:
    report_logs(_expand(args.logs), args.out, args.json)
    return 0


def report_logs(paths: list[Path], out: Path | None, as_json: bool = False) -> dict:
    """Write the report of ``paths`` to ``out`` (default: the first log's parent) and print
    its tables, or its JSON."""
    from juggle.study.report import print_report, write_report

    report, data, files = write_report(paths, out if out is not None else paths[0].parent)
    if as_json:
        print(json.dumps(data, indent=2))
    else:
        console = Console()
        print_report(report, console)
        console.print(f"wrote {', '.join(str(f) for f in files)}")
    return data


def _study(args: argparse.Namespace) -> int:
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
    )

    from juggle.study.run import run_study

    if args.participants < 1:
        raise JuggleError(f"--participants {args.participants}: must be >= 1")
    if args.workers < 0:
        raise JuggleError(f"--workers {args.workers}: must be >= 0")
    cfg = load_config(args.config, args.overrides)  # a bad setting fails here, named
    out = args.out or Path(cfg.logging.dir) / time.strftime("study-%Y%m%d-%H%M%S",
                                                            time.gmtime())
    err = Console(stderr=True)
    jobs = args.participants * len(args.conditions)
    progress = Progress(TextColumn("[bold]study[/]"), BarColumn(), MofNCompleteColumn(),
                        TextColumn("sessions"), TimeElapsedColumn(), console=err)
    with progress:
        task = progress.add_task("sessions", total=jobs)

        def done(job: Any, path: str) -> None:
            progress.update(task, advance=1)
            err.print(f"participant {job.participant}, {job.condition} ball(s): {path}")

        paths = run_study(args.config, args.overrides, range(1, args.participants + 1),
                          args.conditions, out / "sessions", args.workers, done)
    report_logs([Path(p) for p in paths], out)
    return 0

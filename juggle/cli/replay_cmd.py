"""``juggle replay LOGDIR``: a run's recorded mocap stream through tracking and planning again.

Replays a ``juggle run`` log (or a ``juggle sim`` log with its time series) with
:func:`juggle.runtime.replay.replay` (the run's own configuration, ``--set`` overrides on top:
the way to try a planner change on yesterday's session), prints where the replayed outputs
differ from the recorded ones and the trial summary, recorded next to replayed (or, with
``--json``, one JSON object on stdout). Exit status 0; with ``--strict`` 1 when any output
differs; 2 for a directory that is not a run log.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from juggle.cli.common import prepare_library
from juggle.errors import JuggleError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "replay", help="replay a run log through tracking and planning and compare",
        description="Feed a run's recorded mocap frames through the tracker and make its "
        "planner calls again (as fast as possible, or at the recorded speed), report where "
        "the outputs differ from the recorded ones and print the trial summary. Exit status "
        "0; with --strict 1 when outputs differ.",
    )
    p.add_argument("logdir", type=Path, metavar="LOGDIR", help="a run directory of juggle run")
    p.add_argument(
        "--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
        help="change a setting of the run's configuration, e.g. --set "
             "planner.jerk_weight=0.02 (repeatable)",
    )
    p.add_argument("--realtime", action="store_true",
                   help="feed the frames at their recorded times (default: as fast as possible)")
    p.add_argument("--json", action="store_true", help="print the result as one JSON object")
    p.add_argument("--strict", action="store_true",
                   help="exit status 1 when any replayed output differs from the recorded one")
    p.add_argument("--max-diffs", type=int, default=20, metavar="N",
                   help="differences to list (default 20)")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from juggle.runtime.logfiles import load_run
    from juggle.runtime.replay import replay, replay_config

    if args.max_diffs < 0:
        raise JuggleError(f"--max-diffs {args.max_diffs}: must be >= 0")
    run = load_run(args.logdir)
    prepare_library(replay_config(run, args.overrides))
    err = Console(stderr=True)
    progress = Progress(TextColumn("[bold]replaying[/]"), BarColumn(), MofNCompleteColumn(),
                        TextColumn("frames and planner calls"), TimeElapsedColumn(),
                        console=err, transient=True, disable=not err.is_terminal)
    with progress:
        task = progress.add_task("replay", total=None)
        result = replay(run, overrides=args.overrides, realtime=args.realtime,
                        max_differences=args.max_diffs,
                        progress=lambda done, total: progress.update(task, completed=done,
                                                                     total=total))
    if args.json:
        json.dump(result.as_dict(), sys.stdout)
        sys.stdout.write("\n")
    else:
        print_result(Console(), result)
    return 1 if args.strict and not result.identical else 0


def _f(x: Any, fmt: str = ".3f") -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return format(float(x), fmt)


def _pct(x: Any) -> str:
    return "-" if x is None else f"{100.0 * float(x):.1f} %"


def _counts(c: dict[str, int]) -> str:
    from juggle.runtime.records import DECISIONS

    return " / ".join(str(c.get(k, 0)) for k in DECISIONS[1:] + DECISIONS[:1])


def print_result(console: Console, r: Any) -> None:
    """A replay result (:class:`juggle.runtime.replay.ReplayResult`) as tables."""
    t, p = r.tracker, r.planner
    head = Table(title=escape(f"Replay of {r.path}"), show_header=False, title_justify="left")
    head.add_column(style="bold")
    head.add_column()
    head.add_row("recorded span / replay time", f"{r.span:.2f} s / {r.wall_time:.2f} s"
                 + (" (at recorded speed)" if r.realtime else ""))
    head.add_row("settings changed", escape(", ".join(r.overrides)) or "none (the run's own)")
    for n in r.notes:
        head.add_row("note", escape(n))
    for n in r.run_notes:
        if n.get("kind") not in ("start",):
            head.add_row(f"run: {escape(str(n.get('kind')))}",
                         escape(f"{n.get('process')}: {n.get('message')}"))
    console.print(head)

    tr = Table(title="Tracker", show_header=False, title_justify="left")
    tr.add_column(style="bold")
    tr.add_column(justify="right")
    tr.add_row("frames fed / compared with the log", f"{t.frames} / {t.compared}")
    tr.add_row("frames rejected by the tracker", str(t.rejected))
    tr.add_row("frames differing", _by_kind(t.differing, t.by_kind))
    tr.add_row("phase events recorded / compared / replayed / differing",
               f"{t.events_recorded} / {t.events_compared} / {t.events_replayed} / "
               f"{t.events_differing}")
    console.print(tr)

    pl = Table(title="Planner", show_header=False, title_justify="left")
    pl.add_column(style="bold")
    pl.add_column(justify="right")
    pl.add_row("calls recorded / replayed", f"{p.decisions} / {p.replayed}")
    pl.add_row("planned / failed / skipped / none: live", _counts(p.recorded))
    pl.add_row("planned / failed / skipped / none: replay", _counts(p.replayed_counts))
    pl.add_row("calls differing", _by_kind(p.differing, p.by_kind))
    pl.add_row("plans compared", str(p.plans_compared)
               + (f" ({p.plans_missing} not in the log)" if p.plans_missing else ""))
    pl.add_row("max plan deviation: t_catch / t_release / knots [s]",
               f"{_f(p.max_t_catch, '.3g')} / {_f(p.max_t_release, '.3g')} / "
               f"{_f(p.max_knot, '.3g')}")
    pl.add_row("max plan deviation: states (q, qd, qdd)", _f(p.max_state, ".3g"))
    pl.add_row("solve time p50: live / replay", f"{_f(p.solve_ms_p50_recorded, '.0f')} / "
               f"{_f(p.solve_ms_p50_replayed, '.0f')} ms")
    console.print(pl)

    if r.differences:
        d = Table(title=f"First {len(r.differences)} of {r.total_differences} differences",
                  title_justify="left")
        d.add_column("kind")
        d.add_column("t [s]", justify="right")
        d.add_column("seq", justify="right")
        d.add_column("what")
        for x in r.differences:
            d.add_row(x.kind, _f(x.t, ".3f"), str(x.seq), escape(x.what))
        console.print(d)

    m = Table(title="Trial summary (tracker's view)", title_justify="left")
    m.add_column("")
    m.add_column("recorded", justify="right")
    m.add_column("replayed", justify="right")
    a, b = r.recorded_metrics, r.replayed_metrics
    rows: list[tuple[str, str, Callable[[Any], str]]] = [
        ("throws toward the robot", "throws_to_robot", str),
        ("robot catches", "robot_catches", str),
        ("robot successes", "robot_successes", str),
        ("completed cycles", "cycles", str),
        ("cycle success rate", "cycle_success_rate", _pct),
        ("robot success rate", "robot_success_rate", _pct),
        ("max streak", "max_streak", str),
        ("expected streak", "expected_streak", lambda x: _f(x, ".1f")),
    ]
    for label, key, fmt in rows:
        m.add_row(label, fmt(a.get(key)), fmt(b.get(key)))
    m.add_row("failures", _failures(a.get("failures")), _failures(b.get("failures")))
    console.print(m)

    if r.robot:
        g = Table(title="Robot results of the run (ground truth, summary.json)",
                  show_header=False, title_justify="left")
        g.add_column(style="bold")
        g.add_column(justify="right")
        g.add_row("throws / catches / successes",
                  f"{r.robot.get('throws')} / {r.robot.get('catches')} / "
                  f"{r.robot.get('successes')}")
        g.add_row("success rate", _pct(r.robot.get("success_rate")))
        g.add_row("failures", _failures(r.robot.get("failures")))
        console.print(g)

    if t.compared == 0 and p.replayed == 0:
        console.print("nothing compared: the log has no frames with a recorded tracker "
                      "output and no planner call that could be made again")
    elif r.identical:
        console.print("[green]identical[/]: the replay reproduces every recorded output it "
                      "was compared with")
        if not r.metrics_equal:
            console.print("the trial summaries differ: the log holds phase events of frames "
                          "it does not have")
    else:
        console.print(f"[yellow]differs[/]: {r.total_differences} difference(s) from the log")


def _by_kind(n: int, kinds: dict[str, int]) -> str:
    return str(n) + (" (" + ", ".join(f"{k} {v}" for k, v in kinds.items()) + ")"
                     if kinds else "")


def _failures(f: Any) -> str:
    return ", ".join(f"{k.replace('_', ' ')} {v}" for k, v in (f or {}).items()) or "none"

"""``juggle sim``: a simulated juggling session with the scripted partner, in lockstep.

Runs :class:`juggle.sim.session.Session` on the configuration (default ``config/sim.yaml``)
with a progress bar on stderr, prints the summary (or, with ``--json``, one JSON object on
stdout and nothing else there), and writes the session log under ``logging.dir``.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from juggle.cli.common import add_config_args, add_study_args, config_from_args, prepare_library
from juggle.errors import JuggleError
from juggle.model.robot import load_robot

if TYPE_CHECKING:
    from juggle.sim.session import Session


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sim", help="run a simulated juggling session and print its summary")
    add_config_args(p)
    p.add_argument("--balls", type=int, metavar="N", help="balls in play (balls.count)")
    p.add_argument("--throws", type=int, metavar="K",
                   help="partner throws toward the robot (sim.throws)")
    p.add_argument("--frequency", type=float, metavar="F",
                   help="partner throws toward the robot per second [Hz] (partner.frequency; "
                        "default balls / partner.cycle_time)")
    p.add_argument("--seed", type=int, metavar="S", help="random seed (sim.seed)")
    p.add_argument("--no-collisions", action="store_true",
                   help="balls pass through each other (sim.collisions=false)")
    add_study_args(p)
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.add_argument("--record", type=Path, metavar="FILE",
                   help="render the session offscreen to FILE.mp4 or FILE.gif")
    p.add_argument("--viewer", action="store_true",
                   help="show the session in MuJoCo's interactive viewer (needs a display)")
    p.add_argument("--no-log", action="store_true", help="do not write a session log")
    p.set_defaults(func=_run)


def _check_args(args: argparse.Namespace) -> None:
    if args.balls is not None and not 1 <= args.balls <= 8:
        raise JuggleError(f"--balls {args.balls}: must be between 1 and 8")
    if args.throws is not None and args.throws < 1:
        raise JuggleError(f"--throws {args.throws}: must be at least 1")
    if args.frequency is not None and not args.frequency > 0:
        raise JuggleError(f"--frequency {args.frequency}: must be > 0 [Hz]")
    if args.seed is not None and args.seed < 0:
        raise JuggleError(f"--seed {args.seed}: must be >= 0")
    if args.viewer and not os.environ.get("DISPLAY") and sys.platform.startswith("linux"):
        raise JuggleError("--viewer needs a display (DISPLAY is not set); use --record "
                          "FILE.mp4 to watch the session later")


def _run(args: argparse.Namespace) -> int:
    from juggle.sim.log import SessionLog
    from juggle.sim.session import Session, SessionSettings

    _check_args(args)
    if args.record is not None:
        from juggle.viz.video import check_video_path

        check_video_path(args.record)
    cfg = config_from_args(args)
    prepare_library(cfg)
    robot = load_robot(cfg.robot.model or None)
    settings = SessionSettings.from_config(
        cfg, balls=args.balls, throws=args.throws, frequency=args.frequency, seed=args.seed,
        collisions=False if args.no_collisions else None)
    err = Console(stderr=True)
    with contextlib.ExitStack() as stack:
        log = None if args.no_log else stack.enter_context(
            SessionLog(cfg.logging.dir, cfg, settings.seed))
        session = Session(cfg, robot, settings, log=log)
        if log is not None:
            log.session(dataclasses.asdict(settings))
        hooks: list[Callable[[Session], object]] = []
        if args.record is not None:
            from juggle.viz.video import VideoRecorder

            rec = stack.enter_context(VideoRecorder(session.model, args.record, shadows=False))
            hooks.append(lambda s: rec.capture(s.data, float(s.data.time)))
        if args.viewer:
            import mujoco.viewer

            view = stack.enter_context(mujoco.viewer.launch_passive(session.model,
                                                                    session.data))
            hooks.append(lambda s: view.sync() if s.step_count % 20 == 0 else None)
        if hooks:
            session.frame_hook = lambda s: [h(s) for h in hooks]
        progress = Progress(TextColumn("[bold]simulating[/]"), BarColumn(),
                            MofNCompleteColumn(),
                            TextColumn("attempts" if settings.attempts else "throws"),
                            TimeElapsedColumn(),
                            console=err, transient=True, disable=not err.is_terminal)
        with progress:
            task = progress.add_task("throws", total=settings.attempts or settings.throws)
            result = session.run(lambda done, total: progress.update(task, completed=done))
        summary = result.summary()
        if log is not None:
            log.summary(summary)
            summary["log"] = str(log.path)
    if args.json:
        json.dump(summary, sys.stdout)
        sys.stdout.write("\n")
    else:
        print_summary(Console(), summary)
    return 0


def _pct(x: object) -> str:
    return "-" if x is None else f"{100.0 * float(x):.1f} %"  # type: ignore[arg-type]


def _f(x: object, fmt: str = ".3f") -> str:
    return "-" if x is None else format(float(x), fmt)  # type: ignore[arg-type]


def print_summary(console: Console, s: dict) -> None:
    """The session summary as tables."""
    head = Table(title=f"Simulated session: {s['balls']} ball(s), {s['frequency']:.3f} throws/s "
                 f"to the robot, seed {s['seed']}, collisions "
                 f"{'on' if s['collisions_simulated'] else 'off'}",
                 show_header=False, title_justify="left")
    head.add_column(style="bold")
    head.add_column(justify="right")
    head.add_row("throws toward the robot", str(s["throws_to_robot"]))
    head.add_row("robot catches", str(s["robot_catches"]))
    head.add_row("robot-side success per throw", _pct(s["robot_success_rate"]))
    head.add_row("cycle success rate", _pct(s["cycle_success_rate"]))
    head.add_row("max streak / expected streak",
                 f"{s['max_streak']} / {_f(s['expected_streak'], '.1f')}")
    tracked = s["tracked"]
    head.add_row("tracker's view: cycles, success rate",
                 f"{tracked['cycles']}, {_pct(tracked['cycle_success_rate'])}")
    p = s["planner"]
    head.add_row("plans: new / replans / failed / late",
                 f"{p['cold']} / {p['warm']} / {p['failed']} / {p['late']}")
    head.add_row("plan compute p50 / p95", f"{_f(p['solve_ms_p50'], '.0f')} / "
                 f"{_f(p['solve_ms_p95'], '.0f')} ms")
    av = s.get("avoidance")
    if s["collisions_simulated"]:
        head.add_row("throws that met another ball", str(s["collisions"]))
    if av is not None:
        head.add_row("avoidance: throws moved / avoided / unclear",
                     f"{av['moved']} / {av['avoided']} / {av['unclear']}")
        head.add_row("avoidance: funnel planned too close to a ball",
                     f"{av['funnel_close']} throws")
        head.add_row("avoidance: re-thrown in the carry / failed",
                     f"{p['rethrown']} / {p['rethrow_failed']}")
    head.add_row("simulated / wall time", f"{s['sim_time']:.1f} s / {s['wall_time']:.1f} s")
    head.add_row("speed factor against real time", f"{_f(s['speed_factor'], '.2f')} x")
    console.print(head)
    fail = Table(title="Failures by cause", title_justify="left")
    fail.add_column("cause")
    fail.add_column("throws", justify="right")
    for cause, n in s["failures"].items():
        fail.add_row(cause.replace("_", " "), str(n))
    console.print(fail)
    tm = s.get("throw_metrics") or {}
    table = Table(title="Partner throws (paper Table II, from the tracker)",
                  title_justify="left")
    for col in ("throws", "period [s]", "TD variability [m]", "apex height [m]"):
        table.add_column(col, justify="right")
    table.add_row(str(tm.get("throws", "-")),
                  f"{_f(tm.get('period_mean'), '.2f')} ± {_f(tm.get('period_std'), '.2f')}",
                  _f(tm.get("td_variability")),
                  f"{_f(tm.get('apex_mean'), '.2f')} ± {_f(tm.get('apex_std'), '.2f')}")
    console.print(table)
    if "log" in s:
        console.print(f"log: {s['log']}")

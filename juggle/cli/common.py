"""Options shared by every ``juggle`` command: the configuration file and ``--set`` overrides."""

from __future__ import annotations

import argparse

from juggle.config import Config, load_config
from juggle.config.fields import ConfigError


def add_config_args(parser: argparse.ArgumentParser, positional: bool = True) -> None:
    """Add ``[CONFIG]`` (or ``--config``) and ``--set KEY=VALUE`` to a command."""
    if positional:
        parser.add_argument(
            "config", nargs="?", default=None, metavar="CONFIG",
            help="YAML configuration file (default: config/sim.yaml)",
        )
    else:
        parser.add_argument("--config", default=None, metavar="CONFIG",
                            help="YAML configuration file (default: config/sim.yaml)")
    parser.add_argument(
        "--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
        help="override a setting, e.g. --set control.rate_hz=250 (repeatable)",
    )


def add_study_args(parser: argparse.ArgumentParser) -> None:
    """``--participant ID`` (the human-like partner, that participant) and ``--condition N``
    (the trial protocol of N balls)."""
    parser.add_argument("--participant", type=int, metavar="ID",
                        help="partner: the human-like participant ID (partner.model=human, "
                        "partner.participant=ID)")
    parser.add_argument("--condition", type=int, choices=(1, 2, 3), metavar="N",
                        help="run the trial protocol of N balls: study.attempts[N] attempts, "
                        "each until a drop (study.condition=N)")


def config_from_args(args: argparse.Namespace) -> Config:
    """Load the configuration named by the parsed arguments (``--participant`` and
    ``--condition`` become their settings, before any ``--set``)."""
    extra = []
    if getattr(args, "participant", None) is not None:
        if args.participant < 1:
            raise ConfigError(f"--participant {args.participant}: must be >= 1")
        extra += ["partner.model=human", f"partner.participant={args.participant}"]
    if getattr(args, "condition", None) is not None:
        extra += [f"study.condition={args.condition}", f"balls.count={args.condition}"]
    return load_config(args.config, [*extra, *args.overrides])


def prepare_library(cfg: Config) -> None:
    """Build the plan library before a command plans (once per robot model and settings,
    20-40 s; then cached), with a progress bar on a terminal and a line about it."""
    if not cfg.planner.library:
        return
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from juggle.model.robot import load_robot
    from juggle.planning.library import ensure_library

    err = Console(stderr=True)
    bar = Progress(TextColumn("[bold]plan library[/] (once per model and settings)"),
                   BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(), console=err,
                   transient=True, disable=not err.is_terminal)
    with bar:
        task = bar.add_task("plans", total=None)
        ensure_library(cfg, load_robot(cfg.robot.model or None),
                       progress=lambda done, total: bar.update(task, completed=done,
                                                               total=total),
                       log=lambda m: None if m.startswith("plan library: ") and " from " in m
                       else err.print(m, highlight=False))

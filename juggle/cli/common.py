"""Options shared by every ``juggle`` command: the configuration file and ``--set`` overrides."""

from __future__ import annotations

import argparse

from juggle.config import Config, load_config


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


def config_from_args(args: argparse.Namespace) -> Config:
    """Load the configuration named by the parsed arguments."""
    return load_config(args.config, args.overrides)

"""The ``juggle`` command: one entry point, one subcommand per task.

Errors that ``juggle`` raises on purpose (:class:`juggle.JuggleError`) are printed as one line
on stderr with exit status 2; there is no traceback for a user mistake.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from juggle import __version__
from juggle.errors import JuggleError
from juggle.viz.gl import ensure_gl_backend


def build_parser() -> argparse.ArgumentParser:
    from juggle.cli import config_cmd, model_cmd, plan_cmd, sim_cmd, sweep_cmd, track_cmd

    parser = argparse.ArgumentParser(
        prog="juggle",
        description="Planning and control for human-robot partner juggling on a 4-DoF WAM.",
    )
    parser.add_argument("--version", action="version", version=f"juggle {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    config_cmd.register(sub)
    model_cmd.register(sub)
    track_cmd.register(sub)
    plan_cmd.register(sub)
    sim_cmd.register(sub)
    sweep_cmd.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    ensure_gl_backend()
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except JuggleError as exc:
        print(f"juggle: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("juggle: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())

"""The ``juggle`` command: one entry point, one subcommand per task.

Errors that ``juggle`` raises on purpose (:class:`juggle.JuggleError`) are printed as one line
on stderr with exit status 2; there is no traceback for a user mistake.
"""

from __future__ import annotations

import os

# One BLAS thread: the planner's matrices are small (120 x 120) and extra BLAS threads only
# contend, with each other and with parallel sweep workers (a replan script ran 2.9 s with one
# thread, 3.3 s with two; two sessions side by side ran 4x slower). Must precede numpy's import.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import sys  # noqa: E402
from collections.abc import Sequence  # noqa: E402

from juggle import __version__  # noqa: E402
from juggle.errors import JuggleError  # noqa: E402
from juggle.viz.gl import ensure_gl_backend  # noqa: E402


def build_parser() -> argparse.ArgumentParser:
    from juggle.cli import (
        config_cmd,
        export_cmd,
        mocap_cmd,
        model_cmd,
        plan_cmd,
        replay_cmd,
        run_cmd,
        sim_cmd,
        study_cmd,
        sweep_cmd,
        track_cmd,
        wam_cmd,
    )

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
    run_cmd.register(sub)
    wam_cmd.register(sub)
    mocap_cmd.register(sub)
    replay_cmd.register(sub)
    export_cmd.register(sub)
    study_cmd.register(sub)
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

"""``juggle run [CONFIG]``: the live system (one process per stage) with its dashboard."""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

from juggle.cli.common import add_config_args, add_study_args, config_from_args, prepare_library
from juggle.config.fields import ConfigError


def register(sub: Any) -> None:
    p = sub.add_parser(
        "run", help="run the live system: processes, channels, watchdogs, dashboard",
        description="Start the live processes (sim, mocap, tracking, planning, control, "
        "logger; no sim with runtime.world: lab) in real time; stop with Ctrl-C, SIGTERM or "
        "--duration, or when the trial protocol of --condition is done. Exit status 0 for a "
        "requested stop, 1 for a fault (the message names the process and the reason).",
    )
    add_config_args(p)
    add_study_args(p)
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="stop after S seconds of run time")
    p.add_argument("--headless", action="store_true",
                   help="no dashboard: a status line every runtime.status_every seconds")
    p.add_argument("--foxglove", action="store_true",
                   help="stream the run live to the Foxglove app (foxglove.enabled; "
                        "WebSocket on foxglove.host, loopback by default)")
    p.add_argument("--foxglove-port", type=int, metavar="N",
                   help="the stream's port (foxglove.port; 0: any free one)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from juggle.runtime.dashboard import SnapshotTaker, render, status_line
    from juggle.runtime.supervisor import Supervisor

    if args.duration is not None and not args.duration > 0:
        raise ConfigError(f"--duration {args.duration:g}: must be > 0 [s]")
    if args.foxglove_port is not None and not args.foxglove:
        raise ConfigError("--foxglove-port: only with --foxglove")
    if args.foxglove:
        args.overrides = ["foxglove.enabled=true", *args.overrides]
        if args.foxglove_port is not None:
            args.overrides.append(f"foxglove.port={args.foxglove_port}")
    cfg = config_from_args(args)
    taker = SnapshotTaker()
    live = None
    if args.headless or not sys.stdout.isatty():
        last = [0.0]

        def view(sup: Any) -> None:
            if time.monotonic() - last[0] >= cfg.runtime.status_every:
                last[0] = time.monotonic()
                print(status_line(taker.take(sup)), flush=True)
    else:
        from rich.live import Live

        live = Live(refresh_per_second=cfg.runtime.dashboard_hz, transient=False)

        def view(sup: Any) -> None:
            live.update(render(taker.take(sup)))

    prepare_library(cfg)
    sup = Supervisor(cfg, duration=args.duration, view=view)
    print(f"juggle run: log {sup.run_dir}", flush=True)
    if live is not None:
        with live:
            outcome = sup.run()
    else:
        outcome = sup.run()
    stream = sys.stdout if outcome.code == 0 else sys.stderr
    print(f"juggle run: {outcome.message}", file=stream, flush=True)
    return outcome.code

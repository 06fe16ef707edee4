"""``juggle mocap listen``: receive NatNet frames from Motive and print or save them.

The stream comes from the configuration's ``natnet`` section (server, local address, ports,
unicast or multicast, version, which markers are the balls, the capture-to-world transform).
``--save take.npz`` writes the frames (in the world frame, z up) as a take file that
``juggle track`` reads.
"""

from __future__ import annotations

import argparse
import time
from typing import Any

from juggle.cli.common import add_config_args, config_from_args
from juggle.config.fields import ConfigError


def register(sub: Any) -> None:
    p = sub.add_parser("mocap", help="motion capture: listen to a NatNet stream")
    msub = p.add_subparsers(dest="mocap_command", required=True, metavar="COMMAND")
    c = msub.add_parser("listen", help="print (or save) the frames of a NatNet server",
                        description="Connect to Motive (natnet.* settings), print one line "
                        "per frame (or every --every frames), optionally save them.")
    add_config_args(c)
    c.add_argument("--seconds", type=float, default=10.0, help="listen this long (default 10)")
    c.add_argument("--every", type=int, default=1, metavar="N", help="print every Nth frame")
    c.add_argument("--save", default=None, metavar="TAKE.npz",
                   help="save the frames as a take file (world frame) for juggle track")
    c.set_defaults(func=listen)


def listen(args: argparse.Namespace) -> int:
    from juggle.hardware.natnet.client import NatNetClient
    from juggle.hardware.natnet.settings import capture_transform, client_config
    from juggle.io.takes import write_take_npz
    from juggle.tracking.gate import MarkerGate

    if not args.seconds > 0 or args.every < 1:
        raise ConfigError(f"--seconds {args.seconds:g} must be > 0 and --every {args.every} "
                          ">= 1")
    cfg = config_from_args(args)
    n = cfg.natnet
    transform = capture_transform(cfg)
    client_cfg = client_config(cfg)
    gate = MarkerGate.from_config(cfg)
    times, markers = [], []
    with NatNetClient(client_cfg) as client:
        info = client.connect(n.connect_timeout)
        print(f"connected: {info.app_name} {'.'.join(map(str, info.app_version))}, NatNet "
              f"{'.'.join(map(str, info.natnet_version))}", flush=True)
        t_end = time.monotonic() + args.seconds
        count = 0
        while time.monotonic() < t_end:
            for f in client.poll(0.05):
                world = gate.filter(f.t_exposure, f.in_world(transform))
                times.append(f.t_exposure)
                markers.append(world)
                if count % args.every == 0:
                    pts = " ".join(f"({x:.3f} {y:.3f} {z:.3f})" for x, y, z in world)
                    print(f"frame {f.frame_number} t {f.timestamp:.3f} s latency "
                          f"{f.latency * 1e3:.2f} ms markers {len(world)} {pts}", flush=True)
                count += 1
        print(rejection_report(count, client.counts, gate.counts), flush=True)
    if args.save:
        import numpy as np

        path = write_take_npz(args.save, np.asarray(times, dtype=float), markers)
        print(f"saved {len(times)} frames to {path}")
    return 0


def rejection_report(frames: int, c: Any, g: Any) -> str:
    """What ``listen`` says at the end: frames delivered, datagrams skipped by reason,
    markers the plausibility gate held back (``c``: ReceiverCounts, ``g``: GateCounts)."""
    skipped = ", ".join(f"{v} {k}" for k, v in c.rejected.items()) or "none"
    return (f"{frames} frames ({c.missed} missed, {c.resets} resets of the frame count); "
            f"datagrams skipped: {skipped}; markers rejected: {g.outside} outside the volume, "
            f"{g.jump} out of reach ({g.markers} seen)")

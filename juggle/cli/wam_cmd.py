"""``juggle wam check``: talk to the WAM without moving it (enumerate, positions, safety).

The bus comes from the configuration's ``can`` section (python-can's own settings:
``interface``, ``channel``, ``bitrate``; ``node`` for the shared-memory bus), e.g.
``--set can.interface=socketcan --set can.channel=can0`` on the lab PC. The pucks are woken and
left idle: no torque is ever sent.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

from juggle.cli.common import add_config_args, config_from_args


def register(sub: Any) -> None:
    p = sub.add_parser("wam", help="the WAM over CAN: check the arm without moving it",
                       description="Lab tools for the Barrett WAM on its CAN bus.")
    wsub = p.add_subparsers(dest="wam_command", required=True, metavar="COMMAND")
    c = wsub.add_parser("check", help="enumerate the pucks, read positions, safety state and "
                        "limits (no motion)")
    add_config_args(c)
    c.add_argument("--json", action="store_true", help="print one JSON object")
    c.set_defaults(func=check)


def check(args: argparse.Namespace) -> int:
    from juggle.hardware.wam.driver import WamDriver
    from juggle.hardware.wam.link import open_bus

    cfg = config_from_args(args)
    settings = cfg.can.bus_settings()
    bus = open_bus(settings)
    try:
        driver = WamDriver(bus)
        pucks = driver.connect()
        state = driver.read_state()
        safety = driver.safety_state()
    finally:
        bus.shutdown()
    report: dict[str, Any] = {
        "bus": settings,
        "pucks": [{"node": n, "vers": p.vers, "role": p.role, "type": p.puck_type.name.lower()}
                  for n, p in sorted(pucks.items())],
        "q": [round(float(v), 6) for v in state.q],
        "counts": [int(v) for v in state.counts],
        "safety": {"mode": safety.mode.name.lower(), "zeroed": safety.zeroed,
                   "velocity_warning": safety.velocity_warning,
                   "velocity_fault": safety.velocity_fault,
                   "torque_warning": safety.torque_warning,
                   "torque_fault": safety.torque_fault,
                   "pendant_button": safety.pendant.button.name.lower()},
    }
    if args.json:
        json.dump(report, sys.stdout)
        print()
        return 0
    from rich.console import Console
    from rich.table import Table

    con = Console()
    t = Table(title=f"WAM on {settings['interface']} {settings['channel']}")
    t.add_column("node")
    t.add_column("type")
    t.add_column("firmware")
    t.add_column("q [rad]", justify="right")
    t.add_column("q [deg]", justify="right")
    qs = {n: (state.q[k], state.counts[k]) for k, n in enumerate((1, 2, 3, 4))}
    for p in report["pucks"]:
        q = qs.get(p["node"])
        t.add_row(str(p["node"]), p["type"], str(p["vers"]),
                  "" if q is None else f"{q[0]:.4f}",
                  "" if q is None else f"{math.degrees(q[0]):.2f}")
    con.print(t)
    s = report["safety"]
    con.print(f"safety module: {s['mode']}, zeroed: {s['zeroed']}, velocity warning/fault "
              f"{s['velocity_warning']:.2f}/{s['velocity_fault']:.2f} m/s, torque warning/fault "
              f"{s['torque_warning']}/{s['torque_fault']} counts, pendant: "
              f"{s['pendant_button']}", markup=False)
    con.print("no motion: the pucks were left idle", markup=False)
    return 0

"""``juggle model``: the robot model summary and an offscreen picture of the arm."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from juggle.cli.common import add_config_args, config_from_args
from juggle.model import wam4
from juggle.model.dynamics import Dynamics
from juggle.model.kinematics import Kinematics
from juggle.model.limits import JointLimits
from juggle.model.robot import load_robot


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("model", help="print the robot model summary; --png renders the arm")
    add_config_args(p)
    p.add_argument("--png", type=Path, metavar="FILE", help="render the arm to a PNG file")
    p.add_argument("--q", type=float, nargs=4, metavar=("Q1", "Q2", "Q3", "Q4"),
                   help="joint angles for the picture [rad] (default: robot.rest_q)")
    p.set_defaults(func=_run)


def _table(title: str, *headers: str) -> Table:
    """A table whose headers may contain [units] (escaped: rich would read them as markup)."""
    return Table(*(escape(h) for h in headers), title=title)


def _vec(v: np.ndarray, digits: int = 2) -> str:
    return " ".join(f"{x + 0.0:.{digits}f}" for x in np.round(v, digits))


def _run(args: argparse.Namespace) -> int:
    cfg = config_from_args(args)
    robot = load_robot(cfg.robot.model or None)
    limits = JointLimits.from_config(cfg.robot.limits)
    kin, dyn = Kinematics(robot), Dynamics(robot)
    console = Console()
    console.print(f"[bold]Robot model[/bold] {escape(str(robot.path))}")
    masses = robot.link_masses()
    limits_table = _table("limits", "joint", "role", "q [rad]", "|qd| [rad/s]", "|tau| [N m]")
    dyn_table = _table("dynamics", "joint", "mass [kg]", "armature [kg m^2]",
                       "damping [N m s]", "friction [N m]")
    for i, name in enumerate(robot.joint_names):
        limits_table.add_row(
            name, wam4.JOINT_LABELS[i], f"{limits.q_min[i]:+.3f} .. {limits.q_max[i]:+.3f}",
            f"{limits.qd_max[i]:.1f}", f"{limits.tau_max[i]:.0f}",
        )
        dyn_table.add_row(name, f"{masses[name]:.3f}", f"{robot.armature[i]:.4f}",
                          f"{robot.damping[i]:.2f}", f"{robot.friction[i]:.2f}")
    console.print(limits_table)
    console.print(dyn_table)
    console.print(f"total moving mass {sum(masses.values()):.3f} kg (funnel included)")
    poses = _table("funnel frame", "pose", "q [rad]", "x [m]", "axis e_h", "g(q) [N m]")
    for label, q in (("rest", np.array(cfg.robot.rest_q)), ("home", np.array(wam4.HOME_Q))):
        pose = kin.pose(q)
        poses.add_row(label, _vec(q), _vec(pose.position), _vec(pose.axis),
                      _vec(dyn.gravity(q), 2))
    console.print(poses)
    if args.png is not None:
        from juggle.viz.scene import render_setting_png

        q = np.array(args.q) if args.q is not None else np.array(cfg.robot.rest_q)
        out = render_setting_png(cfg, robot.path, q, args.png)
        console.print(f"wrote {escape(str(out))}")
    return 0

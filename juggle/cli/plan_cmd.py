"""``juggle plan``: solve one catch-and-throw instance and print how it went.

The instance comes from the configuration: the arm at rest at ``robot.rest_q``, a catch at
``plan.catch`` on the catch plane ``plan.lead`` seconds later, a throw to ``throw.target`` in
``throw.flight_time``; ``--set`` changes any of them (and the planner's settings). ``--png``
draws the plan, ``--compare`` also solves it with IPOPT (needs the test extra: casadi).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from juggle.cli.common import add_config_args, config_from_args, prepare_library
from juggle.config.schema import Config
from juggle.errors import JuggleError
from juggle.model.robot import load_robot
from juggle.planning.planner import Plan, Planner
from juggle.planning.problem import CatchThrowProblem, PlannerSettings
from juggle.planning.verify import HARD, TASK_UNITS
from juggle.tracking.ballistics import GRAVITY


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("plan", help="solve one catch-and-throw plan and print its statistics")
    add_config_args(p)
    p.add_argument("--png", type=Path, metavar="FILE",
                   help="plot joints, funnel height and speed, carry and cone margins")
    p.add_argument("--compare", action="store_true",
                   help="also solve with IPOPT (the reference) and report the cost gap")
    p.add_argument("--json", action="store_true", help="print the statistics as JSON")
    p.add_argument("--library", action="store_true",
                   help="start from the plan library's nearest plan, as the live planner "
                   "does a new catch (default: the cold guess, which --compare gives IPOPT)")
    p.set_defaults(func=_run)


def problem_from_config(cfg: Config) -> CatchThrowProblem:
    """The configured instance: catch at ``plan.catch`` after ``plan.lead``, from rest."""
    rest = np.array(cfg.robot.rest_q)
    x, y = cfg.plan.catch
    return CatchThrowProblem(0.0, rest, np.zeros(4), np.zeros(4), cfg.plan.lead,
                             np.array([x, y, cfg.catch.plane_z]), np.array(cfg.throw.target))


def summary(plan: Plan, cfg: Config) -> dict:
    """The plan's statistics as plain values (for tables and JSON)."""
    st = plan.stats
    out: dict = {
        "status": plan.status, "ok": plan.ok, "message": st.message, "start": plan.start,
        "iterations": st.iterations, "qp_iterations": st.qp_iterations,
        "qp_ms": 1e3 * st.qp_time, "total_ms": 1e3 * st.total_time,
        "violation": st.violation, "cost": st.cost,
        "t_catch": plan.grid.t_catch if plan.grid.knots.size > 1 else None,
        "t_release": plan.grid.t_release if plan.grid.knots.size > 1 else None,
        "t_end": plan.grid.t_end if plan.grid.knots.size > 1 else None,
    }
    if plan.release is not None:
        x, v = plan.release
        big_t = cfg.throw.flight_time
        land = x + v * big_t + 0.5 * GRAVITY * big_t**2
        out["release_position"] = x.tolist()
        out["release_velocity"] = v.tolist()
        out["landing"] = land.tolist()
    if plan.verification is not None:
        out["dense_check"] = plan.verification.excess
    return out


def _run(args: argparse.Namespace) -> int:
    cfg = config_from_args(args)
    robot = load_robot(cfg.robot.model or None)
    settings = PlannerSettings.from_config(cfg)
    planner = Planner(robot, settings)
    if args.library:
        from juggle.planning.library import attach_library

        prepare_library(cfg)
        attach_library(planner, cfg)
        if planner.library is None:
            raise JuggleError("--library: planner.library is false in this configuration")
    problem = problem_from_config(cfg)
    plan = planner.plan(problem, cold=not args.library)
    info = summary(plan, cfg)
    if args.compare:
        info["ipopt"] = _compare(robot, settings, planner, problem, plan)
    if args.png is not None:
        if not plan.ok:
            raise JuggleError(f"no plot: the plan failed ({plan.stats.message})")
        from juggle.viz.plan_plot import plot_plan

        out = plot_plan(plan, settings, planner.kin, planner.dyn, args.png, cfg.catch.plane_z)
        info["png"] = str(out)
    if args.json:
        print(json.dumps(info, indent=2))
    else:
        _print(info, problem)
    return 0 if plan.ok else 1


def _compare(robot, settings, planner, problem, plan) -> dict:
    try:
        from juggle.planning.reference import ReferenceSolver
    except ImportError as exc:  # pragma: no cover - the test extra installs casadi
        raise JuggleError(str(exc)) from exc
    grid = planner.grid_for(problem)
    ref = ReferenceSolver(robot, settings)
    z0 = planner.tr.join(*planner.initial_guess(problem, grid))
    res = ref.solve(problem, grid, z0)
    out = {"status": res.status, "cost": res.cost, "iterations": res.iterations,
           "total_ms": 1e3 * res.time,
           "violation": planner.tr.violation(res.z, grid, problem)}
    if plan.ok:
        out["cost_gap"] = (plan.stats.cost - res.cost) / res.cost
        out["speed_ratio"] = res.time / plan.stats.total_time
    return out


def _print(info: dict, problem: CatchThrowProblem) -> None:
    console = Console()
    ok = "[green]" if info["ok"] else "[red]"
    console.print(f"{ok}{info['status']}[/] {escape(info['message'])}")
    t = Table("", "value", title="plan", show_header=False)
    t.add_row(escape("catch point [m]"), " ".join(f"{v:.3f}" for v in problem.catch))
    if info["t_catch"] is not None:
        t.add_row(escape("t catch / release / end [s]"),
                  f"{info['t_catch']:.3f} / {info['t_release']:.3f} / {info['t_end']:.3f}")
    t.add_row(escape("SQP iterations"), str(info["iterations"]))
    t.add_row(escape("ADMM iterations"), str(info["qp_iterations"]))
    t.add_row(escape("time in OSQP / total [ms]"), f"{info['qp_ms']:.1f} / {info['total_ms']:.1f}")
    t.add_row(escape("constraint violation"), f"{info['violation']:.2e}")
    t.add_row(escape("cost [rad^2/s^3]"), f"{info['cost']:.3f}")
    if "release_position" in info:
        t.add_row(escape("release at [m]"), " ".join(f"{v:.3f}" for v in info["release_position"]))
        t.add_row(escape("release velocity [m/s]"),
                  " ".join(f"{v:.3f}" for v in info["release_velocity"]))
        t.add_row(escape("ball lands at [m]"), " ".join(f"{v:.3f}" for v in info["landing"]))
    console.print(t)
    if "dense_check" in info:
        d = Table("constraint", "worst excess (<= 0: holds)", title="dense check, 2 ms samples")
        for k, v in info["dense_check"].items():
            val = (f"{100 * v:+.2f} % of the limit" if k in HARD
                   else f"{v:+.2e} {TASK_UNITS.get(k, '')}")
            d.add_row(k, escape(val))
        console.print(d)
    if "ipopt" in info:
        r = info["ipopt"]
        line = (f"IPOPT: {escape(r['status'])}, cost {r['cost']:.3f}, {r['iterations']} "
                f"iterations, {r['total_ms']:.0f} ms")
        if "cost_gap" in r:
            line += (f"; SQP cost gap {100 * r['cost_gap']:+.3f} %, IPOPT time / SQP time "
                     f"{r['speed_ratio']:.2f}")
        console.print(line)
    if "png" in info:
        console.print(f"wrote {escape(info['png'])}")

"""The catch-and-throw planner: cold solves, warm-started replans, and IPOPT on the same NLP.

Instances: ``JUGGLE_BENCH_PLANS`` (default 50) seeded random catches across the workspace
(juggle.planning.instances: from rest, lead 0.5-0.8 s, target moved by up to 0.1 m). For each:

- a cold solve by the SQP (from the joint-space quintic guess), timed end to end (grid,
  guess, SQP, dense check);
- IPOPT (CasADi, expanded graph, MUMPS) on the same NLP from the same initial guess, timed;
- five warm-started replans 50 ms apart (the paper's 20 Hz), each from the state the
  previous plan reaches 10 ms later, with the prediction moved by tracker-like noise
  (touchdown point 2 mm, time 2 ms, per replan) — the online loop's real-time iterations,
  as the live planner runs them (``Planner.plan(problem, warm=previous)``);
- IPOPT on each replan, warm-started from the same previous plan (the same initial
  trajectory as ours) and from its own previous solution's multipliers, with IPOPT's
  warm-start options;
- new catches as the live planner solves them (the plan library's nearest plan, the cold
  guess as the fallback): the same instance from rest, and from mid-motion (0.15 s into the
  previous instance's recovery, the catch 0.5-0.8 s later), against a cold solve of it;
- the planner calls of a lockstep session (``JUGGLE_BENCH_SESSION_THROWS``, default 40
  throws of the default 3-ball session, seed 0): the replans and new catches the online loop
  makes on the tracker's real predictions, timed as they happen (``session_*``). These are
  the replans the live planner runs; the synthetic ones above move the prediction less.

The cost gap compares instances that both solvers converged on.
"""

from __future__ import annotations

import os
import sys

import numpy as np

from juggle.config import load_config
from juggle.model.robot import load_robot
from juggle.planning.instances import random_instances
from juggle.planning.library import attach_library
from juggle.planning.planner import LIBRARY, Planner
from juggle.planning.problem import CatchThrowProblem, PlannerSettings
from juggle.planning.sqp import CONVERGED

PLANS = int(os.environ.get("JUGGLE_BENCH_PLANS", "50"))
SESSION_THROWS = int(os.environ.get("JUGGLE_BENCH_SESSION_THROWS", "40"))
REPLANS = 5
SEED = 7

DESCRIPTION = {
    "instances": "random catch/throw instances",
    "cold_ms_p50": "cold solve, median [ms]",
    "cold_ms_p95": "cold solve, p95 [ms]",
    "cold_ms_max": "cold solve, max [ms]",
    "cold_iterations_p50": "SQP iterations of a cold solve, median",
    "cold_iterations_p95": "SQP iterations of a cold solve, p95",
    "cold_iterations_max": "SQP iterations of a cold solve, max",
    "cold_converged": "fraction of cold solves that converged",
    "cold_ok": "fraction of cold solves that passed the dense check (usable plans)",
    "new_catch_ms_p50": "new catch (library start, cold fallback), from rest and mid-motion, "
                        "median [ms]",
    "new_catch_ms_p95": "new catch, p95 [ms] (target <= 50)",
    "new_catch_ms_max": "new catch, max [ms]",
    "new_catch_iterations_p50": "SQP iterations of a new catch, median",
    "new_catch_iterations_p95": "SQP iterations of a new catch, p95",
    "new_catch_from_library": "fraction of new catches the library start solved (no fallback)",
    "new_catch_same_cost": "fraction of new catches within 0.1 % of the cold solve's cost",
    "new_catch_worse_1pct": "fraction of new catches more than 1 % above the cold solve's cost",
    "library_plans": "plans in the library (5 cm lattice over the catch workspace)",
    "session_replan_ms_p50": "replans of a lockstep session (tracker predictions), median "
                             "[ms] (target <= 5)",
    "session_replan_ms_p95": "replans of a lockstep session, p95 [ms] (target <= 10)",
    "session_replan_ms_max": "replans of a lockstep session, max [ms]",
    "session_replan_dense": "fraction of session replans with a condensed (dense) QP",
    "session_replans": "replans in the session",
    "session_new_catch_ms_p50": "new catches of a lockstep session, median [ms]",
    "session_new_catch_ms_p95": "new catches of a lockstep session, p95 [ms] (target <= 50)",
    "session_avoid_ms_p50": "collision avoidance per planner call of the session (the throw's "
                            "choice and its check, planner.avoid_collisions), p50 [ms]",
    "session_avoid_ms_p95": "... p95 [ms]",
    "session_new_catches": "new catches in the session",
    "session_rethrow_ms_p50": "throws replanned in the carry (planner.avoid_rethrow) of the "
                              "session, median [ms]",
    "session_rethrow_ms_p95": "... p95 [ms]",
    "session_rethrow_ms_max": "... max [ms]",
    "session_rethrows": "throws replanned in the carry in the session (solves, taken or not)",
    "replan_ms_p50": "synthetic warm-started replan, median [ms]",
    "replan_ms_p95": "synthetic warm-started replan, p95 [ms]",
    "replan_ms_max": "warm-started replan, max [ms]",
    "replan_iterations_p50": "SQP iterations of a replan, median",
    "replan_iterations_p95": "SQP iterations of a replan, p95",
    "replan_iterations_max": "SQP iterations of a replan, max",
    "replan_converged": "fraction of replans that converged",
    "replan_ok": "fraction of replans that passed the dense check",
    "ipopt_ms_p50": "IPOPT on the same NLP, median [ms]",
    "ipopt_ms_p95": "IPOPT, p95 [ms]",
    "ipopt_iterations_p50": "IPOPT iterations, median",
    "ipopt_converged": "fraction IPOPT solved",
    "ipopt_speed_ratio": "median over instances of IPOPT time / SQP cold time, same guess "
                         "(target >= 2)",
    "ipopt_replan_ms_p50": "IPOPT warm-started on the same replans, median [ms]",
    "ipopt_replan_iterations_p50": "IPOPT iterations of a warm-started replan, median",
    "ipopt_replan_ratio": "median over replans of IPOPT's warm-started time / ours (target >= 5)",
    "cost_gap_p98": "98th percentile of the relative cost difference SQP - IPOPT, both "
                    "converged (target <= 0.01)",
    "cost_gap_max": "largest relative cost difference SQP - IPOPT, both converged",
    "cost_gap_min": "most negative relative cost difference (SQP found a better minimum)",
    "cost_within_1pct": "fraction of both-converged instances with |gap| <= 1 %",
    "sqp_violation_max": "largest constraint violation of a converged SQP plan",
    "qp_admm_converged": "fraction of all QPs (cold and replans) that OSQP's ADMM solved to "
                         "its tolerance before any polish",
    "qp_exact": "fraction of all QPs whose step met the QP's optimality conditions",
}


def _q(values: list[float], q: float) -> float:
    return float(np.percentile(values, q)) if values else float("nan")


def _session() -> dict[str, float]:
    """Every planner call of a lockstep session, timed and sorted into replans and new
    catches."""
    import time

    from juggle.planning.online import OnlinePlanner
    from juggle.sim.session import Session, SessionSettings

    cfg = load_config()
    calls: list[tuple[str, float, int]] = []  # kind (replan, new, rethrow), time, dense QPs
    avoid: list[float] = []  # collision avoidance's choice and check per planner call
    plan = Planner.plan
    choose, check = OnlinePlanner._avoid, OnlinePlanner.plan_slack

    def timed_choose(self, *a, **kw):  # type: ignore[no-untyped-def]
        t = time.perf_counter()
        out = choose(self, *a, **kw)
        avoid.append(time.perf_counter() - t)
        return out

    def timed_check(self, *a, **kw):  # type: ignore[no-untyped-def]
        t = time.perf_counter()
        out = check(self, *a, **kw)
        avoid[-1] += time.perf_counter() - t
        return out

    def timed(self, problem, warm=None, **kw):  # type: ignore[no-untyped-def]
        t = time.perf_counter()
        out = plan(self, problem, warm=warm, **kw)
        kind = "rethrow" if problem.caught else "replan" if warm is not None else "new"
        calls.append((kind, time.perf_counter() - t, out.stats.qp_dense))
        return out

    Planner.plan = timed  # type: ignore[method-assign]
    OnlinePlanner._avoid = timed_choose  # type: ignore[method-assign]
    OnlinePlanner.plan_slack = timed_check  # type: ignore[method-assign]
    try:
        session = Session(cfg, load_robot(), SessionSettings.from_config(
            cfg, throws=SESSION_THROWS, seed=0))
        session.run()
    finally:
        Planner.plan = plan  # type: ignore[method-assign]
        OnlinePlanner._avoid, OnlinePlanner.plan_slack = choose, check  # type: ignore
    rep = [1e3 * t for k, t, _ in calls if k == "replan"]
    new = [1e3 * t for k, t, _ in calls if k == "new"]
    rethrow = [1e3 * t for k, t, _ in calls if k == "rethrow"]
    dense = [d > 0 for k, _, d in calls if k == "replan"]
    return {
        "session_replan_ms_p50": _q(rep, 50), "session_replan_ms_p95": _q(rep, 95),
        "session_replan_ms_max": max(rep, default=float("nan")),
        "session_replan_dense": float(np.mean(dense)) if dense else float("nan"),
        "session_replans": float(len(rep)),
        "session_new_catch_ms_p50": _q(new, 50), "session_new_catch_ms_p95": _q(new, 95),
        "session_new_catches": float(len(new)),
        "session_rethrow_ms_p50": _q(rethrow, 50), "session_rethrow_ms_p95": _q(rethrow, 95),
        "session_rethrow_ms_max": max(rethrow, default=float("nan")),
        "session_rethrows": float(len(rethrow)),
        "session_avoid_ms_p50": _q([1e3 * t for t in avoid], 50),
        "session_avoid_ms_p95": _q([1e3 * t for t in avoid], 95),
    }


def run() -> dict[str, float]:
    from juggle.planning.reference import ReferenceSolver

    cfg = load_config()
    settings = PlannerSettings.from_config(cfg)
    robot = load_robot()
    planner = Planner(robot, settings)
    attach_library(planner, cfg, log=lambda m: print(f"  {m}", file=sys.stderr, flush=True))
    assert planner.library is not None
    ref = ReferenceSolver(robot, settings)
    rng = np.random.default_rng(SEED + 1)
    cold_ms, cold_it, cold_conv, cold_ok = [], [], [], []
    ipopt_ms, ipopt_it, ipopt_ok, ratio, gaps, viol = [], [], [], [], [], []
    rep_ms, rep_it, rep_conv, rep_ok = [], [], [], []
    ip_rep_ms, ip_rep_it, rep_ratio = [], [], []
    qp_solves = qp_admm = qp_exact = 0
    new_ms, new_it, new_lib, new_gap = [], [], [], []
    previous = None
    for i, problem in enumerate(random_instances(cfg, PLANS, SEED)):
        print(f"  instance {i + 1}/{PLANS}", file=sys.stderr, flush=True)
        plan = planner.plan(problem, cold=True)
        cold_ms.append(1e3 * plan.stats.total_time)
        cold_it.append(plan.stats.iterations)
        cold_conv.append(plan.status == CONVERGED)
        cold_ok.append(plan.ok)
        qp_solves += plan.stats.qp_solves
        qp_admm += plan.stats.qp_admm_converged
        qp_exact += plan.stats.qp_exact
        grid = planner.grid_for(problem)
        z0 = planner.tr.join(*planner.initial_guess(problem, grid))
        res = ref.solve(problem, grid, z0)
        ipopt_ms.append(1e3 * res.time)
        ipopt_it.append(res.iterations)
        ipopt_ok.append(res.success)
        ratio.append(res.time / plan.stats.total_time)
        if res.success and plan.status == CONVERGED:
            gaps.append((plan.stats.cost - res.cost) / res.cost)
            viol.append(plan.stats.violation)
        current, ip_prev = plan, res
        for _ in range(REPLANS):
            if not current.ok:
                break
            pr = current.problem
            t0 = pr.t0 + 0.05 + cfg.planner.latency
            if pr.t_catch - t0 < cfg.planner.min_lead:
                break
            q, qd, qdd = current.trajectory.sample(t0)
            catch = pr.catch + np.append(rng.normal(scale=0.002, size=2), 0.0)
            nxt = CatchThrowProblem(t0, q, qd, qdd, pr.t_catch + rng.normal(scale=0.002),
                                    catch, pr.target)
            replan = planner.plan(nxt, warm=current)
            ip = ref.solve(nxt, planner.grid_for(nxt),
                           planner.tr.join(*planner.warm_guess(nxt, current)), warm=ip_prev)
            if ip.success:
                ip_prev = ip
                ip_rep_ms.append(1e3 * ip.time)
                ip_rep_it.append(ip.iterations)
                rep_ratio.append(ip.time / replan.stats.total_time)
            qp_solves += replan.stats.qp_solves
            qp_admm += replan.stats.qp_admm_converged
            qp_exact += replan.stats.qp_exact
            rep_ms.append(1e3 * replan.stats.total_time)
            rep_it.append(replan.stats.iterations)
            rep_conv.append(replan.status == CONVERGED)
            rep_ok.append(replan.ok)
            if replan.ok:
                current = replan
        starts = [problem]
        if previous is not None and previous.ok:
            t0 = previous.trajectory.t_release + 0.15
            q, qd, qdd = previous.trajectory.sample(t0)
            starts.append(CatchThrowProblem(t0, q, qd, qdd, t0 + float(rng.uniform(0.5, 0.8)),
                                            problem.catch, problem.target))
        for k, start in enumerate(starts):
            new = planner.plan(start)
            base = plan if k == 0 else planner.plan(start, cold=True)
            new_ms.append(1e3 * new.stats.total_time)
            new_it.append(new.stats.iterations)
            new_lib.append(new.start == LIBRARY)
            if new.ok and base.ok:
                new_gap.append((new.stats.cost - base.stats.cost) / base.stats.cost)
        previous = plan
    return {
        "instances": float(PLANS),
        "cold_ms_p50": _q(cold_ms, 50), "cold_ms_p95": _q(cold_ms, 95),
        "cold_ms_max": max(cold_ms),
        "cold_iterations_p50": _q(cold_it, 50), "cold_iterations_p95": _q(cold_it, 95),
        "cold_iterations_max": float(max(cold_it)),
        "cold_converged": float(np.mean(cold_conv)), "cold_ok": float(np.mean(cold_ok)),
        "new_catch_ms_p50": _q(new_ms, 50), "new_catch_ms_p95": _q(new_ms, 95),
        "new_catch_ms_max": max(new_ms),
        "new_catch_iterations_p50": _q(new_it, 50), "new_catch_iterations_p95": _q(new_it, 95),
        "new_catch_from_library": float(np.mean(new_lib)),
        "new_catch_same_cost": float(np.mean(np.abs(new_gap) <= 1e-3)) if new_gap else np.nan,
        "new_catch_worse_1pct": float(np.mean(np.array(new_gap) > 0.01)) if new_gap else np.nan,
        "library_plans": float(len(planner.library)),
        "replan_ms_p50": _q(rep_ms, 50), "replan_ms_p95": _q(rep_ms, 95),
        "replan_ms_max": max(rep_ms) if rep_ms else float("nan"),
        "replan_iterations_p50": _q(rep_it, 50), "replan_iterations_p95": _q(rep_it, 95),
        "replan_iterations_max": float(max(rep_it, default=0)),
        "replan_converged": float(np.mean(rep_conv)) if rep_conv else float("nan"),
        "replan_ok": float(np.mean(rep_ok)) if rep_ok else float("nan"),
        "ipopt_ms_p50": _q(ipopt_ms, 50), "ipopt_ms_p95": _q(ipopt_ms, 95),
        "ipopt_iterations_p50": _q(ipopt_it, 50),
        "ipopt_converged": float(np.mean(ipopt_ok)),
        "ipopt_speed_ratio": _q(ratio, 50),
        "ipopt_replan_ms_p50": _q(ip_rep_ms, 50),
        "ipopt_replan_iterations_p50": _q(ip_rep_it, 50),
        "ipopt_replan_ratio": _q(rep_ratio, 50),
        "cost_gap_p98": _q(gaps, 98),
        "cost_gap_max": max(gaps) if gaps else float("nan"),
        "cost_gap_min": min(gaps) if gaps else float("nan"),
        "cost_within_1pct": float(np.mean(np.abs(gaps) <= 0.01)) if gaps else float("nan"),
        "sqp_violation_max": max(viol) if viol else float("nan"),
        "qp_admm_converged": qp_admm / qp_solves if qp_solves else float("nan"),
        "qp_exact": qp_exact / qp_solves if qp_solves else float("nan"),
        **_session(),
    }

"""The planning process: the replanning loop of :class:`juggle.planning.online.OnlinePlanner`.

On every new ``balls`` record: the selected ball's touchdown prediction goes to
:meth:`OnlinePlanner.update`; a new plan goes to the ``plan`` slot (the controller's) and the
``plans`` ring (the log); every call is logged in ``decisions``. A live plan starts after the
measured solve time (:class:`~juggle.runtime.policies.StartOffsets`: new catches, small and
large replans, primed by :func:`~juggle.planning.warmup.warm_up` before the run starts), so
that it is ready when it takes effect. The fault injection ``runtime.inject: planner_error``
raises inside the loop from ``runtime.inject_at`` on.
"""

from __future__ import annotations

import time
from collections import deque

import numpy as np

from juggle.model.robot import load_robot
from juggle.planning.avoidance import TrafficModel
from juggle.planning.library import attach_library
from juggle.planning.online import CARRY, OnlinePlanner
from juggle.planning.planner import Planner
from juggle.planning.problem import PlannerSettings
from juggle.planning.warmup import warm_up
from juggle.runtime.codec import encode_decision, encode_plan, prediction_of, with_traffic
from juggle.runtime.node import Node
from juggle.runtime.policies import NEW_CATCH, StartOffsets, Window
from juggle.runtime.records import DECISIONS
from juggle.tracking.selection import Workspace

IDLE_SLEEP = 0.0005  # [s] between polls of the balls slot when nothing is new


class InjectedFaultError(RuntimeError):
    """The planner fault of ``runtime.inject: planner_error``."""


def run(node: Node) -> None:
    cfg, rt = node.cfg, node.cfg.runtime
    robot = load_robot(cfg.robot.model or None)
    online = OnlinePlanner(Planner(robot, PlannerSettings.from_config(cfg)), cfg)
    attach_library(online.planner, cfg)  # cached by the supervisor before the start
    online.planner.solver.on_iteration = lambda _it: node.beat()  # alive inside a long solve
    # start offsets for new catches and for small and large replans, from the plans that
    # succeeded (a failed solve takes no effect, and its time is often the iteration cap's),
    # primed by the warm-up solves
    offsets = StartOffsets(cfg.planner.latency, rt.plan_latency_max, rt.plan_latency_window,
                           rt.plan_latency_quantile, rt.plan_latency_margin)
    for kind, times in warm_up(online.planner, cfg).items():
        for t in times:
            offsets.add(kind, t)
    kp, kd = np.asarray(cfg.control.kp), np.asarray(cfg.control.kd)
    period = 1.0 / cfg.control.rate_hz  # a late plan reaches the arm at the next tick
    balls = node.reader("balls")
    # the next ball's touchdown only for adaptive carry (prediction_of reads it then)
    adaptive = cfg.planner.carry_min is not None
    plane_z = cfg.catch.plane_z if adaptive else None
    workspace = Workspace(np.array(cfg.catch.workspace)) if adaptive else None
    traffic = TrafficModel.for_config(cfg)
    plan, plans, decisions = node.writer("plan"), node.writer("plans"), node.writer("decisions")
    solves, m2p = Window(500), Window(500)
    calls, plan_times = 0, deque(maxlen=50)
    if not node.ready(rt.start_timeout):
        return
    last = 0
    while node.running:
        rec = balls.read_new(last)
        if rec is None:
            node.beat()
            time.sleep(IDLE_SLEEP)
            continue
        last = int(rec["seq"])
        now = node.clock.now()
        if rt.inject == "planner_error" and now >= rt.inject_at:
            raise InjectedFaultError(f"injected planner fault at t = {now:.2f} s")
        prediction = with_traffic(traffic, rec, prediction_of(rec, plane_z, workspace))
        kind = NEW_CATCH
        if online.phase(now) == CARRY:  # a call in the carry may re-throw the ball
            kind = StartOffsets.kind(False, rethrow=True)
        elif online.is_replan(now, prediction) and online.current is not None:
            assert prediction is not None
            cur = online.current.problem
            kind = StartOffsets.kind(True, np.asarray(prediction.point), prediction.t,
                                     cur.catch, cur.t_catch)
        online.latency = offsets.value(kind)
        decision = online.update(now, prediction)
        calls += 1
        tried = decision.attempted
        d = decisions.staging
        encode_decision(d, decision, prediction, balls_seq=last, t_frame=float(rec["t_frame"]),
                        t_call=now, latency=online.latency)
        if tried is not None:
            if decision.plan is not None:
                offsets.add(kind, tried.stats.total_time)
            solves.add(tried.stats.total_time * 1e3)
        d["plan_seq"] = plan.seq
        traj = None if decision.plan is None else decision.plan.trajectory
        if traj is not None and online.too_late(node.clock.now(), rt.plan_late_max,
                                                rt.plan_jump_max, kp, kd, period):
            online.withdraw()  # the arm would jump onto it: keep the current plan
            d["decision"] = DECISIONS.index("late")
            traj = None
        if traj is not None:
            p = plan.staging
            encode_plan(p, traj)
            p["plan_id"] = plan.seq + 1
            p["ball"] = online.ball if decision.rethrow and online.ball is not None \
                else d["ball"]
            p["balls_seq"], p["t_frame"] = last, float(rec["t_frame"])
            p["solve_s"] = decision.plan.stats.total_time
            t_pub = node.clock.now()
            plan.publish(t_pub)
            plans.publish(t_pub, p)
            d["plan_seq"] = plan.seq
            plan_times.append(t_pub)
        if prediction is not None:
            m2p.add((now - float(rec["t_frame"])) * 1e3)
        decisions.publish(node.clock.now())
        st = online.stats
        recent = [t for t in plan_times if now - t < 5.0]
        node.set(calls=calls, cold=st.cold, warm=st.warm, failed=st.failed + st.withdrawn,
                 skipped=st.skipped_rate + st.skipped_lead + st.skipped_small,
                 solve_ms_p50=solves.percentile(50), solve_ms_p99=solves.percentile(99),
                 replan_hz=len(recent) / 5.0, mocap_to_plan_ms_p50=m2p.percentile(50))
        node.beat()

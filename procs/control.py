"""The control process: the 500 Hz loop of PD plus inverse dynamics on the robot backend.

Per tick (a fixed schedule, next tick += period, sleep then spin, overruns counted, never
bursting): read the measured joint state from the backend, take a new plan once its start
time has come (:class:`~juggle.planning.schedule.PlanSchedule`, the planner's own rule),
:meth:`juggle.control.Controller.step` (with its pre-send checks), send the command, publish
the robot state (with the funnel pose) and log the tick. A silent planner means hold the last
setpoint, then stop safely (:class:`~juggle.runtime.policies.PlannerSilence`); the
supervisor's stop order starts the safe stop (damp, hold, idle), and so does the supervisor's
death: the loop goes on until the arm is idle (the real WAM outlives its supervisor).
"""

from __future__ import annotations

import numpy as np

from juggle.control import Controller, ControllerSettings
from juggle.control.stop import Stage
from juggle.model.kinematics import Kinematics
from juggle.model.robot import load_robot
from juggle.planning.schedule import PlanSchedule
from juggle.runtime.clock import LoopClock
from juggle.runtime.codec import decode_plan, encode_control
from juggle.runtime.node import Node
from juggle.runtime.policies import PlannerSilence, Window
from juggle.runtime.records import FAULT, MODES, SHUTDOWN
from juggle.runtime.robot_link import CanRobotLink, SimRobotLink

STAGES = tuple(Stage)
FIRST_STATE_TIMEOUT = 2.0  # [s] of run time for the robot backend's first joint state
_ORPHAN_STOP = 5.0  # [s] the longest safe stop after the supervisor's death (damp 2, hold 0.5)
_NAN4 = np.full(4, np.nan)


def run(node: Node) -> None:
    cfg, rt = node.cfg, node.cfg.runtime
    robot = load_robot(cfg.robot.model or None)
    controller = Controller(robot, ControllerSettings.from_config(cfg))
    kin = Kinematics(robot)
    link = _link(node)
    plans = node.reader("plan")
    planner_status = node.reader("status.planning")
    robot_out = node.writer("robot")
    log = node.writer("control")
    silence = PlannerSilence(rt.planner_silence, rt.planner_timeout)
    errors, plan_lat = Window(int(60 * cfg.control.rate_hz)), Window(200)
    if not node.ready(rt.start_timeout, getattr(link, "keep_alive", None)):
        if isinstance(link, CanRobotLink):  # no run: the WAM's pucks and safety module idle
            link.send_idle(node.clock.now())
            link.close()
        return
    clock = LoopClock(node.clock, 1.0 / cfg.control.rate_hz, spin=cfg.control.spin)
    schedule: PlanSchedule = PlanSchedule()
    traj, plan_seq, bad_plans, ordered = None, 0, 0, False
    orphaned_until = None  # the supervisor died: the safe stop's deadline [s of run time]
    while node.running or _orphaned_stop(node, controller, orphaned_until):
        if orphaned_until is None and not node.parent_alive:
            orphaned_until = node.clock.now() + _ORPHAN_STOP
            if not controller.stopping:
                controller.safe_stop("supervisor died")
            ordered = True
        err = clock.wait()
        errors.add(err)
        state = link.read()
        now = node.clock.now()  # after the read: a state is never from this tick's future
        if state is None:  # the robot has not spoken yet: nothing to control
            link.send_idle(now)
            if now > FIRST_STATE_TIMEOUT:
                node.fault(f"no joint state from the robot within {FIRST_STATE_TIMEOUT:g} s")
            node.beat()
            continue
        t_state, q, qd = state
        rec = plans.read_new(plan_seq)
        if rec is not None:
            plan_seq = int(rec["seq"])
            plan_lat.add((now - float(rec["t"])) * 1e6)
            try:
                schedule.add(decode_plan(rec))  # it takes over at its start time
            except ValueError:
                bad_plans += 1  # a malformed plan is dropped; the current one stays
        schedule.prune(now)
        traj = schedule.at(now)
        if node.stop_requested and not ordered:
            ordered = True
            controller.safe_stop(f"supervisor: {node.stop_reason() or 'stop'}")
        verdict = silence.update(planner_status.seq, now)
        if verdict == PlannerSilence.STOP and not controller.stopping:
            controller.safe_stop(f"planner silent for {silence.silent_for(now):.2f} s")
        cmd = controller.step(now, q, qd, t_state, traj if verdict == PlannerSilence.RUN
                              else None)
        if controller.stopping and not ordered and node.state != FAULT:
            node.fault(f"safe stop: {controller.stats.last_stop}"[:150])
        link.send(cmd)
        mode = MODES.index(cmd.mode.value)
        r = robot_out.staging
        r["t_state"], r["q"], r["qd"], r["mode"] = t_state, q, qd, mode
        if np.isfinite(q).all():
            pose = kin.pose(q)
            r["funnel"], r["axis"] = pose.position, pose.axis
        robot_out.publish(now)
        encode_control(log.staging, t_tick=cmd.t, period_err=err, t_state=t_state, q=q, qd=qd,
                       tau=cmd.tau, mode=mode, stage=controller.stage.value, plan_seq=plan_seq)
        log.publish(node.clock.now())  # t - t_tick: the tick's work
        if clock.ticks % 50 == 0:
            st = controller.stats
            node.set(ticks=clock.ticks, overruns=clock.overruns,
                     period_err_us_p99=errors.percentile(99) * 1e6,
                     period_err_us_max=errors.max() * 1e6, mode=mode,
                     stage=STAGES.index(controller.stage), rejected=st.rejected + bad_plans,
                     clipped=st.clipped, safe_stops=st.safe_stops,
                     plan_latency_us_p50=plan_lat.percentile(50),
                     plan_latency_us_p99=plan_lat.percentile(99),
                     planner_silent=silence.silent_for(now),
                     can_errors=getattr(link, "errors", 0),
                     can_missed_before_run=getattr(link, "missed_before_run", 0),
                     motor_clipped=link.driver.stats.torque_clipped
                     if isinstance(link, CanRobotLink) else 0,
                     can_unsolicited=link.driver.stats.stray
                     if isinstance(link, CanRobotLink) else 0,
                     can_malformed=link.driver.stats.malformed
                     if isinstance(link, CanRobotLink) else 0)
        node.beat()
    link.send_idle(node.clock.now())
    if isinstance(link, CanRobotLink):
        link.close()


def _orphaned_stop(node: Node, controller: Controller, until: float | None) -> bool:
    """After the supervisor's death: go on until the safe stop has idled the arm (the robot
    outlives its supervisor: the WAM on its bus), at most ``_ORPHAN_STOP`` [s]."""
    if node.parent_alive or node.command() >= SHUTDOWN:
        return False  # a running supervisor, or its ordered shutdown
    if until is None:
        return True  # the loop body starts the safe stop
    return controller.stage != Stage.IDLE and node.clock.now() < until


def _link(node: Node) -> SimRobotLink | CanRobotLink:
    """The robot backend ``runtime.robot`` names. Over CAN, a safety stop of the WAM is a
    fault of this process; a missed cycle is only counted and shown in its message (the
    controller's stale-state check stops the arm if the bus stays quiet)."""
    if node.cfg.runtime.robot != "can":
        return SimRobotLink(node)

    def report(message: str, fatal: bool) -> None:
        if fatal:
            node.fault(message)
        elif node.state != FAULT:
            node.message = message

    return CanRobotLink(node.cfg.can, lambda: node.clock.now(), report)

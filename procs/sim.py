"""The sim process: MuJoCo in real time as the robot, the balls and the scripted partner.

The world (:class:`juggle.sim.world.World`, the same one the lockstep session steps) advances
in physics steps of ``sim.timestep`` until its time reaches the run clock, then sleeps: the
simulated time is the run time (after a stall it catches up, as the real world would not wait).
Each step applies the newest command from the control process, unless that is older than
``runtime.robot_watchdog``: then the simulated WAM idles the arm (zero torque), as the real
WAM's safety module does when its controller goes quiet. It publishes the joint state
(``joints``, the encoders), the visible balls (``truth``, for the simulated cameras) and the
ground truth of every decided throw (``throws``).

With ``runtime.robot: can`` (software in the loop) the arm is driven by a
:class:`~juggle.hardware.wam.WamEmulator` on node ``can.emulator_node`` of the CAN bus
instead of the ``command`` slot: its pucks' torques go to the world's actuators
(:class:`~juggle.sim.wam_arm.WorldArm`), its frames are served after every physics step and
every loop iteration (non-blocking), and its safety module's clock is the run clock (the
host's requests come in real time; after a stall of this process the world's time races to
catch up). Before the run a thread serves the driver's setup and presses the operator's
Shift-activate once the driver has connected. The emulator's heartbeat fault (no position
requests for ``can.heartbeat_timeout``) idles the arm: that is the robot's watchdog then,
reported as ``idle_watchdog`` (as is any other fault of its safety module: after a kill -9 of
the control process a velocity fault of the arm moving under its last torques came first in
one run of the suite).
"""

from __future__ import annotations

import threading
import time

import numpy as np

from juggle.model.robot import load_robot
from juggle.runtime.codec import encode_throw
from juggle.runtime.node import Node
from juggle.runtime.records import FAULT, MAX_VISIBLE, MODES
from juggle.sim.partner import protocol
from juggle.sim.truth import ThrowRecord
from juggle.sim.world import World

IDLE = MODES.index("idle")
SLEEP = 0.0005  # [s] between catch-ups with the run clock
MATCH_TIME = 0.25  # [s] a plan's catch time this close to a throw's target time plans it


def run(node: Node) -> None:
    cfg, rt = node.cfg, node.cfg.runtime
    robot = load_robot(cfg.robot.model or None)
    rng = np.random.default_rng(cfg.sim.seed)
    rng_partner = np.random.default_rng(rng.integers(0, 2**63))
    proto = protocol(cfg)  # --condition: the trial protocol's attempts, then the run stops
    world = World(cfg, robot, cfg.balls.count if proto is None else proto[0],
                  cfg.sim.collisions, rng_partner, throws=10**9,
                  attempts=None if proto is None else proto[1])
    commands = node.reader("command")
    plans = node.reader("plan")
    joints, truth, throws = node.writer("joints"), node.writer("truth"), node.writer("throws")
    decided = {"n": 0, "ok": 0}

    def on_decided(rec: ThrowRecord) -> None:
        encode_throw(throws.staging, rec)
        throws.publish(node.clock.now())
        decided["n"] += 1
        decided["ok"] += rec.success

    world.on_decided = on_decided
    q, qd = world.joint_state()
    j = joints.staging
    j["t_state"], j["q"], j["qd"], j["tau"] = 0.0, q, qd, 0.0  # the encoders before the start
    joints.publish(0.0)
    emu = _emulator(node, world) if rt.robot == "can" else None
    cameras = None
    if rt.mocap_source == "natnet":
        from juggle.sim.natnet_cameras import NatNetCameras

        cameras = NatNetCameras(node.cfg, np.random.default_rng([node.cfg.sim.seed, 0x6E6E]),
                                node.clock.now)
    if emu is None:
        started = node.ready(rt.start_timeout)
    else:
        done = threading.Event()
        setup = threading.Thread(target=_serve_setup, args=(emu, done), daemon=True)
        setup.start()
        try:
            started = node.ready(rt.start_timeout)
        finally:
            done.set()
            setup.join(2.0)
    try:
        if started:
            if cameras is not None:
                cameras.emitter.clock = node.clock.now  # the run clock, now that it runs
            _loop(node, world, commands, plans, joints, truth, decided, emu, cameras)
    finally:
        if emu is not None:
            emu.bus.shutdown()
        if cameras is not None:
            cameras.close()


def _emulator(node: Node, world: World):
    """The WAM emulator on the sim's node of the CAN bus, driving the world's arm."""
    from juggle.hardware.wam import EmulatorConfig, WamEmulator, open_bus
    from juggle.sim.wam_arm import WorldArm

    c = node.cfg.can
    bus = open_bus(c.bus_settings(c.emulator_node))
    now = lambda: node.clock.now()  # noqa: E731 (node.clock becomes the run clock at start)
    return WamEmulator(bus, WorldArm(world, now), EmulatorConfig(
        zeroed=True, heartbeat_timeout=c.heartbeat_timeout), clock=now)


def _connected(emu) -> bool:
    """The driver has connected: every puck awake and IFAULT set (connect()'s last step)."""
    return all(p.ready for p in emu.pucks) and emu.safety.ifault > 0


def _serve_setup(emu, done: threading.Event) -> None:
    """Before the run: serve the driver's setup; Shift-activate once it has connected. The
    safety module's checks run meanwhile (the arm does not move: the world is not stepped
    yet), so its heartbeat holds the driver to the lab's startup: positions requested from
    the activation on."""
    pressed = False
    while not done.is_set():
        emu.serve(0.002)
        emu.advance(0.0)
        if not pressed and _connected(emu):
            pressed = emu.shift_activate()


def _serve(emu) -> None:
    """Handle the pending frames and send their replies, unless the world lags the run clock
    by more than the arm's extrapolation (a stall of this process): then the positions would
    be from the past, and the next ones from the present, a false speed; the replies are
    dropped (the driver times out and holds its last state), while the torques and the
    heartbeat (the requests the host sent in time) still count."""
    while emu.serve(0.0, reply=emu.arm.lag() <= emu.arm.max_lead):
        pass


def _loop(node: Node, world: World, commands, plans, joints, truth, decided, emu,
          cameras) -> None:
    rt = node.cfg.runtime
    zero = np.zeros(4)
    idle_since = 0.0
    steps = plan_seq = 0
    dt = node.cfg.sim.timestep
    while node.running:
        now = node.clock.now()
        while world.time + dt <= now:
            t = world.time
            if emu is None:
                cmd = commands.read()
                if cmd is None or t - float(cmd["t"]) > rt.robot_watchdog:
                    tau = zero
                    if cmd is not None and not idle_since:
                        idle_since = t  # the controller went quiet: idle the arm
                else:
                    tau = zero if int(cmd["mode"]) == IDLE else cmd["tau"]
                world.set_torque(tau)
            world.before_physics(t)
            world.physics_step()
            steps += 1
            if emu is not None:
                _serve(emu)  # the frames that came, then the safety module's checks
                emu.advance(dt)
                if (failed := emu.failure()) is not None and node.state != FAULT:
                    node.fault(failed[:150])  # the arm is idle; the supervisor stops the run
                if not idle_since and emu.safety.faults_seen:
                    # the safety module idled the arm: the heartbeat fault (no position
                    # requests), or a velocity or torque fault that came first (an arm left
                    # moving under its last torques when the host died)
                    idle_since = world.time
            q, qd = world.joint_state()
            j = joints.staging
            j["t_state"], j["q"], j["qd"] = world.time, q, qd
            j["tau"] = world.applied_torque()
            joints.publish(node.clock.now())
            pos = world.visible_positions()[:MAX_VISIBLE]
            tr = truth.staging
            tr["t_sim"], tr["n"] = world.time, len(pos)
            tr["pos"][0][:len(pos)] = pos
            truth.publish(node.clock.now())
            if cameras is not None:
                cameras.step(world.time, world.visible_positions)
        if emu is not None:
            _serve(emu)
        if cameras is not None:
            cameras.flush(world.time)
        plan_seq = _mark_planned(world, plans, plan_seq)
        node.set(sim_time=world.time, lag_ms=(node.clock.now() - world.time) * 1e3,
                 steps=steps, throws=world.partner.throws, decided=decided["n"],
                 successes=decided["ok"], idle_watchdog=idle_since,
                 ball_speed=0.0, attempt=world.attempt,
                 protocol_done=float(world.attempts_target is not None and world.finished()))
        node.beat()
        time.sleep(SLEEP)


def _mark_planned(world: World, plans, seq: int) -> int:  # plans: the plan slot's reader
    """Ground truth's ``planned`` flag: a new plan whose catch time is within
    :data:`MATCH_TIME` of an open throw's target time plans that throw."""
    rec = plans.read_new(seq)
    if rec is None:
        return seq
    t_catch = float(rec["t_catch"])
    open_ = [r for r in world.active.values() if r.outcome is None and r.t < t_catch]
    if open_:
        best = min(open_, key=lambda r: abs(r.t_target - t_catch))
        if abs(best.t_target - t_catch) < MATCH_TIME:
            best.planned = True
    return int(rec["seq"])

"""Four WAM motor pucks and a safety module on a python-can bus, driving an arm backend.

:class:`WamEmulator` answers the host's frames as the protocol says (:mod:`.protocol`,
``shared/reference/wam-can.md``): enumeration (GET STAT, also in reset), wake-up (SET STAT 2),
property GET/SET with replies from each puck's firmware table (:mod:`.properties`), position
replies to GET P, packed torques consumed per PIDX slot (:mod:`.emulated_pucks`), and the
safety module (:mod:`.emulated_safety`). It never talks unasked, but for
:meth:`~WamEmulator.send_error_frame`.

Time is the emulator's own: :meth:`~WamEmulator.advance` steps the arm and runs the velocity
and heartbeat checks. The safety module's heartbeat runs on that time too, unless a ``clock``
is given (the sim process's run clock: its world catches up with the run clock in bursts
after a stall, when simulated time races ahead of the requests the host sent in time).
Serve frames with :meth:`~WamEmulator.serve` (one frame) or a thread
(:meth:`~WamEmulator.start`), which can also advance the arm by the wall clock
(``realtime_step``); or the owner advances it (a test, the sim process in lockstep). Public
methods take the emulator's lock, so a thread may serve while another steps.

Torques reach the arm only while the safety module is active and the puck in torque mode:
``tau = j2mp^T @ (T / IPNM)``. Activation puts the awake pucks in torque mode, idle and E-stop
put them in idle, and the E-stop cuts their power (they power up again in reset).

Hostile input: a SET of a value a puck or the safety module cannot hold (:func:`~.emulated_pucks.
set_allowed`, :data:`SAFETY_SET_RANGES`) is ignored and counted per node
(:meth:`~WamEmulator.refused_sets`); a malformed frame is counted and dropped. Should anything
inside the emulator raise all the same (a bug, a broken arm backend), it fails safe: the pucks
drop to idle with zero torque, the safety module to idle, the arm gets zero torque, and
:attr:`~WamEmulator.error` holds the exception for its owner to report; it keeps serving, idle.
"""

from __future__ import annotations

import contextlib
import os
import threading
import time
from collections.abc import Callable

import can
import numpy as np

from juggle.hardware.wam import ids
from juggle.hardware.wam import protocol as pr
from juggle.hardware.wam.arm import ArmBackend, RigidArm
from juggle.hardware.wam.emulated_pucks import EmulatedPuck, EmulatorConfig
from juggle.hardware.wam.emulated_safety import SafetyLogic, watched_speed
from juggle.hardware.wam.errors import CanProtocolError
from juggle.hardware.wam.properties import MotorMode, Prop, PuckType, Stat, property_map
from juggle.hardware.wam.safety import VELOCITY_SCALE, PendantState, SafetyMode
from juggle.model import wam4

_SAFETY_FIXED = {Prop.ROLE: 2, Prop.SN: 1010, Prop.ID: ids.SAFETY_MODULE, Prop.STAT: Stat.READY}
# What the safety module holds (inclusive): the limits are non-negative counts (0: the check is
# off; libbarrett SafetyModule::setVelocityLimit / setTorqueLimit), IFAULT a count of faults
# to ignore, ZERO a flag.
SAFETY_SET_RANGES = {Prop.VL1: (0, 0xFFFF), Prop.VL2: (0, 0xFFFF), Prop.TL1: (0, 0xFFFF),
                     Prop.TL2: (0, 0xFFFF), Prop.IFAULT: (0, 0xFFFF), Prop.ZERO: (0, 1)}


class WamEmulator:
    """The emulated WAM (see the module docstring). ``bus``: any python-can bus."""

    def __init__(self, bus: can.BusABC, arm: ArmBackend | None = None,
                 config: EmulatorConfig | None = None,
                 clock: Callable[[], float] | None = None) -> None:
        self.bus = bus
        self.clock = clock
        self.arm: ArmBackend = arm if arm is not None else RigidArm()
        self.cfg = cfg = config or EmulatorConfig()
        self.t = 0.0  # emulated time [s]
        self.frames = self.malformed = 0  # frames from the host handled; of them, malformed
        self.error: BaseException | None = None  # the internal failure that idled the arm
        self.internal_errors = 0  # exceptions caught inside the emulator (each idled the arm)
        self.safety_refused = 0  # SETs to the safety module of a value it cannot hold
        self.safety_silent = False
        self._lock = threading.RLock()
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self.safety = SafetyLogic(
            self._on_mode, int(cfg.velocity_warning * VELOCITY_SCALE),
            int(cfg.velocity_fault * VELOCITY_SCALE), cfg.torque_warning, cfg.torque_fault,
            cfg.heartbeat_timeout, cfg.zeroed)
        self.safety_table = property_map(PuckType.SAFETY, cfg.safety_vers, ids.SAFETY_MODULE)
        self.safety_props = {Prop.TEMP: 30, Prop.GRPA: 0x1F, Prop.GRPB: 0x1F, Prop.GRPC: 0x1F}
        q, _ = self.arm.joint_state()
        self.pucks = [EmulatedPuck.power_up(cfg, i, q, cfg.awake, cfg.zeroed) for i in range(4)]
        self._apply()

    # --- state changes ------------------------------------------------------------------------
    def _on_mode(self, old: SafetyMode, new: SafetyMode) -> None:
        q, _ = self.arm.joint_state()
        for i, puck in enumerate(self.pucks):
            if new == SafetyMode.ESTOP:
                puck.powered = False
            elif old == SafetyMode.ESTOP:
                puck = self.pucks[i] = EmulatedPuck.power_up(self.cfg, i, q, False, False)
            puck.props[Prop.T] = 0
            puck.props[Prop.MODE] = MotorMode.TORQUE if new == SafetyMode.ACTIVE and \
                puck.ready else MotorMode.IDLE
        self._apply()

    def _torques(self) -> np.ndarray:
        active = self.safety.mode == SafetyMode.ACTIVE
        tau_m = np.array([p.motor_torque() if active else 0.0 for p in self.pucks])
        return wam4.J2MP.T @ tau_m

    def _apply(self) -> None:
        self.arm.apply(self._torques())

    def _torque_changed(self) -> None:
        self.safety.check_torques([p.props[Prop.T] for p in self.pucks])
        self._apply()

    # --- frames -------------------------------------------------------------------------------
    def handle(self, msg: can.Message) -> list[can.Message]:
        """The replies to one received message (no bus I/O). Only the host's frames count.
        Never raises: an internal failure idles the arm (:meth:`fail_safe`)."""
        with self._lock:
            try:
                return self._handle(msg)
            except Exception as exc:  # fail safe, whatever it was
                self.fail_safe(exc)
                return []

    def fail_safe(self, exc: BaseException) -> None:
        """An internal failure: every puck idle with zero torque, the safety module idle, zero
        torque to the arm; ``exc`` kept in :attr:`error` (the first one) and counted."""
        with self._lock:
            self.internal_errors += 1
            if self.error is None:
                self.error = exc
            for puck in self.pucks:
                puck.props[Prop.T] = 0
                puck.props[Prop.MODE] = MotorMode.IDLE
            try:
                self.safety.internal_fault()
            finally:
                self.arm.apply(np.zeros(4))

    def _handle(self, msg: can.Message) -> list[can.Message]:
        if msg.is_error_frame or msg.is_remote_frame or msg.is_extended_id:
            return []
        frame = pr.Frame.from_message(msg)
        if frame.sender != ids.HOST:
            return []
        self.frames += 1
        try:
            req = pr.decode_request(frame)
        except CanProtocolError:
            self.malformed += 1
            return []
        if ids.is_group(req.to):
            targets = [p for p in self.pucks if p.in_group(req.to)]
        else:
            targets = [p for p in self.pucks if p.node == req.to]
        q = self._encoders(msg) if targets else np.zeros(4)
        out = [r for p in targets if (r := self._puck_request(p, req, q)) is not None]
        if req.to == ids.SAFETY_MODULE and (r := self._safety_request(req)) is not None:
            out.append(r)
        if isinstance(req, pr.PackedTorques) and targets:
            self._torque_changed()
        return [f.to_message() for f in out]

    def _encoders(self, msg: can.Message) -> np.ndarray:
        """The joint angles the encoders read when ``msg`` reached the pucks: when it was sent
        (a real bus delivers a frame within microseconds), for an arm backend that can look
        back (``joint_state_ago(age)``: the sim's world, served later than the send)."""
        ago = getattr(self.arm, "joint_state_ago", None)
        if ago is None or not msg.timestamp:
            return self.arm.joint_state()[0]
        return ago(max(0.0, time.time() - msg.timestamp))[0]

    def _puck_request(self, puck: EmulatedPuck, req, q: np.ndarray) -> pr.Frame | None:
        if isinstance(req, pr.PackedTorques):
            puck.take_torque(req)
        elif isinstance(req, pr.SetRequest):
            if puck.set(req, q):
                self._torque_changed()
        else:
            reply = puck.reply(req, q)
            if reply is not None and reply.to == ids.MOTOR_POSITION:
                self.safety.last_positions = self.now()  # the heartbeat: positions reported
            return reply
        return None

    def _safety_request(self, req) -> pr.Frame | None:
        name = self.safety_table.name(req.prop)
        if name is None or isinstance(req, pr.PackedTorques):
            return None
        s = self.safety
        if isinstance(req, pr.SetRequest):
            if name == Prop.MODE:
                s.host_set_mode(req.value)
            elif name in SAFETY_SET_RANGES and not (
                    SAFETY_SET_RANGES[name][0] <= req.value <= SAFETY_SET_RANGES[name][1]):
                self.safety_refused += 1
            elif name == Prop.ZERO:
                s.zeroed = req.value == 1
            elif name in (Prop.VL1, Prop.VL2, Prop.TL1, Prop.TL2):
                setattr(s, name.value.lower(), req.value)
            elif name == Prop.IFAULT:
                s.ifault = req.value
            elif name in self.safety_props:
                self.safety_props[name] = req.value
            return None
        if self.safety_silent:
            return None
        live = {Prop.VERS: self.cfg.safety_vers, Prop.MODE: s.mode, Prop.ZERO: int(s.zeroed),
                Prop.PEN: s.pen(), Prop.VL1: s.vl1, Prop.VL2: s.vl2, Prop.TL1: s.tl1,
                Prop.TL2: s.tl2, Prop.IFAULT: s.ifault, **_SAFETY_FIXED}
        value = live.get(name, self.safety_props.get(name, 0))
        return pr.encode_property_reply(ids.SAFETY_MODULE, req.prop, int(value))

    # --- time and service ---------------------------------------------------------------------
    def advance(self, dt: float) -> None:
        """Step the arm by ``dt`` [s], then run the velocity and heartbeat checks (an internal
        failure idles the arm, :meth:`fail_safe`)."""
        with self._lock:
            try:
                self.arm.step(dt)
                self.t += dt
                q, qd = self.arm.joint_state()
                self.safety.check_speed(watched_speed(q, qd))
                self.safety.check_heartbeat(self.now())
            except Exception as exc:  # fail safe, whatever it was
                self.fail_safe(exc)

    def now(self) -> float:
        """The safety module's time [s]: the ``clock``, or the emulated time."""
        return self.t if self.clock is None else self.clock()

    def serve(self, timeout: float, reply: bool = True) -> bool:
        """Receive one frame (waiting up to ``timeout`` [s]) and send its replies (or, with
        ``reply`` False, handle it and drop them: positions the owner knows to be stale)."""
        msg = self.bus.recv(timeout)
        if msg is None:
            return False
        for out in self.handle(msg):
            if reply:
                self.bus.send(out)
        return True

    def start(self, realtime_step: float | None = None,
              priority: int | None = None) -> WamEmulator:
        """Serve frames in a daemon thread; with ``realtime_step`` [s] also advance the arm by
        the wall clock in steps of that size (after a stall at most 5 steps at once). With
        ``priority`` the thread runs under SCHED_FIFO at it where permitted (else as it is):
        an emulator that plays the WAM beside a live run takes the sim process's tier."""
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, args=(realtime_step, priority),
                                        name="wam-emulator", daemon=True)
        self._thread.start()
        return self

    def _run(self, step: float | None, priority: int | None = None) -> None:
        if priority:
            with contextlib.suppress(OSError, AttributeError):  # this thread only
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        last = time.monotonic()
        try:
            while not self._stop.is_set():
                self.serve(0.002 if step is None else min(0.002, step))
                if step is not None and (n := int((time.monotonic() - last) / step)):
                    self.advance(min(n, 5) * step)
                    last += n * step
        except Exception as exc:  # a closed bus: the thread ends, the arm idle
            self.fail_safe(exc)

    def stop(self) -> None:
        """Stop the service thread (the bus stays open: its owner shuts it down)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None

    def __enter__(self) -> WamEmulator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # --- the operator's pendant, the tests' hooks, inspection ---------------------------------
    def press_estop(self) -> None:
        with self._lock:
            self.safety.press_estop()

    def reset_estop(self) -> None:
        with self._lock:
            self.safety.reset_estop()

    def shift_idle(self) -> None:
        with self._lock:
            self.safety.shift_idle()

    def shift_activate(self) -> bool:
        """The operator's Shift-activate; False if the safety module refused."""
        with self._lock:
            return self.safety.shift_activate(self.now())

    def set_joint_state(self, q, qd=None) -> None:
        """Put the arm at ``q`` (4,) [rad] (the backend needs a ``set_state``)."""
        with self._lock:
            self.arm.set_state(np.asarray(q, dtype=float), qd)  # type: ignore[attr-defined]

    def silence(self, node: int, silent: bool = True) -> None:
        """Puck ``node`` (or the safety module) stops answering, or answers again."""
        with self._lock:
            if node == ids.SAFETY_MODULE:
                self.safety_silent = silent
            else:
                self.pucks[ids.WAM_PUCKS.index(node)].silent = silent

    def send_error_frame(self) -> None:
        """Put an error frame on the bus (as an interface reports a bus error)."""
        self.bus.send(can.Message(is_error_frame=True, arbitration_id=0x4, data=bytes(8)))

    def applied_torque(self) -> np.ndarray:
        """The joint torques (4,) [N m] the pucks apply to the arm now."""
        with self._lock:
            return self._torques()

    def puck_torques(self) -> np.ndarray:
        """The torque counts (4,) each puck holds."""
        with self._lock:
            return np.array([p.props[Prop.T] for p in self.pucks])

    def failure(self) -> str | None:
        """What idled the arm from inside (:meth:`fail_safe`), as the sim process reports it;
        None while the emulator works."""
        with self._lock:
            if self.error is None:
                return None
            e = self.error
            return (f"WAM emulator failed, arm idled ({self.internal_errors}x): "
                    f"{type(e).__name__}: {e}")

    def refused_sets(self) -> dict[int, int]:
        """SETs ignored for a value the node cannot hold, by node (pucks 1-4, the safety
        module)."""
        with self._lock:
            out = {p.node: p.refused for p in self.pucks}
            out[ids.SAFETY_MODULE] = self.safety_refused
            return out

    def puck_modes(self) -> tuple[int, ...]:
        with self._lock:
            return tuple(p.props[Prop.MODE] for p in self.pucks)

    @property
    def mode(self) -> SafetyMode:
        return self.safety.mode

    def pendant(self) -> PendantState:
        with self._lock:
            return self.safety.pendant()


__all__ = ["SAFETY_SET_RANGES", "EmulatorConfig", "WamEmulator"]

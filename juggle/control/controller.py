"""The joint controller (paper IV): PD with inverse-dynamics feedforward, checked every tick.

:meth:`Controller.step` is called once per control period (500 Hz) with the measured joint
state and the trajectory to follow (or None), the same in the lockstep simulation and the live
control process. It returns a :class:`Command` whose torque has passed every check: finite and
within ±tau_max (clipped, counted). No input makes it raise.

Normal operation (stage ``run``):

- with a trajectory, **track** the setpoint sampled at the tick time:
  ``tau = ID(q_d, qd_d, qdd_d) + F(qd_d) + Kp (q_d - q) + Kd (qd_d - qd)``, where the optional
  ``F(qd_d) = f tanh(qd_d / friction_speed)`` compensates the joints' Coulomb friction f (the
  model's ``frictionloss``; at Kp = 150 the 1.6 N m of J1 alone would leave 11 mrad), and
  during the trajectory's carry (``t_catch <= t < t_release``) the optional payload term
  ``J^T m (xdd_d - g)`` that accelerates the seated ball (m: ``payload_mass``, at the funnel
  origin);
- without one, **hold** a pose with the same law at ``(q_h, 0, 0)`` (PD plus gravity): the last
  good setpoint's position, or the measured pose at the first tick (clipped into the joint
  limits).

Reactions to bad input:

- a **setpoint** that fails its checks (non-finite, outside the position or speed limits, or a
  trajectory that cannot be sampled) is rejected and counted; the tick repeats the last good
  setpoint in full (position, speed and acceleration: the smoothest bridge at speed), or holds
  if there is none. Up to ``max_rejected`` rejections in a row are bridged so; the next one
  starts a safe stop.
- a **measured state** that is malformed, non-finite, stale, from the future or over speed
  (``velocity_margin * qd_max``) starts a safe stop at once. A usable state measured before
  the tick (up to ``stale_after``) is carried to the tick time along its speed
  (``q + qd * age``) for the tracking and hold laws.
- a **non-finite torque** from the law sends zero torque this tick and starts a safe stop (or,
  in the stop itself, goes straight to idle); so does an exception inside the controller.

The safe stop (:mod:`juggle.control.stop`): **damp** (``g(q) - D qd``) until the arm is still
or the timeout, **hold** the pose where it stopped (PD plus gravity) for ``hold_time``, then
**idle** (zero torque) until :meth:`Controller.reset`. During the stop a finite but stale state
is still used for the torque (gravity at the last known pose beats none) but never counts as
still. A non-finite or malformed measured state leaves no safe torque to compute but zero:
every such tick is sent as ``idle`` with zero torque, whatever the stage, and the stage's clock
runs on.
"""

from __future__ import annotations

import math

import numpy as np

from juggle.control.checks import (
    Bounds,
    Check,
    Fault,
    check_setpoint,
    check_state,
    check_torque,
    clip_torque,
)
from juggle.control.command import Command, ControllerStats, Mode
from juggle.control.settings import N_JOINTS, ControllerSettings
from juggle.control.stop import Stage, StopSequence
from juggle.model.dynamics import Dynamics
from juggle.model.kinematics import Kinematics
from juggle.model.robot import RobotModel
from juggle.planning.trajectory import JointTrajectory
from juggle.tracking.ballistics import GRAVITY

TRACKING = "tracking"
HOLDING = "holding: no trajectory"
_UNUSABLE = (Fault.STATE_MALFORMED, Fault.STATE_NONFINITE)
_STALE = (Fault.STATE_STALE, Fault.STATE_FUTURE)


class Controller:
    """PD plus inverse-dynamics feedforward with pre-send checks and a safe stop.

    One instance per control loop (it owns a Pinocchio ``Data``). Attributes: ``settings``,
    ``bounds`` (what every tick is checked against), ``stats`` (counters).
    """

    def __init__(self, robot: RobotModel, settings: ControllerSettings) -> None:
        s = settings
        self.settings = s
        self.bounds = Bounds.from_limits(s.limits, s.velocity_margin, s.stale_after)
        self.stats = ControllerStats()
        self._dyn = Dynamics(robot)
        self._stop = StopSequence(s.still_speed, s.still_time, s.stop_timeout, s.hold_time)
        self._kp, self._kd, self._damping = s.kp, s.kd, s.stop_damping
        self._q_min, self._q_max = s.limits.q_min, s.limits.q_max
        self._zero = np.zeros(N_JOINTS)
        self._zero.setflags(write=False)
        self._good = np.zeros((3, N_JOINTS))  # last good setpoint: q, qd, qdd
        self._have_good = False
        self._hold_q: np.ndarray | None = None  # None: take it at the next tick that holds
        self._hold_g = self._zero  # g(q_h) [N m]
        self._rejected_run = 0
        self._friction = robot.friction if s.friction_speed is not None else None
        self._friction_speed = s.friction_speed or 1.0
        self._payload = s.payload_mass
        self._kin = Kinematics(robot) if s.payload_mass > 0.0 else None

    @property
    def stage(self) -> Stage:
        """``run``, or the safe-stop stage (``damp``, ``hold``, ``idle``)."""
        return self._stop.stage

    @property
    def stopping(self) -> bool:
        """True from a safe stop's start until :meth:`reset`."""
        return self._stop.stopping

    def safe_stop(self, reason: str) -> bool:
        """Begin the safe stop (damp, hold, idle); True if it began, False if one is under way.
        The stage clocks start at the next tick."""
        return self._begin_stop(reason, reason)

    def reset(self) -> None:
        """Leave the safe stop (or any state) for normal operation: the next tick holds the
        measured pose, or tracks the trajectory it is given. The counters are kept."""
        self._stop.reset()
        self._have_good = False
        self._hold_q = None
        self._rejected_run = 0

    def step(self, t: float, q: np.ndarray, qd: np.ndarray, state_time: float,
             trajectory: JointTrajectory | None = None) -> Command:
        """One control tick at time ``t`` [s] with the measured ``q`` [rad], ``qd`` [rad/s]
        (4,) stamped ``state_time`` [s]; ``trajectory`` is sampled at ``t`` (None: hold).

        Never raises. The torque is finite and within ±tau_max. A measured state that is not
        finite (or not a state at all) leaves zero torque (``idle``) as the only safe output:
        no law can be computed without the state."""
        st = self.stats
        st.ticks += 1
        try:
            cmd = self._tick(t, q, qd, state_time, trajectory)
        except Exception as exc:  # the loop goes on: an error is a safe stop, zero torque now
            st.errors += 1
            text = f"internal error: {type(exc).__name__}: {exc}"
            if not self._begin_stop("internal_error", text):
                self._stop.abort(text)
            cmd = self._zero_command(t, text)
        st.modes[cmd.mode] += 1
        return cmd

    # -- one tick ----------------------------------------------------------------------------

    def _tick(self, t: float, q: np.ndarray, qd: np.ndarray, state_time: float,
              trajectory: JointTrajectory | None) -> Command:
        state = check_state(t, q, qd, state_time, self.bounds)
        if state.fault is not None:
            self._count_state(state.fault)
            self._begin_stop(state.fault.value, str(state))
        if self._stop.stage is not Stage.RUN:
            return self._stop_tick(t, q, qd, state)
        t = float(t)
        q, qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
        age = t - float(state_time)
        if age > 0.0:
            # the state was measured ``age`` before the tick (at most stale_after): carried to
            # the tick time, so that the PD does not read the setpoint's progress since then
            # as an error (10 rad/s over a 40 ms stall of the simulated WAM is 0.4 rad)
            q = q + qd * age
        if trajectory is None:
            return self._hold(t, q, qd, Mode.HOLD, HOLDING)
        try:
            q_d, qd_d, qdd_d = trajectory.sample(t)
            check = check_setpoint(q_d, qd_d, qdd_d, self.bounds)
        except Exception as exc:  # a trajectory that cannot be sampled is a bad setpoint
            check = Check(Fault.SETPOINT_MALFORMED, f"sampling failed: {type(exc).__name__}: "
                                                     f"{exc}")
        if check.fault is None:
            self._rejected_run = 0
            good = self._good
            good[0], good[1], good[2] = q_d, qd_d, qdd_d
            self._have_good = True
            self._hold_q = None  # a later hold starts from this setpoint
            carrying = self._kin is not None and _carrying(trajectory, t)
            return self._track(t, q, qd, good[0], good[1], good[2], Mode.TRACK, TRACKING,
                               carrying)
        st = self.stats
        st.rejected += 1
        st.rejected_by[check.fault.value] += 1
        self._rejected_run += 1
        if self._rejected_run > self.settings.max_rejected:
            self._begin_stop(check.fault.value,
                             f"{self._rejected_run} setpoints rejected in a row, last {check}")
            return self._stop_tick(t, q, qd, state)
        if self._have_good:
            good = self._good
            return self._track(t, q, qd, good[0], good[1], good[2], Mode.TRACK,
                               f"setpoint rejected ({check}): repeating the last good one")
        return self._hold(t, q, qd, Mode.HOLD, f"setpoint rejected ({check}): holding")

    def _stop_tick(self, t: float, q: np.ndarray, qd: np.ndarray, state: Check) -> Command:
        stop = self._stop
        if state.fault in _UNUSABLE:
            time = _as_time(t)
            if math.isfinite(time):
                stop.update(time, None)
            return self._zero_command(time, f"safe stop ({stop.reason}), {stop.stage.value}: "
                                            f"zero torque, no usable state ({state})")
        t = float(t)
        q, qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
        fresh = state.fault is None or state.fault is Fault.OVERSPEED
        stage = stop.update(t, float(np.abs(qd).max()) if fresh else None)
        if stage is Stage.DAMP:
            tau = self._dyn.gravity(q)
            tau -= self._damping * qd
            return self._send(t, tau, Mode.DAMP, f"safe stop ({stop.reason}): damping")
        if stage is Stage.HOLD:
            return self._hold(t, q, qd, Mode.HOLD, f"safe stop ({stop.reason}): holding")
        return self._zero_command(t, f"safe stop ({stop.reason}): idle until reset")

    # -- control laws ------------------------------------------------------------------------

    def _track(self, t: float, q: np.ndarray, qd: np.ndarray, q_d: np.ndarray,
               qd_d: np.ndarray, qdd_d: np.ndarray, mode: Mode, reason: str,
               carrying: bool = False) -> Command:
        tau = self._dyn.inverse(q_d, qd_d, qdd_d)  # a fresh array: the command owns it
        if self._friction is not None:
            tau += self._friction * np.tanh(qd_d / self._friction_speed)
        if carrying and self._kin is not None:
            xdd = self._kin.state(q_d, qd_d, qdd_d).xdd
            jac = self._kin.fk_jacobian(q_d)[2]
            tau += jac[:3].T @ (self._payload * (xdd - GRAVITY))
        tau += self._kp * (q_d - q)
        tau += self._kd * (qd_d - qd)
        return self._send(t, tau, mode, reason)

    def _hold(self, t: float, q: np.ndarray, qd: np.ndarray, mode: Mode,
              reason: str) -> Command:
        if self._hold_q is None:
            pose = self._good[0] if self._have_good and not self.stopping else q
            self._hold_q = np.clip(pose, self._q_min, self._q_max)
            self._hold_g = self._dyn.gravity(self._hold_q)  # = ID(q_h, 0, 0)
        tau = self._kp * (self._hold_q - q)
        tau -= self._kd * qd
        tau += self._hold_g
        return self._send(t, tau, mode, reason)

    def _send(self, t: float, tau: np.ndarray, mode: Mode, reason: str) -> Command:
        st = self.stats
        check = check_torque(tau)
        if check.fault is not None:
            st.bad_torques += 1
            text = f"{check} in {mode.value}"
            if not self._begin_stop(check.fault.value, text):
                self._stop.abort(text)
            return self._zero_command(t, f"{text}: zero torque")
        over = clip_torque(tau, self.bounds)
        if over is not None:
            st.clipped += 1
            st.clipped_joints += over
        tau.setflags(write=False)
        return Command(t, tau, mode, reason)

    # -- helpers -----------------------------------------------------------------------------

    def _begin_stop(self, key: str, text: str) -> bool:
        if not self._stop.start(text):
            return False
        st = self.stats
        st.safe_stops += 1
        st.stop_reasons[key] += 1
        st.last_stop = text
        self._hold_q = None  # the stop holds where the arm stopped, not an old pose
        self._rejected_run = 0
        return True

    def _count_state(self, fault: Fault) -> None:
        st = self.stats
        if fault in _UNUSABLE:
            st.bad_states += 1
        elif fault in _STALE:
            st.stale_states += 1
        else:
            st.overspeed += 1

    def _zero_command(self, t: object, reason: str) -> Command:
        return Command(_as_time(t), self._zero, Mode.IDLE, reason)


def _as_time(t: object) -> float:
    """``t`` as a float, NaN if it is not a number."""
    try:
        return float(t)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return math.nan


def _carrying(trajectory: JointTrajectory, t: float) -> bool:
    """True between the trajectory's catch and release (a trajectory without them: False)."""
    try:
        return bool(trajectory.t_catch <= t < trajectory.t_release)
    except (AttributeError, TypeError):
        return False

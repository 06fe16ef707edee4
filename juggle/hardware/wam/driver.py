"""The WAM driver: setup, the 500 Hz cycle, safety, shutdown, over one python-can bus.

Life cycle (libbarrett ``ProductManager``, ``LowLevelWam``, ``SafetyModule``; the reference
``shared/reference/wam-can.md``)::

    drv = WamDriver(open_bus({"interface": "socketcan", "channel": "can0"}))
    drv.connect()          # enumerate, wake, property tables by VERS, CTS/IPNM/PIDX, pucks idle
    drv.zero(HOME_Q)       # only if not zeroed yet, with the arm at its home pose
    ...                    # cycle read_state() at 500 Hz (the heartbeat) until the operator
    drv.start()            # has Shift-activated; start refuses unless zeroed and active
    state = drv.read_state(); drv.send_torques(tau)    # or drv.cycle(control), every tick
    drv.shutdown()         # after the safe stop: zero torques, safety module and pucks idle

Positions are readable whenever connected; torques only while armed (after :meth:`start`).
Every ``safety_poll_every`` cycles the position request is accompanied by a GET MODE to the
safety module; when it reports anything but active while armed, the driver disarms and the
cycle raises :class:`SafetyStopError` (a heartbeat, torque or velocity fault, or the E-stop).

Failures in the cycle raise, never return stale data: :class:`ReplyTimeoutError` names the pucks
that did not send their position within ``position_timeout``; :class:`CanBusError` a failed
send or receive or an error frame. The driver stays usable: the caller decides (the control
process starts its safe stop, which needs positions and torques, and ends with
:meth:`shutdown`; if the bus is gone, the safety module's heartbeat fault idles the pucks).
Late replies of a failed cycle are dropped at the next one.
"""

from __future__ import annotations

import collections
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import can
import numpy as np

from juggle.hardware.wam import ids
from juggle.hardware.wam import protocol as pr
from juggle.hardware.wam.errors import (
    CanProtocolError,
    NotActiveError,
    NotArmedError,
    NotZeroedError,
    SafetyStopError,
    WamError,
)
from juggle.hardware.wam.link import PuckLink
from juggle.hardware.wam.properties import MotorMode, Prop
from juggle.hardware.wam.protocol import MAX_TORQUE_COUNTS
from juggle.hardware.wam.pucks import PuckInfo, PuckSetup
from juggle.hardware.wam.safety import (
    IGNORE_VELOCITY_FAULTS,
    SafetyMode,
    SafetyState,
    decode_pen,
    units_to_velocity,
    velocity_to_units,
)
from juggle.hardware.wam.transmission import Transmission

TORQUE_FAULT_MARGIN = 0.02  # commands saturate this fraction below the safety torque fault

@dataclass(frozen=True)
class DriverConfig:
    """Timeouts and periods [s] of the driver; defaults from libbarrett where it has them."""

    reply_timeout: float = 0.05  # a property reply (libbarrett waits 50 ms for a waking puck)
    position_timeout: float = 0.004  # the four position replies (the exchange takes ~0.5 ms)
    enumerate_window: float = 0.02  # how long enumeration listens for GET STAT replies
    wake_wait: float = 1.0  # libbarrett Puck::WAKE_UP_TIME
    wake_spacing: float = 0.01  # libbarrett Puck::TURN_OFF_TIME, between two pucks' SET STAT
    safety_poll_every: int = 50  # cycles between GET MODE polls of the safety module (10 Hz)
    error_frames_fatal: bool = True
    # [rad/s] first-order low-pass of the finite-difference joint velocity (libbarrett
    # config/wam4.conf joint_velocity_filter: low_pass, omega_p 180); 0: the raw difference
    velocity_cutoff: float = 180.0

    def __post_init__(self) -> None:
        times = (self.reply_timeout, self.position_timeout, self.enumerate_window)
        if min(times) <= 0 or min(self.wake_wait, self.wake_spacing) < 0:
            raise ValueError(f"driver timeouts are positive and waits >= 0: {self}")
        if self.safety_poll_every < 1:
            raise ValueError(f"safety_poll_every is >= 1 cycle, got {self.safety_poll_every}")
        if self.velocity_cutoff < 0:
            raise ValueError(f"velocity_cutoff is >= 0 rad/s, got {self.velocity_cutoff}")


@dataclass(frozen=True)
class WamState:
    """One cycle's measurement.

    Attributes:
        t: the driver clock when the position request went out [s]; q: joint angles (4,)
        [rad]; qd: joint velocities (4,) [rad/s], the finite difference to the previous
        cycle through the low-pass :attr:`DriverConfig.velocity_cutoff` (zero at the first);
        counts: the pucks' positions (4,) [counts].
    """

    t: float
    q: np.ndarray
    qd: np.ndarray
    counts: np.ndarray

    def __post_init__(self) -> None:
        for a in (self.q, self.qd, self.counts):
            a.setflags(write=False)


@dataclass
class DriverStats:
    """What the driver's cycles saw. ``unsolicited`` counts the frames nobody waited for by
    (kind, sending node): ``stray`` (well formed: late replies, broadcasts, other traffic) and
    ``malformed`` (not what their id says); neither ever stops the cycle."""

    cycles: int = 0  # successful position reads
    missed: int = 0  # reads that raised ReplyTimeoutError
    stray: int = 0  # frames nobody waited for (late replies, broadcasts, other traffic)
    malformed: int = 0  # of them, frames that did not parse (counted, dropped)
    safety_polls: int = 0  # GET MODE polls sent by the cycle
    torque_clipped: int = 0  # torque commands with a motor saturated at count_limit
    unsolicited: collections.Counter[tuple[str, int]] = field(
        default_factory=collections.Counter)


class WamDriver:
    """The 4-DoF WAM on one bus (see the module docstring). Not thread-safe: one thread (the
    control loop) owns it.

    Args:
        bus: an open python-can bus (:func:`~juggle.hardware.wam.link.open_bus`);
        config: timeouts; clock: the time source of :attr:`WamState.t` [s].
    """

    def __init__(self, bus: can.BusABC, config: DriverConfig | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.cfg = config or DriverConfig()
        self.clock = clock
        self.link = PuckLink(bus, self.cfg.error_frames_fatal)
        self.link.on_other = self._on_other
        self.setup = PuckSetup(self.link, self.cfg.reply_timeout)
        self.stats = DriverStats()
        self.transmission: Transmission | None = None
        self.armed = False
        # the most torque counts a motor is sent: the pucks' ±8191, and below the safety
        # module's torque fault once set_torque_limit has set one
        self.count_limit = MAX_TORQUE_COUNTS
        self.safety_mode_seen: SafetyMode | None = None  # the last MODE the cycle's poll read
        self._slots: tuple[int, ...] = (0, 1, 2, 3)  # packed-torque slot of pucks 1-4 (PIDX - 1)
        self._last: tuple[float, np.ndarray, np.ndarray] | None = None  # t, q, qd
        self._dropped: SafetyMode | None = None

    # --- setup -------------------------------------------------------------------------------
    def connect(self) -> dict[int, PuckInfo]:
        """Enumerate, wake, look up the property tables, read CTS/IPNM/PIDX, idle the pucks.

        Raises PuckNotFoundError, WakeError, FirmwareError, ReplyTimeoutError, CanBusError."""
        c = self.cfg
        self.armed = False
        found = self.setup.connect(c.enumerate_window, c.wake_wait, c.wake_spacing)
        self.setup.set(ids.WAM, ids.WAM_PUCKS[0], Prop.MODE, MotorMode.IDLE)
        cts, ipnm, pidx = (
            [self.get_property(n, p) for n in ids.WAM_PUCKS] for p in (Prop.CTS, Prop.IPNM,
                                                                         Prop.PIDX))
        if sorted(pidx) != [1, 2, 3, 4]:
            raise WamError(f"pucks 1-4 report PIDX {pidx}: a packed torque frame needs 1-4")
        self._slots = tuple(p - 1 for p in pidx)
        self.transmission = Transmission.for_wam4(cts, ipnm)
        self.ignore_velocity_faults()  # libbarrett LowLevelWam: motion while no program ran
        self._last = None
        return found

    def _tr(self) -> Transmission:
        if self.transmission is None:
            raise WamError("the driver is not connected: call connect() first")
        return self.transmission

    def get_property(self, node: int, prop: Prop | str, timeout: float | None = None) -> int:
        """GET ``prop`` of one node (:class:`ReplyTimeoutError` names the node, property, wait)."""
        return self.setup.get(node, Prop(prop), timeout)

    def set_property(self, node: int, prop: Prop | str, value: int, verify: bool = False) -> None:
        """SET ``prop`` of one node; ``verify`` reads it back and raises if it differs."""
        self.setup.set(node, node, Prop(prop), value)
        if verify and (got := self.get_property(node, prop)) != value:
            raise WamError(f"puck {node} kept {prop}={got} after SET {prop}={value}")

    # --- safety module ------------------------------------------------------------------------
    def safety_mode(self) -> SafetyMode:
        return SafetyMode(self.get_property(ids.SAFETY_MODULE, Prop.MODE))

    def safety_state(self) -> SafetyState:
        """Mode, ZERO, pendant and limits (seven property reads: not for the 500 Hz cycle)."""
        g = {p: self.get_property(ids.SAFETY_MODULE, p) for p in (
            Prop.MODE, Prop.ZERO, Prop.PEN, Prop.VL1, Prop.VL2, Prop.TL1, Prop.TL2)}
        return SafetyState(SafetyMode(g[Prop.MODE]), g[Prop.ZERO] == 1, decode_pen(g[Prop.PEN]),
                           units_to_velocity(g[Prop.VL1]), units_to_velocity(g[Prop.VL2]),
                           g[Prop.TL1], g[Prop.TL2])

    def set_velocity_limit(self, fault: float, warning: float | None = None) -> None:
        """VL2/VL1 [m/s] at the elbow and end point; warning defaults to 0.9 fault (libbarrett);
        0 switches the velocity fault off."""
        warning = 0.9 * fault if warning is None else warning
        self.set_property(ids.SAFETY_MODULE, Prop.VL2, velocity_to_units(fault), verify=True)
        self.set_property(ids.SAFETY_MODULE, Prop.VL1, velocity_to_units(warning), verify=True)

    def set_torque_limit(self, fault: int, warning: int | None = None) -> None:
        """TL2/TL1 [puck counts per motor]; warning defaults to 0.9 fault (libbarrett). From
        then on every motor's command saturates TORQUE_FAULT_MARGIN below the fault, so that
        a command the controller let through (its joint torque limits are per joint; a motor
        of the J2/J3 differential carries both, and 150 N m at J1 alone is 9600 counts) does
        not trip the safety module: the saturated commands are counted
        (``stats.torque_clipped``)."""
        warning = int(0.9 * fault) if warning is None else warning
        self.set_property(ids.SAFETY_MODULE, Prop.TL2, int(fault), verify=True)
        self.set_property(ids.SAFETY_MODULE, Prop.TL1, int(warning), verify=True)
        self.count_limit = min(MAX_TORQUE_COUNTS, int(fault * (1.0 - TORQUE_FAULT_MARGIN)))

    def ignore_velocity_faults(self, n: int = IGNORE_VELOCITY_FAULTS) -> None:
        """IFAULT: the safety module ignores the next ``n`` velocity faults."""
        self.set_property(ids.SAFETY_MODULE, Prop.IFAULT, n)

    def zero(self, q: np.ndarray) -> None:
        """Define the arm's present pose as ``q`` (4,) [rad] and set ZERO (libbarrett
        definePosition). The arm must really be at ``q``; refused while armed."""
        if self.armed:
            raise WamError("zeroing moves the position frame: not while armed")
        counts = self._tr().joint_to_counts(q)
        self.ignore_velocity_faults()  # the position jumps
        for node, c in zip(ids.WAM_PUCKS, counts, strict=True):
            self.set_property(node, Prop.P, int(c))
        self.set_property(ids.SAFETY_MODULE, Prop.ZERO, 1, verify=True)
        self._last = None

    def start(self) -> None:
        """Arm the torques. Refuses (NotZeroedError, NotActiveError, WamError) unless ZERO is set,
        the safety module is active and every puck is in torque mode."""
        self._tr()
        if self.get_property(ids.SAFETY_MODULE, Prop.ZERO) != 1:
            raise NotZeroedError("the WAM is not zeroed: put it at its home pose and call zero()")
        mode = self.safety_mode()
        if mode != SafetyMode.ACTIVE:
            raise NotActiveError(f"the safety module is in {mode.name} mode: the operator "
                                 "must Shift-activate before torques are allowed")
        modes = self.setup.get_many(ids.WAM, ids.WAM_PUCKS, Prop.MODE)
        wrong = {n: m for n, m in modes.items() if m != MotorMode.TORQUE}
        if wrong:
            raise WamError(f"pucks not in torque mode after activation: {wrong} "
                           "(Shift-idle, then Shift-activate)")
        self._dropped = None
        self.safety_mode_seen = mode
        self.armed = True

    # --- the cycle ----------------------------------------------------------------------------
    def _on_other(self, frame: pr.Frame) -> None:
        """Frames nobody waited for: the safety poll's MODE reply, late positions, broadcasts,
        and anything else on the bus; counted by kind and node, never raised (libbarrett, too,
        parses only the reply it waits for)."""
        mode_number = self.setup.number(ids.SAFETY_MODULE, Prop.MODE, default=-1)
        if frame.to == ids.PROPERTY_REPLY and frame.sender == ids.SAFETY_MODULE:
            try:
                reply = pr.decode_property_reply(frame)
            except CanProtocolError:
                self._unsolicited("malformed", frame)
                return
            if reply.prop == mode_number and reply.value in (0, 1, 2):
                self.safety_mode_seen = SafetyMode(reply.value)
                if self.armed and reply.value != SafetyMode.ACTIVE:
                    self._dropped = SafetyMode(reply.value)
                return
        self._unsolicited("stray", frame)

    def _unsolicited(self, kind: str, frame: pr.Frame) -> None:
        st = self.stats
        st.stray += 1
        st.malformed += kind == "malformed"
        st.unsolicited[(kind, frame.sender)] += 1

    def read_state(self) -> WamState:
        """Request the positions, collect the four replies, convert them to (q, qd)."""
        tr = self._tr()
        self.link.drain()
        t = self.clock()
        self.link.send(pr.position_request(self.setup.number(ids.WAM_PUCKS[0], Prop.P)))
        if self.armed and self.stats.cycles % self.cfg.safety_poll_every == 0:
            self.link.send(pr.encode_get(ids.SAFETY_MODULE,
                                         self.setup.number(ids.SAFETY_MODULE, Prop.MODE)))
            self.stats.safety_polls += 1
        try:
            got = self.link.collect(ids.MOTOR_POSITION, ids.WAM_PUCKS, lambda f: True,
                                    self.cfg.position_timeout, "the position request")
        except WamError:
            self.stats.missed += 1
            raise
        counts = np.array([pr.decode_position_reply(got[n]).counts for n in ids.WAM_PUCKS])
        q = tr.counts_to_joint(counts)
        qd = self._velocity(t, q)
        self.stats.cycles += 1
        if self.armed and self._dropped is not None:
            self.armed = False
            raise SafetyStopError(self._dropped)
        return WamState(t, q, qd, counts)

    def _velocity(self, t: float, q: np.ndarray) -> np.ndarray:
        """The filtered finite difference: ``qd += (1 - exp(-w dt)) (dq/dt - qd)``, the exact
        step of ``w / (s + w)`` for the measured ``dt`` (a missed cycle's longer gap too)."""
        last = self._last
        if last is None:
            qd = np.zeros(4)
        elif t <= last[0]:
            qd = last[2]
        else:
            dt = t - last[0]
            raw = (q - last[1]) / dt
            w = self.cfg.velocity_cutoff
            qd = raw if w <= 0 else last[2] + (1.0 - np.exp(-w * dt)) * (raw - last[2])
        self._last = (t, q, qd)
        return qd

    def send_torques(self, tau: np.ndarray) -> np.ndarray:
        """Send joint torques ``tau`` (4,) [N m] packed to the lower-WAM group; returns the
        joint torques the rounded, saturated counts stand for. NotArmedError unless started."""
        if not self.armed:
            raise NotArmedError("torques are refused until start() (zeroed and active)")
        tau = np.asarray(tau, dtype=float)
        if tau.shape != (4,) or not np.all(np.isfinite(tau)):
            raise WamError(f"joint torques must be 4 finite numbers, got {tau}")
        tr = self._tr()
        counts = tr.joint_torque_to_counts(tau, self.count_limit)
        if np.any(np.abs(tr.motor_counts(tau)) > self.count_limit + 0.5):
            self.stats.torque_clipped += 1
        slots = [0, 0, 0, 0]
        for i, slot in enumerate(self._slots):
            slots[slot] = int(counts[i])
        self.link.send(pr.encode_packed_torques(slots, self.setup.number(1, Prop.T)))
        return tr.counts_to_joint_torque(counts)

    def cycle(self, control: Callable[[WamState], np.ndarray]) -> tuple[WamState, np.ndarray]:
        """One tick: read the state, ``tau = control(state)``, send it; (state, sent tau)."""
        state = self.read_state()
        return state, self.send_torques(control(state))

    def shutdown(self) -> None:
        """Zero torques, then the safety module and the pucks to idle. Call it when the arm is
        still (after the safe stop): idle pucks let it fall. Every step is tried; the first
        error is raised at the end."""
        errors: list[WamError] = []
        steps = [lambda: self.send_torques(np.zeros(4)) if self.armed else None,
                 lambda: self.setup.set(ids.SAFETY_MODULE, ids.SAFETY_MODULE, Prop.MODE,
                                        SafetyMode.IDLE),
                 lambda: self.setup.set(ids.WAM, ids.WAM_PUCKS[0], Prop.MODE, MotorMode.IDLE)]
        for step in steps:
            try:
                step()
            except WamError as exc:
                errors.append(exc)
        self.armed = False
        if errors:
            raise errors[0]


__all__ = ["DriverConfig", "DriverStats", "WamDriver", "WamState"]

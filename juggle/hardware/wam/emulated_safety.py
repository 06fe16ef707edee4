"""The emulated safety module's logic: modes, limits, faults and the pendant.

What the firmware is known to do (libbarrett and ``shared/reference/wam-can.md``): modes
E-stop/idle/active; the host may only lower the mode, activation is the operator's; velocity
(VL1/VL2, m/s * 0x1000 at the elbow and the end point) and torque (TL1/TL2, per-motor puck
counts) warnings and faults; IFAULT ignores the next N velocity faults; a heartbeat fault when
the pucks stop reporting positions; the ZERO flag; the PEN field.

What is this emulator's own model, because the firmware is closed (all configurable in
:class:`~juggle.hardware.wam.emulator.EmulatorConfig`): the heartbeat timeout; faults only
while active; a fault sends the module to idle and stays latched in PEN until the operator's
Shift-idle; Shift-activate is refused from E-stop and while a fault is latched; the E-stop
clears ZERO (the pucks lose power, and with it their positions).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from juggle.hardware.wam.safety import (
    PARAMETERS,
    Button,
    Level,
    PendantState,
    SafetyMode,
    encode_pen,
)
from juggle.model import wam4

ModeHook = Callable[[SafetyMode, SafetyMode], None]


class SafetyLogic:
    """State of the emulated safety module. ``on_mode(old, new)`` runs on every mode change.

    Args:
        vl1, vl2: velocity warning/fault [m/s * 0x1000]; tl1, tl2: torque warning/fault
        [puck counts]; heartbeat_timeout [s]; zeroed: the initial ZERO flag.
    """

    def __init__(self, on_mode: ModeHook, vl1: int, vl2: int, tl1: int, tl2: int,
                 heartbeat_timeout: float, zeroed: bool) -> None:
        self.on_mode = on_mode
        self.mode = SafetyMode.IDLE
        self.zeroed = zeroed
        self.vl1, self.vl2, self.tl1, self.tl2 = vl1, vl2, tl1, tl2
        self.ifault = 0
        self.heartbeat_timeout = heartbeat_timeout
        self.last_positions = 0.0  # emulated time of the last position report [s]
        self.levels = {name: Level.SAFE for name in PARAMETERS}
        self.latched: set[str] = set()  # faults waiting for the operator's Shift-idle
        self.button = Button.NONE
        self.faults_seen: list[str] = []  # every fault, in order (for tests and logs)

    # --- mode -------------------------------------------------------------------------------
    def _set_mode(self, mode: SafetyMode) -> None:
        old, self.mode = self.mode, mode
        if old != mode:
            self.on_mode(old, mode)

    def host_set_mode(self, value: int) -> bool:
        """A host's SET MODE: accepted only if it lowers the mode. True if accepted."""
        if value not in (0, 1, 2) or value >= self.mode:
            return False
        self._set_mode(SafetyMode(value))
        return True

    def internal_fault(self) -> None:
        """The emulator failed inside: latched as an ``other`` fault (the pendant shows it),
        and to idle."""
        self.fault("other")

    def press_estop(self) -> None:
        """The E-stop button: cuts the pucks' power; ZERO is lost."""
        self.button = Button.ESTOP
        self.zeroed = False
        self._set_mode(SafetyMode.ESTOP)

    def reset_estop(self) -> None:
        """The E-stop released and reset: the module comes back idle."""
        self.button = Button.NONE
        if self.mode == SafetyMode.ESTOP:
            self._set_mode(SafetyMode.IDLE)

    def shift_idle(self) -> None:
        """Shift-idle: clears latched faults; from active, to idle."""
        self.latched.clear()
        for name in PARAMETERS:
            self.levels[name] = Level.SAFE
        if self.mode == SafetyMode.ACTIVE:
            self._set_mode(SafetyMode.IDLE)

    def shift_activate(self, now: float) -> bool:
        """Shift-activate: from idle without latched faults, to active. True if it did."""
        if self.mode != SafetyMode.IDLE or self.latched:
            return False
        self.last_positions = now  # the heartbeat clock starts at activation
        self._set_mode(SafetyMode.ACTIVE)
        return True

    # --- checks -----------------------------------------------------------------------------
    def fault(self, name: str) -> None:
        """Latch a fault of parameter ``name`` and drop to idle."""
        self.levels[name] = Level.FAULT
        self.latched.add(name)
        self.faults_seen.append(name)
        if self.mode == SafetyMode.ACTIVE:
            self._set_mode(SafetyMode.IDLE)

    def _grade(self, name: str, value: float, warning: float, fault: float) -> bool:
        """Set the level of ``name``; True if ``value`` is over the fault limit."""
        if name in self.latched:
            return False
        over_fault = fault > 0 and value > fault
        self.levels[name] = Level.WARNING if warning > 0 and value > warning else Level.SAFE
        return over_fault

    def check_torques(self, counts: list[int]) -> None:
        """The largest |motor torque| [counts] against TL1/TL2 (while active)."""
        if self.mode != SafetyMode.ACTIVE:
            return
        if self._grade("torque", max(abs(c) for c in counts), self.tl1, self.tl2):
            self.fault("torque")

    def check_speed(self, speed: float) -> None:
        """The larger of elbow and end-point speed [m/s] against VL1/VL2 (while active)."""
        if self.mode != SafetyMode.ACTIVE:
            return
        units = speed * 0x1000
        if self._grade("velocity", units, self.vl1, self.vl2):
            if self.ifault > 0:
                self.ifault -= 1
            else:
                self.fault("velocity")

    def check_heartbeat(self, now: float) -> None:
        """Fault if no positions were reported for longer than the timeout (while active)."""
        if self.mode == SafetyMode.ACTIVE and now - self.last_positions > self.heartbeat_timeout:
            self.fault("heartbeat")

    # --- PEN --------------------------------------------------------------------------------
    def pendant(self) -> PendantState:
        lv = tuple(self.levels[name] for name in PARAMETERS)
        display = {SafetyMode.ESTOP: 0x79, SafetyMode.IDLE: 0x3F, SafetyMode.ACTIVE: 0x77}
        return PendantState(
            button=self.button,
            idle_light=self.mode == SafetyMode.IDLE,
            activate_light=self.mode == SafetyMode.ACTIVE,
            display=display[self.mode],  # E, 0, A: this emulator's choice, not the firmware's
            levels=(lv[0], lv[1], lv[2], lv[3], lv[4]),
        )

    def pen(self) -> int:
        return encode_pen(self.pendant())


# The DH chain of juggle.model.dh in scalar arithmetic: the emulator checks the speed every
# physics step (500-2000 Hz), where numpy's (4, 4) products cost 80 us a call and this 15 us.
_LINKS = tuple((math.cos(link.alpha), math.sin(link.alpha), link.a, link.d)
               for link in wam4.DH_TABLE)
_MOUNT_R = tuple(tuple(float(v) for v in row) for row in wam4.MOUNT_ROTATION)
_MOUNT_P = tuple(float(v) for v in wam4.SHOULDER_POSITION)


def watched_points(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Elbow (DH frame 3's origin, on the J4 axis) and end point (the tool plate, libbarrett
    wam4.conf toolplate d 0.36 m) [m], each (3,): the points whose speed VL1/VL2 limit.
    The same chain as :func:`juggle.model.dh.link_frames` (tested against it)."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = _MOUNT_R
    px, py, pz = _MOUNT_P
    elbow = (0.0, 0.0, 0.0)
    for i, ((ca, sa, a, d), theta) in enumerate(zip(_LINKS, q, strict=True)):
        ct, st = math.cos(theta), math.sin(theta)
        # frame <- frame @ [[ct, -st ca, st sa, a ct], [st, ct ca, -ct sa, a st], [0, sa, ca, d]]
        tx, ty = a * ct, a * st
        px, py, pz = (px + r00 * tx + r01 * ty + r02 * d, py + r10 * tx + r11 * ty + r12 * d,
                      pz + r20 * tx + r21 * ty + r22 * d)
        c1, c2 = ct * ca, st * ca
        s1, s2 = st * sa, ct * sa
        r00, r01, r02 = r00 * ct + r01 * st, -r00 * c2 + r01 * c1 + r02 * sa, \
            r00 * s1 - r01 * s2 + r02 * ca
        r10, r11, r12 = r10 * ct + r11 * st, -r10 * c2 + r11 * c1 + r12 * sa, \
            r10 * s1 - r11 * s2 + r12 * ca
        r20, r21, r22 = r20 * ct + r21 * st, -r20 * c2 + r21 * c1 + r22 * sa, \
            r20 * s1 - r21 * s2 + r22 * ca
        if i == 2:
            elbow = (px, py, pz)
    d = wam4.TOOLPLATE_D
    return np.array(elbow), np.array((px + r02 * d, py + r12 * d, pz + r22 * d))


def watched_speed(q: np.ndarray, qd: np.ndarray, h: float = 1e-5) -> float:
    """The larger of elbow and end-point speed [m/s], a forward difference over ``h`` [s]."""
    e0, p0 = watched_points(q)
    e1, p1 = watched_points(np.asarray(q, dtype=float) + h * np.asarray(qd, dtype=float))
    return float(max(math.dist(e1, e0), math.dist(p1, p0)) / h)


__all__ = ["SafetyLogic", "watched_points", "watched_speed"]

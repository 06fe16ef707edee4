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
from juggle.model import dh, wam4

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


def watched_points(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Elbow (DH frame 3's origin, on the J4 axis) and end point (the tool plate, libbarrett
    wam4.conf toolplate d 0.36 m) [m]: the points whose speed VL1/VL2 limit."""
    frames = dh.link_frames(q)
    return frames[3][:3, 3], (frames[4] @ np.array([0.0, 0.0, wam4.TOOLPLATE_D, 1.0]))[:3]


def watched_speed(q: np.ndarray, qd: np.ndarray, h: float = 1e-5) -> float:
    """The larger of elbow and end-point speed [m/s], a forward difference over ``h`` [s]."""
    e0, p0 = watched_points(q)
    e1, p1 = watched_points(q + h * qd)
    return float(max(np.linalg.norm(e1 - e0), np.linalg.norm(p1 - p0)) / h)


__all__ = ["SafetyLogic", "watched_points", "watched_speed"]

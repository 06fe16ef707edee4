"""The safety module's (puck 10) values: modes, the pendant bit field, limit units.

Sources: libbarrett ``safety_module.h`` / ``safety_module.cpp`` (as collected in
``shared/reference/wam-can.md``).

MODE: 0 E-stop, 1 idle, 2 active. The host may only lower it; activation is the operator's
(Shift-activate on the pendant), and when it activates the pucks go to torque mode.

PEN, a 32-bit field (libbarrett SafetyModule::getPendantState)::

    bits 0-14   five 3-bit fields: velocity, torque, voltage, heartbeat, other; in each
                exactly one bit is set: bit 0 safe, bit 1 warning, bit 2 fault
    bits 16-23  the seven-segment character on the display
    bit 24      idle light;  bit 25 activate light
    bits 26-27  pressed button: 11 none, 10 idle, 01 activate, 00 E-stop (bit 27, bit 26)

VL1/VL2 (velocity warning/fault at the elbow and the 4-DoF end point) are m/s * 0x1000,
0 meaning "never a velocity fault"; TL1/TL2 (torque warning/fault, per motor) are puck torque
counts; IFAULT ignores the next N velocity faults (libbarrett sets 5 at startup).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

from juggle.hardware.wam.errors import CanProtocolError

VELOCITY_SCALE = 0x1000  # VL1/VL2 units per m/s (libbarrett SafetyModule::setVelocityLimit)
IGNORE_VELOCITY_FAULTS = 5  # libbarrett VELOCITY_FAULT_HISTORY_BUFFER_SIZE (IFAULT at startup)


class SafetyMode(enum.IntEnum):
    """The safety module's MODE (libbarrett SafetyModule::SafetyMode)."""

    ESTOP = 0
    IDLE = 1
    ACTIVE = 2


class Button(enum.IntEnum):
    """The pendant button held down (libbarrett PendantState::Button)."""

    ESTOP = 0
    ACTIVATE = 1
    IDLE = 2
    NONE = 3


class Level(enum.IntEnum):
    """One safety parameter's state (libbarrett PendantState::Parameter)."""

    SAFE = 0
    WARNING = 1
    FAULT = 2


PARAMETERS = ("velocity", "torque", "voltage", "heartbeat", "other")  # PEN field order
# Seven-segment codes (libbarrett PendantState::decodeDisplayedCharacter).
DISPLAY = {0x3F: "0", 0x06: "1", 0x5B: "2", 0x4F: "3", 0x66: "4", 0x6D: "5", 0x7D: "6",
           0x07: "7", 0x77: "A", 0x79: "E", 0x76: "H", 0x38: "L"}
# (bit 27, bit 26) -> button
_BUTTONS = {(1, 1): Button.NONE, (1, 0): Button.IDLE, (0, 1): Button.ACTIVATE,
            (0, 0): Button.ESTOP}


@dataclass(frozen=True)
class PendantState:
    """The decoded PEN property.

    Attributes:
        button: the pressed button; idle_light, activate_light: the pendant's lamps;
        display: the seven-segment code shown; levels: one :class:`Level` per name of
        :data:`PARAMETERS` (velocity, torque, voltage, heartbeat, other).
    """

    button: Button = Button.NONE
    idle_light: bool = False
    activate_light: bool = False
    display: int = 0x3F
    levels: tuple[Level, Level, Level, Level, Level] = (Level.SAFE,) * 5

    def level(self, name: str) -> Level:
        """The level of one parameter by name (``"heartbeat"``...)."""
        return self.levels[PARAMETERS.index(name)]

    @property
    def faults(self) -> tuple[str, ...]:
        """Names of the parameters in fault."""
        return tuple(n for n, lv in zip(PARAMETERS, self.levels, strict=True) if lv is Level.FAULT)

    @property
    def all_safe(self) -> bool:
        return all(lv is Level.SAFE for lv in self.levels)

    @property
    def display_char(self) -> str:
        """The displayed character, '?' for a code libbarrett does not list."""
        return DISPLAY.get(self.display, "?")


def encode_pen(state: PendantState) -> int:
    """The PEN value of a pendant state (a non-negative int below 2^28)."""
    value = 0
    for i, lv in enumerate(state.levels):
        value |= (1 << int(lv)) << (3 * i)
    value |= (state.display & 0xFF) << 16
    value |= int(state.idle_light) << 24 | int(state.activate_light) << 25
    b27, b26 = next(k for k, v in _BUTTONS.items() if v is state.button)
    return value | b26 << 26 | b27 << 27


def decode_pen(value: int) -> PendantState:
    """Decode PEN; a parameter field without exactly one bit set is a protocol error."""
    levels = []
    for i, name in enumerate(PARAMETERS):
        field = (value >> (3 * i)) & 0x7
        if field not in (1, 2, 4):
            raise CanProtocolError(f"PEN {value:#010x}: the {name} field {field:03b} needs "
                                   "exactly one bit set")
        levels.append(Level(field.bit_length() - 1))
    return PendantState(
        button=_BUTTONS[((value >> 27) & 1, (value >> 26) & 1)],
        idle_light=bool(value >> 24 & 1),
        activate_light=bool(value >> 25 & 1),
        display=(value >> 16) & 0xFF,
        levels=(levels[0], levels[1], levels[2], levels[3], levels[4]),
    )


def velocity_to_units(speed: float) -> int:
    """A VL1/VL2 value of a speed [m/s] (truncated, as libbarrett's ``(int)``)."""
    if speed < 0:
        raise ValueError(f"a velocity limit is >= 0 (0: never fault), got {speed}")
    return int(speed * VELOCITY_SCALE)


def units_to_velocity(units: int) -> float:
    """The speed [m/s] of a VL1/VL2 value."""
    return units / VELOCITY_SCALE


@dataclass(frozen=True)
class SafetyState:
    """What the safety module reports (see :meth:`WamDriver.safety_state`).

    Attributes:
        mode: E-stop, idle or active; zeroed: the ZERO flag; pendant: the decoded PEN;
        velocity_warning, velocity_fault: VL1, VL2 [m/s] (0: off); torque_warning,
        torque_fault: TL1, TL2 [puck torque counts, per motor].
    """

    mode: SafetyMode
    zeroed: bool
    pendant: PendantState
    velocity_warning: float
    velocity_fault: float
    torque_warning: int
    torque_fault: int


__all__ = [
    "IGNORE_VELOCITY_FAULTS",
    "PARAMETERS",
    "Button",
    "Level",
    "PendantState",
    "SafetyMode",
    "SafetyState",
    "decode_pen",
    "encode_pen",
    "units_to_velocity",
    "velocity_to_units",
]

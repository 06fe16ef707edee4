"""Puck properties: names, the firmware-dependent property numbers, and their lookup.

A property travels as a 7-bit number, and the number of a name depends on the puck's type and
firmware version (``VERS``). The numbers below are libbarrett's generated tables
(``src/products/property_list.cpp``, ``Puck::getPropertyIdNoThrow``), of which the reference
(``shared/reference/wam-can.md``) quotes the newest: motor firmware >= 175, safety >= 61.
For the properties this package uses the motor tables agree from version 65 on; 61-64 differ
only in CTS, PIDX and IPNM; before 61 the whole layout differs (not supported here).

``VERS``, ``ROLE``, ``SN``, ``ID``, ``ERROR``, ``STAT``, ``ADDR`` and ``VALUE`` are 0..7 in every
table, including the monitor firmware a puck runs before it is woken (STAT 0): the driver
reads VERS, ROLE and STAT with these before it knows anything else.
"""

from __future__ import annotations

import enum
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

from juggle.hardware.wam.errors import FirmwareError


class Prop(enum.StrEnum):
    """The property names this package uses (libbarrett's names)."""

    VERS = "VERS"
    ROLE = "ROLE"
    SN = "SN"
    ID = "ID"
    ERROR = "ERROR"
    STAT = "STAT"
    ADDR = "ADDR"
    VALUE = "VALUE"
    MODE = "MODE"
    TEMP = "TEMP"
    GRPA = "GRPA"
    GRPB = "GRPB"
    GRPC = "GRPC"
    T = "T"  # motor torque [puck counts]
    P = "P"  # motor position [encoder counts]
    CTS = "CTS"  # encoder counts per motor revolution
    PIDX = "PIDX"  # slot (1-4) in a packed-torque frame
    IPNM = "IPNM"  # torque counts per N m at the motor
    ZERO = "ZERO"  # safety: the WAM was zeroed (1)
    PEN = "PEN"  # safety: pendant state bit field
    SAFE = "SAFE"  # safety: (not used by this package)
    VL1 = "VL1"  # safety: velocity warning [m/s * 0x1000]
    VL2 = "VL2"  # safety: velocity fault [m/s * 0x1000]
    TL1 = "TL1"  # safety: torque warning [puck counts]
    TL2 = "TL2"  # safety: torque fault [puck counts]
    IFAULT = "IFAULT"  # safety: ignore the next N velocity faults


class PuckType(enum.StrEnum):
    """What a puck is, from its ROLE (libbarrett Puck::PuckType); MONITOR: not yet woken."""

    MONITOR = "monitor"
    SAFETY = "safety"
    MOTOR = "motor"
    FORCE_TORQUE = "force-torque"
    UNKNOWN = "unknown"


class Stat(enum.IntEnum):
    """Values of STAT (libbarrett puck.h, from the firmware's PARSE.H)."""

    RESET = 0  # running the monitor firmware: answers only the common properties
    ERROR = 1
    READY = 2


class MotorMode(enum.IntEnum):
    """Values of a motor puck's MODE (libbarrett MotorPuck::MotorMode)."""

    IDLE = 0
    DUTY = 1
    TORQUE = 2
    PID = 3
    VELOCITY = 4
    TRAPEZOIDAL = 5


# ROLE & 0x1F -> type (libbarrett Puck::updateRole: TATER, BHAND and WRAPTOR are motors).
ROLE_MASK = 0x1F
ROLE_MOTOR, ROLE_SAFETY, ROLE_FORCE = 0, 2, 6  # ROLE_TATER, ROLE_SAFETY, ROLE_FORCE
_ROLE_TYPES = {0: PuckType.MOTOR, 2: PuckType.SAFETY, 3: PuckType.MOTOR, 5: PuckType.MOTOR,
               6: PuckType.FORCE_TORQUE}


def puck_type(role: int, stat: int) -> PuckType:
    """The effective type of a puck (libbarrett Puck::updateStatus): MONITOR while in reset."""
    if stat == Stat.RESET:
        return PuckType.MONITOR
    return _ROLE_TYPES.get(role & ROLE_MASK, PuckType.UNKNOWN)


P = Prop
# The same in every table, monitor included (libbarrett property_list.cpp).
_COMMON = {P.VERS: 0, P.ROLE: 1, P.SN: 2, P.ID: 3, P.ERROR: 4, P.STAT: 5, P.ADDR: 6, P.VALUE: 7}
_MAIN = {P.MODE: 8, P.TEMP: 9, P.GRPA: 26, P.GRPB: 27, P.GRPC: 28}
# libbarrett PL_Motor[20] (VERS >= 175; tables 11-19, VERS 65..174, agree for these names).
_MOTOR_65 = {**_COMMON, **_MAIN, P.T: 42, P.P: 48, P.CTS: 68, P.PIDX: 70, P.IPNM: 86}
# libbarrett PL_Motor[10] (VERS 64) and PL_Motor[8], [9] (VERS 61-63).
_MOTOR_64 = {**_MOTOR_65, P.CTS: 66, P.PIDX: 68, P.IPNM: 83}
_MOTOR_61 = {**_MOTOR_65, P.CTS: 65, P.PIDX: 67, P.IPNM: 83}
# libbarrett PL_Safety[8] (VERS >= 61).
_SAFETY_61 = {**_COMMON, **_MAIN, P.ZERO: 42, P.PEN: 43, P.SAFE: 44, P.VL1: 45, P.VL2: 46,
              P.TL1: 47, P.TL2: 48, P.IFAULT: 55}
del P

# (type, lowest VERS, table), newest first within a type.
_TABLES: tuple[tuple[PuckType, int, dict[Prop, int]], ...] = (
    (PuckType.MOTOR, 65, _MOTOR_65),
    (PuckType.MOTOR, 64, _MOTOR_64),
    (PuckType.MOTOR, 61, _MOTOR_61),
    (PuckType.SAFETY, 61, _SAFETY_61),
)
MIN_SUPPORTED_VERS = 61


@dataclass(frozen=True)
class PropertyMap:
    """The property numbers of one puck type and firmware version.

    Attributes:
        puck_type, vers: what the table is for; numbers: name -> 7-bit property number.
    """

    puck_type: PuckType
    vers: int
    numbers: Mapping[Prop, int]

    def number(self, prop: Prop | str, node: int | None = None) -> int:
        """The number of ``prop``; :class:`FirmwareError` if this firmware lacks it."""
        try:
            return self.numbers[Prop(prop)]
        except (KeyError, ValueError):
            who = f"puck {node} " if node is not None else ""
            raise FirmwareError(
                f"{who}({self.puck_type}, VERS {self.vers}) has no property {prop}") from None

    def name(self, number: int) -> Prop | None:
        """The name of a property number, None if this table has none."""
        for prop, n in self.numbers.items():
            if n == number:
                return prop
        return None


COMMON = PropertyMap(PuckType.UNKNOWN, 0, MappingProxyType(dict(_COMMON)))
MONITOR = PropertyMap(PuckType.MONITOR, 0, MappingProxyType(dict(_COMMON)))


def property_map(ptype: PuckType, vers: int, node: int | None = None) -> PropertyMap:
    """The property table of a puck of type ``ptype`` running firmware ``vers``.

    MONITOR and UNKNOWN pucks get the common properties only; motor and safety pucks older
    than version 61 raise :class:`FirmwareError` (naming the node if given).
    """
    if ptype in (PuckType.MONITOR, PuckType.UNKNOWN):
        return PropertyMap(ptype, vers, MONITOR.numbers)
    for kind, lowest, table in _TABLES:
        if kind == ptype and vers >= lowest:
            return PropertyMap(ptype, vers, MappingProxyType(dict(table)))
    who = f"puck {node}" if node is not None else "a puck"
    raise FirmwareError(
        f"{who} of type {ptype} runs firmware VERS {vers}: this driver knows the property "
        f"numbers of motor and safety firmware >= {MIN_SUPPORTED_VERS} only")


__all__ = [
    "COMMON",
    "MONITOR",
    "MotorMode",
    "Prop",
    "PropertyMap",
    "PuckType",
    "Stat",
    "property_map",
    "puck_type",
]

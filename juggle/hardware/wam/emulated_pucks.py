"""The emulated motor pucks: their properties, firmware state, positions and torques.

A puck starts in reset (the monitor firmware, STAT 0: only properties 0..7 answer, VERS is the
monitor's) unless the configuration says ``awake``; SET STAT 2 wakes it. Its reported
position is ``rint(CTS / 2 pi * motor angle) + offset`` with the motor angle ``j2mp[i] @ q``
(libbarrett wam4.conf); the offset makes the counts 0 at power-up unless ``zeroed``, and SET
P moves it (libbarrett's definePosition). It belongs to the groups in GRPA/B/C, takes its
slot ``PIDX - 1`` of a packed torque frame, and applies ``T / IPNM`` N m at its motor.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from juggle.hardware.wam import ids
from juggle.hardware.wam import protocol as pr
from juggle.hardware.wam.properties import (
    MIN_SUPPORTED_VERS,
    MONITOR,
    MotorMode,
    Prop,
    PropertyMap,
    PuckType,
    Stat,
    property_map,
)
from juggle.model import wam4


@dataclass(frozen=True)
class EmulatorConfig:
    """The emulated hardware. Per-puck tuples are in joint order (pucks 1-4).

    Firmware facts come from libbarrett; the rest (versions, serial numbers, limits, the
    heartbeat timeout) are this emulator's defaults. ``awake``: pucks start ready, not in
    reset; ``zeroed``: the ZERO flag starts set and the counts absolute.
    """

    motor_vers: tuple[int, int, int, int] = (200, 200, 200, 200)
    safety_vers: int = 200
    monitor_vers: int = 8  # what VERS reads before the wake-up (the monitor firmware's)
    cts: tuple[int, int, int, int] = (4096, 4096, 4096, 4096)
    ipnm: tuple[int, int, int, int] = (2700, 2700, 2700, 2700)
    pidx: tuple[int, int, int, int] = (1, 2, 3, 4)
    groups: tuple[int, int, int] = (0, 1, 4)  # GRPA/B/C: whole bus, lower WAM, WAM
    awake: bool = False
    zeroed: bool = False
    heartbeat_timeout: float = 0.1  # [s]; the real one is in closed firmware
    velocity_warning: float = 1.35  # [m/s]; Barrett's samples fault at 1.5 m/s (VL2)
    velocity_fault: float = 1.5
    torque_warning: int = 7200  # [puck counts]
    torque_fault: int = 8000


# What a puck holds, inclusive ranges: a SET outside is ignored (and counted), as a puck refuses
# values it cannot hold. MODE and STAT: the firmware's values (libbarrett MotorPuck::MotorMode,
# Puck::STATUS_RESET/READY); PIDX: a slot of the 4-DoF WAM's packed torque frame (wam-can.md);
# IPNM, CTS: positive (the puck divides by IPNM; CTS counts per revolution) within a 16- and a
# 24-bit field; GRPA-C: a node or group number (5 bits, libbarrett Puck::NODE_ID_MASK).
SET_RANGES: dict[Prop, tuple[int, int]] = {
    Prop.MODE: (min(MotorMode), max(MotorMode)),
    Prop.PIDX: (1, 4),
    Prop.IPNM: (1, 0x7FFF),
    Prop.CTS: (1, 0xFFFFFF),
    Prop.GRPA: (0, ids.NODE_MASK),
    Prop.GRPB: (0, ids.NODE_MASK),
    Prop.GRPC: (0, ids.NODE_MASK),
}


def set_allowed(name: Prop, value: int) -> bool:
    """Whether a puck accepts ``value`` for its property ``name`` (:data:`SET_RANGES`; STAT
    only RESET or READY; properties without a range take any value)."""
    if name == Prop.STAT:
        return value in (Stat.RESET, Stat.READY)
    lo, hi = SET_RANGES.get(name, (-(2**31), 2**31 - 1))
    return lo <= value <= hi


@dataclass
class EmulatedPuck:
    """One motor puck. ``props`` holds MODE, T, CTS, IPNM, PIDX, GRPA-C and the rest."""

    node: int
    vers: int
    monitor_vers: int
    props: dict[Prop, int]
    stat: int = Stat.RESET
    offset: int = 0  # reported minus true counts
    powered: bool = True
    silent: bool = False  # a test's broken puck: hears everything, answers nothing
    refused: int = 0  # SETs of a value it cannot hold (ignored)

    @classmethod
    def power_up(cls, cfg: EmulatorConfig, i: int, q: np.ndarray, awake: bool, zeroed: bool
                 ) -> EmulatedPuck:
        """Puck ``i`` (0-3) as it comes up with the arm at ``q``: in reset unless ``awake``,
        its counts 0 unless ``zeroed`` (then absolute)."""
        props = {Prop.MODE: MotorMode.IDLE, Prop.T: 0, Prop.CTS: cfg.cts[i],
                 Prop.IPNM: cfg.ipnm[i], Prop.PIDX: cfg.pidx[i], Prop.GRPA: cfg.groups[0],
                 Prop.GRPB: cfg.groups[1], Prop.GRPC: cfg.groups[2], Prop.TEMP: 30,
                 Prop.ERROR: 0, Prop.ADDR: 0, Prop.VALUE: 0}
        puck = cls(ids.WAM_PUCKS[i], cfg.motor_vers[i], cfg.monitor_vers, props,
                   stat=Stat.READY if awake else Stat.RESET)
        if not zeroed:
            puck.offset = -puck.true_counts(q)
        return puck

    @property
    def ready(self) -> bool:
        return self.powered and self.stat == Stat.READY

    def table(self) -> PropertyMap:
        if self.stat == Stat.RESET or self.vers < MIN_SUPPORTED_VERS:
            return MONITOR  # (firmware this package has no table for: the common ones only)
        return property_map(PuckType.MOTOR, self.vers, self.node)

    def in_group(self, to: int) -> bool:
        """Whether a frame to group ``to`` reaches this puck (awake pucks, GRPA/B/C)."""
        p = self.props
        return self.ready and (to & ids.NODE_MASK) in (p[Prop.GRPA], p[Prop.GRPB], p[Prop.GRPC])

    def true_counts(self, q: np.ndarray) -> int:
        motor = wam4.J2MP[self.node - 1] @ np.asarray(q, dtype=float)
        return int(np.rint(self.props[Prop.CTS] / (2 * np.pi) * motor))

    def reply(self, req: pr.GetRequest, q: np.ndarray) -> pr.Frame | None:
        """The answer to a GET (None: silent, unpowered, or a property it does not have)."""
        name = self.table().name(req.prop)
        if not self.powered or self.silent or name is None:
            return None
        if name == Prop.P:
            return pr.encode_position_reply(self.node, self.true_counts(q) + self.offset)
        fixed = {Prop.VERS: self.monitor_vers if self.stat == Stat.RESET else self.vers,
                 Prop.ROLE: 0, Prop.SN: 1000 + self.node, Prop.ID: self.node,
                 Prop.STAT: self.stat}
        value = fixed.get(name, self.props.get(name, 0))
        return pr.encode_property_reply(self.node, req.prop, int(value))

    def set(self, req: pr.SetRequest, q: np.ndarray) -> bool:
        """Apply a SET; True if it changed the torque or the mode (the arm needs an update). A
        value the puck cannot hold (:func:`set_allowed`) is ignored and counted in
        :attr:`refused`."""
        name = self.table().name(req.prop)
        if not self.powered or name is None or name in (Prop.VERS, Prop.ROLE, Prop.SN, Prop.ID):
            return False
        if not set_allowed(name, req.value):
            self.refused += 1
            return False
        if name == Prop.STAT:
            self.stat = Stat(req.value)
        elif name == Prop.P:
            self.offset = req.value - self.true_counts(q)
        elif name == Prop.T:
            self.props[Prop.T] = pr.saturate_torque(req.value)
        else:
            self.props[name] = req.value
        return name in (Prop.T, Prop.MODE, Prop.IPNM)

    def take_torque(self, frame: pr.PackedTorques) -> None:
        """Keep this puck's slot of a packed torque frame (if it is for property T)."""
        slot = self.props[Prop.PIDX] - 1
        if self.ready and frame.prop == self.table().numbers.get(Prop.T) and (
                0 <= slot < len(frame.counts)):
            self.props[Prop.T] = frame.counts[slot]

    def motor_torque(self) -> float:
        """The torque at the motor [N m] (zero unless in torque mode)."""
        ipnm = self.props[Prop.IPNM]
        if not self.ready or self.props[Prop.MODE] != MotorMode.TORQUE or ipnm <= 0:
            return 0.0
        return self.props[Prop.T] / ipnm


__all__ = ["SET_RANGES", "EmulatedPuck", "EmulatorConfig", "set_allowed"]

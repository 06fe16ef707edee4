"""Joint-level control (paper IV): 500 Hz PD with inverse-dynamics feedforward, pre-send checks
and a staged safe stop (damp, hold, idle)."""

from juggle.control.checks import (
    PASS,
    Bounds,
    Check,
    Fault,
    check_setpoint,
    check_state,
    check_torque,
    clip_torque,
)
from juggle.control.command import Command, ControllerStats, Mode
from juggle.control.controller import Controller
from juggle.control.settings import ControlError, ControllerSettings
from juggle.control.stop import Stage, StopSequence

__all__ = [
    "PASS", "Bounds", "Check", "Command", "ControlError", "Controller", "ControllerSettings",
    "ControllerStats", "Fault", "Mode", "Stage", "StopSequence", "check_setpoint", "check_state",
    "check_torque", "clip_torque",
]

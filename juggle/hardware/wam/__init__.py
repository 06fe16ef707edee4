"""The 4-DoF Barrett WAM over CAN: protocol, transmission, driver and an emulator.

- :mod:`.protocol` (with :mod:`.ids`, :mod:`.properties`, :mod:`.safety`): pure encode and
  decode of every frame; property numbers by firmware version.
- :mod:`.transmission`: joint <-> motor <-> puck units.
- :mod:`.driver` (with :mod:`.link`, :mod:`.pucks`): the host side on python-can.
- :mod:`.emulator` (with :mod:`.emulated_safety`, :mod:`.arm`): pucks and safety module on
  any python-can bus, for tests and the simulated lab.

Facts come from libbarrett (GPL, read as a specification) via ``shared/reference/wam-can.md``.
"""

from juggle.hardware.wam.arm import ArmBackend, RigidArm
from juggle.hardware.wam.driver import DriverConfig, WamDriver, WamState
from juggle.hardware.wam.emulator import EmulatorConfig, WamEmulator
from juggle.hardware.wam.errors import (
    CanBusError,
    CanProtocolError,
    FirmwareError,
    NotActiveError,
    NotArmedError,
    NotZeroedError,
    PuckNotFoundError,
    ReplyTimeoutError,
    SafetyError,
    SafetyStopError,
    WakeError,
    WamError,
)
from juggle.hardware.wam.link import WAM_BITRATE, open_bus
from juggle.hardware.wam.safety import SafetyMode, SafetyState
from juggle.hardware.wam.transmission import Transmission

__all__ = [
    "WAM_BITRATE",
    "ArmBackend",
    "CanBusError",
    "CanProtocolError",
    "DriverConfig",
    "EmulatorConfig",
    "FirmwareError",
    "NotActiveError",
    "NotArmedError",
    "NotZeroedError",
    "PuckNotFoundError",
    "ReplyTimeoutError",
    "RigidArm",
    "SafetyError",
    "SafetyMode",
    "SafetyState",
    "SafetyStopError",
    "Transmission",
    "WakeError",
    "WamDriver",
    "WamEmulator",
    "WamError",
    "WamState",
    "open_bus",
]

"""Errors of the WAM's CAN layer: one family under :class:`WamError`.

The driver raises them; the caller (the control process's CAN backend) turns them into a safe
stop or a clean exit. Every message names what failed: the puck, the property, how long the
driver waited.

- :class:`CanBusError`: python-can could not open, send or receive, or an error frame arrived.
- :class:`CanProtocolError`: a frame that breaks the puck protocol (length, flags, property).
- :class:`ReplyTimeoutError`: a puck did not answer in time (a property or a position reply).
- :class:`PuckNotFoundError`, :class:`WakeError`, :class:`FirmwareError`: setup failures.
- :class:`SafetyError` and its subclasses: the safety module does not allow torques (not
  zeroed, not active) or left the active state while the driver was commanding torques.
- :class:`NotArmedError`: torques were sent before ``WamDriver.start``.
"""

from __future__ import annotations

from juggle.errors import JuggleError


class WamError(JuggleError):
    """Root of the errors of the WAM's CAN layer."""


class CanBusError(WamError):
    """The CAN interface failed (open, send, receive) or reported a bus error frame."""


class CanProtocolError(WamError, ValueError):
    """A frame that does not follow the puck protocol (the message says which rule)."""


class ReplyTimeoutError(WamError):
    """No reply within the timeout.

    Attributes:
        nodes: the node ids that did not answer; what: the request ("GET MODE", "position");
        waited: how long the driver waited [s].
    """

    def __init__(self, nodes: tuple[int, ...], what: str, waited: float) -> None:
        self.nodes, self.what, self.waited = tuple(nodes), what, float(waited)
        who = ", ".join(str(n) for n in self.nodes)
        noun = "puck" if len(self.nodes) == 1 else "pucks"
        super().__init__(f"{noun} {who} did not answer {what} within {1e3 * waited:.1f} ms")


class PuckNotFoundError(WamError):
    """A puck the 4-DoF WAM needs did not answer the enumeration."""


class WakeError(WamError):
    """A puck did not come out of reset (STAT did not become ready)."""


class FirmwareError(WamError):
    """A puck's firmware version (VERS) has no known property table, or lacks a property."""


class SafetyError(WamError):
    """The safety module does not allow (or no longer allows) torques."""


class NotZeroedError(SafetyError):
    """The safety module's ZERO flag is not set: the joint positions are not calibrated."""


class NotActiveError(SafetyError):
    """The safety module is not in the active mode (the operator has not Shift-activated)."""


class SafetyStopError(SafetyError):
    """The safety module left the active mode while the driver was armed (fault or E-stop).

    Attributes:
        mode: the mode it reported (a :class:`~juggle.hardware.wam.safety.SafetyMode`).
    """

    def __init__(self, mode: object) -> None:
        self.mode = mode
        name = getattr(mode, "name", mode)
        super().__init__(f"the safety module left active mode (now {name}): torques are off")


class NotArmedError(WamError):
    """Torques were sent while the driver is not armed (call ``start`` first)."""


__all__ = [
    "CanBusError",
    "CanProtocolError",
    "FirmwareError",
    "NotActiveError",
    "NotArmedError",
    "NotZeroedError",
    "PuckNotFoundError",
    "ReplyTimeoutError",
    "SafetyError",
    "SafetyStopError",
    "WakeError",
    "WamError",
]

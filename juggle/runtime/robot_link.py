"""The control process's robot backend: where measured joint states come from and commands go.

``sim``: :class:`SimRobotLink`, the simulated WAM of the sim process over two slots (``joints``
in, ``command`` out). The CAN backend for the real WAM and its emulator comes with the hardware
support.
"""

from __future__ import annotations

import numpy as np

from juggle.control.command import Command
from juggle.runtime.records import MODES


class SimRobotLink:
    """Joint states from the ``joints`` slot, commands to the ``command`` slot."""

    def __init__(self, node) -> None:  # node: juggle.runtime.node.Node
        self._joints = node.reader("joints")
        self._command = node.writer("command")
        self._node = node

    def read(self) -> tuple[float, np.ndarray, np.ndarray] | None:
        """(t_state [s], q (4,) [rad], qd (4,) [rad/s]) of the newest state, None before any."""
        rec = self._joints.read()
        if rec is None:
            return None
        return float(rec["t_state"]), np.array(rec["q"]), np.array(rec["qd"])

    def send(self, cmd: Command) -> None:
        c = self._command.staging
        c["t_tick"], c["tau"], c["mode"] = cmd.t, cmd.tau, MODES.index(cmd.mode.value)
        self._command.publish(self._node.clock.now())

    def send_idle(self, t: float) -> None:
        """Zero torque, mode idle (the last command at the process's end)."""
        c = self._command.staging
        c["t_tick"], c["tau"], c["mode"] = t, 0.0, MODES.index("idle")
        self._command.publish(self._node.clock.now())

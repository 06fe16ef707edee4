"""The control process's robot backend: where measured joint states come from and commands go.

``sim``: :class:`SimRobotLink`, the simulated WAM of the sim process over two slots (``joints``
in, ``command`` out). ``can``: :class:`CanRobotLink`, the WAM driver on a CAN bus (the lab's
WAM, or the sim process's WAM emulator on the shared-memory bus in software in the loop).

Both have the same small interface: ``read() -> (t_state, q, qd) | None`` (None only before
the first state), ``send(cmd)``, ``send_idle(t)``.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable

import numpy as np

from juggle.control.command import Command
from juggle.runtime.records import MODES

ACTIVATE_POLL = 0.02  # [s] between GET MODE polls while waiting for the operator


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


class CanRobotLink:
    """The WAM over CAN through :class:`~juggle.hardware.wam.WamDriver`.

    At construction: open the bus, connect (enumerate, wake, tables), set the safety module's
    velocity and torque limits, wait up to ``can.activate_timeout`` for the operator's
    Shift-activate, then arm the torques (``start``). The arm must be zeroed already (the
    emulator powers up zeroed; the lab's WAM keeps its ZERO flag while powered). From the
    connection on the positions are requested every ``ACTIVATE_POLL`` while waiting (and,
    through :meth:`keep_alive`, until the run starts): the safety module's heartbeat faults
    an active WAM whose positions are not requested.

    :meth:`read` never raises for the bus: a :class:`ReplyTimeoutError` or
    :class:`CanBusError` of the cycle (or the safety module dropping out,
    :class:`SafetyStopError`) is counted in :attr:`errors` and passed to ``report(message,
    fatal)``, and the last good state is returned again (its ``t_state`` ages, so the
    controller's stale-state check starts the safe stop if the bus stays quiet; before the
    first good state it returns None). The connection is retried until
    ``can.activate_timeout`` (the emulator's process may attach to the bus after this one).
    ``fatal`` is True for a safety stop (the WAM will not take torques any more), False for
    a single missed cycle.

    Args:
        can_cfg: the ``can`` section; clock: the run clock (``t_state`` is on it);
        report: the error hook; bus: an open python-can bus (default: the one ``can_cfg``
        names, on ``can_cfg.node``); driver_config: the driver's timeouts.
    """

    def __init__(self, can_cfg, clock: Callable[[], float],
                 report: Callable[[str, bool], None] | None = None, bus=None,
                 driver_config=None) -> None:
        from juggle.hardware.wam import (
            NotActiveError,
            PuckNotFoundError,
            ReplyTimeoutError,
            SafetyMode,
            WamDriver,
            open_bus,
        )

        self.report = report or (lambda message, fatal: None)
        self.errors = 0
        self.missed_before_run = 0
        self.last_error = ""
        self.bus = bus if bus is not None else open_bus(can_cfg.bus_settings())
        self._owns_bus = bus is None
        self.driver = WamDriver(self.bus, driver_config, clock)
        self._last: tuple[float, np.ndarray, np.ndarray] | None = None
        self._shut = False
        try:
            deadline = time.monotonic() + can_cfg.activate_timeout
            while True:  # the WAM (or the emulator's process) may come up after us
                try:
                    self.driver.connect()
                    break
                except (PuckNotFoundError, ReplyTimeoutError):
                    if time.monotonic() > deadline:
                        raise
                    time.sleep(10 * ACTIVATE_POLL)
            self.driver.set_velocity_limit(can_cfg.velocity_limit)
            self.driver.set_torque_limit(can_cfg.torque_limit)
            while True:
                self.keep_alive()
                if self.driver.safety_mode() == SafetyMode.ACTIVE:
                    break
                if time.monotonic() > deadline:
                    raise NotActiveError(
                        f"the safety module was not activated within can.activate_timeout = "
                        f"{can_cfg.activate_timeout:g} s: Shift-activate on the pendant")
                time.sleep(ACTIVATE_POLL)
            self.driver.start()
            self.keep_alive()
        except BaseException:
            self.close()
            raise

    def keep_alive(self) -> None:
        """Request the positions once (the safety module's heartbeat) before the run; a missed
        reply is only counted (:attr:`missed_before_run`, the control process's status stat
        ``can_missed_before_run``)."""
        from juggle.hardware.wam import CanBusError, ReplyTimeoutError

        try:
            self.driver.read_state()
        except (ReplyTimeoutError, CanBusError):
            self.missed_before_run += 1

    def read(self) -> tuple[float, np.ndarray, np.ndarray] | None:
        """(t_state [s], q (4,) [rad], qd (4,) [rad/s]): this cycle's state, or after a failed
        cycle the last good one (None before any)."""
        from juggle.hardware.wam import CanBusError, ReplyTimeoutError, SafetyStopError

        try:
            st = self.driver.read_state()
        except SafetyStopError as exc:
            self._error(f"WAM safety stop: {exc}{self._latched()}", True)
        except (ReplyTimeoutError, CanBusError) as exc:
            self._error(f"CAN: {exc}", False)
        else:
            self._last = (st.t, st.q, st.qd)
        return self._last

    def _latched(self) -> str:
        """The safety module's latched faults (its PEN field), as '; fault: ...' or ''."""
        from juggle.hardware.wam import WamError, ids
        from juggle.hardware.wam.properties import Prop
        from juggle.hardware.wam.safety import decode_pen

        try:
            pen = decode_pen(self.driver.get_property(ids.SAFETY_MODULE, Prop.PEN))
        except WamError:
            return ""
        return f"; fault: {', '.join(pen.faults)}" if pen.faults else ""

    def _error(self, message: str, fatal: bool) -> None:
        self.errors += 1
        self.last_error = message[:150]
        self.report(self.last_error, fatal)

    def send(self, cmd: Command) -> None:
        """The command's torques (zero in mode idle); nothing once the WAM is disarmed."""
        from juggle.hardware.wam import CanBusError

        if not self.driver.armed or self._shut:
            return
        tau = np.zeros(4) if cmd.mode.value == "idle" else np.asarray(cmd.tau, dtype=float)
        try:
            self.driver.send_torques(tau)
        except CanBusError as exc:
            self._error(f"CAN: {exc}", False)

    def send_idle(self, t: float) -> None:
        """Zero torque; after the first state (the end of the safe stop) the driver's
        shutdown: the safety module and the pucks idle. ``t`` is unused (the slot's field)."""
        from juggle.hardware.wam import WamError

        if self._shut:
            return
        try:
            if self._last is None:
                if self.driver.armed:
                    self.driver.send_torques(np.zeros(4))
                return
            self._shut = True
            self.driver.shutdown()
        except WamError as exc:
            self._error(f"CAN at shutdown: {exc}", False)

    def close(self) -> None:
        """Shut the bus down if this link opened it."""
        if self._owns_bus:
            with contextlib.suppress(Exception):  # closing must not raise
                self.bus.shutdown()

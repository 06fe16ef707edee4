"""The host's side of the bus: opening it, sending and receiving frames, property exchanges.

Bus settings are python-can's own keyword arguments (``interface``, ``channel``, ``bitrate``,
...) from a plain mapping, so the lab PC can use SocketCAN, PCAN or Kvaser without code
changes: ``{"interface": "socketcan", "channel": "can0"}`` (SocketCAN takes its bitrate from
``ip link set can0 type can bitrate 1000000``), ``{"interface": "pcan", "channel":
"PCAN_USBBUS1", "bitrate": 1000000}``, ``{"interface": "kvaser", "channel": 0, "bitrate":
1000000}``; the WAM's bus runs at 1 Mbit/s (:data:`WAM_BITRATE`). Tests use
``{"interface": "virtual", "channel": "name"}``.

:class:`PuckLink` turns python-can's errors and received error frames into
:class:`CanBusError`, and waits for property replies with a timeout that names the puck, the
property and the wait (:class:`ReplyTimeoutError`). Frames that arrive while it waits and are not
the awaited reply go to its ``on_other`` hook (the driver's late positions, safety polls).
"""

from __future__ import annotations

import collections
import time
from collections.abc import Callable, Iterable, Mapping
from typing import Any

import can

from juggle.hardware.wam import ids
from juggle.hardware.wam import protocol as pr
from juggle.hardware.wam.errors import CanBusError, ReplyTimeoutError

WAM_BITRATE = 1_000_000  # [bit/s], shared/reference/wam-can.md


def open_bus(settings: Mapping[str, Any]) -> can.BusABC:
    """``can.Bus(**settings)``; python-can's config files and environment are ignored unless
    ``settings`` says ``ignore_config: False``. Raises :class:`CanBusError`."""
    kwargs = dict(settings)
    if "interface" not in kwargs:
        raise CanBusError(f"CAN bus settings {kwargs} need an 'interface' (socketcan, pcan, "
                          "kvaser, virtual, ...)")
    kwargs.setdefault("ignore_config", True)
    try:
        return can.Bus(**kwargs)
    except (can.CanError, OSError, ValueError, TypeError, ImportError, NotImplementedError) as exc:
        raise CanBusError(f"cannot open the CAN bus {dict(settings)}: {exc}") from exc


class PuckLink:
    """Frames to and from the pucks over one python-can bus.

    Args:
        bus: the open bus (the caller owns it); error_frames_fatal: a received error frame
        raises :class:`CanBusError` (else it is only counted in ``error_frames``).
    """

    def __init__(self, bus: can.BusABC, error_frames_fatal: bool = True) -> None:
        self.bus = bus
        self.error_frames_fatal = error_frames_fatal
        self.error_frames = 0
        self.ignored: collections.Counter[str] = collections.Counter()  # remote, extended, fd
        self.on_other: Callable[[pr.Frame], None] = lambda frame: None

    def send(self, frame: pr.Frame) -> None:
        try:
            self.bus.send(frame.to_message())
        except (can.CanError, OSError, ValueError) as exc:
            raise CanBusError(f"sending id {frame.can_id:#05x} [{frame.data.hex()}] "
                              f"failed: {exc}") from exc

    def recv(self, timeout: float) -> pr.Frame | None:
        """The next standard data frame within ``timeout`` [s] (0: only what is pending)."""
        deadline = time.monotonic() + timeout
        while True:
            try:
                msg = self.bus.recv(max(0.0, deadline - time.monotonic()))
            except (can.CanError, OSError, ValueError) as exc:
                raise CanBusError(f"receiving failed: {exc}") from exc
            if msg is None:
                return None
            if msg.is_error_frame:
                self.error_frames += 1
                if self.error_frames_fatal:
                    raise CanBusError(f"the CAN interface reported a bus error: {msg}")
            elif msg.is_remote_frame or msg.is_extended_id or msg.is_fd:
                # no puck sends these: counted, never taken for a reply
                kind = ("remote" if msg.is_remote_frame else
                        "extended" if msg.is_extended_id else "fd")
                self.ignored[kind] += 1
            else:
                return pr.Frame(int(msg.arbitration_id), bytes(msg.data[: msg.dlc]))
            if time.monotonic() >= deadline:
                return None

    def drain(self) -> None:
        """Hand every frame already received to ``on_other``."""
        while (frame := self.recv(0.0)) is not None:
            self.on_other(frame)

    def collect(self, to: int, nodes: Iterable[int], accept: Callable[[pr.Frame], bool],
                timeout: float, what: str) -> dict[int, pr.Frame]:
        """Wait up to ``timeout`` [s] for one frame to group ``to`` from each of ``nodes`` that
        ``accept`` takes; :class:`ReplyTimeoutError` names the nodes that did not answer.
        Frames that arrived in time are taken even if this process wakes after the deadline
        (a descheduled caller is no missing reply): after it, the pending ones are polled."""
        wanted = set(nodes)
        got: dict[int, pr.Frame] = {}
        deadline = time.monotonic() + timeout
        while len(got) < len(wanted):
            remaining = deadline - time.monotonic()
            frame = self.recv(max(remaining, 0.0))
            if frame is None:
                if remaining <= 0:
                    missing = tuple(sorted(wanted - set(got)))
                    raise ReplyTimeoutError(missing, what, timeout)
                continue
            if frame.to == to and frame.sender in wanted and accept(frame):
                got[frame.sender] = frame
            else:
                self.on_other(frame)
        return got

    def get(self, node: int, prop: int, name: str, timeout: float) -> int:
        """GET property number ``prop`` (called ``name``) of one node and wait for its value."""
        return self.get_many(node, (node,), prop, name, timeout)[node]

    def get_many(self, to: int, nodes: Iterable[int], prop: int, name: str,
                 timeout: float) -> dict[int, int]:
        """GET ``prop`` from a node or group ``to``; the values of ``nodes`` (each must answer).

        A reply of the node for another property (a late answer) is passed on, not taken; a
        malformed one raises :class:`CanProtocolError`."""
        self.send(pr.encode_get(to, prop))

        def accept(frame: pr.Frame) -> bool:
            return pr.decode_property_reply(frame).prop == prop

        got = self.collect(ids.PROPERTY_REPLY, nodes, accept, timeout, f"GET {name} "
                           f"(property {prop})")
        return {n: pr.decode_property_reply(f, prop).value for n, f in got.items()}

    def set(self, to: int, prop: int, value: int) -> None:
        """SET property number ``prop`` of a node or group (no reply comes)."""
        self.send(pr.encode_set(to, prop, value))


__all__ = ["WAM_BITRATE", "PuckLink", "open_bus"]

"""A minimal simulated Motive: streams NatNet 3.x frames of marker positions over UDP.

For software-in-the-loop runs and tests: the simulation hands it marker positions, it sends
FRAMEOFDATA messages unicast (to a fixed address such as ``127.0.0.1:port``, or to every client
that has sent CONNECT or KEEPALIVE to its command socket), and it answers the requests a client
needs: CONNECT (SERVERINFO), REQUEST_MODELDEF (an empty model), ECHOREQUEST (its clock),
REQUEST ("FrameRate" and "UnitsToMillimeters"; anything else gets 0), DISCONNECT. Its clock
ticks are nanoseconds of ``clock`` (default ``time.monotonic``), so a client that pings it can
recover the exposure times it was given.
"""

from __future__ import annotations

import contextlib
import select
import socket
import time
from collections.abc import Callable

import numpy as np

from juggle.hardware.natnet.encode import (
    encode_echo,
    encode_frame,
    encode_modeldef,
    encode_server_info,
    marker_frame,
)
from juggle.hardware.natnet.frame import MocapFrame
from juggle.hardware.natnet.messages import Echo, Sender, ServerInfo, Text, decode_message
from juggle.hardware.natnet.protocol import (
    NATNET_3,
    MessageId,
    NatNetError,
    PacketError,
    Version,
    pack_message,
)

EMITTER_CLOCK_HZ = 1_000_000_000  # ticks are nanoseconds of the emitter's clock
APP_NAME = "juggle-sim"
APP_VERSION = Version(2, 1, 0, 0)


class NatNetEmitter:
    """Sends frames and serves the command port (non-blocking; call :meth:`serve` often).

    Args:
        data_to: (address, port) to send every frame to; None: to the clients that connected.
        host: address to bind the command socket on. command_port: 0 for any free port.
        version: the NatNet version streamed (3.x or 4.x layouts; SERVERINFO says it).
        rate_hz: the frame rate reported to "FrameRate" requests.
        clock: the clock [s] frames are stamped with.
    """

    def __init__(self, data_to: tuple[str, int] | None = None, host: str = "127.0.0.1",
                 command_port: int = 0, version: Version = NATNET_3,
                 rate_hz: float = 120.0, clock: Callable[[], float] = time.monotonic) -> None:
        if version < (3, 0):
            raise NatNetError(f"emitter: NatNet {version} is not supported (3.0 or later)")
        self.data_to = data_to
        self.version = version
        self.rate_hz = rate_hz
        self.clock = clock
        self.subscribers: set[tuple[str, int]] = set()
        self.frame_number = 0
        self.ignored = 0  # datagrams on the command socket that were not requests it knows
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM, socket.IPPROTO_UDP)
        try:
            self._sock.bind((host, command_port))
        except OSError as exc:
            self._sock.close()
            raise NatNetError(f"emitter: cannot bind {host}:{command_port}: {exc}") from None
        self._sock.setblocking(False)
        port = self._sock.getsockname()[1]
        self.info = ServerInfo(APP_NAME, APP_VERSION, version, EMITTER_CLOCK_HZ, port, False,
                               "0.0.0.0")

    @property
    def command_address(self) -> tuple[str, int]:
        return self._sock.getsockname()

    def ticks(self, t: float) -> int:
        """Server clock ticks at time ``t`` [s] of the emitter's clock."""
        return max(0, round(t * EMITTER_CLOCK_HZ))

    # -- frames ------------------------------------------------------------------------------

    def send_markers(self, markers: np.ndarray, t_exposure: float | None = None) -> int:
        """Send the next frame with unlabeled ``markers`` (M, 3) [m] in Motive's frame,
        exposed at ``t_exposure`` [s] of the emitter's clock (default: now); returns the number
        of datagrams sent."""
        now = self.clock()
        t_exp = now if t_exposure is None else min(t_exposure, now)
        self.frame_number += 1
        ticks = (self.ticks(t_exp), self.ticks(t_exp + 0.5 * (now - t_exp)), self.ticks(now))
        return self.send_frame(marker_frame(self.frame_number, markers, t_exp, ticks))

    def send_frame(self, frame: MocapFrame) -> int:
        """Send a frame as it is (its own number and stamps)."""
        return self.send_raw(encode_frame(frame, self.version))

    def send_raw(self, data: bytes) -> int:
        """Send bytes to the frame destinations (tests use it for garbage)."""
        targets = [self.data_to] if self.data_to is not None else sorted(self.subscribers)
        sent = 0
        for target in targets:
            try:
                self._sock.sendto(data, target)
                sent += 1
            except OSError:
                self.subscribers.discard(target)
        return sent

    # -- commands ----------------------------------------------------------------------------

    def serve(self, timeout: float = 0.0, max_datagrams: int = 64) -> int:
        """Answer the pending requests (at most ``max_datagrams``), waiting up to ``timeout``
        [s] for the first; returns how many were handled."""
        if timeout > 0:
            select.select([self._sock], [], [], timeout)
        handled = 0
        for _ in range(max_datagrams):
            try:
                data, client = self._sock.recvfrom(65536)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                continue
            handled += 1
            reply = self._reply(data, client)
            if reply is not None:
                with contextlib.suppress(OSError):
                    self._sock.sendto(reply, client)
        return handled

    def _reply(self, data: bytes, client: tuple[str, int]) -> bytes | None:
        try:
            msg = decode_message(data, self.version)
        except PacketError:
            self.ignored += 1
            return None
        if isinstance(msg, Sender) and msg.id == MessageId.CONNECT:
            self.subscribers.add(client)
            return encode_server_info(self.info)
        if isinstance(msg, Echo) and msg.server_ticks is None:
            return encode_echo(msg.stamp, self.ticks(self.clock()))
        if isinstance(msg, Text):
            if msg.id == MessageId.KEEPALIVE:
                self.subscribers.add(client)
                return None
            if msg.id == MessageId.DISCONNECT:
                self.subscribers.discard(client)
                return None
            if msg.id == MessageId.REQUEST_MODELDEF:
                return encode_modeldef({}, self.version)
            if msg.id == MessageId.REQUEST:
                return self._answer(msg.text)
        self.ignored += 1
        return None

    def _answer(self, request: str) -> bytes:
        name = request.split(",", 1)[0].strip().lower()
        if name == "framerate":
            value = np.float32(self.rate_hz).tobytes()
        elif name == "unitstomillimeters":
            value = np.float32(1000.0).tobytes()
        else:
            value = np.int32(0).tobytes()
        return pack_message(MessageId.RESPONSE, value)

    def close(self) -> None:
        self._sock.close()

    def __enter__(self) -> NatNetEmitter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

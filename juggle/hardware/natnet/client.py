"""A NatNet client over UDP: connect to Motive, receive frames unicast or multicast.

Two sockets, as NatNet has them: the **command socket** (ephemeral port) sends CONNECT,
REQUEST_MODELDEF, string requests, KEEPALIVE (unicast clients, every ``keepalive_s``) and
ECHOREQUEST pings (clock synchronisation, every ``ping_s``) to the server's command port, and
receives the replies; the **data socket** receives the frames: bound to ``local:data_port`` in
unicast, or joined to the multicast group on ``data_port``. Frames are accepted on either
socket (NatNet 4 servers in unicast send them to the command socket's address).

Nothing here blocks longer than the timeout it is given, and nothing a datagram contains can
raise out of :meth:`NatNetClient.poll`: malformed, truncated, oversized, foreign and
unsolicited datagrams are counted in :attr:`NatNetClient.counts` and skipped. Under a flood,
``poll(timeout)`` stops reading when its timeout has passed (it returns within the timeout
plus one datagram's decode, which the frame limits bound); what is left stays queued in the
socket for the next poll.
"""

from __future__ import annotations

import contextlib
import select
import socket
import time
from collections.abc import Callable
from dataclasses import dataclass

from juggle.hardware.natnet.decode import DEFAULT_LIMITS, FrameLimits
from juggle.hardware.natnet.encode import encode_echo, encode_sender, encode_text
from juggle.hardware.natnet.errors import ConnectTimeoutError, NatNetError
from juggle.hardware.natnet.messages import ServerInfo
from juggle.hardware.natnet.protocol import (
    COMMAND_PORT,
    DATA_PORT,
    MULTICAST_GROUP,
    MessageId,
    Version,
)
from juggle.hardware.natnet.receiver import MarkerFrame, MarkerSource, Receiver, ReceiverCounts

CLIENT_NAME = "juggle"
CLIENT_NATNET = Version(3, 0, 0, 0)  # the protocol version this client announces
RECV_BYTES = 65536
MAX_DRAIN = 512  # datagrams read per socket per poll at most (and never past the timeout)


@dataclass(frozen=True)
class ClientConfig:
    """Where Motive is and how it streams.

    Attributes:
        server: Motive's IPv4 address. local: this machine's address on that network (the
            interface to bind and to join the multicast group on). command_port: Motive's
            command port. data_port: the port frames arrive on (0: any free port, unicast only).
        multicast: join ``group`` (Motive's "Transmission Type"), else unicast.
        version: NatNet version to decode with until the server's SERVERINFO arrives (None:
            drop frames until then). source: which markers the frames carry.
        keepalive_s, ping_s: periods [s] of KEEPALIVE (unicast) and echo pings (0: never).
        recv_buffer: the sockets' receive buffer [bytes] (room for a flood of 64 KB frames
            to queue without losing the frames behind it; as root it may exceed
            net.core.rmem_max, else the kernel caps it there).
        limits: the most one frame may carry (larger ones are dropped as ``oversized``).
    """

    server: str = "127.0.0.1"
    local: str = "127.0.0.1"
    command_port: int = COMMAND_PORT
    data_port: int = DATA_PORT
    multicast: bool = False
    group: str = MULTICAST_GROUP
    version: Version | None = None
    source: MarkerSource = MarkerSource.UNLABELED
    keepalive_s: float = 1.0
    ping_s: float = 1.0
    recv_buffer: int = 8 << 20
    limits: FrameLimits = DEFAULT_LIMITS


class NatNetClient:
    """Receives frames from a NatNet server (use as a context manager, or open/close).

    Args:
        config: the connection. clock: the local clock [s] frames are stamped with (the live
            processes pass their own; default ``time.monotonic``).
    """

    def __init__(self, config: ClientConfig, clock: Callable[[], float] = time.monotonic) -> None:
        if config.multicast and config.data_port == 0:
            raise NatNetError("multicast needs the server's data port (data_port 0 is only "
                              "for unicast)")
        self.config = config
        self.clock = clock
        self.receiver = Receiver(config.version, config.source, server=config.server,
                                 limits=config.limits)
        self._command: socket.socket | None = None
        self._data: socket.socket | None = None
        self._next_keepalive = self._next_ping = 0.0
        self.socket_errors = 0

    # -- lifecycle ---------------------------------------------------------------------------

    def open(self) -> NatNetClient:
        """Create and bind both sockets (NatNetError naming the address if that fails)."""
        if self._command is not None:
            return self
        cfg = self.config
        try:
            self._command = _udp_socket(cfg.recv_buffer)
            self._command.bind((cfg.local, 0))
            self._data = _udp_socket(cfg.recv_buffer)
            if cfg.multicast:
                self._data.bind(("", cfg.data_port))
                membership = socket.inet_aton(cfg.group) + socket.inet_aton(cfg.local)
                self._data.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP, membership)
            else:
                self._data.bind((cfg.local, cfg.data_port))
        except OSError as exc:
            self.close()
            raise NatNetError(f"NatNet client: cannot bind on {cfg.local} (data port "
                              f"{cfg.data_port}, multicast {cfg.multicast}): {exc}") from None
        return self

    def close(self) -> None:
        """Tell the server (unicast) and close the sockets (idempotent)."""
        if self._command is not None and not self.config.multicast:
            self._send(encode_text(MessageId.DISCONNECT))
        for s in (self._command, self._data):
            if s is not None:
                s.close()
        self._command = self._data = None

    def __enter__(self) -> NatNetClient:
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def data_address(self) -> tuple[str, int]:
        """(address, port) the data socket is bound to (for a unicast emitter)."""
        return self._sockets()[1].getsockname()

    @property
    def command_address(self) -> tuple[str, int]:
        return self._sockets()[0].getsockname()

    @property
    def counts(self) -> ReceiverCounts:
        return self.receiver.counts

    @property
    def server_info(self) -> ServerInfo | None:
        return self.receiver.server_info

    # -- requests ----------------------------------------------------------------------------

    def send_connect(self) -> None:
        """Send one CONNECT (the server answers with SERVERINFO, which the receiver takes as
        the answer for the next few seconds only); see :meth:`connect`."""
        self.receiver.expect_server_info(self.clock())
        self._send(encode_sender(MessageId.CONNECT, CLIENT_NAME, CLIENT_NATNET, CLIENT_NATNET))

    def connect(self, timeout: float = 2.0) -> ServerInfo:
        """Send CONNECT (every 0.25 s) until SERVERINFO arrives; :class:`ConnectTimeoutError`
        after ``timeout`` [s]. Frames that arrive meanwhile are handled as usual and dropped."""
        deadline = time.monotonic() + timeout
        while True:
            self.send_connect()
            wait_until = min(deadline, time.monotonic() + 0.25)
            while self.receiver.server_info is None and time.monotonic() < wait_until:
                self.poll(max(0.0, wait_until - time.monotonic()))
            if self.receiver.server_info is not None:
                return self.receiver.server_info
            if time.monotonic() >= deadline:
                raise ConnectTimeoutError((self.config.server, self.config.command_port),
                                          timeout)

    def request_model_definitions(self) -> None:
        """Ask for MODELDEF; the reply lands in ``receiver.model_definitions``."""
        self._send(encode_text(MessageId.REQUEST_MODELDEF))

    def request(self, command: str) -> None:
        """Send a string request (e.g. "FrameRate"); replies land in ``receiver.messages``."""
        self._send(encode_text(MessageId.REQUEST, command))

    def ping(self) -> None:
        """Send an ECHOREQUEST stamped with the local clock (for clock synchronisation)."""
        self._send(encode_echo(int(self.clock() * 1e9) & 0xFFFF_FFFF_FFFF_FFFF))

    # -- receiving ---------------------------------------------------------------------------

    def poll(self, timeout: float = 0.0) -> list[MarkerFrame]:
        """Wait up to ``timeout`` [s] for datagrams and handle the pending ones until the
        timeout has passed (at least one per ready socket; the rest wait for the next poll);
        returns the frames delivered, oldest first. Sends KEEPALIVE and pings when due."""
        command, data = self._sockets()
        deadline = self.clock() + max(0.0, timeout)
        self._periodic()
        try:
            ready, _, _ = select.select([command, data], [], [], max(0.0, timeout))
        except (OSError, ValueError):
            self.socket_errors += 1
            return []
        frames = []
        handled = 0
        for s in ready:
            for _ in range(MAX_DRAIN):
                if handled and self.clock() >= deadline:
                    break
                try:
                    payload, sender = s.recvfrom(RECV_BYTES)
                except BlockingIOError:
                    break
                except OSError:  # e.g. ICMP port unreachable reported on a later read
                    self.socket_errors += 1
                    break
                handled += 1
                frame = self.receiver.handle(payload, self.clock(), sender)
                if frame is not None:
                    frames.append(frame)
        if self.receiver.models_changed:
            self.receiver.models_changed = False
            self.request_model_definitions()
        return frames

    def _periodic(self) -> None:
        now = time.monotonic()
        cfg = self.config
        if not cfg.multicast and cfg.keepalive_s > 0 and now >= self._next_keepalive:
            self._next_keepalive = now + cfg.keepalive_s
            self._send(encode_text(MessageId.KEEPALIVE))
        if cfg.ping_s > 0 and self.receiver.server_info is not None and now >= self._next_ping:
            self._next_ping = now + cfg.ping_s
            self.ping()

    def _send(self, message: bytes) -> None:
        command, _ = self._sockets()
        try:
            command.sendto(message, (self.config.server, self.config.command_port))
        except OSError:
            self.socket_errors += 1

    def _sockets(self) -> tuple[socket.socket, socket.socket]:
        if self._command is None or self._data is None:
            raise NatNetError("NatNet client: not open (call open() or use it in a with block)")
        return self._command, self._data


def _udp_socket(recv_buffer: int) -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM, socket.IPPROTO_UDP)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:  # past net.core.rmem_max with CAP_NET_ADMIN (root)
        s.setsockopt(socket.SOL_SOCKET, getattr(socket, "SO_RCVBUFFORCE", 33), recv_buffer)
    except OSError:
        with contextlib.suppress(OSError):  # the kernel caps it at net.core.rmem_max
            s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, recv_buffer)
    s.setblocking(False)
    return s

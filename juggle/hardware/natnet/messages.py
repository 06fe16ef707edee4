"""The NatNet messages besides frames: server info, connect/discovery, echo, commands.

- SERVERINFO: ``char name[256]`` (NUL-terminated; Motive leaves stale bytes after the NUL),
  uint8 application version[4], uint8 NatNet version[4]; NatNet 3.0+ adds uint64 high-resolution
  clock frequency [Hz], uint16 data port, uint8 multicast flag, uint8 multicast group[4].
- CONNECT and DISCOVERY: the client's ``name[256], version[4], NatNet version[4]``; NatNet 4.x
  clients append uint8 "subscribed data only" and the uint8 bitstream version[4] they ask for.
- ECHOREQUEST: uint64 client stamp; ECHORESPONSE: that stamp and the server's uint64 clock
  ticks when it answered (for clock synchronisation).
- REQUEST and MESSAGESTRING: a NUL-terminated string; RESPONSE: 4 bytes (an int32 or float32,
  depending on the request) or a string; KEEPALIVE, REQUEST_MODELDEF, REQUEST_FRAMEOFDATA,
  DISCONNECT: empty (some clients send a single NUL).
"""

from __future__ import annotations

import socket
import struct
from dataclasses import dataclass

from juggle.hardware.natnet.decode import DEFAULT_LIMITS, FrameLimits, decode_frame
from juggle.hardware.natnet.frame import MocapFrame
from juggle.hardware.natnet.modeldef import ModelDefinitions, decode_modeldef
from juggle.hardware.natnet.protocol import MessageId, PacketError, Version, split_message
from juggle.hardware.natnet.reader import Reader

NAME_BYTES = 256


@dataclass(frozen=True)
class ServerInfo:
    """SERVERINFO: who streams, which NatNet version, and its clock.

    Attributes:
        app_name, app_version: e.g. "Motive", 2.1.0.0. natnet_version: the stream's version.
        clock_hz: frequency of the frame stamps' clock [Hz] (NatNet 3.0+, else None).
        data_port, multicast, multicast_group: the server's data connection (3.0+, else None).
    """

    app_name: str
    app_version: Version
    natnet_version: Version
    clock_hz: int | None = None
    data_port: int | None = None
    multicast: bool | None = None
    multicast_group: str | None = None


@dataclass(frozen=True)
class Sender:
    """CONNECT or DISCOVERY (``id``): the client's name and versions; ``requested_version``:
    the bitstream version a NatNet 4 client asks for (None if absent or 0.0.0.0)."""

    id: MessageId
    name: str
    app_version: Version
    natnet_version: Version
    requested_version: Version | None = None


@dataclass(frozen=True)
class Echo:
    """ECHOREQUEST (``server_ticks`` None) or ECHORESPONSE: the client's ``stamp`` as sent,
    and the server's clock ticks when it answered."""

    stamp: int
    server_ticks: int | None = None


@dataclass(frozen=True)
class Text:
    """REQUEST, MESSAGESTRING, UNRECOGNIZED_REQUEST or an empty request (KEEPALIVE, ...)."""

    id: MessageId
    text: str = ""


@dataclass(frozen=True)
class Response:
    """RESPONSE to a REQUEST: raw ``payload``; read it as the request implies."""

    payload: bytes

    @property
    def as_int(self) -> int | None:
        return struct.unpack("<i", self.payload)[0] if len(self.payload) == 4 else None

    @property
    def as_float(self) -> float | None:
        return struct.unpack("<f", self.payload)[0] if len(self.payload) == 4 else None

    @property
    def text(self) -> str:
        return self.payload.split(b"\0", 1)[0].decode("utf-8", errors="replace")


Message = ServerInfo | Sender | Echo | Text | Response | MocapFrame | ModelDefinitions


def decode_message(data: bytes | memoryview, version: Version | None,
                   limits: FrameLimits = DEFAULT_LIMITS) -> Message:
    """Any NatNet message. Frames and model definitions need the stream's ``version``
    (PacketError "no_version" without one: the bytes cannot be read); the rest do not.
    Frames over ``limits`` are refused (PacketError "oversized")."""
    mid, payload = split_message(data)
    m = MessageId(mid)
    if m in (MessageId.FRAMEOFDATA, MessageId.MODELDEF):
        if version is None:
            raise PacketError("no_version", f"{m.name} before the NatNet version is known")
        if m == MessageId.FRAMEOFDATA:
            return decode_frame(payload, version, limits)
        return decode_modeldef(payload, version)
    if m == MessageId.SERVERINFO:
        return decode_server_info(payload)
    if m in (MessageId.CONNECT, MessageId.DISCOVERY):
        return decode_sender(m, payload)
    if m in (MessageId.ECHOREQUEST, MessageId.ECHORESPONSE):
        r = Reader(payload, what=m.name)
        stamp = r.uint64("client stamp")
        ticks = r.uint64("server ticks") if m == MessageId.ECHORESPONSE else None
        r.done(m.name)
        return Echo(stamp, ticks)
    if m == MessageId.RESPONSE:
        return Response(bytes(payload))
    text = bytes(payload).split(b"\0", 1)[0].decode("utf-8", errors="replace")
    return Text(m, text)


def decode_server_info(payload: bytes | memoryview) -> ServerInfo:
    r = Reader(payload, what="server info")
    name = r.fixed_string(NAME_BYTES, "application name")
    app, natnet = Version(*r.bytes(4, "version")), Version(*r.bytes(4, "NatNet version"))
    if r.remaining < 15:
        r.done("server info")  # a pre-3.0 server: no clock and connection info
        return ServerInfo(name, app, natnet)
    clock_hz = r.uint64("clock frequency")
    port = r.bytes(2, "data port")
    multicast = r.bytes(1, "multicast flag")[0] != 0
    group = socket.inet_ntoa(r.bytes(4, "multicast group"))
    r.done("server info")
    return ServerInfo(name, app, natnet, clock_hz, int.from_bytes(port, "little"), multicast,
                      group)


def decode_sender(mid: MessageId, payload: bytes | memoryview) -> Sender:
    r = Reader(payload, what=mid.name)
    name = r.fixed_string(NAME_BYTES, "client name")
    app, natnet = Version(*r.bytes(4, "version")), Version(*r.bytes(4, "NatNet version"))
    requested = None
    if r.remaining >= 5:
        r.bytes(1, "subscribed data only")
        v = Version(*r.bytes(4, "bitstream version"))
        requested = v if any(v) else None
    return Sender(mid, name, app, natnet, requested)

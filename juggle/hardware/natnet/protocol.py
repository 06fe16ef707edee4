"""NatNet protocol basics: message ids, versions, ports, the message header, errors.

Every NatNet message is ``uint16 id, uint16 size`` (little-endian) followed by ``size`` bytes of
payload. The server listens for commands on the command port (1510) and streams frames of data
from the data port (1511), to the multicast group 239.255.42.99 or unicast to each client. The
payload layouts depend on the NatNet version the server streams (its SERVERINFO reply says
which), so the decoders take a :class:`Version`. The errors live in
:mod:`~juggle.hardware.natnet.errors` and are re-exported here.
"""

from __future__ import annotations

import enum
import struct
from typing import NamedTuple

from juggle.hardware.natnet.errors import NatNetError, PacketError, malformed, truncated

COMMAND_PORT = 1510
DATA_PORT = 1511
MULTICAST_GROUP = "239.255.42.99"
MAX_PAYLOAD = 0xFFFF  # the size field is 16 bits: no message is longer than 4 + 65535 bytes
HEADER = struct.Struct("<HH")


class MessageId(enum.IntEnum):
    """The message ids of NatNet 3.x and 4.x."""

    CONNECT = 0
    SERVERINFO = 1
    REQUEST = 2
    RESPONSE = 3
    REQUEST_MODELDEF = 4
    MODELDEF = 5
    REQUEST_FRAMEOFDATA = 6
    FRAMEOFDATA = 7
    MESSAGESTRING = 8
    DISCONNECT = 9
    KEEPALIVE = 10
    DISCONNECT_BY_TIMEOUT = 11
    ECHOREQUEST = 12
    ECHORESPONSE = 13
    DISCOVERY = 14
    UNRECOGNIZED_REQUEST = 100


KNOWN_IDS = frozenset(int(m) for m in MessageId)


class Version(NamedTuple):
    """A NatNet or application version ``major.minor.revision.build``; compares as a tuple,
    so ``version >= (4, 1)`` reads as "4.1 or later"."""

    major: int
    minor: int = 0
    revision: int = 0
    build: int = 0

    def __str__(self) -> str:
        return ".".join(map(str, self))

    @classmethod
    def parse(cls, text: str) -> Version:
        """``"3.0"`` or ``"4.1.0.0"`` to a version (NatNetError if it is not one)."""
        parts = text.strip().split(".")
        try:
            numbers = [int(p) for p in parts]
        except ValueError:
            numbers = []
        if not 1 <= len(numbers) <= 4 or any(not 0 <= n <= 255 for n in numbers):
            raise NatNetError(f"NatNet version {text!r}: expected 1 to 4 numbers 0-255 "
                              "separated by dots, e.g. '3.0' or '4.1.0.0'")
        return cls(*numbers)


NATNET_3 = Version(3, 0, 0, 0)  # what the lab's Motive 2.1 streams (the fixtures)
__all__ = ["COMMAND_PORT", "DATA_PORT", "HEADER", "KNOWN_IDS", "MAX_PAYLOAD", "MULTICAST_GROUP",
           "NATNET_3", "MessageId", "NatNetError", "PacketError", "Version", "malformed",
           "pack_message", "split_message", "truncated"]


def split_message(data: bytes | memoryview) -> tuple[int, memoryview]:
    """(message id, payload) of one datagram; PacketError if it is cut short or too long for
    its header (``foreign`` for an id that NatNet does not use)."""
    view = memoryview(data)
    if len(view) < HEADER.size:
        raise truncated(f"datagram of {len(view)} bytes: shorter than the 4-byte header")
    mid, size = HEADER.unpack_from(view, 0)
    if mid not in KNOWN_IDS:
        raise PacketError("foreign", f"message id {mid} is not a NatNet message")
    body = len(view) - HEADER.size
    if size > body:
        raise truncated(f"message {MessageId(mid).name}: header says {size} payload bytes, "
                        f"the datagram has {body}")
    if size < body:
        raise malformed(f"message {MessageId(mid).name}: header says {size} payload bytes, "
                        f"the datagram has {body} (trailing bytes)")
    return mid, view[HEADER.size:]


def pack_message(mid: int, payload: bytes = b"") -> bytes:
    """A message: header and payload (NatNetError if the payload exceeds 65535 bytes)."""
    if len(payload) > MAX_PAYLOAD:
        raise NatNetError(f"message {mid}: payload of {len(payload)} bytes exceeds "
                          f"{MAX_PAYLOAD} (the size field is 16 bits)")
    return HEADER.pack(mid, len(payload)) + payload

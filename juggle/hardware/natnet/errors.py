"""Errors of the NatNet layer: one family under :class:`NatNetError`.

- :class:`NatNetError`: configuration and connection problems (a bad version string, a socket
  that cannot be bound, a client used before it is open).
- :class:`ConnectTimeoutError`: the server did not answer CONNECT; names it and the wait.
- :class:`PacketError`: a datagram that is not a well-formed NatNet message. The decoders raise
  it; the receiver counts and skips it by ``kind`` and never lets it out.
"""

from __future__ import annotations

from juggle.errors import JuggleError

PACKET_ERROR_KINDS = ("truncated", "malformed", "foreign", "no_version", "oversized",
                      "unsolicited")


class NatNetError(JuggleError):
    """Root of the NatNet errors."""


class ConnectTimeoutError(NatNetError, TimeoutError):
    """No SERVERINFO came back. Attributes: server (address, port); waited [s]."""

    def __init__(self, server: tuple[str, int], waited: float) -> None:
        super().__init__(f"NatNet server {server[0]}:{server[1]} did not answer CONNECT "
                         f"within {waited:.1f} s (is Motive streaming, and to this address?)")
        self.server = server
        self.waited = waited


class PacketError(NatNetError):
    """A malformed datagram; ``kind`` is one of :data:`PACKET_ERROR_KINDS`: ``truncated``
    (shorter than its header or its counts say), ``malformed`` (inconsistent), ``foreign``
    (not a NatNet message id), ``no_version`` (a frame before the NatNet version is known),
    ``oversized`` (more marker sets, markers or rigid bodies than :class:`~juggle.hardware.
    natnet.decode.FrameLimits` allow: refused before the rest is decoded), ``unsolicited`` (a
    SERVERINFO that answers no CONNECT of this client)."""

    def __init__(self, kind: str, message: str) -> None:
        super().__init__(message)
        self.kind = kind


def truncated(message: str) -> PacketError:
    return PacketError("truncated", message)


def malformed(message: str) -> PacketError:
    return PacketError("malformed", message)


def oversized(message: str) -> PacketError:
    return PacketError("oversized", message)

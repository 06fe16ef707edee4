"""CAN frames as fixed records of the shared-memory bus: the layout, encode and decode.

A frame is one 40-byte record of :data:`FRAME` (aligned; every field is read and written in
one access):

========================  =====================================================================
``seq``, ``t``            the ring's sequence number (1, 2, ... per node) and the frame's
                          timestamp [s, ``time.time()`` epoch], as every channel record has
``mono``                  the sender's ``time.monotonic_ns()`` at the send [ns]: the order in
                          which a reader merges the rings of the nodes (one clock machine-wide)
``arbitration_id``        11-bit (standard) or 29-bit (extended) identifier
``dlc``                   0..8; of a remote frame, the length it requests
``flags``                 :data:`EXTENDED` | :data:`REMOTE` | :data:`ERROR`
``node``                  the sending node's index on the bus
``data``                  the 8 data bytes as one little-endian uint64 (byte i in bits 8i..8i+7;
                          bytes past ``dlc`` are zero)
========================  =====================================================================

:data:`RECORD` is the same layout as a ``struct`` (the bus's per-frame path, see
:mod:`~juggle.hardware.canbus.rings`); :func:`encode` and :func:`decode` are the numpy one,
for tools reading the rings' records.

Only classic CAN 2.0 frames: CAN FD (``is_fd``, up to 64 bytes) is refused, as is a frame the
wire could not carry (checks as python-can's ``Message(check=True)``).
"""

from __future__ import annotations

import struct

import numpy as np
from can import Message

from juggle.errors import JuggleError
from juggle.ipc import record_dtype

EXTENDED = 0x01  # flags: 29-bit identifier
REMOTE = 0x02  # flags: remote transmission request (no data)
ERROR = 0x04  # flags: an error frame (as python-can's is_error_frame)

MAX_STANDARD_ID = 0x7FF
MAX_EXTENDED_ID = 0x1FFF_FFFF

FRAME = record_dtype([
    ("mono", np.int64),
    ("arbitration_id", np.uint32),
    ("dlc", np.uint8),
    ("flags", np.uint8),
    ("node", np.uint8),
    ("data", np.uint64),
])

RECORD = struct.Struct("<QdqIBBBxQ")  # FRAME's bytes, field by field (the rings' fast path)


class FrameError(JuggleError, ValueError):
    """A message this bus cannot carry (the message names the field and its value)."""


def pack(msg: Message) -> tuple[int, int, int, int]:
    """``(arbitration_id, dlc, flags, data)`` of ``msg`` as stored in a :data:`FRAME` record.

    Raises :class:`FrameError` for CAN FD, an identifier out of its range, ``dlc`` outside
    0..8, data whose length is not ``dlc`` (data frames) or any data (remote frames), and a
    frame marked both remote and error."""
    if msg.is_fd:
        raise FrameError("CAN FD frames are not supported (classic CAN 2.0 only: is_fd=False)")
    arb = msg.arbitration_id
    top = MAX_EXTENDED_ID if msg.is_extended_id else MAX_STANDARD_ID
    if not 0 <= arb <= top:
        kind = "an extended" if msg.is_extended_id else "a standard"
        raise FrameError(f"arbitration_id {arb:#x} out of range for {kind} id "
                         f"(0..{top:#x})")
    dlc = msg.dlc
    if not 0 <= dlc <= 8:
        raise FrameError(f"dlc {dlc} out of range (0..8)")
    data = bytes(msg.data or b"")
    flags = ((EXTENDED if msg.is_extended_id else 0) | (REMOTE if msg.is_remote_frame else 0)
             | (ERROR if msg.is_error_frame else 0))
    if msg.is_remote_frame:
        if msg.is_error_frame:
            raise FrameError("a frame cannot be both a remote and an error frame")
        if data:
            raise FrameError(f"a remote frame carries no data (got {len(data)} bytes)")
    elif len(data) != dlc:
        raise FrameError(f"dlc {dlc} but {len(data)} data bytes (they must match)")
    return arb, dlc, flags, int.from_bytes(data, "little")


def encode(msg: Message, out: np.ndarray, node: int, mono: int) -> None:
    """Write ``msg`` into the one-record array ``out`` (of :data:`FRAME`; ``seq`` and ``t``
    are the ring's to set at publication). ``node``: the sender; ``mono`` [ns]: its
    ``time.monotonic_ns()``."""
    arb, dlc, flags, data = pack(msg)
    out[0] = (0, 0.0, mono, arb, dlc, flags, node, data)


def unpack(arb: int, dlc: int, flags: int, data: int, timestamp: float, channel: str | None,
           is_rx: bool = True) -> Message:
    """The :class:`can.Message` of a record's fields (the inverse of :func:`pack`)."""
    remote = bool(flags & REMOTE)
    return Message(
        timestamp=timestamp,
        arbitration_id=arb,
        is_extended_id=bool(flags & EXTENDED),
        is_remote_frame=remote,
        is_error_frame=bool(flags & ERROR),
        channel=channel,
        dlc=dlc,
        data=None if remote else data.to_bytes(8, "little")[:dlc],
        is_rx=is_rx,
    )


def decode(record: np.void, channel: str | None = None, is_rx: bool = True) -> Message:
    """The :class:`can.Message` of one :data:`FRAME` record (its ``t`` is the timestamp)."""
    return unpack(int(record["arbitration_id"]), int(record["dlc"]), int(record["flags"]),
                  int(record["data"]), float(record["t"]), channel, is_rx)

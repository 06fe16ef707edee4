"""The packet handler behind the client: datagrams in, marker frames out, never an exception.

:class:`Receiver` holds what decoding needs between datagrams (the NatNet version and clock
frequency from SERVERINFO, or a configured version; the latest model definitions; clock
synchronisation from echo replies) and counts every datagram it drops, by reason. It does no
I/O, so tests feed it captured or mutated packets directly.

What a datagram cannot do: switch the NatNet version unasked (a SERVERINFO is taken only as
the answer to this client's own CONNECT, see :meth:`Receiver.expect_server_info`, or as the
first one of a receiver that has no version yet; any other is counted ``unsolicited``), make
one frame's decode unbounded (:class:`~juggle.hardware.natnet.decode.FrameLimits`, counted
``oversized``), or turn a corrupt frame number into millions of missed frames (a jump no
stream can make in the time since the last frame is a ``reset``).
"""

from __future__ import annotations

import collections
import enum
import math
from dataclasses import dataclass, fields

import numpy as np

from juggle.hardware.natnet.decode import DEFAULT_LIMITS, FrameLimits
from juggle.hardware.natnet.frame import FRAME_MODELS_CHANGED, MocapFrame
from juggle.hardware.natnet.messages import (
    Echo,
    Response,
    ServerInfo,
    Text,
    decode_message,
)
from juggle.hardware.natnet.modeldef import ModelDefinitions
from juggle.hardware.natnet.protocol import PacketError, Version

# A frame up to this many numbers behind the last one is late (reordered or duplicated) and
# dropped; further behind, Motive has restarted its count (new take, looped playback) and it is
# delivered. Small, so that one corrupt frame number ahead costs at most this many frames.
REORDER_WINDOW = 16
ECHO_WINDOW = 16  # clock synchronisation keeps the fastest of the last 16 echo round trips
# A frame number further ahead than a stream of MAX_FRAME_RATE_HZ could have counted in the
# time since the last frame (plus FRAME_GAP_SLACK) is a reset of the count, or corrupt: it is
# delivered and counted as a reset, its gap not as missed frames. 1000 Hz: the fastest
# OptiTrack cameras (Prime 13W/x 13 at full frame, per OptiTrack's camera specifications).
MAX_FRAME_RATE_HZ = 1000.0
FRAME_GAP_SLACK = 64
SERVERINFO_WINDOW = 2.0  # [s] after a CONNECT in which a SERVERINFO is taken as its answer


class MarkerSource(enum.StrEnum):
    """Which markers of a frame a :class:`MarkerFrame` carries."""

    UNLABELED = "unlabeled"  # labeled list, model id 0, not occluded: loose markers (balls)
    LABELED = "labeled"  # the whole labeled list, not occluded
    OTHER = "other"  # the legacy "other markers" list


@dataclass(frozen=True)
class MarkerFrame:
    """One received frame, reduced to what the mocap process needs.

    Attributes:
        frame_number: Motive's frame counter. markers: (M, 3) [m] in Motive's frame (convert
            with :meth:`in_world`), finite rows only. t_received: local time of arrival [s]
            (the client's clock).
        timestamp: Motive's frame time [s]. latency: mid-exposure to transmit [s] (NaN if
            unknown). software_latency: camera data received to transmit [s] (NaN if unknown).
        t_exposure: estimated local time [s] of the cameras' mid-exposure: through echo clock
            synchronisation if the client pings, else ``t_received - latency`` (which misses
            the network transit, well under a millisecond on a switched LAN), else t_received.
        frame: the whole decoded frame.
    """

    frame_number: int
    markers: np.ndarray
    t_received: float
    timestamp: float
    latency: float
    software_latency: float
    t_exposure: float
    frame: MocapFrame

    def in_world(self, transform: np.ndarray) -> np.ndarray:
        """(M, 3) [m] the markers through a (4, 4) capture-to-world transform, e.g.
        :func:`juggle.io.takes.world_transform` (up axis, yaw, offset) as for Motive takes."""
        r, d = transform[:3, :3], transform[:3, 3]
        return self.markers @ r.T + d


# the counters of ReceiverCounts that are datagrams skipped, one per reason
REJECT_REASONS = ("truncated", "malformed", "foreign", "no_version", "out_of_order",
                  "oversized", "unsolicited", "internal")


@dataclass(frozen=True)
class ReceiverCounts:
    """Datagrams handled, by outcome. ``frames`` are delivered; the rest were skipped:
    ``truncated`` (shorter than their header or a count says), ``malformed`` (inconsistent
    content), ``foreign`` (not NatNet, or not from the server), ``no_version`` (frames before
    the NatNet version was known), ``out_of_order`` (at most REORDER_WINDOW numbers behind
    the last frame delivered, or equal to it), ``oversized`` (frames over the receiver's
    :class:`~juggle.hardware.natnet.decode.FrameLimits`), ``unsolicited`` (a SERVERINFO that
    answers no CONNECT of this client: ignored, the version stays).
    ``internal``: datagrams that raised an unexpected exception in the decoder (a bug to
    report; they are skipped too). ``missed``: frame numbers skipped between delivered frames.
    ``resets``: delivered frames whose number jumped back (a restarted count) or further ahead
    than the stream can have counted since the last frame (see MAX_FRAME_RATE_HZ); their gaps
    are not missed frames. ``other``: non-frame messages handled."""

    datagrams: int = 0
    frames: int = 0
    truncated: int = 0
    malformed: int = 0
    foreign: int = 0
    no_version: int = 0
    out_of_order: int = 0
    oversized: int = 0
    unsolicited: int = 0
    internal: int = 0
    missed: int = 0
    resets: int = 0
    other: int = 0

    @property
    def dropped(self) -> int:
        """Datagrams skipped, for any reason."""
        return sum(getattr(self, k) for k in REJECT_REASONS)

    @property
    def rejected(self) -> dict[str, int]:
        """The skipped datagrams by reason (the non-zero ones), for status lines."""
        return {k: v for k in REJECT_REASONS if (v := getattr(self, k))}


class Receiver:
    """Decodes datagrams into :class:`MarkerFrame` values.

    Args:
        version: the NatNet version to decode frames with until the answer to a CONNECT says
            otherwise (None: drop frames until a SERVERINFO arrives; the first one is taken).
        source: which markers to deliver.
        server: accept datagrams only from this IPv4 address (None: from anyone).
        limits: the most one frame may carry (frames over it are dropped, ``oversized``).
    """

    def __init__(self, version: Version | None = None,
                 source: MarkerSource = MarkerSource.UNLABELED,
                 server: str | None = None, limits: FrameLimits = DEFAULT_LIMITS) -> None:
        self.version = version
        self.limits = limits
        self.source = MarkerSource(source)
        self.server = server
        self.server_info: ServerInfo | None = None
        self.model_definitions: ModelDefinitions | None = None
        self.models_changed = False  # a frame said so: the client re-requests MODELDEF
        self.messages: collections.deque = collections.deque(maxlen=32)  # Text, Response
        self.last_error = ""
        self._counts = {f.name: 0 for f in fields(ReceiverCounts)}
        self._last_frame: int | None = None
        self._last_frame_t = 0.0
        # a SERVERINFO is taken until this local time [s]; a receiver without a version
        # takes the first one whenever it comes
        self._expect_info_until = math.inf if version is None else -math.inf
        self._echoes: collections.deque = collections.deque(maxlen=ECHO_WINDOW)

    @property
    def counts(self) -> ReceiverCounts:
        return ReceiverCounts(**self._counts)

    @property
    def clock_hz(self) -> float | None:
        info = self.server_info
        return float(info.clock_hz) if info is not None and info.clock_hz else None

    def expect_server_info(self, now: float, window: float = SERVERINFO_WINDOW) -> None:
        """A CONNECT was sent at local time ``now`` [s]: take a SERVERINFO (and the NatNet
        version it names) that arrives within ``window`` [s]; the first one ends the wait."""
        self._expect_info_until = now + window

    def handle(self, data: bytes | memoryview, t_received: float,
               sender: tuple[str, int] | None = None) -> MarkerFrame | None:
        """Handle one datagram received at ``t_received`` [s] from ``sender``; returns the
        frame it carried, or None (another message, or a dropped datagram, counted)."""
        c = self._counts
        c["datagrams"] += 1
        try:
            if self.server is not None and sender is not None and sender[0] != self.server:
                raise PacketError("foreign", f"datagram from {sender[0]}, not the server "
                                  f"{self.server}")
            msg = decode_message(data, self.version, self.limits)
            if isinstance(msg, MocapFrame):
                return self._frame(msg, t_received)
            if isinstance(msg, ServerInfo) and not t_received <= self._expect_info_until:
                raise PacketError("unsolicited", f"SERVERINFO (NatNet {msg.natnet_version}) "
                                  "that answers no CONNECT: ignored")
            c["other"] += 1
            self._message(msg, t_received)
        except PacketError as exc:
            c[exc.kind if exc.kind in c else "malformed"] += 1
            self.last_error = str(exc)
        except Exception as exc:  # a decoder bug must not stop the mocap process: count it
            c["internal"] += 1
            self.last_error = f"{type(exc).__name__}: {exc}"
        return None

    def _message(self, msg: object, t_received: float) -> None:
        if isinstance(msg, ServerInfo):
            self.server_info = msg
            self.version = msg.natnet_version
            self._expect_info_until = -math.inf
        elif isinstance(msg, ModelDefinitions):
            self.model_definitions = msg
            self.models_changed = False
        elif isinstance(msg, Echo) and msg.server_ticks is not None:
            t_sent = msg.stamp * 1e-9
            if 0 <= t_received - t_sent < 10.0:
                self._echoes.append((t_received - t_sent, 0.5 * (t_sent + t_received),
                                     msg.server_ticks))
        elif isinstance(msg, Text | Response):
            self.messages.append(msg)

    def _frame(self, frame: MocapFrame, t_received: float) -> MarkerFrame | None:
        c, n = self._counts, frame.frame_number
        last = self._last_frame
        if last is not None and 0 <= last - n <= REORDER_WINDOW:
            c["out_of_order"] += 1
            self.last_error = f"frame {n} after frame {last}"
            return None
        if last is not None:
            gap = n - last - 1
            reachable = (t_received - self._last_frame_t) * MAX_FRAME_RATE_HZ + FRAME_GAP_SLACK
            if n < last or not gap <= reachable:  # a restarted or corrupt count
                c["resets"] += 1
                self.last_error = f"frame number {n} after {last}: a reset of the count"
            else:
                c["missed"] += gap
        self._last_frame, self._last_frame_t = n, t_received
        c["frames"] += 1
        if frame.timing.params & FRAME_MODELS_CHANGED:
            self.models_changed = True
        hz = self.clock_hz
        latency = frame.timing.system_latency(hz)
        return MarkerFrame(n, self._markers(frame), t_received, frame.timing.timestamp, latency,
                           frame.timing.software_latency(hz),
                           self._exposure(frame, t_received, latency, hz), frame)

    def _markers(self, frame: MocapFrame) -> np.ndarray:
        if self.source == MarkerSource.UNLABELED:
            m = frame.unlabeled_markers()
        elif self.source == MarkerSource.LABELED:
            m = frame.labeled_markers()
        else:
            m = frame.other_markers
        finite = np.isfinite(m).all(axis=1)
        return m if finite.all() else m[finite]

    def _exposure(self, frame: MocapFrame, t_received: float, latency: float,
                  hz: float | None) -> float:
        mid = frame.timing.mid_exposure
        if self._echoes and hz and mid is not None:
            _, t_local, ticks = min(self._echoes)  # the fastest round trip
            return t_local + (mid - ticks) / hz
        return t_received - latency if math.isfinite(latency) else t_received

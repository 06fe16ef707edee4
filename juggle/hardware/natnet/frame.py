"""One NatNet frame of mocap data (FRAMEOFDATA) as values, in Motive's frame and units.

Positions are in Motive's streaming coordinates: metres, Y up by default (Motive's streaming
setting "Up Axis"); convert with :func:`juggle.io.takes.world_transform` like a Motive CSV
take. Labeled markers are one structured array (:data:`LABELED_DTYPE`) rather than objects,
so that a frame decodes in tens of microseconds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# One labeled marker as streamed from NatNet 3.0 on (26 bytes, packed, little-endian):
# id = model id << 16 | marker id; params: the LABELED_* bits; residual [m].
LABELED_DTYPE = np.dtype([("id", "<i4"), ("pos", "<f4", (3,)), ("size", "<f4"),
                          ("params", "<i2"), ("residual", "<f4")])
LABELED_OCCLUDED = 0x01
LABELED_PC_SOLVED = 0x02  # point cloud solved
LABELED_MODEL_SOLVED = 0x04
LABELED_HAS_MODEL = 0x08
LABELED_UNLABELED = 0x10
LABELED_ACTIVE = 0x20
FRAME_RECORDING = 0x01  # frame params: Motive is recording
FRAME_MODELS_CHANGED = 0x02  # frame params: the tracked models changed (re-request MODELDEF)


@dataclass(frozen=True)
class MarkerSet:
    """A named marker set: ``positions`` (n, 3) [m], in the order of its description."""

    name: str
    positions: np.ndarray


@dataclass(frozen=True)
class RigidBody:
    """A rigid body's pose: ``position`` (3,) [m], ``orientation`` (4,) quaternion
    (qx, qy, qz, qw); ``mean_error`` [m] (NaN before NatNet 2.0); ``valid``: tracked this frame.
    ``markers`` (n, 3) [m]: its markers, streamed only before NatNet 3.0 (else (0, 3))."""

    id: int
    position: np.ndarray
    orientation: np.ndarray
    mean_error: float
    valid: bool
    markers: np.ndarray


@dataclass(frozen=True)
class Skeleton:
    """A skeleton: its bones as rigid bodies."""

    id: int
    rigid_bodies: tuple[RigidBody, ...]


@dataclass(frozen=True)
class Asset:
    """A NatNet 4.1+ asset (e.g. a trained markerset): rigid bodies and markers (raw records)."""

    id: int
    rigid_bodies: tuple[RigidBody, ...]
    markers: np.ndarray  # LABELED_DTYPE records


@dataclass(frozen=True)
class Analog:
    """A force plate or a device (NI-DAQ): per channel, its samples this mocap frame."""

    id: int
    channels: tuple[np.ndarray, ...]


@dataclass(frozen=True)
class FrameTiming:
    """The frame's time stamps.

    Attributes:
        timecode, timecode_sub: SMPTE timecode (hours, minutes, seconds, frames packed one byte
            each, high to low) and subframe. timestamp: Motive's time of the frame [s].
        mid_exposure, data_received, transmit: server clock ticks (NatNet 3.0+, else None) at
            the cameras' mid-exposure, when Motive received the camera data, and when it sent
            the frame; :class:`~juggle.hardware.natnet.messages.ServerInfo` has the frequency.
        precision_s, precision_frac: NatNet 4.1+ precision time stamp (seconds, fraction of a
            second in units of 2^-32 s), else None. params: FRAME_* bits.
    """

    timecode: int
    timecode_sub: int
    timestamp: float
    mid_exposure: int | None
    data_received: int | None
    transmit: int | None
    precision_s: int | None
    precision_frac: int | None
    params: int

    def system_latency(self, clock_hz: float | None) -> float:
        """Mid-exposure to transmit [s] (NaN if unknown): what Motive adds to a frame's age."""
        if clock_hz is None or clock_hz <= 0 or self.transmit is None or \
                self.mid_exposure is None:
            return float("nan")
        return (self.transmit - self.mid_exposure) / clock_hz

    def software_latency(self, clock_hz: float | None) -> float:
        """Camera data received to transmit [s] (NaN if unknown): Motive's processing time."""
        if clock_hz is None or clock_hz <= 0 or self.transmit is None or \
                self.data_received is None:
            return float("nan")
        return (self.transmit - self.data_received) / clock_hz

    def timecode_text(self) -> str:
        """The timecode as ``HH:MM:SS:FF.S`` (how the NatNet sample client prints it)."""
        t = self.timecode
        h, m, s, f = (t >> 24) & 0xFF, (t >> 16) & 0xFF, (t >> 8) & 0xFF, t & 0xFF
        return f"{h:02d}:{m:02d}:{s:02d}:{f:02d}.{self.timecode_sub}"


@dataclass(frozen=True)
class MocapFrame:
    """One frame of data.

    Attributes:
        frame_number: Motive's frame counter. marker_sets: named marker sets (with Motive's
            special set ``all``). other_markers: (M, 3) [m] the legacy "other"/unlabeled list.
        rigid_bodies, skeletons, assets (NatNet 4.1+, else empty). labeled: LABELED_DTYPE
            records (every labeled and unlabeled marker; model id 0 means unlabeled).
        force_plates, devices: analog data. timing: time stamps.
    """

    frame_number: int
    marker_sets: tuple[MarkerSet, ...]
    other_markers: np.ndarray
    rigid_bodies: tuple[RigidBody, ...]
    skeletons: tuple[Skeleton, ...]
    assets: tuple[Asset, ...]
    labeled: np.ndarray
    force_plates: tuple[Analog, ...]
    devices: tuple[Analog, ...]
    timing: FrameTiming

    @property
    def model_ids(self) -> np.ndarray:
        """(L,) model id of each labeled-list marker (0: unlabeled)."""
        return (self.labeled["id"].astype(np.int64) >> 16) & 0xFFFF

    @property
    def marker_ids(self) -> np.ndarray:
        """(L,) marker id of each labeled-list marker within its model."""
        return self.labeled["id"].astype(np.int64) & 0xFFFF

    def unlabeled_markers(self) -> np.ndarray:
        """(U, 3) [m] the labeled-list markers of model 0 that are not occluded: the balls."""
        keep = (self.model_ids == 0) & ((self.labeled["params"] & LABELED_OCCLUDED) == 0)
        return self.labeled["pos"][keep].astype(float)

    def labeled_markers(self) -> np.ndarray:
        """(L', 3) [m] every labeled-list marker that is not occluded."""
        keep = (self.labeled["params"] & LABELED_OCCLUDED) == 0
        return self.labeled["pos"][keep].astype(float)

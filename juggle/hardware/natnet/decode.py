"""Decode a FRAMEOFDATA payload for a given NatNet version (2.x to 4.x).

Layout, in order (``count`` is an int32; from NatNet 4.1 on every count is followed by an int32
byte count of its section, which is checked):

- int32 frame number
- marker sets: count, then per set a cstring name, int32 n, n x 3 float32
- legacy "other" markers: count, count x 3 float32
- rigid bodies: count, then per body int32 id, 3f position, 4f quaternion (qx qy qz qw);
  before 3.0 its markers (int32 n, n x 3f, and from 2.0 n x int32 ids, n x f32 sizes); from
  2.0 f32 mean error; from 2.6 int16 params (bit 0: tracking valid)
- skeletons (2.1+): count, then per skeleton int32 id, int32 n, n rigid bodies
- assets (4.1+): count, then per asset int32 id, rigid bodies (int32 n, n x (int32 id, 3f,
  4f, f32 error, int16 params)), markers (int32 n, n x labeled marker of 3.0)
- labeled markers (2.3+): count, then int32 id, 3f, f32 size, int16 params (2.6+), f32
  residual (3.0+)
- force plates (2.9+), devices (2.11+): count, then per item int32 id, int32 channels, per
  channel int32 n and n x f32
- uint32 timecode, uint32 subframe; timestamp (float64 from 2.7, float32 before); 3.0+: uint64
  mid-exposure, data-received and transmit ticks; 4.1+: uint32 precision seconds and fraction;
  int16 params; then an int32 end-of-data tag (optional here).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from juggle.hardware.natnet.errors import oversized
from juggle.hardware.natnet.frame import (
    LABELED_DTYPE,
    Analog,
    Asset,
    FrameTiming,
    MarkerSet,
    MocapFrame,
    RigidBody,
    Skeleton,
)
from juggle.hardware.natnet.protocol import Version, malformed
from juggle.hardware.natnet.reader import Reader

_EMPTY3 = np.zeros((0, 3))
_ASSET_RB_DTYPE = np.dtype([("id", "<i4"), ("pos", "<f4", (3,)), ("quat", "<f4", (4,)),
                            ("error", "<f4"), ("params", "<i2")])
_LABELED_2_6 = np.dtype([("id", "<i4"), ("pos", "<f4", (3,)), ("size", "<f4"),
                         ("params", "<i2")])
_LABELED_2_3 = np.dtype([("id", "<i4"), ("pos", "<f4", (3,)), ("size", "<f4")])


@dataclass(frozen=True)
class FrameLimits:
    """The most a frame may carry; a frame over any limit is refused (PacketError
    ``oversized``) when its count is read, before its items are decoded, so that one frame's
    decode is bounded (a valid 64 KB frame of 13,080 empty marker sets took 96 ms).

    Attributes: marker_sets, markers (per list: each marker set, the other markers, the
    labeled markers), rigid_bodies (per list: rigid bodies, skeletons' bones, assets' bodies),
    skeletons, assets, analog (force plates and devices together).
    """

    marker_sets: int = 64
    markers: int = 2048
    rigid_bodies: int = 128
    skeletons: int = 16
    assets: int = 16
    analog: int = 16

    def check(self, n: int, limit: int, what: str) -> None:
        if n > limit:
            raise oversized(f"frame: {n} {what}, more than the {limit} allowed")


DEFAULT_LIMITS = FrameLimits()


def decode_frame(payload: bytes | memoryview, version: Version,
                 limits: FrameLimits = DEFAULT_LIMITS) -> MocapFrame:
    """The frame in a FRAMEOFDATA payload (after the 4-byte header), decoded as ``version``
    streams it; PacketError if it is truncated, inconsistent or over ``limits``."""
    r = Reader(payload, what="frame")
    lim = limits
    sized = version >= (4, 1)
    frame_number = r.int32("frame number")
    sec = _section(r, 5, "marker sets", sized)
    lim.check(sec.n, lim.marker_sets, "marker sets")
    marker_sets = tuple(_marker_set(sec.r, lim) for _ in range(sec.n))
    sec.finish()
    sec = _section(r, 12, "other markers", sized)
    lim.check(sec.n, lim.markers, "other markers")
    other = sec.r.floats(3 * sec.n, "other markers").reshape(-1, 3)
    sec.finish()
    sec = _section(r, 32, "rigid bodies", sized)
    lim.check(sec.n, lim.rigid_bodies, "rigid bodies")
    rigid_bodies = tuple(_rigid_body(sec.r, version, lim) for _ in range(sec.n))
    sec.finish()
    skeletons: tuple[Skeleton, ...] = ()
    if version >= (2, 1):
        sec = _section(r, 8, "skeletons", sized)
        lim.check(sec.n, lim.skeletons, "skeletons")
        skeletons = tuple(_skeleton(sec.r, version, lim) for _ in range(sec.n))
        sec.finish()
    assets: tuple[Asset, ...] = ()
    if sized:
        sec = _section(r, 12, "assets", sized)
        lim.check(sec.n, lim.assets, "assets")
        assets = tuple(_asset(sec.r, lim) for _ in range(sec.n))
        sec.finish()
    labeled = np.zeros(0, dtype=LABELED_DTYPE)
    if version >= (2, 3):
        dtype = _labeled_dtype(version)
        sec = _section(r, dtype.itemsize, "labeled markers", sized)
        lim.check(sec.n, lim.markers, "labeled markers")
        labeled = _as_labeled(sec.r.records(dtype, sec.n, "labeled markers"))
        sec.finish()
    force_plates: tuple[Analog, ...] = ()
    if version >= (2, 9):
        sec = _section(r, 8, "force plates", sized)
        lim.check(sec.n, lim.analog, "force plates")
        force_plates = tuple(_analog(sec.r, "force plate") for _ in range(sec.n))
        sec.finish()
    devices: tuple[Analog, ...] = ()
    if version >= (2, 11):
        sec = _section(r, 8, "devices", sized)
        lim.check(sec.n, lim.analog, "devices")
        devices = tuple(_analog(sec.r, "device") for _ in range(sec.n))
        sec.finish()
    timing = _timing(r, version)
    if r.remaining >= 4:
        r.int32("end-of-data tag")
    if r.remaining:
        raise malformed(f"frame {frame_number}: {r.remaining} bytes after the end of the frame")
    return MocapFrame(frame_number, marker_sets, other, rigid_bodies, skeletons, assets,
                      labeled, force_plates, devices, timing)


class _Section:
    """A section's count and the reader of its items (a window of its byte count in 4.1+)."""

    __slots__ = ("n", "name", "r")

    def __init__(self, r: Reader, n: int, name: str) -> None:
        self.r, self.n, self.name = r, n, name

    def finish(self) -> None:
        self.r.done(self.name)


class _Unsized(_Section):
    def finish(self) -> None:
        pass


def _section(r: Reader, min_item: int, name: str, sized: bool) -> _Section:
    n = r.count(min_item, name)
    if not sized:
        return _Unsized(r, n, name)
    size = r.int32(f"{name} byte count")
    if size < n * min_item:
        raise malformed(f"frame: {name}: byte count {size} too small for {n} items")
    return _Section(r.window(size, name), n, name)


def _marker_set(r: Reader, lim: FrameLimits) -> MarkerSet:
    name = r.cstring("marker set name", limit=256)
    n = r.count(12, f"markers of set {name!r}")
    lim.check(n, lim.markers, f"markers in set {name!r}")
    return MarkerSet(name, r.floats(3 * n, "marker positions").reshape(-1, 3))


def _rigid_body(r: Reader, version: Version, lim: FrameLimits) -> RigidBody:
    rb_id = r.int32("rigid body id")
    pose = r.floats(7, "rigid body pose")
    markers = _EMPTY3
    if version < (3, 0):
        n = r.count(12, "rigid body markers")
        lim.check(n, lim.markers, "markers of a rigid body")
        markers = r.floats(3 * n, "rigid body markers").reshape(-1, 3)
        if version >= (2, 0):
            r.need(8 * n, "rigid body marker ids and sizes")
    error = r.float32("rigid body error") if version >= (2, 0) else float("nan")
    valid = bool(r.int16("rigid body params") & 0x01) if version >= (2, 6) else True
    return RigidBody(rb_id, pose[:3], pose[3:], error, valid, markers)


def _skeleton(r: Reader, version: Version, lim: FrameLimits) -> Skeleton:
    sk_id = r.int32("skeleton id")
    n = r.count(32, "skeleton bones")
    lim.check(n, lim.rigid_bodies, "bones of a skeleton")
    return Skeleton(sk_id, tuple(_rigid_body(r, version, lim) for _ in range(n)))


def _asset(r: Reader, lim: FrameLimits) -> Asset:
    asset_id = r.int32("asset id")
    n = r.count(_ASSET_RB_DTYPE.itemsize, "asset rigid bodies")
    lim.check(n, lim.rigid_bodies, "rigid bodies of an asset")
    rbs = r.records(_ASSET_RB_DTYPE, n, "asset rigid bodies")
    bodies = tuple(RigidBody(int(b["id"]), b["pos"].astype(float), b["quat"].astype(float),
                             float(b["error"]), bool(b["params"] & 1), _EMPTY3) for b in rbs)
    m = r.count(LABELED_DTYPE.itemsize, "asset markers")
    lim.check(m, lim.markers, "markers of an asset")
    return Asset(asset_id, bodies, r.records(LABELED_DTYPE, m, "asset markers"))


def _labeled_dtype(version: Version) -> np.dtype:
    if version >= (3, 0):
        return LABELED_DTYPE
    return _LABELED_2_6 if version >= (2, 6) else _LABELED_2_3


def _as_labeled(rec: np.ndarray) -> np.ndarray:
    if rec.dtype == LABELED_DTYPE:
        return rec
    out = np.zeros(rec.size, dtype=LABELED_DTYPE)
    for name in rec.dtype.names or ():
        out[name] = rec[name]
    out["residual"] = np.nan
    return out


def _analog(r: Reader, what: str) -> Analog:
    item_id = r.int32(f"{what} id")
    n = r.count(4, f"{what} channels", limit=4096)
    channels = []
    for _ in range(n):
        k = r.count(4, f"{what} samples")
        channels.append(r.floats(k, f"{what} samples"))
    return Analog(item_id, tuple(channels))


def _timing(r: Reader, version: Version) -> FrameTiming:
    timecode, sub = r.uint32("timecode"), r.uint32("subframe")
    timestamp = r.float64("timestamp") if version >= (2, 7) else r.float32("timestamp")
    mid = received = transmit = None
    if version >= (3, 0):
        mid, received = r.uint64("mid-exposure stamp"), r.uint64("data-received stamp")
        transmit = r.uint64("transmit stamp")
    prec_s = prec_frac = None
    if version >= (4, 1):
        prec_s, prec_frac = r.uint32("precision seconds"), r.uint32("precision fraction")
    params = r.int16("frame params")
    return FrameTiming(timecode, sub, timestamp, mid, received, transmit, prec_s, prec_frac,
                       params & 0xFFFF)

"""Model definitions (MODELDEF, the reply to REQUEST_MODELDEF): what the frames' items are.

Layout: int32 count, then per description an int32 type and (NatNet 4.1+) an int32 byte count:

- 0 marker set: cstring name, int32 n, n cstring marker names
- 1 rigid body: cstring name (2.0+), int32 id, int32 parent id, 3f offset, 4f orientation
  (4.2+); 3.0+: int32 n, n x 3f marker offsets, n x int32 active labels, n cstring names (4.0+)
- 2 skeleton: cstring name, int32 id, int32 n, n rigid body descriptions
- 3 force plate, 4 device (3.0+), 5 camera, 6 asset (4.1+): read to skip them; names kept

Without byte counts (before 4.1) an unknown type ends the decoding: ``complete`` is then False
and the descriptions read so far are kept.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from juggle.hardware.natnet.protocol import PacketError, Version
from juggle.hardware.natnet.reader import Reader

MARKER_SET, RIGID_BODY, SKELETON, FORCE_PLATE, DEVICE, CAMERA, ASSET = range(7)


@dataclass(frozen=True)
class MarkerSetDescription:
    name: str
    marker_names: tuple[str, ...]


@dataclass(frozen=True)
class RigidBodyDescription:
    """A rigid body: ``offset`` (3,) [m] from its parent, ``orientation`` (4,) (4.2+, else
    None), ``marker_offsets`` (n, 3) [m], active ``marker_labels``, ``marker_names`` (4.0+)."""

    name: str
    id: int
    parent_id: int
    offset: np.ndarray
    orientation: np.ndarray | None
    marker_offsets: np.ndarray
    marker_labels: tuple[int, ...]
    marker_names: tuple[str, ...]


@dataclass(frozen=True)
class SkeletonDescription:
    name: str
    id: int
    bones: tuple[RigidBodyDescription, ...]


@dataclass(frozen=True)
class ModelDefinitions:
    """The descriptions in one MODELDEF message; ``others``: (type, name) of force plates,
    devices, cameras and assets; ``complete``: every description was understood."""

    marker_sets: tuple[MarkerSetDescription, ...]
    rigid_bodies: tuple[RigidBodyDescription, ...]
    skeletons: tuple[SkeletonDescription, ...]
    others: tuple[tuple[int, str], ...]
    complete: bool = True


def decode_modeldef(payload: bytes | memoryview, version: Version) -> ModelDefinitions:
    """The model definitions in a MODELDEF payload (PacketError if malformed)."""
    r = Reader(payload, what="model definitions")
    n = r.count(8, "descriptions")
    sized = version >= (4, 1)
    sets: list[MarkerSetDescription] = []
    bodies: list[RigidBodyDescription] = []
    skeletons: list[SkeletonDescription] = []
    others: list[tuple[int, str]] = []
    for _ in range(n):
        kind = r.int32("description type")
        d = r.window(r.int32("description byte count"), "description") if sized else r
        if kind == MARKER_SET:
            name = d.cstring("marker set name")
            k = d.count(1, "marker names")
            sets.append(MarkerSetDescription(name, tuple(d.cstring("marker name")
                                                         for _ in range(k))))
        elif kind == RIGID_BODY:
            bodies.append(_rigid_body(d, version))
        elif kind == SKELETON:
            name, sk_id = d.cstring("skeleton name"), d.int32("skeleton id")
            k = d.count(20, "bones")
            skeletons.append(SkeletonDescription(name, sk_id, tuple(
                _rigid_body(d, version) for _ in range(k))))
        elif sized:  # the byte count says where it ends: skip it whatever its layout
            others.append((kind, _name_of_other(d, kind, version)))
            d.pos = d.end
        elif kind in (FORCE_PLATE, DEVICE, CAMERA) and version >= (3, 0):
            others.append((kind, _skip_other(d, kind, version)))
        else:
            return ModelDefinitions(tuple(sets), tuple(bodies), tuple(skeletons),
                                    tuple(others), complete=False)
        if sized:
            d.done("description")
    return ModelDefinitions(tuple(sets), tuple(bodies), tuple(skeletons), tuple(others))


def _rigid_body(r: Reader, version: Version) -> RigidBodyDescription:
    name = r.cstring("rigid body name") if version >= (2, 0) else ""
    rb_id, parent = r.int32("rigid body id"), r.int32("parent id")
    offset = r.floats(3, "rigid body offset")
    orientation = r.floats(4, "rigid body orientation") if version >= (4, 2) else None
    offsets = np.zeros((0, 3))
    labels: tuple[int, ...] = ()
    names: tuple[str, ...] = ()
    if version >= (3, 0):
        n = r.count(16, "rigid body markers")
        offsets = r.floats(3 * n, "marker offsets").reshape(-1, 3)
        labels = tuple(int(v) for v in r.records(np.dtype("<i4"), n, "marker labels"))
        if version >= (4, 0):
            names = tuple(r.cstring("marker name") for _ in range(n))
    return RigidBodyDescription(name, rb_id, parent, offset, orientation, offsets, labels,
                                names)


def _skip_other(r: Reader, kind: int, version: Version) -> str:
    """Read past a force plate, device, camera or asset description; returns its name."""
    if kind == FORCE_PLATE:
        r.int32("force plate id")
        name = r.cstring("serial number")
        r.need(4 * (2 + 3 + 144 + 12) + 8, "force plate geometry")
        k = r.count(1, "force plate channels")
        for _ in range(k):
            r.cstring("channel name")
        return name
    if kind == DEVICE:
        r.int32("device id")
        name = r.cstring("device name")
        r.cstring("serial number")
        r.need(8, "device types")
        for _ in range(r.count(1, "device channels")):
            r.cstring("channel name")
        return name
    if kind == CAMERA:
        name = r.cstring("camera name")
        r.need(28, "camera pose")
        return name
    name = r.cstring("asset name")
    r.need(8, "asset type and id")
    for _ in range(r.count(20, "asset rigid bodies")):
        _rigid_body(r, version)
    for _ in range(r.count(27, "asset markers")):
        r.cstring("marker name")
        r.need(22, "asset marker")
    return name


def _name_of_other(r: Reader, kind: int, version: Version) -> str:
    """The name of a description that has a byte count ("" if it cannot be read)."""
    try:
        return _skip_other(r, kind, version) if kind in (FORCE_PLATE, DEVICE, CAMERA,
                                                         ASSET) else ""
    except PacketError:
        return ""

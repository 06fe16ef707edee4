"""Foxglove 3D scene entities of a run: the arm, the setting, the balls, predictions, plans.

Pure builders from library values and log records to ``foxglove.messages`` values; positions
in the world frame [m] unless an entity is locked to a link frame. Colours by ball phase:
:data:`PHASE_RGBA`.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np
from foxglove.messages import (
    Color,
    CubePrimitive,
    CylinderPrimitive,
    FrameTransform,
    FrameTransforms,
    LinePrimitive,
    LinePrimitiveLineType,
    Point3,
    Pose,
    Quaternion,
    SceneEntity,
    SceneEntityDeletion,
    SceneEntityDeletionType,
    SceneUpdate,
    SpherePrimitive,
    TextPrimitive,
    Timestamp,
    Vector3,
)

from juggle.foxglove.geometry import WORLD, Shape
from juggle.tracking.ballistics import G
from juggle.tracking.phases import Phase

GRAVITY_Z = -G  # [m/s^2]
PHASE_RGBA: dict[Phase | None, tuple[float, float, float, float]] = {
    Phase.HELD_BY_HUMAN: (0.55, 0.35, 0.85, 1.0),
    Phase.FLIGHT_TO_ROBOT: (0.95, 0.55, 0.10, 1.0),
    Phase.HELD_BY_ROBOT: (0.20, 0.65, 0.30, 1.0),
    Phase.FLIGHT_TO_HUMAN: (0.15, 0.55, 0.95, 1.0),
    Phase.FELL_TO_GROUND: (0.50, 0.50, 0.50, 1.0),
    None: (0.80, 0.80, 0.80, 1.0),
}
TRUTH_RGBA = (1.0, 1.0, 1.0, 0.35)  # ground truth: a translucent shell around the estimate
UNIT = Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)
Vec = Sequence[float] | np.ndarray  # a point, size or colour: (3,) or (4,)


def stamp(t: float) -> Timestamp:
    """The run clock ``t`` [s] (>= 0) as a Foxglove time stamp."""
    ns = max(0, round(t * 1e9))
    return Timestamp(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)


def color(rgba: Vec) -> Color:
    return Color(r=float(rgba[0]), g=float(rgba[1]), b=float(rgba[2]), a=float(rgba[3]))


def pose(p: Vec, q: Vec | None = None) -> Pose:
    o = UNIT if q is None else Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]),
                                          w=float(q[3]))
    return Pose(position=Vector3(x=float(p[0]), y=float(p[1]), z=float(p[2])), orientation=o)


def point(p: Vec) -> Point3:
    return Point3(x=float(p[0]), y=float(p[1]), z=float(p[2]))


def _size(d: Vec) -> Vector3:
    return Vector3(x=float(d[0]), y=float(d[1]), z=float(d[2]))


def sphere(p: Vec, diameter: float, rgba: Vec) -> SpherePrimitive:
    return SpherePrimitive(pose=pose(p), size=_size((diameter,) * 3), color=color(rgba))


def _clear(t: float, ids: Iterable[str] = ()) -> list[SceneEntityDeletion]:
    """Deletions of the entities ``ids``, or of all of the topic's when there are none."""
    ids = list(ids)
    if not ids:
        return [SceneEntityDeletion(timestamp=stamp(t), type=SceneEntityDeletionType.All,
                                    id="")]
    return [SceneEntityDeletion(timestamp=stamp(t), type=SceneEntityDeletionType.MatchingId,
                                id=i) for i in ids]


# -- the arm --------------------------------------------------------------------------------

def arm_update(t: float, shapes: Iterable[Shape]) -> SceneUpdate:
    """The arm's shapes, one entity per link frame, locked to it (sent once: the frames
    move them)."""
    by_frame: dict[str, list[Shape]] = {}
    for s in shapes:
        by_frame.setdefault(s.frame, []).append(s)
    entities = []
    for frame, items in by_frame.items():
        cubes = [CubePrimitive(pose=pose(s.position, s.orientation), size=_size(s.size),
                               color=color(s.rgba)) for s in items if s.kind == "cube"]
        spheres = [SpherePrimitive(pose=pose(s.position, s.orientation), size=_size(s.size),
                                   color=color(s.rgba)) for s in items if s.kind == "sphere"]
        cylinders = [CylinderPrimitive(pose=pose(s.position, s.orientation), size=_size(s.size),
                                       bottom_scale=1.0, top_scale=1.0, color=color(s.rgba))
                     for s in items if s.kind == "cylinder"]
        entities.append(SceneEntity(timestamp=stamp(t), frame_id=frame, id=f"arm/{frame}",
                                    frame_locked=True, cubes=cubes, spheres=spheres,
                                    cylinders=cylinders))
    return SceneUpdate(entities=entities)


def link_transforms(t: float, frames: Sequence[str], positions: np.ndarray,
                    orientations: np.ndarray) -> FrameTransforms:
    """The link frames (B,) at world positions (B, 3) and orientations (B, 4) (x, y, z, w)."""
    ts = stamp(t)
    return FrameTransforms(transforms=[
        FrameTransform(timestamp=ts, parent_frame_id=WORLD, child_frame_id=f,
                       translation=Vector3(x=float(p[0]), y=float(p[1]), z=float(p[2])),
                       rotation=Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]),
                                           w=float(q[3])))
        for f, p, q in zip(frames, positions, orientations, strict=True)])


# -- the setting ----------------------------------------------------------------------------

def setting_update(t: float, workspace: np.ndarray, plane_z: float, target: Vec,
                   partner_min: Vec, partner_max: Vec) -> SceneUpdate:
    """The catch workspace (polygon (P, 2) on the catch plane z = ``plane_z``), the throw
    target and the partner's region (a box between its corners)."""
    ts = stamp(t)
    ring = [point((x, y, plane_z)) for x, y in np.asarray(workspace, dtype=float)]
    ws = SceneEntity(timestamp=ts, frame_id=WORLD, id="setting/workspace", lines=[
        LinePrimitive(type=LinePrimitiveLineType.LineLoop, pose=pose((0, 0, 0)), thickness=0.01,
                      scale_invariant=False, points=ring, color=color((0.2, 0.7, 0.3, 1.0)))])
    tg = SceneEntity(timestamp=ts, frame_id=WORLD, id="setting/throw_target",
                     spheres=[sphere(target, 0.08, (0.9, 0.3, 0.1, 0.8))])
    lo, hi = np.asarray(partner_min, dtype=float), np.asarray(partner_max, dtype=float)
    region = SceneEntity(timestamp=ts, frame_id=WORLD, id="setting/partner_region", cubes=[
        CubePrimitive(pose=pose(0.5 * (lo + hi)), size=_size(hi - lo),
                      color=color((0.55, 0.35, 0.85, 0.12)))])
    return SceneUpdate(entities=[ws, tg, region])


# -- balls ----------------------------------------------------------------------------------

def truth_update(t: float, positions: np.ndarray, diameter: float) -> SceneUpdate:
    """The true positions (B, 3) of the balls in view, one entity (replaced each time)."""
    ent = SceneEntity(timestamp=stamp(t), frame_id=WORLD, id="truth", spheres=[
        sphere(p, diameter * 1.25, TRUTH_RGBA) for p in positions])
    return SceneUpdate(entities=[ent])


def tracks_update(t: float, ids: Sequence[int], phases: Sequence[Phase | None],
                  positions: np.ndarray, diameter: float, selected: int | None) -> SceneUpdate:
    """The tracker's balls: spheres coloured by phase with their id and phase as text; the
    selected ball (the one to catch) marked ``*``. One entity, replaced each time."""
    spheres, texts = [], []
    for i, ph, p in zip(ids, phases, positions, strict=True):
        spheres.append(sphere(p, diameter, PHASE_RGBA.get(ph, PHASE_RGBA[None])))
        label = f"{'*' if i == selected else ''}{i} {ph.value if ph is not None else '?'}"
        texts.append(TextPrimitive(pose=pose(np.asarray(p) + (0.0, 0.0, 0.08)), billboard=True,
                                   font_size=14.0, scale_invariant=True,
                                   color=color((1, 1, 1, 1)), text=label))
    ent = SceneEntity(timestamp=stamp(t), frame_id=WORLD, id="tracks", spheres=spheres,
                      texts=texts)
    return SceneUpdate(entities=[ent])


def plane_crossing(p: np.ndarray, v: np.ndarray, plane_z: float) -> np.ndarray | None:
    """Where the drag-free flight from ``p`` with ``v`` (3,) next crosses z = ``plane_z``
    going down (3,), or None."""
    a, b, c = 0.5 * GRAVITY_Z, float(v[2]), float(p[2]) - plane_z
    disc = b * b - 4 * a * c
    if disc < 0:
        return None
    tau = (-b - np.sqrt(disc)) / (2 * a)  # the later root (a < 0)
    if tau <= 0:
        return None
    return np.array([p[0] + v[0] * tau, p[1] + v[1] * tau, plane_z])


def touchdowns_update(t: float, selected_td: np.ndarray | None, std_xy: np.ndarray | None,
                      others: Iterable[np.ndarray]) -> SceneUpdate:
    """The selected ball's predicted touchdown (3,) with its 2-sigma ellipse (std_xy (2,)
    [m]) as a flat disc, and the other incoming balls' drag-free touchdowns, on the catch
    plane. One entity, replaced each time."""
    spheres, cylinders = [], []
    if selected_td is not None:
        spheres.append(sphere(selected_td, 0.05, (1.0, 0.85, 0.1, 1.0)))
        if std_xy is not None and np.all(np.isfinite(std_xy)):
            d = np.maximum(4.0 * np.asarray(std_xy, dtype=float), 0.01)
            cylinders.append(CylinderPrimitive(pose=pose(selected_td), size=_size((d[0], d[1],
                                                                                     0.004)),
                                               bottom_scale=1.0, top_scale=1.0,
                                               color=color((1.0, 0.85, 0.1, 0.35))))
    for p in others:
        spheres.append(sphere(p, 0.035, (0.95, 0.55, 0.1, 0.7)))
    ent = SceneEntity(timestamp=stamp(t), frame_id=WORLD, id="touchdowns", spheres=spheres,
                      cylinders=cylinders)
    return SceneUpdate(entities=[ent])


# -- plans ----------------------------------------------------------------------------------

def plan_update(t: float, funnel_path: np.ndarray, catch: np.ndarray | None,
                release: np.ndarray | None, flight: np.ndarray | None) -> SceneUpdate:
    """The current plan: the funnel's path (T, 3), its catch and release points, and the
    thrown ball's planned flight (F, 3) from the release (None: the plan has no throw left).
    Two entities (``plan/funnel``, ``plan/throw``), replaced each time."""
    ts = stamp(t)
    path = SceneEntity(timestamp=ts, frame_id=WORLD, id="plan/funnel", lines=[
        LinePrimitive(type=LinePrimitiveLineType.LineStrip, pose=pose((0, 0, 0)), thickness=3.0,
                      scale_invariant=True, points=[point(p) for p in funnel_path],
                      color=color((0.2, 0.8, 0.9, 1.0)))],
        spheres=[sphere(p, 0.04, rgba) for p, rgba in ((catch, (0.2, 0.8, 0.3, 1.0)),
                                                        (release, (0.15, 0.55, 0.95, 1.0)))
                 if p is not None])
    entities = [path]
    deletions = []
    if flight is not None and len(flight) > 1:
        entities.append(SceneEntity(timestamp=ts, frame_id=WORLD, id="plan/throw", lines=[
            LinePrimitive(type=LinePrimitiveLineType.LineStrip, pose=pose((0, 0, 0)),
                          thickness=2.0, scale_invariant=True,
                          points=[point(p) for p in flight],
                          color=color((0.15, 0.55, 0.95, 0.8)))]))
    else:
        deletions = _clear(t, ["plan/throw"])
    return SceneUpdate(deletions=deletions, entities=entities)


def ballistic(p0: np.ndarray, v0: np.ndarray, until_z: float, duration: float = 2.0,
              dt: float = 0.02) -> np.ndarray:
    """Points (F, 3) of the drag-free flight from ``p0`` with ``v0`` until it falls below
    ``until_z`` [m] on the way down, at most ``duration`` [s]."""
    tau = np.arange(0.0, duration + 1e-9, dt)
    pts = p0[None, :] + v0[None, :] * tau[:, None]
    pts[:, 2] += 0.5 * GRAVITY_Z * tau * tau
    falling = (v0[2] + GRAVITY_Z * tau) < 0
    below = np.flatnonzero(falling & (pts[:, 2] < until_z))
    return pts[:below[0] + 1] if below.size else pts

"""The arm's link geometry from its MJCF file, and the links' poses for given joint positions.

:func:`arm_shapes` reads the robot file's geoms (boxes, spheres, capsules, cylinders: the WAM
file's links and funnel walls) as :class:`Shape` values in their body's frame; a viewer draws
them locked to the body frames, which :class:`LinkPoser` places from the logged joint
positions (MuJoCo's forward kinematics of the same file). Frames are named by the file's body
names (``wam/base``, ``wam/link1`` .. ``wam/funnel``) under :data:`WORLD`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from juggle.errors import JuggleError
from juggle.model.robot import load_mujoco

WORLD = "world"


class GeometryError(JuggleError):
    """The robot file has geometry that cannot be drawn."""


@dataclass(frozen=True)
class Shape:
    """One primitive of a link: ``kind`` ``cube``, ``sphere`` or ``cylinder`` (along its z),
    in frame ``frame`` at ``position`` (3,) [m] with ``orientation`` (4,) (x, y, z, w), of
    full extents ``size`` (3,) [m] (a sphere's and a cylinder's diameter in x and y), colour
    ``rgba`` (4,) in [0, 1]; ``name``: the geom's (or ``geom<k>``)."""

    name: str
    frame: str
    kind: str
    position: tuple[float, float, float]
    orientation: tuple[float, float, float, float]
    size: tuple[float, float, float]
    rgba: tuple[float, float, float, float]


def _xyzw(wxyz: np.ndarray) -> tuple[float, float, float, float]:
    w, x, y, z = (float(v) for v in wxyz)
    return x, y, z, w


def _rotate(wxyz: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``v`` (3,) rotated by the unit quaternion ``wxyz``."""
    w, u = float(wxyz[0]), np.asarray(wxyz[1:], dtype=float)
    return v + 2.0 * np.cross(u, np.cross(u, v) + w * v)


def arm_shapes(model_path: str | Path | None = None) -> tuple[Shape, ...]:
    """The geoms of the robot file (default: the packaged WAM) as shapes; a capsule is a
    cylinder and two spheres. A plane, mesh or height field raises :class:`GeometryError`."""
    import mujoco

    model = load_mujoco(model_path)
    g = mujoco.mjtGeom
    out: list[Shape] = []
    for k in range(model.ngeom):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, k) or f"geom{k}"
        body = int(model.geom_bodyid[k])
        frame = WORLD if body == 0 else mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body)
        pos, quat = np.array(model.geom_pos[k]), np.array(model.geom_quat[k])
        size, rgba = np.array(model.geom_size[k]), tuple(float(v) for v in model.geom_rgba[k])
        kind = int(model.geom_type[k])

        def shape(kind_name: str, p: np.ndarray, extents: tuple[float, float, float],
                  part: str = "", name: str = name, frame: str = frame, quat: np.ndarray = quat,
                  rgba: tuple = rgba) -> Shape:
            return Shape(name + part, frame, kind_name, (float(p[0]), float(p[1]), float(p[2])),
                         _xyzw(quat), extents, rgba)

        if kind == g.mjGEOM_BOX:
            out.append(shape("cube", pos, tuple(float(2 * v) for v in size)))  # type: ignore[arg-type]
        elif kind == g.mjGEOM_SPHERE:
            d = float(2 * size[0])
            out.append(shape("sphere", pos, (d, d, d)))
        elif kind in (g.mjGEOM_CYLINDER, g.mjGEOM_CAPSULE):
            d, length = float(2 * size[0]), float(2 * size[1])
            out.append(shape("cylinder", pos, (d, d, length)))
            if kind == g.mjGEOM_CAPSULE:
                axis = _rotate(quat, np.array([0.0, 0.0, size[1]]))
                out.append(shape("sphere", pos + axis, (d, d, d), "/end"))
                out.append(shape("sphere", pos - axis, (d, d, d), "/start"))
        else:
            raise GeometryError(f"{model_path or 'the packaged robot file'}: geom {name} is of "
                                f"type {kind}; only boxes, spheres, capsules and cylinders "
                                "are drawn")
    return tuple(out)


class LinkPoser:
    """World poses of the robot file's bodies for joint positions (MuJoCo kinematics)."""

    def __init__(self, model_path: str | Path | None = None) -> None:
        import mujoco

        self._mj = mujoco
        self.model = load_mujoco(model_path)
        self.data = mujoco.MjData(self.model)
        self.frames = tuple(mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_BODY, b)
                            for b in range(1, self.model.nbody))
        self.nq = int(self.model.nq)

    def poses(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Positions (B, 3) [m] and orientations (B, 4) (x, y, z, w) of the bodies
        :attr:`frames` for joint positions ``q`` (nq,) [rad]."""
        self.data.qpos[:] = np.asarray(q, dtype=float)[:self.nq]
        self._mj.mj_kinematics(self.model, self.data)
        pos = np.array(self.data.xpos[1:])
        quat = np.array(self.data.xquat[1:])[:, [1, 2, 3, 0]]
        return pos, quat

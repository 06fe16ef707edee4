"""Offscreen pictures of the arm in its setting: floor, catch workspace, throw target, partner."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from juggle.config.schema import Config
from juggle.errors import JuggleError
from juggle.viz.gl import ensure_gl_backend


class RenderError(JuggleError):
    """Offscreen rendering is not available (no OpenGL backend) or failed."""


def setting_spec(config: Config, model_path: Path):  # -> mujoco.MjSpec
    """The robot file with a floor, lights, the catch workspace, the throw target, the partner."""
    ensure_gl_backend()
    import mujoco

    spec = mujoco.MjSpec.from_file(str(model_path))
    wb = spec.worldbody
    floor = wb.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[3.0, 3.0, 0.1])
    floor.rgba = [0.82, 0.82, 0.80, 1.0]
    for pos in ([1.5, -1.5, 3.5], [-1.0, 1.5, 3.0]):
        light = wb.add_light(pos=pos, dir=-np.array(pos) / np.linalg.norm(pos))
        light.diffuse = [0.6, 0.6, 0.6]
        light.castshadow = pos[0] > 0
    poly = np.array(config.catch.workspace, dtype=float)
    z = config.catch.plane_z
    verts = np.concatenate([np.c_[poly, np.full(len(poly), z - 0.002)],
                            np.c_[poly, np.full(len(poly), z + 0.002)]])
    spec.add_mesh(name="workspace", uservert=verts.ravel().tolist())
    ws = wb.add_geom(name="workspace", type=mujoco.mjtGeom.mjGEOM_MESH, meshname="workspace")
    ws.rgba, ws.contype, ws.conaffinity = [0.2, 0.6, 0.3, 0.35], 0, 0
    target = wb.add_geom(name="throw_target", type=mujoco.mjtGeom.mjGEOM_SPHERE,
                         size=[0.04, 0, 0], pos=list(config.throw.target))
    target.rgba, target.contype, target.conaffinity = [0.9, 0.3, 0.1, 1.0], 0, 0
    lo, hi = np.array(config.partner.region_min), np.array(config.partner.region_max)
    region = wb.add_geom(name="partner_region", type=mujoco.mjtGeom.mjGEOM_BOX,
                         size=list(0.5 * (hi - lo)), pos=list(0.5 * (hi + lo)))
    region.rgba, region.contype, region.conaffinity = [0.3, 0.4, 0.9, 0.12], 0, 0
    return spec


def render_setting_png(
    config: Config, model_path: Path, q: np.ndarray, out: Path, size: tuple[int, int] = (800, 600)
) -> Path:
    """Render the arm at joint angles ``q`` [rad] in its setting to the PNG file ``out``."""
    ensure_gl_backend()
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import mujoco

    model = setting_spec(config, model_path).compile()
    data = mujoco.MjData(model)
    data.qpos[:4] = q
    mujoco.mj_forward(model, data)
    width, height = size
    model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
    model.vis.global_.offheight = max(model.vis.global_.offheight, height)
    try:
        renderer = mujoco.Renderer(model, height, width)
    except Exception as exc:  # mujoco raises plain Exception subclasses for GL failures
        raise RenderError(
            f"cannot render offscreen ({exc}); set MUJOCO_GL=egl or MUJOCO_GL=osmesa"
        ) from None
    cam = mujoco.MjvCamera()
    cam.lookat[:] = [0.75, 0.35, 0.95]
    cam.distance, cam.azimuth, cam.elevation = 3.6, 105.0, -16.0
    renderer.update_scene(data, cam)
    image = renderer.render()
    renderer.close()
    out.parent.mkdir(parents=True, exist_ok=True)
    plt.imsave(out, image)
    return out

"""Offscreen pictures of the arm in its setting (:func:`juggle.sim.scene.setting_spec`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from juggle.config.schema import Config
from juggle.errors import JuggleError
from juggle.sim.scene import setting_spec
from juggle.viz.gl import ensure_gl_backend


class RenderError(JuggleError):
    """Offscreen rendering is not available (no OpenGL backend) or failed."""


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

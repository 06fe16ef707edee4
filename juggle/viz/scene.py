"""Offscreen pictures of the arm in its setting (:func:`juggle.sim.scene.setting_spec`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from juggle.config.schema import Config
from juggle.sim.scene import setting_spec
from juggle.viz.gl import ensure_gl_backend, open_renderer, setting_camera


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
    renderer = open_renderer(model, width, height)
    renderer.update_scene(data, setting_camera())
    image = renderer.render()
    renderer.close()
    out.parent.mkdir(parents=True, exist_ok=True)
    plt.imsave(out, image)
    return out

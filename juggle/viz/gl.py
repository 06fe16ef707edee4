"""MuJoCo's offscreen rendering: the OpenGL backend (chosen before ``mujoco`` is first
imported), opening a renderer, and the fixed camera of the setting pictures and videos."""

from __future__ import annotations

import os
import sys
from typing import Any

from juggle.errors import JuggleError

# The setting camera: looks at the arm and the partner from the front left.
SETTING_LOOKAT = (0.75, 0.35, 0.95)  # [m]
SETTING_DISTANCE = 3.6  # [m]
SETTING_AZIMUTH = 105.0  # [deg]
SETTING_ELEVATION = -16.0  # [deg]


class RenderError(JuggleError):
    """Offscreen rendering is not available (no OpenGL backend) or failed."""


def ensure_gl_backend() -> str:
    """Set ``MUJOCO_GL=egl`` when unset and no display exists; return the backend in use.

    MuJoCo reads ``MUJOCO_GL`` once, at import: calling this after ``import mujoco`` has no
    effect on that process (it still returns what was chosen).
    """
    unset = "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY")
    if unset and "mujoco" not in sys.modules:
        os.environ["MUJOCO_GL"] = "egl"
    return os.environ.get("MUJOCO_GL", "glfw")


def open_renderer(model: Any, width: int, height: int) -> Any:
    """A ``mujoco.Renderer`` of ``model`` at ``width`` x ``height`` pixels, the model's
    offscreen buffer enlarged when needed; :class:`RenderError` when OpenGL is missing."""
    ensure_gl_backend()
    import mujoco

    model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
    model.vis.global_.offheight = max(model.vis.global_.offheight, height)
    try:
        return mujoco.Renderer(model, height, width)
    except Exception as exc:  # mujoco raises plain Exception subclasses for GL failures
        raise RenderError(
            f"cannot render offscreen ({exc}); set MUJOCO_GL=egl or MUJOCO_GL=osmesa"
        ) from None


def setting_camera() -> Any:  # -> mujoco.MjvCamera
    """The fixed free camera looking at the arm and the partner."""
    import mujoco

    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = SETTING_LOOKAT
    cam.distance, cam.azimuth, cam.elevation = SETTING_DISTANCE, SETTING_AZIMUTH, SETTING_ELEVATION
    return cam

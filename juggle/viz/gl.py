"""Choose MuJoCo's OpenGL backend before ``mujoco`` is first imported."""

from __future__ import annotations

import os
import sys


def ensure_gl_backend() -> str:
    """Set ``MUJOCO_GL=egl`` when unset and no display exists; return the backend in use.

    MuJoCo reads ``MUJOCO_GL`` once, at import: calling this after ``import mujoco`` has no
    effect on that process (it still returns what was chosen).
    """
    unset = "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY")
    if unset and "mujoco" not in sys.modules:
        os.environ["MUJOCO_GL"] = "egl"
    return os.environ.get("MUJOCO_GL", "glfw")

"""The libbarrett DH chain of the 4-DoF WAM: an independent reference for the MJCF model.

Pure numpy, no model file: ``world <- frame 0`` (our mounting), the four DH links of
libbarrett's ``wam4.conf``, then the tool plate and the funnel offset. The tests hold the MJCF
model (through MuJoCo and Pinocchio) to this chain.
"""

from __future__ import annotations

import numpy as np

from juggle.model import wam4
from juggle.model.transforms import dh_transform


def link_frames(q: np.ndarray) -> list[np.ndarray]:
    """World poses of DH frames 0..4 for joint angles ``q`` [rad] (4,): a list of (4, 4)."""
    frame = wam4.mount_transform()
    frames = [frame]
    for link, theta in zip(wam4.DH_TABLE, np.asarray(q, dtype=float), strict=True):
        frame = frame @ dh_transform(link.alpha, link.a, link.d, theta)
        frames.append(frame)
    return frames


def funnel_pose(q: np.ndarray) -> np.ndarray:
    """World pose of the funnel frame (4, 4): origin where the ball rests, z axis = e_h."""
    return link_frames(q)[-1] @ wam4.tool_transform()

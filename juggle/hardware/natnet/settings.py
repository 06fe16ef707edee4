"""The ``natnet`` configuration section as NatNet objects: the client's settings and the
capture-to-world transform (shared by the mocap process, `juggle mocap listen` and the
simulated cameras)."""

from __future__ import annotations

import numpy as np

from juggle.config.schema import Config
from juggle.hardware.natnet.client import ClientConfig
from juggle.hardware.natnet.decode import FrameLimits
from juggle.hardware.natnet.protocol import Version
from juggle.hardware.natnet.receiver import MarkerSource
from juggle.io.takes import world_transform


def capture_transform(cfg: Config) -> np.ndarray:
    """(4, 4) capture-to-world transform of the ``natnet`` section."""
    n = cfg.natnet
    x, y, z = n.offset
    return world_transform(n.up_axis, n.yaw_deg, (x, y, z))


def client_config(cfg: Config) -> ClientConfig:
    """The NatNet client's settings of the ``natnet`` section."""
    n = cfg.natnet
    return ClientConfig(n.server, n.local, n.command_port, n.data_port, n.multicast, n.group,
                        Version.parse(n.version), MarkerSource(n.source),
                        recv_buffer=n.recv_buffer, limits=frame_limits(cfg))


def frame_limits(cfg: Config) -> FrameLimits:
    """The most one frame may carry, from the ``natnet`` section."""
    n = cfg.natnet
    return FrameLimits(marker_sets=n.max_marker_sets, markers=n.max_markers,
                       rigid_bodies=n.max_rigid_bodies)

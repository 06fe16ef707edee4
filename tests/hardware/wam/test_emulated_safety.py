"""The emulated safety module's watched points and speeds against the DH chain."""

from __future__ import annotations

import numpy as np
import pytest

from juggle.hardware.wam.emulated_safety import watched_points, watched_speed
from juggle.model import dh, wam4


@pytest.mark.parametrize("seed", range(5))
def test_watched_points_are_the_dh_chains_elbow_and_tool_plate(seed):
    q = np.random.default_rng(seed).uniform(-np.pi, np.pi, 4)
    frames = dh.link_frames(q)
    elbow, end = watched_points(q)
    np.testing.assert_allclose(elbow, frames[3][:3, 3], atol=1e-12)
    np.testing.assert_allclose(end, (frames[4] @ [0.0, 0.0, wam4.TOOLPLATE_D, 1.0])[:3],
                               atol=1e-12)


def test_watched_speed_of_a_base_rotation_is_rate_times_radius():
    q = np.array([0.3, 0.4, -0.2, 1.1])
    rate = 2.0  # [rad/s] about J1: DH frame 0's z axis, through the shoulder
    axis = wam4.MOUNT_ROTATION[:, 2]

    def off_axis(x):
        r = x - np.asarray(wam4.SHOULDER_POSITION)
        return np.linalg.norm(r - (r @ axis) * axis)

    radius = max(off_axis(x) for x in watched_points(q))
    speed = watched_speed(q, np.array([rate, 0.0, 0.0, 0.0]))
    assert speed == pytest.approx(rate * radius, rel=1e-4)
    assert watched_speed(q, np.zeros(4)) == 0.0

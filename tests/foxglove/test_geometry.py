"""The arm's shapes from the MJCF file, and the link poses."""

from __future__ import annotations

import numpy as np

from juggle.foxglove.geometry import LinkPoser, arm_shapes


def test_the_wam_file_gives_every_geom_a_shape_and_a_capsule_three():
    shapes = {s.name: s for s in arm_shapes()}
    # upper_arm: capsule of radius 0.05 from (0, 0, 0.1) to (0, 0, 0.5) in wam/link3
    body = shapes["upper_arm"]
    assert (body.kind, body.frame) == ("cylinder", "wam/link3")
    np.testing.assert_allclose(body.size, (0.1, 0.1, 0.4))
    np.testing.assert_allclose(body.position, (0, 0, 0.3), atol=1e-12)
    ends = sorted(shapes[f"upper_arm/{e}"].position[2] for e in ("start", "end"))
    np.testing.assert_allclose(ends, (0.1, 0.5), atol=1e-12)
    assert shapes["upper_arm/end"].kind == "sphere"
    np.testing.assert_allclose(shapes["shoulder"].size, (0.16, 0.16, 0.16))
    # the pillar: a box of half sizes 0.06 0.06 0.775
    np.testing.assert_allclose(shapes["pillar"].size, (0.12, 0.12, 1.55))
    walls = [s for s in shapes.values() if s.name.startswith("funnel_wall")]
    assert walls and all(s.frame == "wam/funnel" and s.kind == "cube" for s in walls)


def test_link_poses_put_the_funnel_where_pinocchio_does(robot, rng):
    """MuJoCo's kinematics of the file (the poser) against Pinocchio's (the planner's)."""
    from juggle.model.kinematics import Kinematics

    poser, kin = LinkPoser(), Kinematics(robot)
    assert poser.frames[0] == "wam/base" and poser.frames[-1] == "wam/funnel"
    lo, hi = robot.pin_model.lowerPositionLimit, robot.pin_model.upperPositionLimit
    for q in rng.uniform(lo, hi, size=(5, 4)):
        pos, quat = poser.poses(q)
        np.testing.assert_allclose(pos[-1], kin.pose(q).position, atol=1e-9)
        np.testing.assert_allclose(np.linalg.norm(quat, axis=1), 1.0)

"""The committed model file, its funnel, and loading errors."""

import re

import numpy as np
import pytest

from juggle.errors import ModelError
from juggle.model import wam4
from juggle.model.mjcf import build_wam_mjcf, same_model_text
from juggle.model.robot import DEFAULT_MJCF, load_mujoco, load_robot

_NUMBER = re.compile(r"-?\d+\.?\d*(?:e[-+]?\d+)?")


def _split(text: str) -> tuple[list[str], np.ndarray]:
    """The text with every number replaced by a marker, and the numbers."""
    numbers = [float(m) for m in _NUMBER.findall(text)]
    return _NUMBER.split(text), np.array(numbers)


def test_committed_model_file_is_the_generator_output():
    """Same structure and names, and every number equal to 1e-12: the last digit of a
    trigonometric value may differ between numpy builds (the committed file was written by
    one), the model may not."""
    committed, generated = _split(DEFAULT_MJCF.read_text()), _split(build_wam_mjcf())
    assert committed[0] == generated[0], "run: python tools/make_model.py"
    assert committed[1].shape == generated[1].shape, "run: python tools/make_model.py"
    np.testing.assert_allclose(generated[1], committed[1], rtol=1e-12, atol=1e-14,
                               err_msg="run: python tools/make_model.py")
    assert same_model_text(DEFAULT_MJCF.read_text(), build_wam_mjcf())


def test_same_model_text_sees_a_changed_number_or_name():
    text = build_wam_mjcf()
    nums = _NUMBER.findall(text)
    big = next(n for n in nums if abs(float(n)) > 0.1)
    assert not same_model_text(text, text.replace(big, str(float(big) * 1.001), 1))
    assert not same_model_text(text, text.replace('name="funnel"', 'name="tunnel"', 1))


def test_reflected_rotor_inertia_through_the_differential():
    armature = wam4.reflected_rotor_inertia()
    np.testing.assert_allclose(armature, np.diag(np.diag(armature)), atol=1e-15)
    expected = wam4.ROTOR_INERTIA * np.array([42.0**2, 2 * 28.25**2, 2 * 16.8155**2, 18.0**2])
    np.testing.assert_allclose(np.diag(armature), expected, rtol=1e-12)


def test_model_carries_the_wam_parameters(robot):
    np.testing.assert_allclose(robot.armature, np.diag(wam4.reflected_rotor_inertia()))
    np.testing.assert_allclose(robot.damping, wam4.JOINT_DAMPING)
    np.testing.assert_allclose(robot.friction, wam4.JOINT_FRICTION)
    masses = robot.link_masses()
    np.testing.assert_allclose(
        list(masses.values()),
        [li.mass for li in wam4.LINK_INERTIA[:3]] + [wam4.LINK_INERTIA[3].mass + wam4.FUNNEL_MASS],
    )


def test_funnel_ring_is_a_27_degree_cone_170_mm_wide(mj_model):
    import mujoco

    data = mujoco.MjData(mj_model)
    mujoco.mj_kinematics(mj_model, data)
    site = mj_model.site("funnel").id
    origin, rot = data.site_xpos[site], data.site_xmat[site].reshape(3, 3)
    walls = [i for i in range(mj_model.ngeom) if mj_model.geom(i).name.startswith("funnel_wall")]
    assert len(walls) == wam4.FUNNEL_SEGMENTS
    for g in walls:
        frame = data.geom_xmat[g].reshape(3, 3)
        along = rot.T @ frame[:, 2]  # the box's long axis runs up the wall
        angle = np.arctan2(np.hypot(along[0], along[1]), along[2])
        assert abs(np.rad2deg(angle) - 27.0) < 1e-9
        # the top inner edge of each piece is on the 85 mm rim
        top = rot.T @ (data.geom_xpos[g] - origin) + along * mj_model.geom_size[g][2]
        inner = top - (rot.T @ frame[:, 1]) * mj_model.geom_size[g][1]
        assert abs(np.hypot(inner[0], inner[1]) - 0.085) < 1e-9
    assert all(mj_model.geom_contype[g] != 0 for g in walls)


def test_missing_file_is_a_model_error(tmp_path):
    with pytest.raises(ModelError, match="no such model file"):
        load_robot(tmp_path / "nope.xml")
    with pytest.raises(ModelError, match="no such model file"):
        load_mujoco(tmp_path / "nope.xml")


def test_model_without_funnel_site_is_rejected(tmp_path):
    text = DEFAULT_MJCF.read_text().replace('<site name="funnel"', '<site name="other"')
    bad = tmp_path / "bad.xml"
    bad.write_text(text)
    with pytest.raises(ModelError, match="funnel"):
        load_robot(bad)


def test_malformed_file_is_a_model_error(tmp_path):
    bad = tmp_path / "broken.xml"
    bad.write_text("<mujoco><worldbody><body>")
    with pytest.raises(ModelError, match="MuJoCo cannot load"):
        load_mujoco(bad)
    with pytest.raises(ModelError, match="Pinocchio cannot load"):
        load_robot(bad)

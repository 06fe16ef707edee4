"""Loading YAML files with overrides; the example configurations."""

from pathlib import Path

import pytest

from juggle.config import ConfigError, load_config
from juggle.config.loader import REPO_ROOT

EXAMPLES = sorted((REPO_ROOT / "config").glob("*.yaml"))


def test_examples_exist():
    assert (REPO_ROOT / "config" / "sim.yaml") in EXAMPLES


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.name)
def test_every_example_validates(path):
    load_config(path)


def test_default_is_sim_yaml():
    assert load_config() == load_config(REPO_ROOT / "config" / "sim.yaml")


def test_overrides_apply_and_parse_as_yaml():
    cfg = load_config(None, ["control.rate_hz=250", "control.kp=[1, 2, 3, 4]", "balls.count=1",
                             "partner.frequency=0.5", "partner.frequency=null"])
    assert cfg.control.rate_hz == 250.0
    assert cfg.control.kp == (1.0, 2.0, 3.0, 4.0)
    assert cfg.balls.count == 1
    assert cfg.partner.frequency is None  # the last override wins


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("control.rat_hz=3", "unknown key 'control.rat_hz': valid keys at control are"),
        ("control.rate_hz=fast", "control.rate_hz = 'fast': expected a number"),
        ("mocap.rate_hz=-100", "mocap.rate_hz = -100.0: must be > 0"),
        ("control.rate_hz.x=1", "'control.rate_hz' is a setting, not a section"),
        ("control", "expected key.path=value"),
        ("robot.limits.q_min=[3, 0, 0, 0]", r"robot.limits.q_min\[0\] = 3 must be below"),
        ("robot.rest_q=[0, 0, 0, 3.5]", r"robot.rest_q\[3\] = 3.5: must lie within"),
        ("catch.workspace=[[0, 0], [0, 1], [1, 0]]", "counter-clockwise"),
        ("planner.carry_min=0.5", r"planner.carry_min = 0.5: must not exceed planner.carry_time"),
        ("planner.beat_carry_min=0.5",
         r"planner.beat_carry_min = 0.5: must not exceed planner.carry_time"),
    ],
)
def test_bad_overrides_are_named(override, message):
    with pytest.raises(ConfigError, match=message):
        load_config(None, [override])


def test_file_errors(tmp_path: Path):
    with pytest.raises(ConfigError, match="no such configuration file"):
        load_config(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("control:\n  rate_hz: [1,\n")
    with pytest.raises(ConfigError, match=r"bad.yaml: line \d+, column \d+: not valid YAML"):
        load_config(bad)
    top = tmp_path / "list.yaml"
    top.write_text("- 1\n- 2\n")
    with pytest.raises(ConfigError, match="expected a mapping"):
        load_config(top)
    empty = tmp_path / "empty.yaml"
    empty.write_text("")
    assert load_config(empty).control.rate_hz == 500.0


def test_relative_model_path_is_relative_to_the_file(tmp_path: Path):
    cfg_file = tmp_path / "c.yaml"
    cfg_file.write_text("robot:\n  model: arm.xml\n")
    assert load_config(cfg_file).robot.model == str(tmp_path / "arm.xml")

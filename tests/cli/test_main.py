"""The juggle command as a user runs it: a subprocess, exit codes, stdout and stderr."""

import json
import os
import subprocess
import sys

import pytest

from juggle.cli.config_cmd import reference_markdown
from juggle.config.loader import REPO_ROOT


def juggle(*args, check=False):
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    proc = subprocess.run([sys.executable, "-m", "juggle.cli.main", *args], capture_output=True,
                          text=True, env=env, cwd=REPO_ROOT, timeout=120)
    if check:
        assert proc.returncode == 0, proc.stderr
    return proc


def test_help_lists_only_working_commands():
    out = juggle("--help", check=True).stdout
    assert "config" in out and "model" in out
    assert "track" in out and "plan" in out and "sim" in out and "sweep" in out
    listed = out.split("positional arguments")[1].split("options")[0]
    commands = [line.split()[0] for line in listed.splitlines() if line.startswith("    ")]
    assert "run" in commands
    assert "replay" in commands


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("config", "show", "--set", "control.rat_hz=1"), "unknown key 'control.rat_hz'"),
        (("config", "show", "--set", "control.kp=abc"), "control.kp = 'abc': expected a list"),
        (("config", "show", "--set", "mocap.rate_hz=-5"), "mocap.rate_hz = -5.0: must be > 0"),
        (("config", "check", "nope.yaml"), "nope.yaml: no such configuration file"),
        (("model", "--set", "robot.model=/nonexistent.xml"), "no such model file"),
    ],
)
def test_user_errors_exit_2_with_one_line_and_no_traceback(args, message):
    proc = juggle(*args)
    assert proc.returncode == 2
    assert message in proc.stderr
    assert "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


def test_config_show_yaml_and_json_agree():
    import yaml

    as_yaml = yaml.safe_load(juggle("config", "show", check=True).stdout)
    as_json = json.loads(juggle("config", "show", "--json", check=True).stdout)
    assert as_yaml == as_json
    assert as_json["control"]["kp"] == [150.0, 150.0, 150.0, 150.0]
    over = json.loads(juggle("config", "show", "--json", "--set", "balls.count=2",
                             check=True).stdout)
    assert over["balls"]["count"] == 2


def test_config_check_ok():
    proc = juggle("config", "check", "config/sim.yaml", check=True)
    assert "OK" in proc.stdout


def test_configuration_reference_is_current():
    doc = (REPO_ROOT / "docs" / "configuration.md").read_text()
    assert doc == reference_markdown(), "run: juggle config doc > docs/configuration.md"


def test_model_summary_and_png(tmp_path):
    png = tmp_path / "arm.png"
    proc = juggle("model", "--png", str(png), check=True)
    for word in ("j1", "j4", "armature", "rest", "funnel", "[rad/s]", "[N m]"):
        assert word in proc.stdout
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    import matplotlib.image

    image = matplotlib.image.imread(png)
    assert image.shape[:2] == (600, 800)
    assert image[..., :3].std() > 0.05  # a picture, not a blank frame

"""`juggle wam check` against the WAM emulator on python-can's virtual bus (no motion)."""

from __future__ import annotations

import itertools
import json
import os

import can
import numpy as np
import pytest

from juggle.cli.main import main
from juggle.hardware.wam.emulator import EmulatorConfig, WamEmulator
from juggle.hardware.wam.properties import MotorMode

_names = itertools.count()


@pytest.fixture
def emulator():
    channel = f"wamcheck-{os.getpid()}-{next(_names)}"
    bus = can.Bus(interface="virtual", channel=channel)
    emu = WamEmulator(bus, config=EmulatorConfig(zeroed=True, heartbeat_timeout=10.0))
    emu.set_joint_state(np.array([0.1, -1.2, 0.3, 1.4]))
    emu.start()
    yield emu, channel
    emu.stop()
    bus.shutdown()


def test_check_reports_pucks_positions_and_safety_without_motion(emulator, capsys):
    emu, channel = emulator
    code = main(["wam", "check", "--set", "can.interface=virtual", "--set",
                 f"can.channel={channel}", "--json"])
    assert code == 0
    report = json.loads(capsys.readouterr().out)
    nodes = [p["node"] for p in report["pucks"]]
    assert {1, 2, 3, 4} <= set(nodes)
    np.testing.assert_allclose(report["q"], [0.1, -1.2, 0.3, 1.4], atol=2e-3)
    assert report["safety"]["mode"] == "idle" and report["safety"]["zeroed"]
    assert not emu.applied_torque().any()  # nothing was commanded
    assert all(m == MotorMode.IDLE for m in emu.puck_modes())  # left idle, never torque mode


def test_check_table_output(emulator, capsys):
    _, channel = emulator
    assert main(["wam", "check", "--set", "can.interface=virtual", "--set",
                 f"can.channel={channel}"]) == 0
    out = capsys.readouterr().out
    assert "no motion" in out and "safety module: idle" in out


def test_check_without_a_wam_is_one_line_error(capsys):
    code = main(["wam", "check", "--set", "can.interface=virtual", "--set",
                 f"can.channel=nobody-{os.getpid()}"])
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("juggle: error: ")

"""runtime.world: the simulated world (the sim process) or the lab (no sim process), and the
checks that tie it to the robot backend, the mocap source and the CAN interface."""

import pytest

from juggle.config import ConfigError, load_config
from juggle.config.fields import describe
from juggle.config.loader import REPO_ROOT
from juggle.config.schema import Config

LAB = ("runtime.world=lab", "runtime.robot=can", "runtime.mocap_source=natnet")


def test_the_default_world_is_the_simulation_and_documented_once():
    assert load_config().runtime.world == "sim"
    (row,) = [r for r in describe(Config) if r.key == "runtime.world"]
    assert row.default == "sim" and row.allowed == "one of sim, lab"
    assert "no sim process" in row.doc


def test_a_lab_configuration_validates():
    cfg = load_config(None, [*LAB, "can.interface=socketcan", "can.channel=can0"])
    assert cfg.runtime.world == "lab" and cfg.can.interface == "socketcan"
    # the shared-memory bus stays allowed in the lab: a test plays the lab's WAM on it
    assert load_config(None, LAB).can.interface == "juggle_shm"


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (("runtime.world=lab", "runtime.mocap_source=natnet"),
         r"^runtime.robot = 'sim': runtime.world = 'lab' needs can \(the lab's WAM over CAN"),
        (("runtime.world=lab", "runtime.robot=can"),
         r"^runtime.mocap_source = 'sim': runtime.world = 'lab' needs natnet \(Motive's"),
        (("runtime.world=moon",), r"^runtime.world = 'moon': must be one of sim, lab$"),
        (("runtime.robot=can", "can.interface=socketcan", "can.channel=can0"),
         r"^can.interface = 'socketcan': with runtime.world = 'sim' and runtime.robot = 'can' "
         r"the WAM is the sim process's emulator, which answers only on juggle_shm; for the "
         r"lab's adapter set runtime.world: lab$"),
    ],
)
def test_inconsistent_worlds_are_named(overrides, message):
    with pytest.raises(ConfigError, match=message):
        load_config(None, overrides)


def test_the_sim_world_keeps_any_interface_for_the_simulated_wam():
    # runtime.robot sim does not touch the can section (juggle wam check uses it alone)
    assert load_config(None, ["can.interface=virtual"]).can.interface == "virtual"


def test_the_sil_file_fails_on_a_lab_adapter_and_passes_as_the_lab():
    sil = REPO_ROOT / "config" / "sil.yaml"
    with pytest.raises(ConfigError, match=r"set runtime\.world: lab"):
        load_config(sil, ["can.interface=socketcan"])
    assert load_config(sil, ["can.interface=socketcan", "runtime.world=lab"]).runtime.world \
        == "lab"

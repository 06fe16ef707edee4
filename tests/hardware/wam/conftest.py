"""A driver and an emulated WAM on one python-can virtual bus (a fresh channel per test)."""

import uuid

import can
import pytest

from juggle.hardware.wam import DriverConfig, EmulatorConfig, RigidArm, WamDriver, WamEmulator

# Generous timeouts: the emulator is a Python thread on a loaded 2-core VM. Tests that expect
# a timeout pass short ones.
FAST = DriverConfig(reply_timeout=0.5, position_timeout=0.5, enumerate_window=0.05,
                    wake_wait=0.0, wake_spacing=0.0, safety_poll_every=5)


class FakeClock:
    """The driver's clock, moved by the test [s]."""

    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


class Rig:
    """An emulator serving in a thread and a driver, each with its own bus on one channel."""

    def __init__(self, channel: str, emu_cfg: EmulatorConfig, drv_cfg: DriverConfig,
                 arm: RigidArm) -> None:
        self.channel = channel
        self.emu_bus = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
        self.drv_bus = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
        self.arm = arm
        self.emu = WamEmulator(self.emu_bus, arm, emu_cfg).start()
        self.clock = FakeClock()
        self.drv = WamDriver(self.drv_bus, drv_cfg, clock=self.clock)

    def close(self) -> None:
        self.emu.stop()
        self.emu_bus.shutdown()
        self.drv_bus.shutdown()

    def activate_and_start(self) -> None:
        """The operator's Shift-activate, then the driver's start."""
        assert self.emu.shift_activate()
        self.drv.start()


@pytest.fixture
def channel(request):
    return f"wam-{request.node.name}-{uuid.uuid4().hex[:8]}"


@pytest.fixture
def make_rig(channel):
    """``make_rig(driver=DriverConfig, arm=RigidArm, **EmulatorConfig fields) -> Rig``."""
    rigs = []

    def make(driver: DriverConfig = FAST, arm: RigidArm | None = None, **emu) -> Rig:
        rig = Rig(f"{channel}-{len(rigs)}", EmulatorConfig(**emu), driver, arm or RigidArm())
        rigs.append(rig)
        return rig

    yield make
    for rig in rigs:
        rig.close()


@pytest.fixture
def rig(make_rig):
    """A connected driver; the emulated arm zeroed, its safety module idle."""
    r = make_rig(zeroed=True)
    r.drv.connect()
    return r

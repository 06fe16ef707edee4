"""The real NatNet 3.0 captures in ../shared/fixtures/natnet (Motive 2.1, 120 Hz; BSD-3)."""

from pathlib import Path

import pytest

from juggle.config.loader import REPO_ROOT
from juggle.hardware.natnet.pcap import read_udp

FIXTURES = REPO_ROOT.parent / "shared" / "fixtures" / "natnet"


def fixture_path(name: str) -> Path:
    p = FIXTURES / name
    if not p.is_file():
        pytest.skip(f"NatNet fixture {p} is missing (shared/ beside the repository)")
    return p


def packet(name: str) -> bytes:
    """One of the single-message .bin captures."""
    return fixture_path(name).read_bytes()


@pytest.fixture(scope="session")
def traffic():
    """Every UDP datagram of raw/traffic.pcapng, in capture order."""
    return list(read_udp(fixture_path("raw/traffic.pcapng")))


@pytest.fixture(scope="session")
def frame_packets(traffic):
    """The 518 FRAMEOFDATA datagrams of the capture."""
    return [d.payload for d in traffic if d.payload[:2] == b"\x07\x00"]

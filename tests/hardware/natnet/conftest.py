"""The real NatNet 3.0 captures (Motive 2.1, 120 Hz), kept in tests/fixtures/natnet with their
BSD-3 licence (a copy of the project's shared fixtures, so that CI runs these tests)."""

from pathlib import Path

import pytest

from juggle.config.loader import REPO_ROOT
from juggle.hardware.natnet.pcap import read_udp

FIXTURES = REPO_ROOT / "tests" / "fixtures" / "natnet"


def fixture_path(name: str) -> Path:
    p = FIXTURES / name
    if not p.is_file():  # a missing capture is a broken checkout, not a reason to skip
        raise FileNotFoundError(f"NatNet fixture {p} is missing")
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

"""A fresh bus per test, with a name of its own; its owner must leave nothing in /dev/shm."""

import os
import secrets
from pathlib import Path

import pytest

from juggle.hardware.canbus import create_bus


def leftovers(channel):
    """The files of ``channel``'s segments still in /dev/shm."""
    return sorted(p.name for p in Path("/dev/shm").glob(f"{channel}-*"))


@pytest.fixture
def channel():
    """A bus name unique to this test (nothing created)."""
    name = f"jcan-test-{os.getpid()}-{secrets.token_hex(3)}"
    yield name
    assert leftovers(name) == []


@pytest.fixture
def owner(channel):
    """A 4-node bus with 64-frame rings, closed (unlinked) at the end."""
    with create_bus(channel, nodes=4, capacity=64) as own:
        yield own

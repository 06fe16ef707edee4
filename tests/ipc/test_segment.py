"""Shared-memory segments: ownership, attach and close, and the resource-tracker pitfall."""

import multiprocessing
import subprocess
import sys
from multiprocessing import resource_tracker
from pathlib import Path

import numpy as np
import pytest

from juggle.ipc import ChannelError, Segment, memory_ordering_ok
from juggle.ipc.channels import new_prefix
from tests.ipc import writer_proc

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def owned():
    """A fresh 4 KiB segment owned by the test, unlinked at the end."""
    seg = Segment.create(f"{new_prefix()}-seg", 4096, "seg")
    yield seg
    seg.unlink()


def _exists(name):
    try:
        Segment.attach(name).close()
    except ChannelError:
        return False
    return True


def test_create_attach_share_the_bytes(owned):
    assert owned.owner and not owned.closed and owned.size >= 4096 and owned.label == "seg"
    assert not owned.array(np.uint8, 4096, 0).any()  # created zeroed
    user = Segment.attach(owned.name, "seg")
    assert not user.owner
    owned.array(np.uint64, 2, 8)[:] = [7, 9]
    assert user.array(np.uint64, 3, 0).tolist() == [0, 7, 9]
    user.array(np.float64, 1, 64)[0] = 2.5
    assert owned.array(np.float64, 1, 64)[0] == 2.5
    user.close()
    assert user.closed and not owned.closed
    assert _exists(owned.name)  # a user's close leaves it


def test_close_is_idempotent_and_unlink_removes(owned):
    name = owned.name
    owned.close()
    owned.close()
    assert owned.closed and _exists(name)  # closing does not remove it
    owned.unlink()
    owned.unlink()  # idempotent
    assert not _exists(name)


def test_attach_to_missing_name_names_the_channel():
    with pytest.raises(ChannelError, match=r"channel state: no shared memory"):
        Segment.attach(f"{new_prefix()}-nothing", "state")


def test_create_of_existing_name_raises(owned):
    with pytest.raises(ChannelError, match="exists already"):
        Segment.create(owned.name, 4096, "again")
    assert _exists(owned.name)  # the first one is untouched


def test_views_are_refused_after_close_and_past_the_end(owned):
    with pytest.raises(ChannelError, match="past the segment's end"):
        owned.array(np.uint64, 4096 // 8 + 1, 0)
    with pytest.raises(ChannelError, match="past the segment's end"):
        owned.array(np.uint8, 2, owned.size - 1)
    owned.close()
    with pytest.raises(ChannelError, match="channel seg: closed"):
        owned.array(np.uint64, 1, 0)


def test_only_the_owner_unlinks(owned):
    user = Segment.attach(owned.name, "seg")
    with pytest.raises(ChannelError, match="only its owner"):
        user.unlink()
    user.close()
    assert _exists(owned.name)


def test_memory_ordering():
    assert memory_ordering_ok("x86_64")
    assert memory_ordering_ok("AMD64")
    assert not memory_ordering_ok("aarch64")
    assert not memory_ordering_ok("arm64")
    assert not memory_ordering_ok("riscv64")


# -- other processes ---------------------------------------------------------------------------


def _run_child(target, *args):
    proc = multiprocessing.get_context("spawn").Process(target=target, args=args)
    proc.start()
    proc.join(30)
    assert proc.exitcode == 0


def test_child_that_attaches_and_closes_leaves_the_segment(owned):
    """gh-82300: a multiprocessing child shares the owner's resource tracker, so its attach
    does not unlink the segment when it ends."""
    _run_child(writer_proc.attach_and_close, owned.name, 41)
    assert _exists(owned.name)
    assert owned.array(np.uint64, 1, 0)[0] == 41


def test_child_that_attaches_and_exits_without_close_leaves_the_segment(owned):
    _run_child(writer_proc.attach_and_leave, owned.name, 42)
    assert _exists(owned.name)
    assert owned.array(np.uint64, 1, 0)[0] == 42


def _run_independent(name, value, mode):
    """A process not started by multiprocessing (its own resource tracker)."""
    return subprocess.run([sys.executable, "-m", "tests.ipc.writer_proc", name, str(value), mode],
                          cwd=ROOT, capture_output=True, text=True, timeout=60, check=True)


def test_independent_process_attaching_foreign_leaves_the_segment(owned):
    _run_independent(owned.name, 43, "foreign")
    assert _exists(owned.name)
    assert owned.array(np.uint64, 1, 0)[0] == 43


def test_independent_process_attaching_tracked_removes_the_segment(owned):
    """The pitfall ``foreign=True`` avoids: the independent process's resource tracker unlinks
    the segment (with a 'leaked shared_memory' warning) when that process ends."""
    run = _run_independent(owned.name, 44, "tracked")
    assert not _exists(owned.name), run.stderr
    # this process's tracker still holds the name (our unlink will find it gone): drop it
    resource_tracker.unregister(f"/{owned.name}", "shared_memory")

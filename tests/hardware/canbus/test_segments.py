"""The segments of a bus: created and unlinked by the owner, node claims, stale cleanup."""

import os
import pickle
from multiprocessing import resource_tracker

import numpy as np
import pytest

from juggle.hardware.canbus import segments
from juggle.hardware.canbus.segments import (
    MAGIC,
    SHM_DIR,
    W_MAGIC,
    W_NODES,
    W_OWNER,
    BusSpec,
    attaches_foreign,
    available_channels,
    claim_node,
    create_bus,
    node_free,
    read_table,
    unlink_stale,
)
from juggle.ipc import ChannelError
from tests.hardware.canbus.conftest import leftovers


def test_spec_is_a_picklable_value_naming_the_segments():
    spec = BusSpec("juggle-sil", nodes=2, capacity=16)
    assert pickle.loads(pickle.dumps(spec)) == spec
    assert spec.segment_names() == ["juggle-sil-bus", "juggle-sil-node0", "juggle-sil-node1"]


@pytest.mark.parametrize(("args", "match"), [
    (("a/b",), "letters, digits"), (("",), "letters, digits"), (("-x",), "letters, digits"),
    (("x", 0), "nodes 0"), (("x", 65), "nodes 65"), (("x", 2, 1), "capacity 1"),
])
def test_spec_refuses_bad_values(args, match):
    with pytest.raises(ChannelError, match=match):
        BusSpec(*args)


def test_create_writes_a_complete_table_and_close_unlinks_everything(channel):
    owner = create_bus(channel, nodes=3, capacity=8)
    assert leftovers(channel) == sorted(owner.spec.segment_names())
    header = read_table(channel)
    assert header is not None and int(header[W_MAGIC]) == MAGIC
    assert int(header[W_NODES]) == 3 and int(header[W_OWNER]) == os.getpid()
    assert channel in available_channels()
    assert owner.holders() == [0, 0, 0]
    owner.close()
    owner.close()  # idempotent
    assert owner.closed and leftovers(channel) == [] and read_table(channel) is None
    with pytest.raises(ChannelError, match="closed"):
        owner.holders()


def test_create_refuses_an_existing_bus_and_leaves_it_alone(owner):
    with pytest.raises(ChannelError, match="exists already"):
        create_bus(owner.channel)
    assert read_table(owner.channel) is not None


def test_claims_are_exclusive_and_released_at_close(owner):
    spec = owner.spec
    fd = claim_node(spec, 1, holder=1234)
    assert fd is not None and not node_free(spec, 1) and node_free(spec, 0)
    with pytest.raises(ChannelError, match=r"node 1 is in use \(pid 1234\)"):
        claim_node(spec, 1, holder=1234)
    os.close(fd)
    assert node_free(spec, 1)


def test_this_process_shares_its_own_tracker(owner):
    header = read_table(owner.channel)
    assert attaches_foreign(header) is False
    other = header.copy()
    other[segments.W_TRACKER_INO] += 1  # another process's tracker
    assert attaches_foreign(other) is True
    assert attaches_foreign(None) is True


def test_unlink_stale_removes_a_dead_owners_bus(channel):
    owner = create_bus(channel, nodes=2, capacity=4)
    with pytest.raises(ChannelError, match=r"owner \(pid \d+\) is alive"):
        unlink_stale(channel)
    dead = np.array([4_194_304], np.uint64)  # above Linux's pid_max: as if the owner crashed
    fd = os.open(SHM_DIR / owner.spec.control_name, os.O_RDWR)
    os.pwrite(fd, dead.tobytes(), 8 * W_OWNER)
    os.close(fd)
    assert sorted(unlink_stale(channel)) == sorted(owner.spec.segment_names())
    assert read_table(channel) is None
    owner.close()  # finds them gone: no error
    for name in owner.spec.segment_names():  # the unlinks failed before unregistering them
        resource_tracker.unregister(f"/{name}", "shared_memory")


def test_unlink_stale_of_a_closed_table_and_of_nothing(channel):
    assert unlink_stale(channel, nodes=2) == []

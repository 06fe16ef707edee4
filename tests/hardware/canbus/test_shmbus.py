"""ShmBus in one process: broadcast in order, own frames, filters, timeouts, overruns, claims,
shutdown, the owner's close, and the python-can entry point."""

import threading
import time
from importlib.metadata import entry_points

import can
import pytest

from juggle.hardware.canbus import FrameError, ShmBus, create_bus
from tests.hardware.canbus.conftest import leftovers


def std(arb, data=b""):
    return can.Message(arbitration_id=arb, is_extended_id=False, data=data)


def drain(bus, timeout=0.0):
    out = []
    while (msg := bus.recv(timeout)) is not None:
        out.append(msg)
    return out


@pytest.fixture
def nodes(owner):
    """Buses on nodes 0, 1 and 2 of ``owner``'s bus, shut down at the end."""
    buses = [ShmBus(owner.channel, node=k) for k in range(3)]
    yield buses
    for bus in buses:
        bus.shutdown()


def test_frames_reach_every_other_node_in_order_and_intact(nodes):
    a, b, c = nodes
    for k in range(10):
        a.send(std(0x100 + k, bytes([k] * (k % 9))))
    a.send(can.Message(arbitration_id=0x1ABCDE0, is_extended_id=True, data=b"\x01\x02"))
    a.send(can.Message(arbitration_id=0x404, is_extended_id=False, is_remote_frame=True, dlc=3))
    a.send(can.Message(arbitration_id=0x004, is_error_frame=True, data=bytes(8)))
    for bus in (b, c):
        got = drain(bus)
        assert [m.arbitration_id for m in got] == [*range(0x100, 0x10A), 0x1ABCDE0, 0x404,
                                                    0x004]
        assert [bytes(m.data) for m in got[:10]] == [bytes([k] * (k % 9)) for k in range(10)]
        ext, rtr, err = got[10:]
        assert ext.is_extended_id and bytes(ext.data) == b"\x01\x02"
        assert rtr.is_remote_frame and rtr.dlc == 3 and not rtr.data
        assert err.is_error_frame and err.dlc == 8
        assert all(m.is_rx and m.channel == a.spec.channel for m in got)
    assert drain(a) == []  # its own frames: not received
    assert (a.sent, b.received, b.overruns) == (13, 13, 0)


def test_frames_of_two_senders_merge_in_send_order(nodes):
    a, b, c = nodes
    for k in range(6):
        (a if k % 2 == 0 else b).send(std(k))
    assert [m.arbitration_id for m in drain(c)] == list(range(6))
    assert [m.arbitration_id for m in drain(a)] == [1, 3, 5]
    assert [m.arbitration_id for m in drain(b)] == [0, 2, 4]


def test_own_frames_with_receive_own_messages(owner, nodes):
    a = nodes[0]
    with ShmBus(owner.channel, node=3, receive_own_messages=True) as me:
        a.send(std(1))
        me.send(std(2))
        got = drain(me)
        assert [(m.arbitration_id, m.is_rx) for m in got] == [(1, True), (2, False)]
        assert [m.arbitration_id for m in drain(nodes[1])] == [1, 2]


def test_frames_sent_before_attaching_are_not_received(owner, nodes):
    nodes[0].send(std(1))
    with ShmBus(owner.channel, node=3) as late:
        nodes[0].send(std(2))
        assert [m.arbitration_id for m in drain(late)] == [2]


def test_software_filters(owner, nodes):
    a = nodes[0]
    with ShmBus(owner.channel, node=3,
                can_filters=[{"can_id": 0x403, "can_mask": 0x41F, "extended": False}]) as f:
        for arb in (0x023, 0x403, 0x423, 0x401, 0x443, 0x406):
            a.send(std(arb))
        assert [m.arbitration_id for m in drain(f, timeout=0.05)] == [0x403, 0x423, 0x443]
        f.set_filters([{"can_id": 0x401, "can_mask": 0x7FF}])
        a.send(std(0x403))
        a.send(std(0x401))
        assert [m.arbitration_id for m in drain(f, timeout=0.05)] == [0x401]


def test_timeouts_return_none(nodes):
    a, b, _ = nodes
    assert b.recv(0) is None
    assert b.recv(0.01) is None
    a.send(std(7))
    assert b.recv(0).arbitration_id == 7


def test_timeout_none_waits_for_a_frame(nodes):
    a, b, _ = nodes
    sender = threading.Timer(0.02, a.send, args=(std(9),))
    sender.start()
    try:
        msg = b.recv(timeout=None)
    finally:
        sender.join()
    assert msg.arbitration_id == 9


def test_a_reader_lapped_by_a_small_ring_counts_the_overruns(channel):
    with create_bus(channel, nodes=2, capacity=8), ShmBus(channel, node=0) as a, \
            ShmBus(channel, node=1) as b:
        for k in range(20):
            a.send(std(k))
        assert [m.arbitration_id for m in drain(b)] == list(range(12, 20))  # the newest 8
        assert (b.overruns, b.received) == (12, 8)
        a.send(std(20))
        assert drain(b)[0].arbitration_id == 20 and b.overruns == 12


def test_send_never_blocks_and_refuses_what_can_cannot_carry(nodes):
    a = nodes[0]
    for k in range(1000):  # 15 times the ring
        a.send(std(k % 0x800), timeout=0)
    with pytest.raises(FrameError, match="out of range"):
        a.send(std(0x800))
    with pytest.raises(ValueError, match="CAN FD"):
        a.send(can.Message(arbitration_id=1, is_fd=True, data=bytes(12)))


def test_a_node_belongs_to_one_bus_and_is_free_again_after_shutdown(owner, nodes):
    a, b, _ = nodes
    with pytest.raises(can.CanInitializationError, match="node 1 is in use"):
        ShmBus(owner.channel, node=1)
    with pytest.raises(can.CanInitializationError, match=r"node 4 out of range \(0..3\)"):
        ShmBus(owner.channel, node=4)
    assert owner.holders()[:3] != [0, 0, 0]
    b.shutdown()
    assert owner.holders()[1] == 0
    with ShmBus(owner.channel, node="1") as again:  # config files give strings
        again.send(std(5))  # the ring's sequence goes on: a's reader takes it
        assert drain(a)[0].arbitration_id == 5


def test_node_none_takes_the_first_free_one(owner, nodes):
    with ShmBus(owner.channel) as free:
        assert free.node == 3
        with pytest.raises(can.CanInitializationError, match="all 4 nodes are in use"):
            ShmBus(owner.channel)


def test_no_bus_names_the_channel():
    with pytest.raises(can.CanInitializationError, match="bus jcan-none: does not exist"):
        ShmBus("jcan-none", node=0)


def test_shutdown_is_idempotent_and_use_afterwards_raises(nodes):
    a = nodes[0]
    a.shutdown()
    a.shutdown()
    with pytest.raises(can.CanOperationError, match="shut down"):
        a.send(std(1))
    with pytest.raises(can.CanOperationError, match="shut down"):
        a.recv(0)
    assert a.overruns == 0


def test_the_owners_close_unlinks_and_stops_the_nodes(channel):
    owner = create_bus(channel, nodes=2, capacity=8)
    a, b = ShmBus(channel, node=0), ShmBus(channel, node=1)
    owner.close()
    assert leftovers(channel) == []
    with pytest.raises(can.CanOperationError, match="closed by its owner"):
        a.send(std(1))
    with pytest.raises(can.CanOperationError, match="closed by its owner"):
        b.recv(None)
    a.shutdown()
    b.shutdown()


def test_periodic_sends_from_python_cans_thread(nodes):
    a, b, _ = nodes
    task = a.send_periodic(std(0x33), period=0.001)
    try:
        got = [b.recv(timeout=5) for _ in range(3)]
    finally:
        task.stop()
    assert [m.arbitration_id for m in got] == [0x33] * 3


def test_the_entry_point_makes_can_bus_open_it(owner):
    (ep,) = [e for e in entry_points(group="can.interface") if e.name == "juggle_shm"]
    assert ep.value == "juggle.hardware.canbus.shmbus:ShmBus"
    with can.Bus(interface="juggle_shm", channel=owner.channel, node=2, bitrate=1_000_000) as bus:
        assert isinstance(bus, ShmBus) and bus.node == 2 and bus.nodes == 4
        assert bus.state == can.BusState.ACTIVE and bus.protocol == can.CanProtocol.CAN_20
    configs = can.detect_available_configs("juggle_shm")
    assert {"interface": "juggle_shm", "channel": owner.channel} in configs


def test_send_and_recv_take_a_few_microseconds_not_milliseconds(nodes):
    """Not a timing assertion: a loose sanity bound (100x the measured cost)."""
    a, b, _ = nodes
    start = time.perf_counter()
    for k in range(100):
        a.send(std(k))
        assert b.recv(0) is not None
    assert time.perf_counter() - start < 5.0

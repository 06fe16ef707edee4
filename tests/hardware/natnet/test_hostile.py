"""Datagrams an attacker on the lab network (or a broken server) can send, and what the
receiver and the client make of them: a forged SERVERINFO, a corrupt frame number, frames too
big to decode cheaply, a flood queued behind a poll. Each of these broke main before issue 15
(the version switched, 28 billion frames "missed", 96 ms per frame, a 2.5 s poll)."""

import socket

import numpy as np
import pytest

from juggle.hardware.natnet.client import ClientConfig, NatNetClient
from juggle.hardware.natnet.decode import FrameLimits, decode_frame
from juggle.hardware.natnet.encode import encode_server_info, marker_set_flood
from juggle.hardware.natnet.messages import ServerInfo
from juggle.hardware.natnet.protocol import NATNET_3, PacketError, Version
from juggle.hardware.natnet.receiver import SERVERINFO_WINDOW, Receiver

from .conftest import packet
from .test_receiver import BALLS, INFO, frame

FORGED = ServerInfo("Motive", Version(2, 1), Version(4, 1, 0, 0), 1_000_000, 1511, False,
                    "0.0.0.0")


def test_a_forged_server_info_does_not_switch_the_version():
    rx = Receiver()
    rx.expect_server_info(0.0)  # the client's CONNECT
    assert rx.handle(encode_server_info(INFO), 0.01) is None
    assert rx.version == NATNET_3
    assert rx.handle(encode_server_info(FORGED), 1.0) is None  # nobody asked
    assert rx.version == NATNET_3 and rx.server_info == INFO
    got = [rx.handle(frame(n), 1.0 + n / 120) for n in range(1, 101)]
    assert all(g is not None for g in got)
    c = rx.counts
    assert (c.unsolicited, c.frames, c.dropped) == (1, 100, 1)
    assert "answers no CONNECT" in rx.last_error


def test_a_configured_version_takes_only_the_answer_to_a_connect():
    rx = Receiver(NATNET_3)
    rx.handle(encode_server_info(FORGED), 0.0)
    assert rx.version == NATNET_3 and rx.server_info is None
    rx.expect_server_info(5.0)
    rx.handle(encode_server_info(FORGED), 5.0 + SERVERINFO_WINDOW + 0.1)  # too late
    assert rx.version == NATNET_3
    rx.expect_server_info(10.0)
    rx.handle(encode_server_info(INFO), 10.05)  # the answer
    rx.handle(encode_server_info(FORGED), 10.06)  # a second one: the wait has ended
    assert rx.server_info == INFO and rx.counts.unsolicited == 3


def test_a_corrupt_frame_number_is_a_reset_not_billions_of_misses():
    rx = Receiver(NATNET_3)
    assert rx.handle(frame(1000), 0.0) is not None
    assert rx.handle(frame(2**31 - 7), 1 / 120) is not None  # corrupt: far ahead
    assert rx.handle(frame(1002), 2 / 120) is not None  # the real count again: behind
    assert rx.handle(frame(1004), 3 / 120) is not None  # 1003 lost
    c = rx.counts
    assert (c.frames, c.resets, c.missed, c.out_of_order) == (4, 2, 1, 0)


def test_a_long_outage_is_missed_frames_not_a_reset():
    rx = Receiver(NATNET_3)
    rx.handle(frame(10), 0.0)
    rx.handle(frame(10 + 1200), 10.0)  # 10 s without frames at 120 Hz
    assert (rx.counts.missed, rx.counts.resets) == (1199, 0)


def test_a_frame_of_empty_marker_sets_is_refused_before_it_is_decoded():
    flood = marker_set_flood(7)
    assert len(flood) > 65_000
    with pytest.raises(PacketError) as info:
        decode_frame(flood[4:], NATNET_3)
    assert info.value.kind == "oversized" and "marker sets" in str(info.value)
    rx = Receiver(NATNET_3)
    assert rx.handle(flood, 0.0) is None
    assert rx.handle(frame(8), 0.01) is not None
    assert (rx.counts.oversized, rx.counts.frames) == (1, 1)
    assert rx.counts.rejected == {"oversized": 1}


@pytest.mark.parametrize("limits, kept", [(FrameLimits(markers=2), True),
                                          (FrameLimits(markers=1), False)])
def test_frame_limits_are_the_receivers(limits, kept):
    rx = Receiver(NATNET_3, limits=limits)
    assert (rx.handle(frame(1, BALLS), 0.0) is not None) == kept  # two markers
    assert rx.counts.oversized == (0 if kept else 1)


def test_limits_cover_every_list():
    """The real capture's first frame (5 labeled, 5 other markers, one rigid body) under
    limits one short of each of its lists."""
    raw = packet("mocapframe_packet_v3.bin")[4:]
    decode_frame(raw, NATNET_3, FrameLimits(markers=6, rigid_bodies=1, marker_sets=2))
    for lim in (FrameLimits(markers=4), FrameLimits(rigid_bodies=0)):
        with pytest.raises(PacketError, match="allowed"):
            decode_frame(raw, NATNET_3, lim)


class StepClock:
    """A clock that moves ``step`` [s] each time it is read: the client's deadline then
    depends on how many datagrams it handled, not on how fast this machine is."""

    def __init__(self, step: float) -> None:
        self.t, self.step = 0.0, step

    def __call__(self) -> float:
        self.t += self.step
        return self.t


def test_poll_stops_at_its_timeout_under_a_flood_and_loses_nothing():
    clock = StepClock(0.005)
    cfg = ClientConfig(server="127.0.0.1", local="127.0.0.1", data_port=0, version=NATNET_3,
                       keepalive_s=0, ping_s=0)
    with NatNetClient(cfg, clock=clock) as client, \
            socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
        tx.bind(("127.0.0.1", 0))
        flood = marker_set_flood(1, size=2000)  # small: the test needs no large buffer
        for _ in range(60):
            tx.sendto(flood, client.data_address)
        for n in range(2, 7):
            tx.sendto(frame(n), client.data_address)
        first = client.poll(0.05)
        handled = client.counts.datagrams
        # two clock reads per datagram (deadline check, stamp): 0.05 s lasts about 5 of them
        assert 1 <= handled <= 8 and first == []
        frames = list(first)
        for _ in range(200):
            if client.counts.datagrams == 65:
                break
            frames += client.poll(0.05)
    assert client.counts.datagrams == 65 and client.counts.oversized == 60
    assert [f.frame_number for f in frames] == [2, 3, 4, 5, 6]
    np.testing.assert_array_equal(frames[0].markers, BALLS)

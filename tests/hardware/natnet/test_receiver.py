"""The receiver's state between datagrams: version, clock, order of frames, sources, counts."""

import dataclasses

import numpy as np
import pytest

from juggle.hardware.natnet.encode import (
    encode_echo,
    encode_frame,
    encode_server_info,
    encode_text,
    marker_frame,
)
from juggle.hardware.natnet.frame import FRAME_MODELS_CHANGED
from juggle.hardware.natnet.messages import Response, ServerInfo, Text
from juggle.hardware.natnet.protocol import NATNET_3, MessageId, Version, pack_message
from juggle.hardware.natnet.receiver import REORDER_WINDOW, MarkerSource, Receiver
from juggle.io.takes import world_transform

from .conftest import packet

HZ = 1_000_000
INFO = ServerInfo("Motive", Version(2, 1), NATNET_3, HZ, 1511, False, "0.0.0.0")
BALLS = np.array([[0.5, 1.0, -0.25], [0.0, 1.5, 0.125]])


def frame(n, markers=BALLS, ticks=(1_000_000, 1_002_000, 1_004_000), params=0):
    f = marker_frame(n, markers, n / 120, ticks)
    return encode_frame(dataclasses.replace(f, timing=dataclasses.replace(f.timing,
                                                                          params=params)))


def test_frames_wait_for_the_version():
    rx = Receiver()
    assert rx.handle(frame(1), 0.0) is None
    assert rx.counts.no_version == 1
    assert rx.handle(encode_server_info(INFO), 0.0) is None
    got = rx.handle(frame(2), 5.0)
    assert got is not None and rx.version == NATNET_3 and rx.counts.frames == 1
    np.testing.assert_array_equal(got.markers, BALLS)
    assert got.latency == pytest.approx(0.004) and got.software_latency == pytest.approx(0.002)
    assert got.t_exposure == pytest.approx(5.0 - 0.004)  # no clock sync: t_received - latency


def test_a_configured_version_decodes_without_server_info():
    rx = Receiver(NATNET_3)
    got = rx.handle(packet("mocapframe_packet_v3.bin"), 1.0)
    assert got.frame_number == 162734 and got.markers.shape == (1, 3)
    assert np.isnan(got.latency) and got.t_exposure == 1.0  # no clock frequency yet


def test_order_of_frames():
    rx = Receiver(NATNET_3)
    assert rx.handle(frame(100), 0.0) is not None
    assert rx.handle(frame(100), 0.0) is None  # duplicate
    assert rx.handle(frame(99), 0.0) is None  # late
    assert rx.handle(frame(103), 0.0) is not None  # 101 and 102 missed
    assert rx.handle(frame(103 - REORDER_WINDOW - 1), 0.0) is not None  # a restart
    c = rx.counts
    assert (c.frames, c.out_of_order, c.missed) == (3, 2, 2)


def test_only_the_server_is_listened_to():
    rx = Receiver(NATNET_3, server="127.0.0.1")
    assert rx.handle(frame(1), 0.0, ("10.0.0.9", 1511)) is None
    assert rx.handle(frame(2), 0.0, ("127.0.0.1", 1511)) is not None
    assert rx.counts.foreign == 1 and "not the server" in rx.last_error


@pytest.mark.parametrize("source, first, occluded", [(MarkerSource.UNLABELED, 1, 0),
                                                     (MarkerSource.LABELED, 6, 3),
                                                     (MarkerSource.OTHER, 5, 0)])
def test_marker_sources(source, first, occluded):
    """The first frame: 5 markers of rigid body 2 (labeled and in the legacy list) and one
    unlabeled; the occluded frame: 4 labeled markers of rigid body 7, one occluded."""
    rx = Receiver(NATNET_3, source=source)
    assert len(rx.handle(packet("mocapframe_packet_v3.bin"), 0.0).markers) == first
    assert len(rx.handle(packet("mocapframe_packet_occluded_v3.bin"), 0.0).markers) == occluded


def test_in_world_is_the_take_transform():
    """Motive's Y-up frame to the Z-up world, as for a Motive CSV take."""
    got = Receiver(NATNET_3).handle(frame(1), 0.0)
    tf = world_transform("y", 90.0, (1.0, 2.0, 0.5))
    np.testing.assert_allclose(got.in_world(tf), BALLS @ tf[:3, :3].T + tf[:3, 3])
    np.testing.assert_allclose(got.in_world(world_transform("y"))[0], [0.5, 0.25, 1.0])


def test_echo_clock_synchronisation():
    """An echo sent at 10.000 s and answered at 10.002 s with server tick 5_000_000 (5 s of a
    1 MHz clock) puts server tick t at local 10.001 + (t - 5e6) / 1e6."""
    rx = Receiver()
    rx.handle(encode_server_info(INFO), 0.0)
    rx.handle(encode_echo(10_000_000_000, 5_000_000), 10.002)
    rx.handle(encode_echo(11_000_000_000, 6_000_000), 11.010)  # slower: not used
    got = rx.handle(frame(1, ticks=(5_500_000, 5_501_000, 5_502_000)), 10.504)
    assert got.t_exposure == pytest.approx(10.501)


def test_messages_and_flags():
    rx = Receiver(NATNET_3)
    rx.handle(pack_message(MessageId.RESPONSE, np.float32(120.0).tobytes()), 0.0)
    rx.handle(encode_text(MessageId.MESSAGESTRING, "hello"), 0.0)
    assert rx.messages[0] == Response(np.float32(120.0).tobytes())
    assert rx.messages[1] == Text(MessageId.MESSAGESTRING, "hello")
    rx.handle(frame(1, params=FRAME_MODELS_CHANGED), 0.0)
    assert rx.models_changed and rx.counts.other == 2


def test_non_finite_markers_are_left_out():
    markers = np.array([[0.0, 1.0, 2.0], [np.nan, 0.0, 0.0], [np.inf, 1.0, 1.0]])
    got = Receiver(NATNET_3).handle(frame(1, markers), 0.0)
    np.testing.assert_array_equal(got.markers, [[0.0, 1.0, 2.0]])

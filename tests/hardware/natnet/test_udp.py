"""The client and the simulated Motive over real UDP on 127.0.0.1 (ephemeral ports). Waits
have generous deadlines and nothing asserts how long anything took."""

import socket
import time

import numpy as np
import pytest

from juggle.hardware.natnet.client import ClientConfig, NatNetClient
from juggle.hardware.natnet.emitter import EMITTER_CLOCK_HZ, NatNetEmitter
from juggle.hardware.natnet.errors import ConnectTimeoutError, NatNetError
from juggle.hardware.natnet.messages import Response
from juggle.hardware.natnet.protocol import Version

LOCAL = "127.0.0.1"
DEADLINE = 5.0  # [s] a wait that is not met by then fails the test


def poll_until(client, done, emitter=None):
    frames = []
    deadline = time.monotonic() + DEADLINE
    while not done(frames) and time.monotonic() < deadline:
        if emitter is not None:
            emitter.serve()
        frames += client.poll(0.01)
    return frames


def config(emitter, **kw):
    return ClientConfig(server=LOCAL, local=LOCAL, command_port=emitter.command_address[1],
                        data_port=0, **kw)


def handshake(client, emitter):
    client.send_connect()
    assert emitter.serve(timeout=DEADLINE) >= 1
    poll_until(client, lambda _: client.server_info is not None)
    assert client.server_info is not None


@pytest.mark.parametrize("version", [Version(3, 0, 0, 0), Version(4, 1, 0, 0)], ids=str)
def test_frames_to_a_fixed_port_with_garbage_between(version, rng):
    with NatNetEmitter(version=version) as emitter, \
            NatNetClient(config(emitter, ping_s=0)) as client:
        emitter.data_to = client.data_address
        handshake(client, emitter)
        assert client.server_info.natnet_version == version
        assert client.server_info.clock_hz == EMITTER_CLOCK_HZ
        sent = [rng.uniform(-2, 2, size=(k, 3)) for k in (3, 0, 5)]
        emitter.send_markers(sent[0])
        emitter.send_raw(b"hello, not NatNet")  # foreign: no such message id
        emitter.send_raw(b"\x07\x00\xff\x00" + bytes(10))  # a frame cut short
        emitter.send_markers(sent[1])
        emitter.send_markers(sent[2])
        frames = poll_until(client, lambda f: len(f) >= 3, emitter)
        assert [f.frame_number for f in frames] == [1, 2, 3]
        for f, m in zip(frames, sent, strict=True):
            np.testing.assert_array_equal(f.markers, m.astype(np.float32).astype(float))
            assert np.isfinite(f.latency) and f.latency >= 0
        c = client.counts
        assert (c.frames, c.foreign, c.truncated, c.internal) == (3, 1, 1, 0)


def test_frames_to_the_connected_client_and_requests():
    """No fixed destination: the emitter streams to the clients that connected, here the
    client's command socket; model definitions, a FrameRate request and echo pings."""
    with NatNetEmitter(rate_hz=240.0) as emitter, \
            NatNetClient(config(emitter, ping_s=0.05)) as client:
        handshake(client, emitter)
        assert emitter.subscribers == {client.command_address}
        client.request_model_definitions()
        client.request("FrameRate")
        client.ping()
        poll_until(client, lambda _: client.receiver.model_definitions is not None and
                   any(isinstance(m, Response) for m in client.receiver.messages), emitter)
        assert client.receiver.model_definitions.complete
        (answer,) = [m for m in client.receiver.messages if isinstance(m, Response)]
        assert answer.as_float == 240.0
        markers = np.array([[0.25, 1.5, -0.5]])
        emitter.send_markers(markers, t_exposure=time.monotonic() - 0.002)
        (got,) = poll_until(client, lambda f: len(f) >= 1, emitter)
        np.testing.assert_array_equal(got.markers, markers)
        assert got.latency > 0 and np.isfinite(got.t_exposure)  # clock synchronised
        assert client.counts.dropped == 0
        client.close()
        emitter.serve(timeout=DEADLINE)  # the DISCONNECT
        assert emitter.subscribers == set()


def test_connect_times_out_naming_the_server():
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind((LOCAL, 0))
    port = probe.getsockname()[1]
    probe.close()  # nobody listens there now
    cfg = ClientConfig(server=LOCAL, local=LOCAL, command_port=port, data_port=0)
    with NatNetClient(cfg) as client, pytest.raises(ConnectTimeoutError) as info:
        client.connect(timeout=0.3)
    assert info.value.server == (LOCAL, port) and info.value.waited == 0.3
    assert f"{LOCAL}:{port} did not answer CONNECT within 0.3 s" in str(info.value)


def test_misuse_is_a_natnet_error():
    with pytest.raises(NatNetError, match="not open"):
        NatNetClient(ClientConfig()).poll()
    with pytest.raises(NatNetError, match="multicast needs"):
        NatNetClient(ClientConfig(multicast=True, data_port=0))
    with pytest.raises(NatNetError, match="not supported"):
        NatNetEmitter(version=Version(2, 9))

"""The simulated cameras as a NatNet server, read back by the lab's NatNet client over UDP."""

from __future__ import annotations

import numpy as np

from juggle.config import load_config
from juggle.hardware.natnet.client import ClientConfig, NatNetClient
from juggle.hardware.natnet.protocol import Version
from juggle.hardware.natnet.settings import capture_transform
from juggle.sim.natnet_cameras import NatNetCameras

SETTINGS = ("mocap.noise_std=[0,0,0]", "mocap.dropout=0", "mocap.latency=0",
            "natnet.command_port=0", "natnet.yaw_deg=30", "natnet.offset=[0.2,-0.1,0.05]")


def _pair(clock):
    cfg = load_config(overrides=SETTINGS)
    cams = NatNetCameras(cfg, np.random.default_rng(0), clock)
    host, port = cams.emitter.command_address
    client = NatNetClient(ClientConfig(server=host, command_port=port, data_port=0,
                                       version=Version(3, 0), ping_s=0.0), clock=clock)
    client.open()
    return cfg, cams, client


def _connect(cams, client):
    client.send_connect()
    for _ in range(200):
        cams.flush(0.0)
        client.poll(0.005)
        if client.server_info is not None:
            return
    raise AssertionError("no SERVERINFO from the simulated cameras")


def test_frames_arrive_in_the_world_frame_with_their_exposure_time():
    now = {"t": 0.0}
    cfg, cams, client = _pair(lambda: now["t"])
    try:
        _connect(cams, client)
        balls = np.array([[0.5, 0.1, 1.2], [1.3, 0.7, 1.0], [0.2, -0.4, 0.8]])
        got = []
        for k in range(30):  # 30 ms of simulated time at 1 kHz: 3 frames at 100 Hz
            t = k * 0.001
            now["t"] = t
            cams.step(t, lambda: balls)
            cams.flush(t)
            got += client.poll(0.01)
        for _ in range(20):
            if len(got) >= 3:
                break
            got += client.poll(0.01)
        assert len(got) == 3
        transform = capture_transform(cfg)
        for f, t in zip(got, (0.0, 0.01, 0.02), strict=True):
            world = f.in_world(transform)
            np.testing.assert_allclose(np.sort(world, axis=0), np.sort(balls, axis=0),
                                       atol=1e-6)  # NatNet sends float32 [m]
            assert abs(f.t_exposure - t) < 1e-6
        # the stream is in Motive's frame (y up), not the world's
        assert not np.allclose(np.sort(got[0].markers, axis=0), np.sort(balls, axis=0))
        assert client.counts.malformed == client.counts.truncated == 0
    finally:
        client.close()
        cams.close()


def test_capture_transform_is_the_take_transform():
    cfg = load_config(overrides=("natnet.up_axis=y", "natnet.yaw_deg=90"))
    t = capture_transform(cfg)
    # Motive's y up becomes the world's z, then a quarter turn about z
    np.testing.assert_allclose(t[:3, :3] @ [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], atol=1e-12)

"""`juggle mocap listen` against the simulated cameras serving NatNet on 127.0.0.1."""

from __future__ import annotations

import threading
import time

import numpy as np

from juggle.cli.main import main
from juggle.config import load_config
from juggle.io.takes import read_take
from juggle.sim.natnet_cameras import NatNetCameras

BALLS = np.array([[0.5, 0.1, 1.2], [1.3, 0.7, 1.0]])


def _serve(cams, stop):
    t0 = time.monotonic()
    while not stop.is_set():
        t = time.monotonic() - t0
        cams.step(t, lambda: BALLS)
        cams.flush(t)
        time.sleep(0.001)


def test_listen_prints_and_saves_a_take(tmp_path, capsys):
    cfg = load_config(overrides=("mocap.noise_std=[0,0,0]", "natnet.command_port=0"))
    cams = NatNetCameras(cfg, np.random.default_rng(0), time.monotonic)
    port = cams.emitter.command_address[1]
    stop = threading.Event()
    th = threading.Thread(target=_serve, args=(cams, stop), daemon=True)
    th.start()
    try:
        out = tmp_path / "take.npz"
        code = main(["mocap", "listen", "--seconds", "1.0", "--every", "10", "--set",
                     f"natnet.command_port={port}", "--save", str(out)])
    finally:
        stop.set()
        th.join(2.0)
        cams.close()
    assert code == 0
    text = capsys.readouterr().out
    assert text.startswith("connected: juggle")
    assert "datagrams skipped: none; markers rejected: 0 outside the volume, 0 out of reach" \
        in text
    take = read_take(out)
    assert len(take.t) >= 20  # 100 Hz for about a second
    last = take.markers[-1]
    np.testing.assert_allclose(np.sort(last[np.isfinite(last[:, 0])], axis=0),
                               np.sort(BALLS, axis=0), atol=1e-5)


def test_listen_reports_what_it_rejected(tmp_path, capsys):
    """Hostile datagrams from the server's address between the cameras' frames: a forged
    SERVERINFO, an oversized frame, garbage, a frame with a 1e30 m marker; listen prints the
    genuine frames' markers only and says what it skipped."""
    import socket

    from juggle.hardware.natnet.encode import (
        encode_frame,
        encode_server_info,
        marker_frame,
        marker_set_flood,
    )
    from juggle.hardware.natnet.messages import ServerInfo
    from juggle.hardware.natnet.protocol import Version

    cfg = load_config(overrides=("mocap.noise_std=[0,0,0]", "natnet.command_port=0",
                                 "mocap.dropout=0"))
    cams = NatNetCameras(cfg, np.random.default_rng(0), time.monotonic)
    port = cams.emitter.command_address[1]
    stop = threading.Event()
    forged = encode_server_info(ServerInfo("Motive", Version(2, 1), Version(4, 1, 0, 0), 1000,
                                           1511, False, "0.0.0.0"))
    crazy = encode_frame(marker_frame(10**6, np.array([[1e30, 0.0, 1.0]]), 0.0))

    def attack():
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
            time.sleep(0.4)  # connected by then
            for dest in sorted(cams.emitter.subscribers):
                for raw in (forged, marker_set_flood(1), b"garbage", crazy):
                    tx.sendto(raw, dest)

    th = threading.Thread(target=_serve, args=(cams, stop), daemon=True)
    at = threading.Thread(target=attack, daemon=True)
    th.start()
    at.start()
    try:
        code = main(["mocap", "listen", "--seconds", "1.0", "--every", "1000", "--set",
                     f"natnet.command_port={port}", "--set", "mocap.dropout=0"])
    finally:
        stop.set()
        th.join(2.0)
        at.join(2.0)
        cams.close()
    assert code == 0
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert "datagrams skipped: 1 foreign, 1 oversized, 1 unsolicited;" in last, last
    assert "markers rejected: 1 outside the volume" in last, last
    assert "2 resets of the frame count" in last, last  # to 10**6 and back


def test_listen_without_a_server_is_one_line_error(capsys):
    code = main(["mocap", "listen", "--seconds", "0.5", "--set", "natnet.command_port=9",
                 "--set", "natnet.connect_timeout=0.3"])
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("juggle: error: ")

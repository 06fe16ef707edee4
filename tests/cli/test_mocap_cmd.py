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
    assert "0 truncated, 0 malformed, 0 foreign" in text
    take = read_take(out)
    assert len(take.t) >= 20  # 100 Hz for about a second
    last = take.markers[-1]
    np.testing.assert_allclose(np.sort(last[np.isfinite(last[:, 0])], axis=0),
                               np.sort(BALLS, axis=0), atol=1e-5)


def test_listen_without_a_server_is_one_line_error(capsys):
    code = main(["mocap", "listen", "--seconds", "0.5", "--set", "natnet.command_port=9",
                 "--set", "natnet.connect_timeout=0.3"])
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("juggle: error: ")

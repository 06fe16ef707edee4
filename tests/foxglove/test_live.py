"""The live stream: a WebSocket client on loopback, against the stream and against juggle run."""

from __future__ import annotations

import json
import os
import re
import signal
import socket
import time
from dataclasses import replace

import numpy as np
import pytest
from websockets.sync.client import connect

from juggle.config import load_config
from juggle.foxglove.live import LiveStream, StreamError
from juggle.foxglove.topics import TOPICS
from juggle.runtime.logfiles import load_run
from tests.runtime.conftest import start_live, wait_for, wait_live

SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]


class Viewer:
    """A minimal Foxglove WebSocket client: the advertised channels, subscriptions, messages
    (subscription id, log time [ns], payload)."""

    def __init__(self, port: int, timeout: float = 30.0, max_queue: int = 16) -> None:
        self._conn = connect(f"ws://127.0.0.1:{port}", subprotocols=SUBPROTOCOLS,
                             open_timeout=timeout, max_queue=max_queue)
        self.ws = self._conn.__enter__()  # websockets' way: the connection as a context
        self.channels: dict[str, dict] = {}
        self.messages: list[tuple[int, int, bytes]] = []
        self._subs: dict[int, str] = {}

    def advertised(self, n: int, timeout: float = 30.0) -> dict[str, dict]:
        deadline = time.monotonic() + timeout
        while len(self.channels) < n and time.monotonic() < deadline:
            self._take(deadline - time.monotonic())
        return self.channels

    def subscribe(self, topics: list[str]) -> None:
        subs = []
        for topic in topics:
            k = len(self._subs) + 1
            self._subs[k] = topic
            subs.append({"id": k, "channelId": self.channels[topic]["id"]})
        self.ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))

    def received(self, topic: str) -> list[tuple[int, bytes]]:
        return [(t, data) for k, t, data in self.messages if self._subs.get(k) == topic]

    def until(self, done, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while not done() and time.monotonic() < deadline:
            self._take(deadline - time.monotonic())

    def _take(self, timeout: float) -> None:
        try:
            m = self.ws.recv(timeout=max(0.01, timeout))
        except TimeoutError:
            return
        if isinstance(m, str):
            d = json.loads(m)
            if d.get("op") == "advertise":
                for c in d["channels"]:
                    self.channels[c["topic"]] = c
        elif m[0] == 1:  # message data: opcode, subscription id, log time, payload
            self.messages.append((int.from_bytes(m[1:5], "little"),
                                  int.from_bytes(m[5:13], "little"), bytes(m[13:])))

    def close(self) -> None:
        self._conn.__exit__(None, None, None)


def _stream(**fx) -> LiveStream:
    cfg = load_config()
    return LiveStream(replace(cfg, foxglove=replace(cfg.foxglove, port=0, **fx)))


def test_a_viewer_gets_every_topic_and_the_records_thinned_to_the_control_rate(sim_log):
    stream = _stream(control_hz=50.0)  # every 10th tick of 500 Hz
    viewer = Viewer(stream.port)
    try:
        channels = viewer.advertised(len(TOPICS))
        assert set(channels) == set(TOPICS)
        for topic, (schema, _) in TOPICS.items():
            assert channels[topic]["schemaName"] == schema
        viewer.subscribe(["/arm/control", "/balls/tracks", "/scene/arm"])
        time.sleep(0.5)  # the server takes the subscription in
        ch = load_run(sim_log).channels
        control, tracks = ch["control"][:100], ch["tracks"][:20]
        stream.static(0.0)
        stream.static(1.0)  # not again before STATIC_EVERY
        stream.publish("control", control[:55])
        stream.publish("control", control[55:])  # thinning goes on across batches
        stream.publish("tracks", tracks)
        viewer.until(lambda: len(viewer.received("/arm/control")) >= 10
                     and len(viewer.received("/balls/tracks")) >= 20, 30.0)
        got = viewer.received("/arm/control")
        assert len(got) == 10 and stream.thinned == 90
        np.testing.assert_array_equal([t for t, _ in got], np.round(control["t"][::10] * 1e9))
        np.testing.assert_array_equal([json.loads(d)["q"] for _, d in got], control["q"][::10])
        assert len(viewer.received("/balls/tracks")) == 20
        assert len(viewer.received("/scene/arm")) == 1
        assert stream.slow_viewers == 0  # a viewer that keeps up loses nothing
    finally:
        viewer.close()
        stream.close()


def test_a_viewer_that_does_not_read_loses_messages_and_never_holds_the_stream(sim_log):
    """The SDK queues ``foxglove.backlog`` messages for a viewer and drops the oldest: a
    viewer that stops reading gets fewer than were sent, and publishing does not wait. The
    viewer's client holds one message and reads no more from the socket meanwhile; the
    stream sends 15 MB, more than the loopback socket's buffers hold, so the server's queue
    for it must overflow (a matter of sizes, not of timing)."""
    stream = _stream(backlog=16, control_hz=500.0)
    viewer = Viewer(stream.port, max_queue=1)
    try:
        viewer.advertised(len(TOPICS))
        viewer.subscribe(["/arm/control"])
        time.sleep(0.5)
        control = load_run(sim_log).channels["control"]
        for k in range(10):  # tens of thousands of ticks at once, nobody reading
            later = control.copy()
            later["t"] += 100.0 * k  # ten runs' worth, one after the other
            stream.publish("control", later)
        sent = stream.topics.counts["/arm/control"]
        assert sent == 10 * len(control) > 30000
        viewer.until(lambda: False, 3.0)  # read what is left for us
        got = viewer.received("/arm/control")
        assert 0 < len(got) < sent
        times = [t for t, _ in got]
        assert times == sorted(times)  # what arrives is in order, the rest is gone
        assert stream.slow_viewers >= 1  # the SDK said so, and the stream counted it
    finally:
        viewer.close()
        stream.close()


def test_a_port_in_use_is_an_error_naming_the_settings():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        cfg = load_config()
        with pytest.raises(StreamError, match=rf"foxglove\.port {port}"):
            LiveStream(replace(cfg, foxglove=replace(cfg.foxglove, port=port)))


def test_juggle_run_foxglove_streams_and_goes_on_when_the_viewer_process_dies(tmp_path):
    """`juggle run --foxglove`: a client on loopback receives the advertised channels and
    messages; a kill -9 of the stream's process is noted and the run ends as asked."""
    proc = start_live(tmp_path, duration=14.0, flags=("--foxglove", "--foxglove-port", "0"))
    err = tmp_path / "stderr.txt"

    def address():
        found = re.search(r"Foxglove: ws://127\.0\.0\.1:(\d+)", err.read_text())
        return found or proc.poll() is not None

    found = wait_for(address, 300, "the stream's address")
    assert proc.poll() is None, err.read_text()
    viewer = Viewer(int(found.group(1)))
    try:
        assert set(viewer.advertised(len(TOPICS))) == set(TOPICS)
        viewer.subscribe(["/arm/control", "/tf", "/tracking/balls"])
        viewer.until(lambda: all(viewer.received(t) for t in
                                 ("/arm/control", "/tf", "/tracking/balls")), 60.0)
        for topic in ("/arm/control", "/tf", "/tracking/balls"):
            assert viewer.received(topic), topic
        q = json.loads(viewer.received("/arm/control")[-1][1])["q"]
        assert len(q) == 4 and all(np.isfinite(q))
    finally:
        viewer.close()
    table = json.loads((next(tmp_path.glob("2*")) / "processes.json").read_text())
    os.kill(next(p["pid"] for p in table if p["name"] == "foxglove"), signal.SIGKILL)
    live = wait_live(proc, tmp_path)
    assert live.code == 0, live.stdout + live.stderr
    assert "foxglove: died" in live.stderr and "the run goes on without it" in live.stderr
    notes = load_run(live.run_dir).notes("viewer_lost")
    assert len(notes) == 1 and notes[0]["process"] == "foxglove"

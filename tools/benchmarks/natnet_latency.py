"""NatNet receive-to-channel latency: a frame sent over UDP -> the ``frames`` ring's reader.

Three spawned processes on the default config (``config/sim.yaml``, with ``mocap.rate_hz``
125 for the ring's size). An **emitter** (a simulated Motive,
:class:`~juggle.hardware.natnet.emitter.NatNetEmitter`, on a free command port of 127.0.0.1)
sends NatNet frames of ``JUGGLE_BENCH_NATNET_MARKERS`` (default 3) unlabeled markers, unicast
to the client that connected, on a fixed 8 ms schedule (125 Hz, the lab's OptiTrack rate) for
``JUGGLE_BENCH_NATNET_SECONDS`` (default 10) seconds; each frame's send time is
``time.monotonic()`` taken just before the ``sendto`` (after encoding), and the emitter answers
the client's requests (CONNECT, KEEPALIVE, echo pings) between frames. The **mocap** process
does what ``procs/mocap.py`` does with ``runtime.mocap_source: natnet``:
:class:`~juggle.hardware.natnet.client.NatNetClient` with ``client_config`` (data port 0: any
free port, so that a live run's 1510/1511 are left alone) connects, then ``poll(0.002)``,
``in_world(capture_transform)``, ``encode_frame`` and ``frames.publish(now)`` on the run clock
with ``t0 = 0`` (so ``t`` is ``time.monotonic()``); it notes the NatNet frame number of every
ring seq it publishes. A **reader** process spins on ``RingReader.read`` and notes when it saw
each record (``JUGGLE_BENCH_NATNET_READER_SLEEP`` [us]: sleep this long between empty reads
instead, e.g. 500 as the tracking process does). Records are matched to send times by seq ->
frame number; the first 0.2 s are not counted. The mocap and reader processes are pinned to
different CPUs where there are two, the emitter to the reader's (it stands for another
machine: it should not take the mocap process's CPU). ``JUGGLE_BENCH_NATNET_FIFO`` gives the
mocap process a SCHED_FIFO priority (default none: the normal scheduler, as in a live run).
"""

from __future__ import annotations

import multiprocessing
import os
import time

import numpy as np

from benchmarks._affinity import cpus as _cpus
from benchmarks._affinity import fifo as _fifo
from benchmarks._affinity import pin as _pin
from juggle.config import load_config
from juggle.config.schema import Config
from juggle.ipc.channels import (
    ChannelSpec,
    create_all,
    new_prefix,
    open_reader,
    open_writer,
    unlink_all,
)
from juggle.runtime.clock import LoopClock, RunClock

SECONDS = float(os.environ.get("JUGGLE_BENCH_NATNET_SECONDS", "10"))
MARKERS = int(os.environ.get("JUGGLE_BENCH_NATNET_MARKERS", "3"))
READER_SLEEP = float(os.environ.get("JUGGLE_BENCH_NATNET_READER_SLEEP", "0")) * 1e-6  # [s]
FIFO = int(os.environ.get("JUGGLE_BENCH_NATNET_FIFO", "0"))  # the mocap process's priority
RATE = 125.0  # [Hz] the lab's OptiTrack
PERIOD = 1.0 / RATE
WARMUP = 0.2  # [s] not counted
NATNET_POLL = 0.002  # [s] procs/mocap.py's longest wait for a datagram
SERVE_MARGIN = 0.001  # [s] the emitter stops answering requests this long before a frame
START_TIMEOUT = 60.0  # [s] for a process to start, the client to connect
OVERRIDES = (f"mocap.rate_hz={RATE}",)

DESCRIPTION = {
    "natnet_to_channel_us_p50": "frame sent (UDP, 127.0.0.1) -> its record read from the "
                                "frames ring by the reader process, median [us]",
    "natnet_to_channel_us_p99": "the same, p99 [us]",
    "natnet_to_channel_us_max": "the same, maximum [us]",
    "natnet_publish_us_p50": "frame sent -> the mocap process's publish stamp (record t), "
                             "median [us]",
    "natnet_publish_us_p99": "the same, p99 [us]",
    "natnet_ring_us_p50": "publish stamp -> read by the reader (the ring alone), median [us]",
    "natnet_frames": "frames the latency figures are over (after the first 0.2 s)",
    "natnet_lost": "frames sent that the reader never saw (UDP, client or ring)",
    "natnet_bad_frames": "records with the wrong marker count or positions (transform)",
    "natnet_dropped_datagrams": "datagrams the client dropped (truncated, malformed, foreign, "
                                "out of order, ...)",
    "emitter_period_err_us_p99": "emitter: how late it woke after its tick, p99 [us]",
    "emitter_skipped": "emitter: ticks skipped after a stall (the schedule never bursts)",
    "reader_sleep_us": "the reader's sleep between empty reads [us] (0: it spins)",
    "mocap_fifo": "the mocap process's SCHED_FIFO priority (0: normal scheduler)",
    "pinned": "1 if the mocap and reader processes ran pinned to two different CPUs",
}


def _config(command_port: int = 0) -> Config:
    """The default config, 125 Hz, the emitter's command port, any free data port."""
    return load_config(None, [*OVERRIDES, f"natnet.command_port={command_port}",
                              "natnet.data_port=0"])


def _frames_spec() -> ChannelSpec:
    from juggle.runtime.records import channel_specs

    return next(s for s in channel_specs(_config()) if s.name == "frames")


def _world(number: int, count: int) -> np.ndarray:
    """(count, 3) [m] the world positions of the markers of frame ``number`` (balls above the
    table, moving so that every frame differs)."""
    i = np.arange(count, dtype=float)
    phase = number * PERIOD * 2.0 * np.pi + i
    return np.column_stack([0.1 * i + 0.05 * np.cos(phase), 0.4 + 0.05 * np.sin(phase),
                            1.0 + 0.3 * np.sin(0.5 * phase)])


def _emitter(cpu, seconds, markers, go, stop, conn) -> None:
    """Simulated Motive: serve until ``go``, then one frame per 8 ms tick for ``seconds``."""
    from juggle.hardware.natnet.emitter import NatNetEmitter
    from juggle.hardware.natnet.encode import encode_frame as natnet_frame
    from juggle.hardware.natnet.encode import marker_frame
    from juggle.hardware.natnet.protocol import Version
    from juggle.hardware.natnet.settings import capture_transform

    _pin(cpu)
    cfg = _config()
    to_capture = np.linalg.inv(capture_transform(cfg))
    r, d = to_capture[:3, :3], to_capture[:3, 3]
    ticks = int(seconds * RATE)
    sent, late = np.full(ticks, np.nan), np.zeros(ticks)
    datagrams = 0
    with NatNetEmitter(host=cfg.natnet.server, command_port=0,
                       version=Version.parse(cfg.natnet.version), rate_hz=RATE) as emitter:
        conn.send(emitter.command_address[1])
        give_up = time.monotonic() + 2 * START_TIMEOUT
        while not go.is_set() and time.monotonic() < give_up:
            emitter.serve(0.01)
        monotonic = time.monotonic
        clock = LoopClock(RunClock(0.0), PERIOD, spin=0.0)  # sleeps: Motive's jitter is not ours
        for k in range(ticks):
            while (rest := clock.next - clock.clock.now() - SERVE_MARGIN) > 0:
                emitter.serve(rest)  # answer pings promptly: the client's clock sync
            late[k] = clock.wait()
            number = k + 1
            capture = _world(number, markers) @ r.T + d
            t = monotonic()
            tick = emitter.ticks(t)
            emitter.frame_number = number
            data = natnet_frame(marker_frame(number, capture, t, (tick, tick, tick)),
                                emitter.version)
            sent[k] = monotonic()
            datagrams += emitter.send_raw(data)
        conn.send((sent, late[int(WARMUP * RATE):], clock.overruns, datagrams))
        while not stop.wait(0.005):  # until the client has finished (its KEEPALIVEs)
            emitter.serve()


def _mocap(spec, prefix, port, cpu, connected, stop, conn) -> None:
    """procs/mocap.py's natnet source, noting the frame number of each seq it publishes."""
    from juggle.hardware.natnet.client import NatNetClient
    from juggle.hardware.natnet.settings import capture_transform, client_config
    from juggle.runtime.codec import encode_frame

    pinned = _pin(cpu)
    fifo = _fifo(FIFO)
    cfg = _config(port)
    transform = capture_transform(cfg)
    frames = open_writer(spec, prefix)
    clock = RunClock(0.0)  # the run clock with t0 = 0: time.monotonic()
    numbers = np.zeros(int(SECONDS * RATE) + 1000, dtype=np.int64)  # [seq - 1]
    try:
        with NatNetClient(client_config(cfg), clock=clock.now) as client:
            client.connect(cfg.natnet.connect_timeout)
            connected.set()
            while not stop.is_set():
                for f in client.poll(NATNET_POLL):
                    markers = f.in_world(transform)
                    encode_frame(frames.staging, f.t_exposure, markers)
                    seq = frames.publish(clock.now())
                    if seq <= len(numbers):
                        numbers[seq - 1] = f.frame_number
            counts, errors = client.counts, client.socket_errors
        conn.send((pinned, fifo, numbers[:frames.seq], counts.dropped, errors))
    finally:
        frames.close()


def _reader(spec, prefix, cpu, ready, stop, conn) -> None:
    """Read the frames ring (spinning, or sleeping READER_SLEEP when empty) until ``stop``."""
    pinned = _pin(cpu)
    reader = open_reader(spec, prefix)
    size = int(SECONDS * RATE) + 1000
    seqs = np.zeros(size, dtype=np.int64)
    t_pub, t_seen = np.zeros(size), np.zeros(size)
    n_markers = np.zeros(size, dtype=np.int64)
    first = np.zeros((size, 3))
    read, monotonic, sleep = reader.read, time.monotonic, time.sleep
    n = 0
    ready.set()
    check = 0.0
    try:
        while True:
            recs = read()
            now = monotonic()
            if not len(recs):
                if now > check:  # (an Event costs a lock: look only every 10 ms)
                    check = now + 0.01
                    if stop.is_set() and not reader.pending:
                        break
                if READER_SLEEP > 0:
                    sleep(READER_SLEEP)
                continue
            for rec in recs:
                if n < size:
                    seqs[n], t_pub[n], t_seen[n] = rec["seq"], rec["t"], now
                    n_markers[n] = rec["n"]
                    first[n] = rec["markers"][0]
                    n += 1
        dropped = reader.dropped
    finally:
        reader.close()
    conn.send((pinned, seqs[:n], t_pub[:n], t_seen[:n], n_markers[:n], first[:n], dropped))


def _recv(conn, timeout: float, who: str):
    if not conn.poll(timeout):
        raise RuntimeError(f"natnet_latency: no answer from the {who} within {timeout:.0f} s")
    return conn.recv()


def run() -> dict[str, float]:
    ctx = multiprocessing.get_context("spawn")
    spec = _frames_spec()
    cpu_mocap, cpu_reader = _cpus()
    go, stop, ready, connected = ctx.Event(), ctx.Event(), ctx.Event(), ctx.Event()
    (e_in, e_out), (m_in, m_out), (r_in, r_out) = (ctx.Pipe(duplex=False) for _ in range(3))
    procs = []
    prefix = new_prefix()
    segments = create_all([spec], prefix)  # the owner: unlinked in the finally below
    try:
        emitter = ctx.Process(target=_emitter,
                              args=(cpu_reader, SECONDS, MARKERS, go, stop, e_out))
        reader = ctx.Process(target=_reader, args=(spec, prefix, cpu_reader, ready, stop, r_out))
        procs += [emitter, reader]
        emitter.start()
        reader.start()
        port = _recv(e_in, START_TIMEOUT, "emitter")
        if not ready.wait(START_TIMEOUT):
            raise RuntimeError("natnet_latency: the reader process did not start")
        mocap = ctx.Process(target=_mocap,
                            args=(spec, prefix, port, cpu_mocap, connected, stop, m_out))
        procs.append(mocap)
        mocap.start()
        if not connected.wait(START_TIMEOUT):
            raise RuntimeError("natnet_latency: the NatNet client did not connect")
        go.set()
        sent, late, skipped, _datagrams = _recv(e_in, SECONDS + START_TIMEOUT, "emitter")
        time.sleep(0.1)  # the last frame's way through
        stop.set()
        pinned_m, fifo, numbers, client_dropped, _errors = _recv(m_in, 30, "mocap process")
        pinned_r, seqs, t_pub, t_seen, n_markers, first, _ring_dropped = _recv(
            r_in, 30, "reader process")
        for p in procs:
            p.join(30)
    finally:
        stop.set()
        for p in procs:
            if p.is_alive():
                p.kill()
        unlink_all(segments)

    # seq -> NatNet frame number -> send time
    number = numbers[seqs - 1]
    valid = (number >= 1) & (number <= len(sent))
    seqs, t_pub, t_seen, n_markers, first, number = (
        a[valid] for a in (seqs, t_pub, t_seen, n_markers, first, number))
    t_sent = sent[number - 1]
    expected = np.array([_world(int(k), MARKERS)[0] for k in number]).reshape(-1, 3)
    bad = (n_markers != MARKERS) | ~np.isclose(first, expected, atol=1e-4).all(axis=1)
    keep = number > int(WARMUP * RATE)
    to_channel = (t_seen - t_sent)[keep] * 1e6
    publish = (t_pub - t_sent)[keep] * 1e6
    ring = (t_seen - t_pub)[keep] * 1e6
    nan = float("nan")

    def pct(us: np.ndarray, q: float) -> float:
        return float(np.percentile(us, q)) if us.size else nan

    return {
        "natnet_to_channel_us_p50": pct(to_channel, 50),
        "natnet_to_channel_us_p99": pct(to_channel, 99),
        "natnet_to_channel_us_max": float(to_channel.max()) if to_channel.size else nan,
        "natnet_publish_us_p50": pct(publish, 50),
        "natnet_publish_us_p99": pct(publish, 99),
        "natnet_ring_us_p50": pct(ring, 50),
        "natnet_frames": float(to_channel.size),
        "natnet_lost": float(np.count_nonzero(~np.isnan(sent)) - np.unique(number).size),
        "natnet_bad_frames": float(np.count_nonzero(bad)),
        "natnet_dropped_datagrams": float(client_dropped),
        "emitter_period_err_us_p99": pct(late * 1e6, 99),
        "emitter_skipped": float(skipped),
        "reader_sleep_us": READER_SLEEP * 1e6,
        "mocap_fifo": float(fifo),
        "pinned": float(pinned_m and pinned_r),
    }

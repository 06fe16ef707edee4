"""One-way latency of a shared-memory Slot between two processes at 500 Hz, and Ring throughput.

Latency: a writer process publishes a state record (q, qd, tau: 4 floats each) into a
:class:`~juggle.ipc.Slot` on a fixed 2 ms schedule for ``JUGGLE_BENCH_CHANNEL_SECONDS`` (default
10) seconds: it sleeps until 0.3 ms before each tick, spins to the tick, and publishes with
``t = time.monotonic()`` (a tick missed in a stall is skipped, as the live loops do). A reader
process spins on ``read_new`` and takes ``time.monotonic() - rec['t']`` for every new record:
publish, visibility and copy together. The first 0.2 s are not counted (start-up). Both
processes are spawned (as the live run starts its processes) and pinned to different CPUs where
there are two. The normal scheduler, unless ``JUGGLE_BENCH_CHANNEL_FIFO`` gives the writer a
SCHED_FIFO priority (the reader busy-waits: under SCHED_FIFO the kernel would throttle it).

Throughput: the writer publishes ``RING_RECORDS`` 64-byte records into a 1024-record
:class:`~juggle.ipc.Ring` without pause while the reader drains it.
"""

from __future__ import annotations

import multiprocessing
import os
import time

import numpy as np

from benchmarks._affinity import cpus as _cpus
from benchmarks._affinity import fifo as _fifo
from benchmarks._affinity import pin as _pin
from juggle.ipc import record_dtype
from juggle.ipc.channels import (
    ChannelSpec,
    create_all,
    new_prefix,
    open_reader,
    open_writer,
    unlink_all,
)
from juggle.runtime.clock import LoopClock, RunClock

SECONDS = float(os.environ.get("JUGGLE_BENCH_CHANNEL_SECONDS", "10"))
FIFO = int(os.environ.get("JUGGLE_BENCH_CHANNEL_FIFO", "0"))  # writer's priority (0: none)
PERIOD = 0.002  # [s] 500 Hz
SPIN = 0.0003  # [s] busy-wait before each tick
WARMUP = 0.2  # [s] not counted
RING_RECORDS = 200_000
RING_CAPACITY = 1024

STATE = record_dtype([("q", np.float64, (4,)), ("qd", np.float64, (4,)),
                      ("tau", np.float64, (4,)), ("last", np.int8)])
SMALL = record_dtype([("v", np.float64, (6,))])  # 64 bytes

DESCRIPTION = {
    "channel_us_p50": "Slot one-way latency, 500 Hz writer -> spinning reader, median [us]",
    "channel_us_p99": "the same, p99 [us]",
    "channel_us_max": "the same, maximum [us]",
    "channel_count": "records the latency figures are over",
    "channel_missed": "records published but never seen by the reader (seq gaps)",
    "channel_busy": "reader reads that fell back to the previous copy (every try overlapped)",
    "writer_period_err_us_p99": "writer: how late it woke after its tick, p99 [us]",
    "writer_skipped": "writer: ticks skipped after a stall (the schedule never bursts)",
    "ring_records_per_s": f"Ring: 64-byte records/s published flat out ({RING_RECORDS} "
                          "records, a reader draining)",
    "ring_read_per_s": "Ring: records/s the draining reader received",
    "ring_dropped_frac": "Ring: share of the records the reader lost to overruns",
    "pinned": "1 if the writer and the reader ran pinned to two different CPUs",
    "writer_fifo": "the writer's SCHED_FIFO priority (0: normal scheduler)",
}


def _slot_writer(spec, prefix, cpu, seconds, conn) -> None:
    pinned = _pin(cpu)
    fifo = _fifo(FIFO)
    slot = open_writer(spec, prefix)
    st = slot.staging
    ticks = int(seconds / PERIOD)
    late = np.empty(ticks)
    clock = LoopClock(RunClock(0.0), PERIOD, SPIN)  # the live loops' schedule: skips, no burst
    for k in range(ticks):
        late[k] = clock.wait()
        st["q"] = k
        st["last"] = k == ticks - 1
        slot.publish(time.monotonic())
    slot.close()
    conn.send((pinned, fifo, late, clock.overruns))


def _slot_reader(spec, prefix, cpu, seconds, ready, conn) -> None:
    pinned = _pin(cpu)
    slot = open_reader(spec, prefix)
    read_new, monotonic = slot.read_new, time.monotonic
    lat = np.empty(int(seconds / PERIOD) + 10)
    seqs = np.empty(len(lat), dtype=np.int64)
    n = seen = 0
    ready.set()
    give_up = monotonic() + seconds + 30
    while True:
        rec = read_new(seen)
        if rec is None or rec["seq"] <= seen:  # (a fallback copy is not new)
            if monotonic() > give_up:
                break
            continue
        lat[n] = monotonic() - rec["t"]
        seen = seqs[n] = int(rec["seq"])
        n += 1
        if rec["last"]:
            break
    busy = slot.busy
    slot.close()
    conn.send((pinned, lat[:n], seqs[:n], busy))


def _ring_writer(spec, prefix, cpu, count, conn) -> None:
    _pin(cpu)
    ring = open_writer(spec, prefix)
    st, publish = ring.staging, ring.publish
    start = time.perf_counter()
    for k in range(count):
        st["v"] = k
        publish(0.0)
    seconds = time.perf_counter() - start
    ring.close()
    conn.send(seconds)


def _ring_reader(spec, prefix, cpu, count, ready, conn) -> None:
    _pin(cpu)
    reader = open_reader(spec, prefix)
    ready.set()
    give_up = time.monotonic() + 120
    while reader.head == 0 and time.monotonic() < give_up:
        pass
    start = time.perf_counter()
    while reader.next <= count and time.monotonic() < give_up:
        reader.read()
    seconds = time.perf_counter() - start
    received, dropped = reader.received, reader.dropped
    reader.close()
    conn.send((seconds, received, dropped))


def _pair(writer, reader, spec, arg):
    """Run ``reader`` and then, once it is ready, ``writer`` in two spawned processes on the
    channel ``spec``; returns what each sent back."""
    ctx = multiprocessing.get_context("spawn")
    prefix = new_prefix()
    segments = create_all([spec], prefix)
    cpu_w, cpu_r = _cpus()
    ready = ctx.Event()
    (r_in, r_out), (w_in, w_out) = ctx.Pipe(duplex=False), ctx.Pipe(duplex=False)
    procs = [ctx.Process(target=reader, args=(spec, prefix, cpu_r, arg, ready, r_out)),
             ctx.Process(target=writer, args=(spec, prefix, cpu_w, arg, w_out))]
    try:
        procs[0].start()
        if not ready.wait(60):
            raise RuntimeError("the reader process did not start")
        procs[1].start()
        got_w, got_r = w_in.recv(), r_in.recv()
        for p in procs:
            p.join(30)
    finally:
        for p in procs:
            if p.is_alive():
                p.kill()
        unlink_all(segments)
    return got_w, got_r


def run() -> dict[str, float]:
    (pinned_w, fifo, late, skipped), (pinned_r, lat, seqs, busy) = _pair(
        _slot_writer, _slot_reader, ChannelSpec("state", STATE), SECONDS)
    skip = int(WARMUP / PERIOD)
    keep = seqs > skip
    us = lat[keep] * 1e6
    out = {
        "channel_us_p50": float(np.percentile(us, 50)),
        "channel_us_p99": float(np.percentile(us, 99)),
        "channel_us_max": float(us.max()),
        "channel_count": float(us.size),
        "channel_missed": float(int(seqs[-1]) - len(seqs)),
        "channel_busy": float(busy),
        "writer_period_err_us_p99": float(np.percentile(late[skip:], 99) * 1e6),
        "writer_skipped": float(skipped),
    }
    w_seconds, (r_seconds, received, dropped) = _pair(
        _ring_writer, _ring_reader, ChannelSpec("stream", SMALL, RING_CAPACITY), RING_RECORDS)
    out["ring_records_per_s"] = RING_RECORDS / w_seconds
    out["ring_read_per_s"] = received / r_seconds
    out["ring_dropped_frac"] = dropped / RING_RECORDS
    out["pinned"] = float(pinned_w and pinned_r)
    out["writer_fifo"] = float(fifo)
    return out

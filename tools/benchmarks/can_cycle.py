"""The WAM's 500 Hz CAN cycle between two processes on the shared-memory bus (``juggle_shm``).

A "WAM" process (node 1) answers each group position request (GET P to group 0x404, data
[48]) with four position replies, one per puck n = 1..4 on id ``(n << 5) | 0x403`` (dlc 3, a
22-bit count: the request's number), and consumes the packed torque frames (id 0x401, dlc 8,
data[0] = 0xAA), as ``../shared/reference/wam-can.md`` describes; the values are dummies. A
"host" process (node 0) runs a fixed 2 ms schedule for ``JUGGLE_BENCH_CAN_SECONDS`` (default
10) seconds: it sleeps until 0.3 ms before each tick and spins to it, sends the request,
receives the four replies (``recv`` with a 10 ms timeout each), then sends one torque frame.
The cycle time is request sent -> fourth reply received (``time.perf_counter``); the first
0.2 s are not counted. Both processes are spawned, each opens its node with
``can.Bus(interface="juggle_shm", ...)``, and they are pinned to different CPUs where there
are two. ``JUGGLE_BENCH_CAN_POLL`` and ``JUGGLE_BENCH_CAN_SPIN`` [us] set the buses'
``poll_interval`` and ``spin`` (default the bus's: 50 us and 300 us); ``JUGGLE_BENCH_CAN_FIFO``
gives both processes a SCHED_FIFO priority (default none: the normal scheduler).
"""

from __future__ import annotations

import multiprocessing
import os
import secrets
import time

import can
import numpy as np

from benchmarks._affinity import cpus as _cpus
from benchmarks._affinity import fifo as _fifo
from benchmarks._affinity import pin as _pin
from juggle.hardware.canbus import create_bus
from juggle.hardware.canbus.shmbus import POLL_INTERVAL
from juggle.hardware.canbus.shmbus import SPIN as BUS_SPIN
from juggle.runtime.clock import LoopClock, RunClock

SECONDS = float(os.environ.get("JUGGLE_BENCH_CAN_SECONDS", "10"))
POLL = float(os.environ.get("JUGGLE_BENCH_CAN_POLL", str(POLL_INTERVAL * 1e6))) * 1e-6  # [s]
RECV_SPIN = float(os.environ.get("JUGGLE_BENCH_CAN_SPIN", str(BUS_SPIN * 1e6))) * 1e-6  # [s]
FIFO = int(os.environ.get("JUGGLE_BENCH_CAN_FIFO", "0"))  # both processes' priority (0: none)
PERIOD = 0.002  # [s] 500 Hz
SPIN = 0.0003  # [s] busy-wait before each tick
WARMUP = 0.2  # [s] not counted
REPLY_TIMEOUT = 0.010  # [s] per reply
GET_P = 0x404  # GET P from the host (node 0) to the group of all WAM pucks
TORQUES = 0x401  # packed torques to the lower WAM group
PUCKS = (1, 2, 3, 4)
REPLY_IDS = tuple((n << 5) | 0x403 for n in PUCKS)

DESCRIPTION = {
    "can_cycle_us_p50": "request sent -> fourth position reply received, median [us]",
    "can_cycle_us_p99": "the same, p99 [us]",
    "can_cycle_us_max": "the same, maximum [us]",
    "can_cycle_count": "cycles the figures are over",
    "can_cycle_total_us_p50": "request sent -> torque frame sent (the whole exchange), median [us]",
    "can_cycle_timeouts": "cycles in which a reply did not come within 10 ms",
    "can_cycle_bad_replies": "replies with an unexpected id or position value",
    "wam_torque_frames": "torque frames the WAM process consumed",
    "bus_overruns": "frames lost to ring overruns, both nodes",
    "host_period_err_us_p99": "host: how late it woke after its tick, p99 [us]",
    "host_skipped": "host: ticks skipped after a stall (the schedule never bursts)",
    "poll_interval_us": "the buses' poll_interval [us] (0: spinning recv)",
    "spin_us": "the buses' spin [us]: a waiting recv polls this long before it sleeps",
    "fifo": "both processes' SCHED_FIFO priority (0: normal scheduler)",
    "pinned": "1 if the two processes ran pinned to two different CPUs",
}


def _count(v: int) -> bytes:
    """A 22-bit position count as a puck sends it (3 bytes, big-endian, 6 bits first)."""
    v &= 0x3FFFFF
    return bytes(((v >> 16) & 0x3F, (v >> 8) & 0xFF, v & 0xFF))


def _wam(channel: str, cpu: int | None, ready, stop, conn) -> None:
    """Node 1: answer position requests, consume torque frames, until ``stop``."""
    pinned = _pin(cpu)
    _fifo(FIFO)
    requests = torques = 0
    with can.Bus(interface="juggle_shm", channel=channel, node=1, poll_interval=POLL,
                 spin=RECV_SPIN) as bus:
        replies = [can.Message(arbitration_id=i, is_extended_id=False, data=b"\0\0\0")
                   for i in REPLY_IDS]
        ready.set()
        while not stop.is_set():
            msg = bus.recv(timeout=0.05)
            if msg is None:
                continue
            if msg.arbitration_id == GET_P and bytes(msg.data) == b"\x30":
                requests += 1
                data = _count(requests)
                for reply in replies:
                    reply.data = bytearray(data)
                    bus.send(reply)
            elif msg.arbitration_id == TORQUES and msg.dlc == 8 and msg.data[0] == 0xAA:
                torques += 1
        overruns = bus.overruns
    conn.send((pinned, requests, torques, overruns))


def _host(channel: str, cpu: int | None, seconds: float, conn) -> None:
    """Node 0: the 500 Hz cycle for ``seconds``."""
    pinned = _pin(cpu)
    fifo = _fifo(FIFO)
    ticks = int(seconds / PERIOD)
    cycle, total, late = np.full(ticks, np.nan), np.full(ticks, np.nan), np.zeros(ticks)
    timeouts = bad = 0
    request = can.Message(arbitration_id=GET_P, is_extended_id=False, data=[48])
    torque = can.Message(arbitration_id=TORQUES, is_extended_id=False, data=[0xAA, *[0] * 7])
    perf = time.perf_counter
    with can.Bus(interface="juggle_shm", channel=channel, node=0, poll_interval=POLL,
                 spin=RECV_SPIN) as bus:
        clock = LoopClock(RunClock(0.0), PERIOD, SPIN)  # the live loops' schedule
        for k in range(ticks):
            late[k] = clock.wait()
            t0 = perf()
            bus.send(request)
            want = _count(k + 1)
            for _ in PUCKS:
                msg = bus.recv(timeout=REPLY_TIMEOUT)
                if msg is None:
                    timeouts += 1
                    break
                if msg.arbitration_id not in REPLY_IDS or bytes(msg.data) != want:
                    bad += 1
            else:
                cycle[k] = perf() - t0
            bus.send(torque)
            total[k] = perf() - t0
            if msg is None:  # a late reply would spoil the next cycle's count
                while bus.recv(timeout=REPLY_TIMEOUT) is not None:
                    pass
        overruns = bus.overruns
        skipped = clock.overruns
    skip = int(WARMUP / PERIOD)
    conn.send((pinned, fifo, cycle[skip:], total[skip:], late[skip:], timeouts, bad, skipped,
               overruns))


def run() -> dict[str, float]:
    ctx = multiprocessing.get_context("spawn")
    channel = f"juggle-bench-{os.getpid()}-{secrets.token_hex(3)}"
    cpu_host, cpu_wam = _cpus()
    ready, stop = ctx.Event(), ctx.Event()
    (w_in, w_out), (h_in, h_out) = ctx.Pipe(duplex=False), ctx.Pipe(duplex=False)
    with create_bus(channel, nodes=2, capacity=256):
        procs = [ctx.Process(target=_wam, args=(channel, cpu_wam, ready, stop, w_out)),
                 ctx.Process(target=_host, args=(channel, cpu_host, SECONDS, h_out))]
        try:
            procs[0].start()
            if not ready.wait(60):
                raise RuntimeError("the WAM process did not open its node within 60 s")
            procs[1].start()
            pinned_h, fifo, cycle, total, late, timeouts, bad, skipped, h_over = h_in.recv()
            stop.set()
            pinned_w, _requests, torques, w_over = w_in.recv()
            for p in procs:
                p.join(30)
        finally:
            for p in procs:
                if p.is_alive():
                    p.kill()
    us = cycle[~np.isnan(cycle)] * 1e6
    return {
        "can_cycle_us_p50": float(np.percentile(us, 50)),
        "can_cycle_us_p99": float(np.percentile(us, 99)),
        "can_cycle_us_max": float(us.max()),
        "can_cycle_count": float(us.size),
        "can_cycle_total_us_p50": float(np.nanpercentile(total, 50) * 1e6),
        "can_cycle_timeouts": float(timeouts),
        "can_cycle_bad_replies": float(bad),
        "wam_torque_frames": float(torques),
        "bus_overruns": float(h_over + w_over),
        "host_period_err_us_p99": float(np.percentile(late, 99) * 1e6),
        "host_skipped": float(skipped),
        "poll_interval_us": POLL * 1e6,
        "spin_us": RECV_SPIN * 1e6,
        "fifo": float(fifo),
        "pinned": float(pinned_h and pinned_w),
    }

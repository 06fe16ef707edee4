"""A NatNet flood: how long one ``poll`` lasts with a burst of crafted frames queued, and
whether the genuine frames behind them arrive.

One :class:`~juggle.hardware.natnet.client.NatNetClient` on 127.0.0.1 (the default
``natnet`` settings: frame limits, receive buffer; the version fixed at 3.0). From the server's
address a sender queues ``FLOOD`` (60) crafted frames of 64 KB each (nothing but empty marker
sets, 13,067 of them: :func:`~juggle.hardware.natnet.encode.marker_set_flood`, the cheapest
frame to send and the dearest to decode) and right after them ``REAL`` (20) genuine frames of
three markers, all before the first poll. Then ``poll(0.05)`` is called until the genuine
frames are in (or 3 s passed); every poll is timed. ``ROUNDS`` (5) rounds, each with a new
client; the figures are the worst round's. The same again with the frame limits lifted
(100,000 of each) for the comparison: what the limits buy.
"""

from __future__ import annotations

import contextlib
import socket
import time
from dataclasses import replace

import numpy as np

from juggle.config import load_config
from juggle.hardware.natnet.client import NatNetClient
from juggle.hardware.natnet.decode import FrameLimits, decode_frame
from juggle.hardware.natnet.encode import encode_frame, marker_frame, marker_set_flood
from juggle.hardware.natnet.errors import PacketError
from juggle.hardware.natnet.protocol import NATNET_3
from juggle.hardware.natnet.settings import client_config

FLOOD, REAL, ROUNDS, TIMEOUT = 60, 20, 5, 0.05
UNLIMITED = FrameLimits(100_000, 100_000, 100_000, 100_000, 100_000, 100_000)
BALLS = np.array([[0.5, 1.0, -0.25], [0.0, 1.5, 0.125], [0.2, 1.2, 0.3]])

DESCRIPTION = {
    "poll_ms_max_under_flood": f"the longest poll({TIMEOUT:g}) [ms] while {FLOOD} crafted "
                               "64 KB frames and the genuine ones behind them are drained, "
                               "worst round (target <= 60)",
    "frames_lost_after_flood": f"genuine frames sent right after the flood and not delivered, "
                               f"of {REAL} per round, summed over {ROUNDS} rounds (target 0)",
    "polls_to_drain": "polls until the genuine frames were in, worst round",
    "oversized_counted": "flood frames counted as oversized, of FLOOD x ROUNDS",
    "recv_buffer_bytes": "the data socket's receive buffer as the kernel set it [bytes]",
    "flood_frame_reject_us": "refusing one flood frame at its marker-set count [us], median",
    "flood_frame_decode_ms_unlimited": "decoding one flood frame whole, without limits [ms], "
                                       "median",
    "poll_ms_max_without_frame_limits": "the same longest poll with the limits lifted [ms] "
                                        "(the timeout alone bounds the drain)",
    "frames_lost_without_frame_limits": "genuine frames not delivered within 3 s with the "
                                        "limits lifted, of 2 rounds",
}


def _round(limits: FrameLimits | None) -> tuple[float, int, int, int, int]:
    """(longest poll [s], genuine frames lost, polls, oversized, receive buffer)."""
    cfg = load_config(overrides=("natnet.data_port=0",))
    base = client_config(cfg)
    ccfg = replace(base, version=NATNET_3, keepalive_s=0, ping_s=0,
                   limits=base.limits if limits is None else limits)
    flood = marker_set_flood(1)
    real = [encode_frame(marker_frame(n, BALLS, n / 120)) for n in range(2, 2 + REAL)]
    with NatNetClient(ccfg) as client, socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
        tx.bind(("127.0.0.1", 0))
        dest = client.data_address
        for _ in range(FLOOD):
            tx.sendto(flood, dest)
        for raw in real:
            tx.sendto(raw, dest)
        buf = client._sockets()[1].getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF)
        got: list[int] = []
        longest, polls = 0.0, 0
        deadline = time.monotonic() + 3.0
        while len(got) < REAL and time.monotonic() < deadline:
            t0 = time.perf_counter()
            frames = client.poll(TIMEOUT)
            longest = max(longest, time.perf_counter() - t0)
            polls += 1
            got += [f.frame_number for f in frames]
        return longest, REAL - len(set(got)), polls, client.counts.oversized, buf


def _per_frame() -> tuple[float, float]:
    payload = marker_set_flood(1)[4:]
    reject, decode = [], []
    for _ in range(20):
        t0 = time.perf_counter()
        with contextlib.suppress(PacketError):
            decode_frame(payload, NATNET_3)
        reject.append(time.perf_counter() - t0)
    for _ in range(5):
        t0 = time.perf_counter()
        decode_frame(payload, NATNET_3, UNLIMITED)
        decode.append(time.perf_counter() - t0)
    return float(np.median(reject)), float(np.median(decode))


def run() -> dict[str, float]:
    limited = [_round(None) for _ in range(ROUNDS)]
    unlimited = [_round(UNLIMITED) for _ in range(2)]
    reject, decode = _per_frame()
    return {
        "poll_ms_max_under_flood": max(r[0] for r in limited) * 1e3,
        "frames_lost_after_flood": float(sum(r[1] for r in limited)),
        "polls_to_drain": float(max(r[2] for r in limited)),
        "oversized_counted": float(sum(r[3] for r in limited)),
        "recv_buffer_bytes": float(min(r[4] for r in limited)),
        "flood_frame_reject_us": reject * 1e6,
        "flood_frame_decode_ms_unlimited": decode * 1e3,
        "poll_ms_max_without_frame_limits": max(r[0] for r in unlimited) * 1e3,
        "frames_lost_without_frame_limits": float(sum(r[1] for r in unlimited)),
    }

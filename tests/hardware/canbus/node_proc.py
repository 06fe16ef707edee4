"""Code the cross-process bus tests run in other processes (spawned: it must be importable).

Frames of the ping-pong carry their counter ``k`` in the id (``0x100 + k % 0x400``) and in
all eight data bytes (``k`` as little-endian uint64), so a reader can check each one whole.
"""

from __future__ import annotations

import sys

import can

from juggle.hardware.canbus import ShmBus

PING, PONG = 0x100, 0x500  # id bases of the two directions


def frame(base: int, k: int) -> can.Message:
    return can.Message(arbitration_id=base + k % 0x300, is_extended_id=False,
                       data=k.to_bytes(8, "little"))


def intact(msg: can.Message, base: int, k: int) -> bool:
    return (msg.arbitration_id == base + k % 0x300 and not msg.is_extended_id
            and bytes(msg.data) == k.to_bytes(8, "little") and msg.is_rx)


def echo(channel: str, node: int, count: int, ready, result) -> None:
    """Open ``node``, set ``ready``, answer each ping ``k`` with pong ``k``; store in
    ``result`` (a ``multiprocessing.Queue``) the errors seen and whether it attached
    foreign."""
    errors = []
    with ShmBus(channel, node=node) as bus:
        ready.set()
        for k in range(count):
            msg = bus.recv(timeout=10)
            if msg is None:
                errors.append(f"ping {k}: none within 10 s")
                break
            if not intact(msg, PING, k):
                errors.append(f"ping {k}: got {msg}")
            bus.send(frame(PONG, k))
        result.put((errors, bus.foreign, bus.overruns))


def main(argv: list[str]) -> int:
    """A process started *not* by multiprocessing: ``python -m tests.hardware.canbus.node_proc
    CHANNEL NODE COUNT`` opens NODE, sends pongs 0..COUNT-1, prints whether it attached
    foreign, and exits."""
    channel, node, count = argv[0], int(argv[1]), int(argv[2])
    with ShmBus(channel, node=node) as bus:
        for k in range(count):
            bus.send(frame(PONG, k))
        print("foreign" if bus.foreign else "tracked")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

"""Code the cross-process tests run in other processes (spawned: it must be importable).

The records of :data:`CHECK_DTYPE` carry their counter ``k`` in every field (``seq``, ``t``,
the 64 floats of ``x`` and the integer ``k``), so a reader can tell a torn copy from a whole one.
"""

from __future__ import annotations

import sys

import numpy as np

from juggle.ipc import Segment, record_dtype
from juggle.ipc.channels import ChannelSpec, open_writer

CHECK_DTYPE = record_dtype([("x", np.float64, (64,)), ("k", np.int64)])


def inconsistent(records: np.ndarray) -> np.ndarray:
    """The records (of :data:`CHECK_DTYPE`) whose fields do not all equal their seq."""
    seq = records["seq"].astype(np.int64)
    k = seq.astype(np.float64)
    ok = (records["x"] == k[:, None]).all(axis=1) & (records["k"] == seq) & (records["t"] == k)
    return records[~ok]


def publish_flat_out(spec: ChannelSpec, prefix: str, count: int, stop, ready, done) -> None:
    """Open the writing end of ``spec``, set ``ready``, then publish records 1, 2, ... with
    every field = k, without pause, until ``count`` records or until ``stop`` is set; store
    the number published in ``done`` (a ``multiprocessing.Value``)."""
    writer = open_writer(spec, prefix)
    staging = writer.staging
    ready.set()
    k = 0
    try:
        while k < count and not (k % 256 == 0 and stop.is_set()):
            k += 1
            staging["x"] = k
            staging["k"] = k
            writer.publish(float(k))
    finally:
        done.value = k
        writer.close()


def attach_and_close(name: str, value: int) -> None:
    """Attach as a multiprocessing child (not foreign), write ``value`` into the first word,
    close and return (the segment must survive this process's end)."""
    seg = Segment.attach(name, "child")
    seg.array(np.uint64, 1, 0)[0] = value
    seg.close()


def attach_and_leave(name: str, value: int) -> None:
    """Attach as a multiprocessing child, write ``value``, and exit without closing."""
    seg = Segment.attach(name, "child")
    seg.array(np.uint64, 1, 0)[0] = value


def main(argv: list[str]) -> int:
    """A process started *not* by multiprocessing: ``python -m tests.ipc.writer_proc NAME
    VALUE foreign|tracked`` attaches, writes VALUE into the first word, closes and exits."""
    name, value, mode = argv
    seg = Segment.attach(name, "independent", foreign=mode == "foreign")
    seg.array(np.uint64, 1, 0)[0] = int(value)
    seg.close()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

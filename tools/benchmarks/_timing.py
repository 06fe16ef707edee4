"""Timing helpers for benchmarks: medians over repeated blocks, in microseconds."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np


def per_call_us(fn: Callable[[], object], calls: int = 2000, blocks: int = 15) -> float:
    """Median over ``blocks`` of the mean time of one call [us], after a warm-up block."""
    for _ in range(calls // 10 + 1):
        fn()
    samples = []
    for _ in range(blocks):
        start = time.perf_counter_ns()
        for _ in range(calls):
            fn()
        samples.append((time.perf_counter_ns() - start) / calls / 1e3)
    return float(np.median(samples))


def machine_reference_us() -> float:
    """Median time [us] of a fixed workload of small-float Python and small numpy calls, the
    mix the per-frame and per-iteration code is made of. This VM's speed drifts by up to 2x
    with the host's load: benchmark figures taken at different times compare by this one."""
    a = np.arange(12.0)

    def work() -> float:
        acc = 0.0
        for i in range(200):
            x, y, z = 0.1 * i, 0.2 * i, 0.3 * i
            acc += (x * x + y * y + z * z) ** 0.5
        for _ in range(20):
            acc += float(np.dot(a, a))
        return acc

    return per_call_us(work, calls=200, blocks=15)

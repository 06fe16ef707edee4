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

"""Timing helpers shared by the benchmarks in this folder (run as ``python bench/X.py``)."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable


def throughput(step: Callable[[dict], int], batches: Iterable, steps: int, warmup: int) -> float:
    """Items per second over ``steps`` calls of ``step(batch)`` (it returns the batch's item
    count), after ``warmup`` untimed calls (worker start, allocator)."""
    it = iter(batches)
    n, t0 = 0, time.perf_counter()
    for k in range(steps + warmup):
        if k == warmup:
            n, t0 = 0, time.perf_counter()
        n += step(next(it))
    return n / (time.perf_counter() - t0)


def latency(fn, x, repeats: int) -> float:
    """Milliseconds per call of ``fn(x)``, after one untimed call."""
    fn(x)
    t0 = time.perf_counter()
    for _ in range(repeats):
        fn(x)
    return (time.perf_counter() - t0) / repeats * 1000

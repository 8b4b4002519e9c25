"""Timing helpers of the benchmark scripts (imported by them; not a benchmark itself).

Both clocks are kept: wall time is what a user waits; process CPU time is the steadier on a
shared machine (it does not count time spent waiting for a core).
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager

import torch
from threadpoolctl import threadpool_limits


def median_seconds(fn: Callable[[], object], repeats: int, warmup: int = 1) -> tuple[float, float]:
    """Median wall time and median process CPU time of one ``fn()`` call [s], over ``repeats``
    timed calls after ``warmup`` untimed ones."""
    if repeats < 1 or warmup < 0:
        raise ValueError(f"repeats, warmup: expected >= 1 and >= 0, got {repeats}, {warmup}")
    for _ in range(warmup):
        fn()
    wall, cpu = [], []
    for _ in range(repeats):
        w, c = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - w)
        cpu.append(time.process_time() - c)
    return statistics.median(wall), statistics.median(cpu)


@contextmanager
def threads(n: int) -> Iterator[None]:
    """torch's intra-op pool and numpy's BLAS limited to ``n`` threads inside the block
    (0: left as they are). One thread is the steadiest on a shared machine and gives every side
    of a comparison the same hardware (the references run on one thread)."""
    if n <= 0:
        yield
        return
    before = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        with threadpool_limits(n):
            yield
    finally:
        torch.set_num_threads(before)

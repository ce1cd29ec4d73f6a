"""Timing helper shared by the benchmarks (run them as scripts: ``python benchmarks/bench_x.py``)."""

import time


def best_of(fn, repeat=3):
    """Run ``fn()`` ``repeat`` times; return the shortest wall time [s] and the last result."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out

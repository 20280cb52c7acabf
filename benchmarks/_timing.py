"""Timing helper shared by the benchmark scripts (run as ``python benchmarks/<script>.py``)."""

import statistics
import time

__all__ = ["median_time"]


def median_time(fn, repeat=7, number=1):
    """Median over ``repeat`` runs of the mean time of ``number`` calls of ``fn()`` (seconds)."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        times.append((time.perf_counter() - t0) / number)
    return statistics.median(times)

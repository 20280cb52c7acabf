"""Timing helper shared by the benchmark scripts (run as ``python benchmarks/<script>.py``)."""

import argparse
import statistics
import time

__all__ = ["median_time", "parse_args"]


def parse_args(doc, argv=None, *, first_call=False):
    """The benchmark's command line: ``--help`` prints its docstring (what it measures and the
    baseline it prints beside); ``first_call`` adds ``--first-call`` (bench_batch.py)."""
    parser = argparse.ArgumentParser(
        description=doc, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    if first_call:
        parser.add_argument(
            "--first-call",
            action="store_true",
            help="also time a fresh process's first batch (its cold compile takes a minute)",
        )
    return parser.parse_args(argv)


def median_time(fn, repeat=7, number=1):
    """Median over ``repeat`` runs of the mean time of ``number`` calls of ``fn()`` (seconds)."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        times.append((time.perf_counter() - t0) / number)
    return statistics.median(times)

"""Benchmark: the robustness explorer's update at n = 1,000 and monte_carlo's throughput, serial against processes.

The setting is notebook 08's: pole set #2, k_f = 0.02 m/N, k_E log-uniform in [1e4, 1e7] N/m,
x_E = 0.2 m +- 1 mm, runs of 10 s at T = 10 ms. The explorer's update is timed on a change of
k_f (every run simulated again, nothing cached) and on a change of n down (the first runs of
the cached Monte Carlo); the baseline of the first is monte_carlo itself on the same setting,
measured in the same run, which is also the serial throughput (one process, the batch's own
threads), set against a process pool of this machine's cores.

Run: python benchmarks/bench_robustness.py
"""

import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor

import matplotlib

matplotlib.use("Agg")

sys.path.insert(0, os.path.dirname(__file__))

from _timing import median_time, parse_args  # noqa: E402

from forcepos.montecarlo import monte_carlo  # noqa: E402
from forcepos.simulation import jit  # noqa: E402
from forcepos.study import paper  # noqa: E402
from forcepos.widgets import RobustnessExplorer  # noqa: E402

N = 1000
SETTING = dict(k_E=(1e4, 1e7), x_E=(0.199, 0.201), t_end=10.0, progress=False)


def main():
    jit.compiled(wait=True)
    threads = {
        k: os.environ[k] for k in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS") if k in os.environ
    }
    print(
        f"BLAS threads from the environment: {threads or 'not set (library default)'}; "
        f"{os.cpu_count()} CPUs; load average {os.getloadavg()[0]:.1f}"
    )
    ctl = paper.controller(2)

    ex = RobustnessExplorer(pole_set=2, k_f=0.02, n=N, t_end=10.0)
    ex.auto_draw = False
    gains = iter([0.021, 0.022, 0.023, 0.024, 0.025, 0.026, 0.027])

    def move_k_f():
        ex.controls["k_f"].value = next(gains)
        assert ex.last_error is None and len(ex.state.result) == N

    update = median_time(move_k_f, repeat=3)
    sizes = iter([900, 800, 700, 600, 500, 400, 300])

    def move_n_down():
        ex.controls["n"].value = next(sizes)

    cached = median_time(move_n_down, repeat=5)
    ex.controls["n"].value = N
    draw = median_time(lambda: ex.figure.canvas.draw(), repeat=5)
    results = []

    def serial():
        results.append(monte_carlo(ctl, paper.FIG9, n=N, seed=8, k_f=0.02, **SETTING))

    core = median_time(serial, repeat=3)
    print(f"explorer update, k_f moved, {N} runs of 10 s:   {update:8.2f} s (median of 3)")
    print(f"  monte_carlo alone, same setting (baseline): {core:8.2f} s; ratio {update / core:.2f}")
    print(f"explorer update, n moved down (cached runs):  {cached * 1e3:8.1f} ms (median of 5)")
    print(f"explorer canvas draw (Agg):                   {draw * 1e3:8.1f} ms (median of 5)")

    t_serial = core
    workers = os.cpu_count() or 1
    with ProcessPoolExecutor(workers) as pool:
        monte_carlo(ctl, paper.FIG9, n=2 * workers, seed=8, chunk_size=1, executor=pool, **SETTING)
        t0 = time.perf_counter()
        parallel = monte_carlo(
            ctl, paper.FIG9, n=N, seed=8, k_f=0.02, executor=pool, chunk_size=50, **SETTING
        )
        t_pool = [time.perf_counter() - t0]
        for _ in range(2):
            t0 = time.perf_counter()
            monte_carlo(
                ctl, paper.FIG9, n=N, seed=8, k_f=0.02, executor=pool, chunk_size=50, **SETTING
            )
            t_pool.append(time.perf_counter() - t0)
    t_pool = sorted(t_pool)[1]
    assert parallel.table.equals(results[0].table)
    print(f"monte_carlo, {N} runs of 10 s, serial:        {N / t_serial:8.0f} runs/s")
    print(
        f"monte_carlo, process pool of {workers}:             {N / t_pool:8.0f} runs/s "
        f"({t_serial / t_pool:.2f}x serial; the same table)"
    )


if __name__ == "__main__":
    parse_args(__doc__)
    main()

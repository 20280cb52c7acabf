"""Benchmark: 1,000 Fig. 9-like runs by simulate_batch against 1,000 calls of simulate.

Fig. 9-like: 5 s, T = 10 ms, pole set #2, k_f = 0.02, x_d = 0.202 m, f_d = 0, k_E log-uniform in
[3e4, 3e5] N/m, x_E = 0.2 m +- 1 mm uniform (issue 13; target >= 2,000 runs/s on 2 cores).
Prints, from one run: the throughput of simulate_batch (median of 7 repeats, default threads
and one thread) and its ratio to 1,000 simulate calls measured in the same run (median of 3),
the median of one simulate of Fig. 8 (5 s; target <= 1.5 ms), the load average and the BLAS
threads setting; CPU times (all threads) next to the wall-clock ones, since the machine is
shared. With ``--first-call``, also the first call in a fresh process: numba loading its cached
kernel (and, with an empty cache, compiling it, about a minute of CPU on a loaded machine)
while the first runs use the same kernel as plain Python.

The machine is shared: run it a few times, with and without ``OPENBLAS_NUM_THREADS=1``.

Run: python benchmarks/bench_batch.py [--first-call]
"""

import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np
from _timing import median_time, parse_args

from forcepos.shortcuts import simulate, simulate_batch
from forcepos.simulation import jit
from forcepos.study import paper

FIRST_CALL = """
import time
t0 = time.perf_counter()
from forcepos.shortcuts import simulate
from forcepos.study import paper
t1 = time.perf_counter()
run = simulate(paper.FIG8.controller(), **paper.FIG8)
t2 = time.perf_counter()
from forcepos.simulation import jit
jit.compiled(wait=True)
t3 = time.perf_counter()
print(f"{t1 - t0:.3f} {t2 - t1:.3f} {t3 - t1:.3f}")
"""

N = 1000


def first_call(env):
    out = subprocess.run(
        [sys.executable, "-c", FIRST_CALL], capture_output=True, text=True, env=env, check=True
    )
    return [float(v) for v in out.stdout.split()]


def timed(fn, repeat):
    """Medians of the wall-clock and the process CPU time (s, all threads) of ``fn()``."""
    wall, cpu = [], []
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return statistics.median(wall), statistics.median(cpu)


def main():
    jit.compiled(wait=True)
    ctl = paper.controller(2)
    rng = np.random.default_rng(2026)
    k_E = np.exp(rng.uniform(np.log(3e4), np.log(3e5), N))
    x_E = 0.2 + rng.uniform(-1e-3, 1e-3, N)
    kw = dict(k_f=0.02, x_d=0.202, f_d=0.0, T=0.01, t_end=5.0)
    simulate_batch(ctl, k_E=k_E[:20], x_E=x_E[:20], **kw)  # warm up

    def singles():
        for k, x in zip(k_E, x_E):
            simulate(ctl, k_E=float(k), x_E=float(x), **kw)

    load = os.getloadavg()[0]
    blas = os.environ.get("OPENBLAS_NUM_THREADS", "not set")
    t_single = timed(singles, 3)
    batch = simulate_batch(ctl, k_E=k_E, x_E=x_E, **kw)
    rows = [
        (label, timed(lambda w=w: simulate_batch(ctl, k_E=k_E, x_E=x_E, workers=w, **kw), 7))
        for label, w in (("default threads", None), ("1 thread", 1))
    ]
    sc8 = paper.FIG8
    ctl8 = sc8.controller()
    fig8 = median_time(lambda: simulate(ctl8, **sc8), 31, 5)
    print(
        f"load average {load:.1f} (1 min, at the start), OPENBLAS_NUM_THREADS={blas}, "
        f"{os.cpu_count()} cores"
    )
    print(f"{N} Fig. 9-like runs ({int(batch.event_count.sum())} contact events):")
    print(
        f"  1,000 calls of simulate: median {t_single[0]:.3f} s, {N / t_single[0]:.0f} runs/s "
        f"(baseline; CPU {t_single[1]:.3f} s)"
    )
    for label, (med, cpu) in rows:
        print(
            f"  simulate_batch, {label}: median {med:.3f} s, {N / med:.0f} runs/s, "
            f"{t_single[0] / med:.1f}x the baseline (target >= 2,000 runs/s); CPU {cpu:.3f} s "
            f"({N / cpu:.0f} runs per CPU second)"
        )
    print(
        f"  settled {int(batch.settled.sum())}, bouncing {int(batch.bouncing.sum())}, "
        f"stable {int(batch.stable.sum())} of {N}"
    )
    print(f"Fig. 8 (5 s): simulate median {fig8 * 1e3:.2f} ms (target <= 1.5 ms)")
    if "--first-call" not in sys.argv[1:]:
        return
    env = dict(os.environ)
    warm = first_call(env)
    with tempfile.TemporaryDirectory() as cache:
        cold = first_call({**env, "NUMBA_CACHE_DIR": cache})
    for name, (imp, first, ready) in (("cache warm", warm), ("empty cache", cold)):
        print(
            f"  fresh process, {name}: import {imp:.2f} s, first simulate (Fig. 8) {first:.2f} s, "
            f"compiled kernel ready after {ready:.2f} s"
        )


if __name__ == "__main__":
    parse_args(__doc__, first_call=True)
    main()

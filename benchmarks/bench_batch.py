"""Benchmark: 1,000 Fig. 9-like runs by simulate_batch against 1,000 calls of simulate.

Fig. 9-like: 5 s, T = 10 ms, pole set #2, k_f = 0.02, x_d = 0.202 m, k_E log-uniform in
[3e4, 3e5] N/m, x_E = 0.2 m +- 1 mm uniform (issue 13; target >= 2,000 runs/s on 2 cores).
Also the first call in a fresh process: numba loading its cached kernel (and, with an empty
cache, compiling it) while the first runs use the same kernel as plain Python.

Run: python benchmarks/bench_batch.py
"""

import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from forcepos import paper, simulate, simulate_batch
from forcepos.simulation import kernel

FIRST_CALL = """
import time
t0 = time.perf_counter()
from forcepos import paper, simulate
t1 = time.perf_counter()
run = simulate(paper.FIG8.controller(), **paper.FIG8)
t2 = time.perf_counter()
from forcepos.simulation import kernel
kernel.compiled(wait=True)
t3 = time.perf_counter()
print(f"{t1 - t0:.3f} {t2 - t1:.3f} {t3 - t1:.3f}")
"""


def first_call(env):
    out = subprocess.run(
        [sys.executable, "-c", FIRST_CALL], capture_output=True, text=True, env=env, check=True
    )
    return [float(v) for v in out.stdout.split()]


def main():
    kernel.compiled(wait=True)
    ctl = paper.controller(2)
    rng = np.random.default_rng(2026)
    N = 1000
    k_E = np.exp(rng.uniform(np.log(3e4), np.log(3e5), N))
    x_E = 0.2 + rng.uniform(-1e-3, 1e-3, N)
    kw = dict(k_f=0.02, x_d=0.202, f_d=0.0, T=0.01, t_end=5.0)
    simulate_batch(ctl, k_E=k_E[:20], x_E=x_E[:20], **kw)  # warm up
    t0 = time.perf_counter()
    for k, x in zip(k_E, x_E):
        simulate(ctl, k_E=float(k), x_E=float(x), **kw)
    t_single = time.perf_counter() - t0
    rows = []
    for workers in (1, 2):
        times = []
        for _ in range(3):
            t0 = time.perf_counter()
            batch = simulate_batch(ctl, k_E=k_E, x_E=x_E, workers=workers, **kw)
            times.append(time.perf_counter() - t0)
        rows.append((workers, min(times), float(np.median(times))))
    print(f"{N} Fig. 9-like runs ({int(batch.event_count.sum())} contact events):")
    print(f"  1,000 calls of simulate: {t_single:.3f} s, {N / t_single:.0f} runs/s (baseline)")
    for workers, best, med in rows:
        print(
            f"  simulate_batch, {workers} thread(s): median {med:.3f} s, {N / med:.0f} runs/s "
            f"(best {N / best:.0f}); {t_single / med:.1f}x the baseline (target >= 2,000 runs/s)"
        )
    print(
        f"  settled {int(batch.settled.sum())}, bouncing {int(batch.bouncing.sum())}, "
        f"stable {int(batch.stable.sum())} of {N}"
    )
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
    main()

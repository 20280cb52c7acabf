"""Benchmark: the design tools over a range of barriers (targets: ``robust_gain_bound`` of one
design over [1e4, 1e7] N/m at 10 ms in <= 20 ms; the robust ``best_poles`` in <= 60 s;
``classify`` of a 60 s run in <= 10 ms beyond the run itself).

- ``robust_gain_bound`` of the paper's pole sets #1 and #2 over k_E in [1e4, 1e7] N/m, sampled
  at 10 ms (and with one sample of delay), continuous for comparison; baseline in the same
  run: a 200-point log grid of single bounds (``Loop.gain_bound`` at each k_E), whose least
  value is printed beside the robust one (the robust bound is never above it).
- ``best_poles`` against the range (``k_E=(1e4, 1e7)``, set #1's free-motion settling time
  and overshoot at 10 ms); baseline: the single-k_E ``best_poles`` at 1e5 N/m on the same spec.
- ``classify`` of Fig. 10's setting (at rest) and Fig. 8's (chaotic) run for 60 s; baseline:
  the 60 s run itself (``simulate``).

Medians of several repeats. Run: python benchmarks/bench_robust.py
"""

import dataclasses
import os
import time

import numpy as np
from _timing import median_time, parse_args

import forcepos
from forcepos import search
from forcepos.study import paper

RANGE = (1e4, 1e7)
GRID = 200


def grid_least(loop):
    """The baseline: the least of 200 single bounds on a log grid of k_E (m/N)."""
    ks = np.geomspace(*RANGE, GRID)
    values = []
    for k in ks:
        b = dataclasses.replace(loop, k_E=float(k), k_f=0.0).gain_bound()
        values.append(b.k_f_max if b.stable_at_zero else 0.0)
    return min(values)


def bounds():
    print(
        f"robust_gain_bound over k_E in [{RANGE[0]:g}, {RANGE[1]:g}] N/m (target <= 20 ms at 10 ms)"
    )
    print(
        f"{'case':34s} {'robust':>10s} {'k_f (m/N)':>12s} {'grid of 200':>12s}"
        f" {'least (m/N)':>12s} {'ratio':>7s}"
    )
    for s in (1, 2):
        ctl = paper.controller(s)
        for name, kw in (
            ("T = 10 ms", {"T": paper.T}),
            ("T = 10 ms, delay 1", {"T": paper.T, "delay": 1}),
            ("continuous", {}),
        ):
            loop = forcepos.Loop(ctl, k_E=RANGE[0], **kw)
            r = loop.robust_gain_bound(RANGE)
            t_r = median_time(lambda loop=loop: loop.robust_gain_bound(RANGE), 7)
            t_g = median_time(lambda loop=loop: grid_least(loop), 3)
            least = grid_least(loop)
            print(
                f"set #{s}, {name:26s} {t_r * 1e3:8.1f} ms {r.k_f:12.6g} {t_g * 1e3:9.0f} ms"
                f" {least:12.6g} {t_g / t_r:6.1f}x"
            )


def search_range():
    perf = search.step_performance(paper.controller(1), T=paper.T)
    spec = dict(settling_time=perf.settling_time, overshoot=perf.overshoot, T=paper.T)
    t0 = time.perf_counter()
    search.best_poles(paper.PLANT, 1e5, **spec)
    t_single = time.perf_counter() - t0
    t0 = time.perf_counter()
    robust = search.best_poles(paper.PLANT, RANGE, **spec)
    t_robust = time.perf_counter() - t0  # one call each: a search takes seconds
    print(
        f"\nbest_poles at set #1's spec (t_s <= {perf.settling_time:.4g} s, T = 10 ms; target <= 60 s):"
        f"\n  over [{RANGE[0]:g}, {RANGE[1]:g}] N/m {t_robust:7.2f} s "
        f"({robust.evaluations} pole sets, robust k_f {robust.robust.k_f:.6g} m/N)"
        f"\n  at 1e5 N/m only (baseline)   {t_single:7.2f} s   ratio {t_robust / t_single:.2f}x"
    )


def classification():
    print("\nclassify of a 60 s run (target <= 10 ms beyond the run itself):")
    for sc in (paper.FIG10, paper.FIG8):
        ctl = sc.controller()
        kw = {**dict(sc), "t_end": 60.0}
        run = forcepos.simulate(ctl, **kw)
        c = forcepos.classify(run, t_limit=60.0)
        t_cls = median_time(lambda run=run: forcepos.classify(run, t_limit=60.0), 7)
        t_run = median_time(lambda ctl=ctl, kw=kw: forcepos.simulate(ctl, **kw), 7)
        print(
            f"  {sc.figure}'s setting ({c.kind}): classify {t_cls * 1e3:7.2f} ms; the run "
            f"itself {t_run * 1e3:7.2f} ms; ratio {t_cls / t_run:.2f}x"
        )


def main():
    print(
        f"load average {os.getloadavg()[0]:.2f}; OPENBLAS_NUM_THREADS="
        f"{os.environ.get('OPENBLAS_NUM_THREADS', 'unset')}"
    )
    bounds()
    classification()
    search_range()


if __name__ == "__main__":
    parse_args(__doc__)
    main()

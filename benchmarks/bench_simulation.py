"""Benchmark: the exact hybrid simulation of Fig. 8 against a solve_ivp reference.

Fig. 8: 5 s, T = 10 ms, k_E = 1e5, about 50 contact events. Prints, from one run:

- the median time of forcepos.simulate (target <= 5 ms on a 2-core machine);
- the solve_ivp reference (DOP853 with event location and restarts, tests/reference.py) at
  several tolerances, each with its error against the tightest one, and the ratio of its time to
  ours for the references whose error is no smaller than ours (equal or better accuracy for us;
  target >= 100x);
- the cost per simulated second for t_end = 5, 10, 20, 40 s (linear in t_end).

Run: python benchmarks/bench_simulation.py
"""

import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from reference import reference  # noqa: E402

from forcepos import paper, simulate  # noqa: E402


def median_time(fn, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main():
    sc = paper.FIG8
    ctl = sc.controller()
    kw = {k: sc[k] for k in ("k_E", "k_f", "x_E", "x_d", "f_d", "T", "t_end")}
    run = simulate(ctl, **sc)
    ours = median_time(lambda: simulate(ctl, **sc), 31)
    print(f"Fig. 8 ({len(run.contact_times)} contact events, {len(run.t) - 1} samples)")
    print(f"  forcepos.simulate: median {ours * 1e3:.2f} ms (target <= 5 ms)")

    # Errors on the span where the loop (unstable as sampled) is reproducible at all.
    tight = reference(ctl, rtol=2.3e-14, atol=1e-16, **kw)[1]  # DOP853's tightest
    loose = reference(ctl, rtol=1e-10, atol=1e-13, **kw)[1]
    bad = np.flatnonzero(np.abs(tight - loose) > 1e-9)
    span = len(tight) if len(bad) == 0 else int(bad[0])
    our_err = float(np.max(np.abs(run.x_e[:span] - tight[:span])))
    print(f"  accuracy span: first {span} samples; our error vs tightest reference {our_err:.1e} m")
    print(f"  {'solve_ivp reference':28s} {'median':>10s} {'error (m)':>10s} {'ratio':>8s}")
    for rtol, atol in ((1e-10, 1e-13), (1e-12, 1e-14), (1e-13, 1e-15)):
        t_ref = median_time(
            lambda rtol=rtol, atol=atol: reference(ctl, rtol=rtol, atol=atol, **kw), 3
        )
        err = float(
            np.max(np.abs(reference(ctl, rtol=rtol, atol=atol, **kw)[1][:span] - tight[:span]))
        )
        fair = err >= our_err
        ratio = f"{t_ref / ours:7.0f}x" if fair else "   (more accurate than us)"
        print(f"  DOP853 rtol={rtol:<8g}          {t_ref * 1e3:7.0f} ms {err:10.1e} {ratio}")

    print("  cost against t_end (linear):")
    for t_end in (5.0, 10.0, 20.0, 40.0):
        t = median_time(lambda t_end=t_end: simulate(ctl, **{**sc, "t_end": t_end}), 7)
        print(
            f"    t_end = {t_end:4.0f} s: {t * 1e3:7.2f} ms, {t / t_end * 1e3:5.2f} ms per simulated second"
        )


if __name__ == "__main__":
    main()

"""Benchmark: the exact hybrid simulation of Fig. 8 against a solve_ivp reference.

Fig. 8: 5 s, T = 10 ms, k_E = 1e5, about 50 contact events. Prints, from one run:

- the median time of forcepos.simulate for Fig. 8 (target <= 5 ms on a 2-core machine);
- the solve_ivp reference (DOP853 with event location and restarts, tests/reference.py) at
  several tolerances: its median time on Fig. 8 and the ratio to ours (target >= 100x), and its
  accuracy. Accuracy is measured on Fig. 9 (45 contact events, stable): Fig. 8's loop is unstable
  as sampled and amplifies rounding-level differences, so errors there say more about the loop
  than about the integrator. A ratio is only claimed against references no more accurate than
  forcepos ("equal or better accuracy").
- the cost per simulated second for t_end = 5, 10, 20, 40 s (linear in t_end).

Run: python benchmarks/bench_simulation.py
"""

import statistics
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from reference import reference  # noqa: E402

from forcepos import paper, simulate  # noqa: E402

KEYS = ("k_E", "k_f", "x_E", "x_d", "f_d", "T", "t_end")


def median_time(fn, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main():
    warnings.simplefilter("ignore", UserWarning)  # scipy clips rtol below 2.2e-14
    sc8, sc9 = paper.FIG8, paper.FIG9
    ctl8, ctl9 = sc8.controller(), sc9.controller()
    kw8 = {k: sc8[k] for k in KEYS}
    kw9 = {k: sc9[k] for k in KEYS}
    run8 = simulate(ctl8, **sc8)
    ours = median_time(lambda: simulate(ctl8, **sc8), 31)
    print(f"Fig. 8: {len(run8.contact_times)} contact events, {len(run8.t) - 1} samples")
    print(f"  forcepos.simulate: median {ours * 1e3:.2f} ms (target <= 5 ms)")
    # accuracy on Fig. 9 against DOP853 at its tightest tolerance
    truth = reference(ctl9, rtol=2.3e-14, atol=1e-16, **kw9)[1]
    our_err = float(np.max(np.abs(simulate(ctl9, **sc9).x_e - truth)))
    print(
        f"  accuracy (Fig. 9, x_e at the samples vs DOP853 at rtol 2.3e-14): forcepos {our_err:.1e} m"
    )
    print(f"  {'solve_ivp reference':24s} {'Fig. 8 time':>12s} {'error (m)':>10s} {'ratio':>8s}")
    for rtol, atol in ((1e-10, 1e-13), (1e-12, 1e-14), (1e-13, 1e-15)):
        t_ref = median_time(lambda r=rtol, a=atol: reference(ctl8, rtol=r, atol=a, **kw8), 3)
        err = float(np.max(np.abs(reference(ctl9, rtol=rtol, atol=atol, **kw9)[1] - truth)))
        ratio = f"{t_ref / ours:7.0f}x" if err >= our_err else "  (more accurate than forcepos)"
        print(f"  DOP853 rtol={rtol:<8g}    {t_ref * 1e3:9.0f} ms {err:10.1e} {ratio}")
    print("  cost against t_end (linear):")
    for t_end in (5.0, 10.0, 20.0, 40.0):
        t = median_time(lambda t_end=t_end: simulate(ctl8, **{**sc8, "t_end": t_end}), 7)
        print(
            f"    t_end = {t_end:4.0f} s: {t * 1e3:7.2f} ms, {t / t_end * 1e3:5.2f} ms per simulated second"
        )


if __name__ == "__main__":
    main()

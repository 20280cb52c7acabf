"""Benchmark: the exact hybrid simulation of Fig. 8 against a solve_ivp reference.

Fig. 8: 5 s, T = 10 ms, k_E = 1e5, about 50 contact events. Prints, from one run:

- the median time of forcepos.simulate for Fig. 8 (target <= 5 ms on a 2-core machine);
- the solve_ivp reference (DOP853 with event location and restarts, tests/reference.py) at
  several tolerances: its median time on Fig. 8, the ratio to ours (target >= 100x at equal or
  better accuracy), and its accuracy next to ours;
- the cost per simulated second for t_end = 5, 10, 20, 40 s (linear in t_end);
- stiff barriers: Fig. 8 with k_E = 1e5 .. 1e10 (k_f k_E = 2000): time, contact events, time
  per contact event and peak memory (tracemalloc) of each run (issue 10: peak < 200 MB at 1e10).

Accuracy is measured on Fig. 9 (45 contact events, stable; Fig. 8's loop is unstable as sampled
and amplifies rounding-level differences, so errors there say more about the loop than about the
integrator) against tests/reference.py:reference_extended, the exact piecewise solution in
80-bit extended precision (self-consistent to 3e-17 m, the float64 spacing of x_e = 0.2 m).
The ratio is claimed against references at least as accurate as forcepos; where none is (DOP853
cannot reach rounding level in float64), against the most accurate one, which bounds the ratio at
equal accuracy from below.

Run: python benchmarks/bench_simulation.py
"""

import sys
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from _timing import median_time, parse_args  # noqa: E402
from reference import reference, reference_extended  # noqa: E402

from forcepos import simulate  # noqa: E402
from forcepos.simulation import jit  # noqa: E402
from forcepos.study import paper  # noqa: E402


def main():
    warnings.simplefilter("ignore", UserWarning)  # scipy clips rtol below 2.2e-14
    jit.compiled(wait=True)  # numba's cached kernel (compiled on the first run)
    sc8, sc9 = paper.FIG8, paper.FIG9
    ctl8, ctl9 = sc8.controller(), sc9.controller()
    run8 = simulate(ctl8, **sc8)
    ours = median_time(lambda: simulate(ctl8, **sc8), 31)
    print(f"Fig. 8: {len(run8.contact_times)} contact events, {len(run8.t) - 1} samples")
    print(f"  forcepos.simulate: median {ours * 1e3:.2f} ms (target <= 1.5 ms)")
    _, xe_true, ev_true, _ = reference_extended(ctl9, **sc9)
    ev_true = ev_true.astype(float)

    def errors(xe, ev):
        return float(np.max(np.abs(xe - xe_true))), float(np.max(np.abs(ev - ev_true)))

    run9 = simulate(ctl9, **sc9)
    our_err = errors(run9.x_e, run9.contact_times)
    print(
        "  accuracy on Fig. 9 against the extended-precision solution: forcepos "
        f"{our_err[0]:.1e} m (x_e at the samples), {our_err[1]:.1e} s (contact instants)"
    )
    print(
        f"  {'solve_ivp reference':25s} {'Fig. 8 time':>11s} {'x_e error':>10s} "
        f"{'t error':>9s} {'ratio':>7s}"
    )
    rows = []
    for rtol, atol in ((1e-10, 1e-13), (1e-12, 1e-14), (1e-13, 1e-15), (2.3e-14, 1e-17)):
        t_ref = median_time(lambda r=rtol, a=atol: reference(ctl8, rtol=r, atol=a, **sc8), 3)
        _, xe, ev, _ = reference(ctl9, rtol=rtol, atol=atol, **sc9)
        err = errors(xe, ev)
        rows.append((t_ref, err))
        print(
            f"  DOP853 rtol={rtol:<7g} atol={atol:<5g} {t_ref * 1e3:6.0f} ms {err[0]:10.1e} "
            f"{err[1]:9.1e} {t_ref / ours:6.0f}x"
        )
    as_good = [r for r in rows if r[1][0] <= our_err[0]]
    if as_good:
        t_ref = min(r[0] for r in as_good)
        print(f"  at equal or better accuracy: {t_ref / ours:.0f}x faster (target >= 100x)")
    else:
        t_ref, err = min(rows, key=lambda r: r[1][0])  # the most accurate
        print(
            f"  no DOP853 setting is as accurate as forcepos (its best: {err[0]:.1e} m against "
            f"{our_err[0]:.1e} m); against that one forcepos is {t_ref / ours:.0f}x faster, a "
            "lower bound at equal accuracy (target >= 100x)"
        )
    print("  cost against t_end (linear):")
    for t_end in (5.0, 10.0, 20.0, 40.0):
        t = median_time(lambda t_end=t_end: simulate(ctl8, **{**sc8, "t_end": t_end}), 7)
        print(
            f"    t_end = {t_end:4.0f} s: {t * 1e3:7.2f} ms, {t / t_end * 1e3:5.2f} ms per simulated second"
        )


def stiff():
    import tracemalloc

    jit.compiled(wait=True)
    ctl = paper.FIG8.controller()
    print("  stiff barriers, Fig. 8 with k_f k_E = 2000 (5 s):")
    for k_E in (1e5, 1e6, 1e7, 1e8, 1e9, 1e10):
        kw = {**paper.FIG8, "k_E": k_E, "k_f": 2000 / k_E}
        t = median_time(lambda kw=kw: simulate(ctl, **kw), 3)
        tracemalloc.start()
        run = simulate(ctl, **kw)
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        n = len(run.contact_times)
        print(
            f"    k_E = {k_E:7.0e}: {t * 1e3:8.1f} ms, {n:5d} contact events, "
            f"{t / n * 1e6:6.1f} us per event, peak {peak / 2**20:5.1f} MiB"
        )


if __name__ == "__main__":
    parse_args(__doc__)
    stiff()
    main()

"""Benchmark: the bound of the sampled loop with an analog integrator (T = 10 ms, k_E = 1e5 N/m).

Times (medians) of one bound, ``Loop(controller, k_E, T=0.01, integrator="analog").gain_bound()``
for pole set #1, by the guarded steps on the eigenvalues (default, ``method="step"``) against the
scan of the spectral radius on about 4,000 gains with Brent (``method="scan"``, the previous
algorithm, its grid now evaluated in stacks of sample maps: about 8 times faster than one gain
at a time, which took 1 to 3 s a loop) in the same run; and of ``forcepos.designs.force_gain_bounds(..., integrator="analog")``
over 100 designs of ``forcepos.search.pole_family`` against the scan one by one over the first
10 of them (scaled to 100). The largest relative difference of the bounds is printed.

Run: python benchmarks/bench_analog_bound.py
"""

import numpy as np
from _timing import median_time, parse_args

import forcepos
from forcepos.analysis.bounds import loop_gain_bound
from forcepos.designs import force_gain_bounds
from forcepos.search import pole_family
from forcepos.study import paper

K_E, T = 1e5, paper.T
N, N_SCAN = 100, 10


def scan_loop(poles):
    out = np.zeros(len(poles))
    for i, p in enumerate(poles):
        try:
            ctl = forcepos.design_position_controller(paper.PLANT, p)
            loop = forcepos.Loop(ctl, K_E, T=T, integrator="analog")
            out[i] = loop_gain_bound(loop, method="scan").g_max
        except ValueError:
            out[i] = 0.0
    return out


def main():
    loop = forcepos.Loop(paper.controller(1), K_E, T=T, integrator="analog")
    t_step = median_time(lambda: loop_gain_bound(loop), 7)
    t_scan = median_time(lambda: loop_gain_bound(loop, method="scan"), 3)
    diff = abs(loop_gain_bound(loop).g_max / loop_gain_bound(loop, method="scan").g_max - 1)
    print(f"one analog bound: steps {t_step * 1e3:.1f} ms, scan {t_scan * 1e3:.0f} ms "
          f"({t_scan / t_step:.0f}x), relative difference {diff:.2g}")  # fmt: skip
    B, S = (a.ravel() for a in np.meshgrid(np.geomspace(2, 200, 10), np.geomspace(1.5, 30, 10)))
    poles = pole_family(B, S)
    force_gain_bounds(paper.PLANT, poles[:5], K_E, T=T, integrator="analog")  # terms cached
    t_batch = median_time(
        lambda: force_gain_bounds(paper.PLANT, poles, K_E, T=T, integrator="analog"), 5
    )
    t_single = median_time(lambda: scan_loop(poles[:N_SCAN]), 1) * N / N_SCAN
    batch = force_gain_bounds(paper.PLANT, poles[:N_SCAN], K_E, T=T, integrator="analog")
    ref = scan_loop(poles[:N_SCAN])
    both = (batch != 0) | (ref != 0)
    diff = np.max(np.abs(batch[both] - ref[both]) / np.abs(ref[both]), initial=0.0)
    print(f"force_gain_bounds, {N} designs: batch {t_batch * 1e3:.0f} ms, scan one by one "
          f"{t_single:.1f} s ({t_single / t_batch:.0f}x), largest relative difference {diff:.2g} "
          f"over the first {N_SCAN}")  # fmt: skip


if __name__ == "__main__":
    parse_args(__doc__)
    main()

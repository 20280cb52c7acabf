"""Benchmark: exact force-loop bounds of many designs at once (targets: >= 10,000 designs/s
continuous, >= 2,000 designs/s sampled at 10 ms).

``forcepos.designs.force_gain_bounds`` over N = 2,000 random pole sets (magnitudes log-uniform in
1..50 1/s, fixed seed; about 60 % of them are unstable in contact already at k_f = 0, which the
single-design path also settles quickly), against the baseline measured in the same run: the
loop of single designs, ``force_gain_bound(design_position_controller(plant, p), k_E, ...)``,
over the first 200 of the same pole sets. Medians of several repeats; the two agree to 1e-9
(``tests/test_designs.py``), the largest difference is printed.

Run: python benchmarks/bench_bounds_batch.py
"""

import numpy as np
from _timing import median_time, parse_args

import forcepos
from forcepos.designs import force_gain_bounds
from forcepos.study import paper

N = 2000
N_SINGLE = 200
K_E = 1e5


def single_loop(plant, poles, design_period=None, **kw):
    out = np.zeros(len(poles))
    for i, p in enumerate(poles):
        try:
            ctl = forcepos.design_position_controller(plant, p, T=design_period)
            out[i] = forcepos.force_gain_bound(ctl, K_E, **kw).g_max
        except ValueError:
            out[i] = 0.0
    return out


def main():
    plant = paper.PLANT
    poles = -np.exp(np.random.default_rng(12).uniform(0.0, np.log(50.0), (N, 5)))
    cases = [
        ("continuous", {}, 10_000),
        ("sampled, T = 10 ms", {"T": paper.T}, 2_000),
        ("sampled, T = 10 ms, delay = 1", {"T": paper.T, "delay": 1}, 2_000),
        ("discrete design, T = 10 ms", {"T": paper.T, "design_period": paper.T}, 2_000),
    ]
    print(f"N = {N} random pole sets, k_E = {K_E:g} N/m; baseline: {N_SINGLE} single designs")
    print(
        f"{'case':32s} {'batch':>12s} {'designs/s':>10s} {'single':>12s} {'designs/s':>10s}"
        f" {'ratio':>7s} {'target':>8s} {'max rel diff':>13s}"
    )
    for name, kw, target in cases:
        force_gain_bounds(plant, poles[:10], K_E, **kw)  # the loop's terms, cached
        t_batch = median_time(lambda kw=kw: force_gain_bounds(plant, poles, K_E, **kw), 5)
        t_single = median_time(lambda kw=kw: single_loop(plant, poles[:N_SINGLE], **kw), 3)
        batch = force_gain_bounds(plant, poles[:N_SINGLE], K_E, **kw)
        ref = single_loop(plant, poles[:N_SINGLE], **kw)
        both = (batch != 0) | (ref != 0)
        diff = np.max(np.abs(batch[both] - ref[both]) / np.abs(ref[both]), initial=0.0)
        rate_b, rate_s = N / t_batch, N_SINGLE / t_single
        print(
            f"{name:32s} {t_batch * 1e3:9.1f} ms {rate_b:10,.0f} {t_single * 1e3:9.1f} ms"
            f" {rate_s:10,.0f} {rate_b / rate_s:6.1f}x {target:8,d} {diff:13.2g}"
        )


if __name__ == "__main__":
    parse_args(__doc__)
    main()

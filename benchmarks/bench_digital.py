"""The digital explorer's callbacks: medians per control, against the core's map and step in the same run.

Run as ``python benchmarks/bench_digital.py``. Baselines measured here: one ``tradeoff_map`` of
the explorer's grid (what a new T or delay costs at least) and one ``step_performance`` plus
bound of a single design. A control that leaves the map alone (k_f, the spec) should update in
well under 100 ms; a new map under about 0.5 s.
"""

import statistics
import time

import matplotlib

matplotlib.use("Agg")

from _timing import median_time, parse_args  # noqa: E402

from forcepos import search, widgets  # noqa: E402
from forcepos.study import paper  # noqa: E402
from forcepos.widgets.digital import MAP_BANDWIDTHS, MAP_SPREADS  # noqa: E402


def time_moves(ex, name, values):
    """Median ``last_update_ms`` of setting ``name`` to each value (no canvas draw)."""
    out = []
    for v in values:
        ex.controls[name].value = v
        out.append(ex.last_update_ms)
    return statistics.median(out)


def main():
    ex = widgets.DigitalExplorer()
    ex.auto_draw = False
    base_map = median_time(
        lambda: search.tradeoff_map(
            paper.PLANT, 1e5, bandwidths=MAP_BANDWIDTHS, spreads=MAP_SPREADS, T=0.007
        ),
        repeat=3,
    )
    ctl = paper.controller(1)
    base_one = median_time(lambda: search.step_performance(ctl, T=paper.T), repeat=7)
    print(f"baseline: tradeoff_map of the explorer's grid {base_map * 1e3:.0f} ms (median of 3)")
    print(f"baseline: step_performance of pole set #1 at 10 ms {base_one * 1e3:.1f} ms")
    rows = [
        ("k_f (map cached)", "k_f", [0.01, 0.012, 0.015, 0.02, 0.03]),
        ("settling spec (map cached)", "settling", [1.0, 1.5, 2.0, 2.5, 1.2]),
        ("k_E (new map, steps reused)", "k_E", [3e4, 5e4, 2e4, 7e4, 1e5]),
        ("delay (new map)", "delay", [1, 2, 0]),
        ("k_E back (cached)", "k_E", [3e4, 5e4, 1e5]),
    ]
    t0 = time.perf_counter()
    for label, name, values in rows:
        ms = time_moves(ex, name, values)
        print(f"{label:32s} median {ms:7.1f} ms   ({ms / (base_map * 1e3):.2f} x one map)")
    ex.controls["complex"].value = True
    ms = time_moves(ex, "damping", [0.5, 0.6, 0.8])
    print(
        f"{'damping (complex map)':32s} median {ms:7.1f} ms   ({ms / (base_map * 1e3):.2f} x one map)"
    )
    print(f"total {time.perf_counter() - t0:.1f} s")
    ex.close()


if __name__ == "__main__":
    parse_args(__doc__)
    main()

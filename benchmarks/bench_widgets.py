"""Benchmark: the explorers' slider callbacks and canvas draws (targets: <= 20 ms and <= 100 ms median).

For each explorer and each of the controls k_f, p1 and k_E, three drags of 40 slider steps
(each a new value, so no cache hit) are timed with the canvas draw off: that is the callback's compute
plus artist update. Two baselines come from the same run:

- the core computation alone for the same moves (forcepos.* calls the explorer needs), so the
  ratio is the explorer's own overhead (artists, readout, caches);
- a bare ``fig.canvas.draw()`` of a figure of the same size and grid of empty axes, so the ratio
  is what the explorer's content costs on top of matplotlib's frame.

Small-matrix work is sensitive to BLAS threading on a busy machine; the thread settings in the
environment are printed. Run: python benchmarks/bench_widgets.py
"""

import os
import statistics
import time

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
from _timing import median_time, parse_args  # noqa: E402

import forcepos  # noqa: E402
from forcepos import plots, widgets  # noqa: E402
from forcepos.study import paper  # noqa: E402

STEPS = 40
T = paper.T
PLANT = paper.PLANT


def drags(start=None):
    """Slider values of a drag (FloatLogSlider steps: 0.01 in the exponent, 0.005 for poles)."""
    k = np.arange(1, STEPS + 1)
    p1 = 5.0 if start is None else start
    return {
        "k_f": 0.02 * 10 ** (-0.01 * k),
        "p1": p1 * 10 ** (0.005 * k),
        "k_E": 1e5 * 10 ** (-0.01 * k),
    }


def beyond_drags():
    """The BeyondExplorer's own controls: k_i and obs_a (log), f_res and tau (linear; the drag's
    passes scale them by less than 1.3, within the sliders' ranges)."""
    k = np.arange(1, STEPS + 1)
    return {
        **drags(start=2.0),
        "k_i": 0.01 * 10 ** (0.01 * k),
        "f_res": 0.1 * k,
        "obs_a": 50.0 * 10 ** (0.01 * k),
        "tau": 1e-3 + 3e-4 * k,
    }


def time_drag(ex, name, values, passes=3):
    """Median time (ms) of setting ``ex.controls[name]`` to each value, draw off.

    ``passes`` drags, each shifted by a fraction of a step so that no value repeats (no cache
    hit); a busy machine makes single drags noisy.
    """
    ex.auto_draw = False
    start = ex.controls[name].value
    ratio = values[1] / values[0]
    times = []
    for p in range(passes):
        for v in values * ratio ** (p / passes):
            t0 = time.perf_counter()
            ex.controls[name].value = float(v)
            times.append(time.perf_counter() - t0)
        ex.controls[name].value = start
    assert ex.last_error is None, ex.last_error
    return statistics.median(times) * 1e3


def time_core(fn, values):
    times = []
    for v in values:
        t0 = time.perf_counter()
        fn(float(v))
        times.append(time.perf_counter() - t0)
    return statistics.median(times) * 1e3


def time_draw(fig, repeat=15):
    fig.canvas.draw()  # the first draw lays out and caches text; time the ones after
    return median_time(fig.canvas.draw, repeat) * 1e3


def bare_figure(ex):
    rows, cols = ex.axes[0].get_subplotspec().get_gridspec().get_geometry()
    fig, _ = plots.new_figure(rows, cols, figsize=tuple(ex.figure.get_size_inches()))
    fig.set_layout_engine("none")
    return fig


# ----------------------------------------------------------------------------- core baselines
def poles_with(p1):
    return (-p1, *paper.POLE_SETS[1][1:])


def force_core():
    ctl = paper.controller(1)

    def at(ctl, k_E, k_f):
        rl = forcepos.root_locus(ctl, k_E)
        bound = forcepos.force_gain_bound(ctl, k_E, T=T)
        # the sampled loop's z-plane locus over the same range, at the explorer's 5 % step
        forcepos.root_locus(ctl, k_E, rl.gains[-1], T=T, bound=bound, rel_step=0.05)
        forcepos.stability(ctl, k_E, k_f, T=T)
        forcepos.force_loop_poles(ctl, k_E, k_f)
        return rl

    return {
        "k_f": lambda k_f: (
            forcepos.stability(ctl, 1e5, k_f, T=T),
            forcepos.force_loop_poles(ctl, 1e5, k_f),
        ),
        "p1": lambda p1: at(forcepos.design_position_controller(PLANT, poles_with(p1)), 1e5, 0.02),
        "k_E": lambda k_E: at(ctl, k_E, 0.02),
    }


def design_core():
    ctl = paper.controller(1)

    def at(ctl, k_E, k_f, new_design):
        if new_design:
            forcepos.gp_step_response(ctl)
        PLANT.mode_magnitudes(k_E)
        forcepos.open_loop_poles(ctl, k_E)
        forcepos.force_gain_bound(ctl, k_E)
        forcepos.force_gain_bound(ctl, k_E, T=T)
        forcepos.stability(ctl, k_E, k_f, T=T)

    return {
        "k_f": lambda k_f: forcepos.stability(ctl, 1e5, k_f, T=T),
        "p1": lambda p1: at(
            forcepos.design_position_controller(PLANT, poles_with(p1)), 1e5, 0.02, True
        ),
        "k_E": lambda k_E: at(ctl, k_E, 0.02, False),
    }


def simulation_core():
    sc = paper.FIG8
    ctl = sc.controller()

    def at(ctl, k_E, k_f, new_bounds):
        if new_bounds:
            forcepos.force_gain_bound(ctl, k_E)
            forcepos.force_gain_bound(ctl, k_E, T=T)
        forcepos.stability(ctl, k_E, k_f, T=T)
        run = forcepos.simulate(ctl, **{**sc, "k_E": k_E, "k_f": k_f})
        run.dense(10)

    return {
        "k_f": lambda k_f: at(ctl, 1e5, k_f, False),
        "p1": lambda p1: at(
            forcepos.design_position_controller(PLANT, poles_with(p1)), 1e5, 0.02, True
        ),
        "k_E": lambda k_E: at(ctl, k_E, 0.02, True),
    }


def beyond_core():
    """What the BeyondExplorer computes for a move (its start: Fig. 14, k_i = 0.05, a switching
    observer at a = 50 1/s): the bounds and verdict with the options, the sampled region and
    the largest k_i on a change of the loop's structure, the run with its dense output."""
    from forcepos.study import beyond
    from forcepos.widgets import beyond_options

    sc = paper.FIG14
    base = {
        "integral": True,
        "k_i": 0.05,
        "f_res": 0.0,
        "sensor": "tip",
        "observer": "switching",
        "obs_a": 50.0,
        "obs_k_E": 1.0,
        "tau": 0.0,
        "k_E": sc.k_E,
    }

    def at(ctl, k_E=sc.k_E, k_f=sc.k_f, bounds=True, regions=True, **values):
        options = beyond_options({**base, "k_E": k_E, **values})
        structure = {k: v for k, v in options.items() if k not in ("k_i", "f_res")}
        if bounds:  # they depend on k_i too
            for T in (None, sc.T):
                forcepos.force_gain_bound(ctl, k_E, T=T, **options)
        if regions:  # the region of the controller shown (sampled)
            forcepos.integral_region(ctl, k_E, T=sc.T, points=64, **structure)
        loop = forcepos.Loop(
            ctl, k_E=k_E, k_f=k_f, x_E=sc.x_E, x_d=sc.x_d, f_d=sc.f_d, T=sc.T, **options
        )
        loop.verdict()
        run = loop.simulate(t_end=sc.t_end, x0=sc.x0)
        run.dense(4)
        beyond.measured_force_at(run, sensor=options["sensor"])

    ctl = sc.controller()
    region = forcepos.integral_region(ctl, sc.k_E, T=sc.T, points=64)
    return {
        "k_f": lambda k_f: (
            region.bound_at(k_f),
            at(ctl, k_f=k_f, bounds=False, regions=False),
        ),
        "p1": lambda p1: at(forcepos.design_position_controller(PLANT, (-p1, -4, -20, -25, -30))),
        "k_E": lambda k_E: at(ctl, k_E=k_E),
        "k_i": lambda k_i: at(ctl, k_i=k_i, regions=False),
        "f_res": lambda f_res: at(ctl, f_res=f_res, bounds=False, regions=False),
        "obs_a": lambda a: at(ctl, obs_a=a),
        "tau": lambda tau: at(ctl, tau=tau),
    }


def main():
    threads = {
        k: os.environ[k] for k in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS") if k in os.environ
    }
    print(
        f"BLAS threads from the environment: {threads or 'not set (library default)'}; "
        f"{os.cpu_count()} CPUs"
    )
    print(f"{'explorer':24s} {'move':5s} {'callback':>10s} {'core alone':>11s} {'ratio':>6s}")
    cases = (
        (widgets.ForceLoopExplorer, force_core, drags()),
        (widgets.PositionDesignExplorer, design_core, drags()),
        (widgets.SimulationExplorer, simulation_core, drags()),
        (widgets.BeyondExplorer, beyond_core, beyond_drags()),
    )
    summary = []
    for cls, core, moves in cases:
        ex = cls()
        fns = core()
        worst = 0.0
        for name, values in moves.items():
            cb = time_drag(ex, name, values)
            base = time_core(fns[name], values)
            worst = max(worst, cb)
            print(f"{cls.__name__:24s} {name:5s} {cb:8.2f} ms {base:8.2f} ms {cb / base:5.2f}x")
        draw = time_draw(ex.figure)
        bare = time_draw(bare_figure(ex))
        print(
            f"{cls.__name__:24s} draw  {draw:8.1f} ms (empty axes of the same grid: "
            f"{bare:.1f} ms, {draw / bare:.2f}x)"
        )
        summary.append((cls.__name__, worst, draw))
    print()
    for name, worst, draw in summary:
        verdict = "met" if worst <= 20.0 and draw <= 100.0 else "NOT met"
        print(
            f"{name}: slowest median callback {worst:.1f} ms (target <= 20), draw {draw:.0f} ms "
            f"(target <= 100): {verdict}"
        )


if __name__ == "__main__":
    parse_args(__doc__)
    main()

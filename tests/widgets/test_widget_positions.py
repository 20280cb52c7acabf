"""Every control of every explorer at every position (or a dense sample with both ends): no setting a slider can reach is refused, none raises."""

import matplotlib

matplotlib.use("Agg")

import html  # noqa: E402
import re  # noqa: E402

import ipywidgets  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import forcepos  # noqa: E402
from forcepos import plots, widgets  # noqa: E402
from forcepos.simulation.run import check_duration  # noqa: E402
from forcepos.study import paper  # noqa: E402
from forcepos.widgets.digital import RUN  # noqa: E402

#: The explorers as notebooks 02-08 build them.
EXPLORERS = {
    "02": lambda: widgets.PositionDesignExplorer(pole_set=1),
    "03": lambda: widgets.ForceLoopExplorer(pole_set=1, k_E=1e5, k_f=0.02, T=paper.T),
    "04": lambda: widgets.SimulationExplorer(scenario=paper.FIG8),
    "05": lambda: widgets.SimulationExplorer(scenario=paper.FIG13),
    "06": lambda: widgets.BeyondExplorer(),
    "07": lambda: widgets.DigitalExplorer(),
    "08": lambda: widgets.RobustnessExplorer(pole_set=1, k_f=0.02, n=20, t_end=5.0),
}
#: Positions per slider (both ends included); notebook 07 recomputes its map per period and 08
#: runs a Monte Carlo per position, so they get fewer.
SAMPLES = {"07": 7, "08": 6}
DEFAULT_SAMPLES = 13
#: Settings of minutes, walked elsewhere: notebook 07's analog-integrator map (one bound scan
#: per design of the map; tests/test_digital_widgets.py moves it).
SKIP = {("07", "integrator")}


def grid(control):
    """Every value the browser's slider can send (its grid), as the slider computes them."""
    if isinstance(control, ipywidgets.FloatLogSlider):
        n = round((control.max - control.min) / control.step)
        return [control.base ** (control.min + k * control.step) for k in range(n + 1)]
    if isinstance(control, (ipywidgets.FloatSlider, ipywidgets.IntSlider)):
        n = round((control.max - control.min) / control.step)
        values = [control.min + k * control.step for k in range(n + 1)]
        return [int(v) for v in values] if isinstance(control, ipywidgets.IntSlider) else values
    if isinstance(control, ipywidgets.Checkbox):
        return [not control.value, control.value]
    if isinstance(control, ipywidgets.Dropdown):
        return [v for _, v in control.options]
    raise AssertionError(f"a control the walk does not know: {control!r}")


def sample(values, n):
    """``n`` of ``values`` evenly spread, both ends included (all of them if fewer)."""
    if len(values) <= n:
        return list(values)
    return [values[i] for i in sorted(set(np.linspace(0, len(values) - 1, n).round().astype(int)))]


def verdict(ex) -> str:
    found = re.findall(r'<span class="fp-verdict">([^<]*)</span>', ex.readout.value)
    return found[0] if found else ex.readout.value[:300]


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(EXPLORERS))
def test_every_control_is_valid_at_every_position(name):
    ex = EXPLORERS[name]()
    ex.auto_draw = False
    try:
        if "continuous" in ex.controls:  # the sampled controller: the period matters
            ex.controls["continuous"].value = False
        refused = []
        for key, control in list(ex.controls.items()):
            if (name, key) in SKIP:
                continue
            start = control.value
            for value in sample(grid(control), SAMPLES.get(name, DEFAULT_SAMPLES)):
                ex.last_error = None
                control.value = value
                text = ex.readout.value
                if "cannot compute" in text or "internal error" in text or ex.last_error:
                    refused.append(f"{key} = {value!r}: {verdict(ex)}")
            control.value = start
        assert not refused, "\n".join(refused)
    finally:
        ex.close()


def test_notebook_07s_run_ends_on_a_sample_at_every_period():
    """All 341 positions of notebook 07's T slider: the contact run is a whole number of
    periods, within half a period of Fig. 8's 3 s (the simulation refuses anything else)."""
    ex = widgets.PositionDesignExplorer(pole_set=1)  # every explorer's T slider is the same
    periods = grid(ex.controls["T"])
    ex.close()
    assert len(periods) == 341
    for T in periods:
        t_end = widgets.run_length(RUN["t_end"], T)
        n = check_duration(t_end, T, 8)  # raises unless a whole number of steps
        assert abs(n * T - RUN["t_end"]) <= T / 2


# ----------------------------------------------------------------------------- one truth per readout
def span(ex, css):
    found = re.findall(f'<span class="{css}">([^<]*)</span>', ex.readout.value)
    assert len(found) == 1, (css, ex.readout.value)
    return html.unescape(found[0])


def plain(ex) -> str:
    return html.unescape(re.sub(r"<[^>]+>", "", ex.readout.value.replace("<br>", "\n")))


def test_06_gives_no_rest_for_a_loop_unstable_in_contact_and_says_why_its_bound_is_0():
    """Notebook 06's start (Fig. 14, k_i = 0.05 m/(N s)): unstable at k_f = 0, stable on a band
    of k_f k_E; at k_f = 0.5 m/N (k_f k_E = 5e4, above the band) unstable in contact."""
    ex = widgets.BeyondExplorer()
    ex.auto_draw = False
    try:
        ctl = paper.controller(paper.FIG14.pole_set)
        options = {"sensor": "tip", "actuator_lag": 0.0, "observer": ex.state.options["observer"]}
        bound = forcepos.force_gain_bound(ctl, 1e5, k_i=0.05, **options)
        assert not bound.stable_at_zero and bound.g_max == 0.0
        lo, hi = bound.intervals[0]
        # the header's 0 is said to be a loop unstable at k_f = 0, with its stable band
        assert f"continuous 0 (unstable at k_f = 0; stable for {lo:.4g} < k_f k_E < {hi:.4g})" in (
            plain(ex)
        )
        ex.controls["k_f"].value = 0.5
        assert ex.last_error is None
        verdict = span(ex, "fp-verdict")
        assert verdict.startswith("unstable")
        assert span(ex, "fp-rest").startswith("none: ")
        assert not ex.artists["run"].x_rest.get_visible()
        # the verdict names the loop and barrier it is for
        assert "in contact at k_E = 100,000 N/m, k_f = 0.5 m/N, sampled, T = 10 ms: " in plain(ex)
    finally:
        ex.close()


def test_07_is_not_green_beside_a_contact_run_still_bouncing():
    """07's start: the chosen design is stable in contact at k_f = 0.02, but Fig. 8's approach
    still makes and breaks contact in the last second of its 3 s (counted here from the run)."""
    ex = widgets.DigitalExplorer()
    ex.auto_draw = False
    try:
        st = ex.state
        run = forcepos.simulate(st.ctl, k_E=1e5, k_f=0.02, T=paper.T, **RUN)
        late = [k for t, k in zip(run.contact_times, run.contact_kinds) if t > 2.0]
        assert st.verdict.stable and "make" in late and "break" in late
        assert span(ex, "fp-run").startswith("still bouncing at 3 s")
        colour = re.search(r'<b style="color:([^"]*)"><span class="fp-verdict">', ex.readout.value)
        assert colour.group(1) != plots.VERDICT_COLORS[True]
        assert "chosen design in contact at k_E = 100,000 N/m, k_f = 0.02 m/N" in plain(ex)
    finally:
        ex.close()


def test_08_names_the_barrier_of_its_verdict_and_swaps_a_crossed_range_in_words():
    ex = widgets.RobustnessExplorer(pole_set=1, k_f=0.002, k_E_range=(1e4, 1e6), n=20, t_end=5.0)
    ex.auto_draw = False
    try:
        # the verdict and the bounds are the loop's at the range's stiffest barrier, 1e6 N/m
        assert (
            span(ex, "fp-verdict")
            == forcepos.stability(paper.controller(1), 1e6, 0.002, T=paper.T).message
        )
        text = plain(ex)
        assert "stiffest barrier: in contact at k_E = 1,000,000 N/m, k_f = 0.002 m/N" in text
        assert "bound at k_E = 1,000,000 N/m, T = 10 ms" in text
        ex.controls["k_E_low"].value = 10.0 ** ex.controls["k_E_low"].max  # 1e8 N/m
        assert ex.last_error is None and "lo <= hi" not in text
        assert span(ex, "fp-k-E-range").startswith("k_E low is above k_E high: the runs draw k_E")
        assert "k_E = 100,000,000 N/m" in plain(ex)
    finally:
        ex.close()


# ----------------------------------------------------------------------------- labels and figures
@pytest.fixture(scope="module")
def explorers():
    built = {name: make() for name, make in EXPLORERS.items()}
    for ex in built.values():
        ex.auto_draw = False
    yield built
    for ex in built.values():
        ex.close()


def test_every_label_fits_its_width_and_names_one_control(explorers):
    """Labels of at most 15 characters in 8.5em (13 px text: about 0.55 em a character, so none
    is cut as "delay (sa…" was), readable names (not pole_set, obs_k_E), one "integral"."""
    for name, ex in explorers.items():
        labels = [c.description for c in ex.controls.values()]
        assert len(labels) == len(set(labels)), (name, labels)
        for key, c in ex.controls.items():
            assert len(c.description) <= 15, (name, key, c.description)
            assert "_" not in key or c.description != key, (name, key)  # not a code name
            if isinstance(c, (ipywidgets.Dropdown, ipywidgets.FloatLogSlider)):
                assert c.style.description_width == "8.5em", (name, key)
            if isinstance(c, ipywidgets.Dropdown):  # room for "continuous design"
                assert int(c.layout.width.rstrip("px")) >= 300, (name, key)
    c06 = explorers["06"].controls
    assert c06["obs_k_E"].description == "obs. k_E (×k_E)"
    assert c06["pole_set"].description == "pole set"
    assert [c.description for c in c06.values()].count("integrator") == 1
    assert not [d for d in (c.description for c in c06.values()) if d.startswith("integral")]


def test_every_figure_fits_a_1000_px_column(explorers):
    for name, ex in explorers.items():
        width, height = ex.figure.get_size_inches() * ex.figure.dpi
        assert width <= 1000, (name, width)
        assert height <= 850, (name, height)


def test_07s_map_has_a_colour_bar_labelled_ticks_and_every_marker_in_its_legend(explorers):
    ex = explorers["07"]
    ax = ex.artists["map"].ax
    assert len(ex.figure.axes) == 4  # map, step, run and the map's colour bar
    ex.figure.canvas.draw()
    labelled = [t for t in ax.get_xticklabels() if t.get_text() and t.get_visible()]
    lo, hi = ax.get_xlim()
    assert len([t for t in labelled if lo <= t.get_position()[0] <= hi]) >= 3
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    for entry in ("Pareto front", "set #1", "set #2", "chosen", "spec t_s", "complex pair"):
        assert entry in legend
    # the legend is below the map's axes, not over its points
    box = ax.get_legend().get_window_extent()
    assert box.y1 <= ax.get_window_extent().y0


def test_07s_error_state_clears_the_chosen_ring():
    ex = widgets.DigitalExplorer()
    ex.auto_draw = False
    try:
        assert len(ex.artists["map"].chosen.get_xdata()) == 1
        ex.controls["settling"].value = ex.controls["settling"].value * 0 + 0.2
        assert "relax the spec" in span(ex, "fp-verdict")
        assert len(ex.artists["map"].chosen.get_xdata()) == 0
    finally:
        ex.close()


def test_06s_legend_has_no_entry_for_a_region_without_points(explorers):
    ex = explorers["06"]
    assert ex.state.region is None  # sampled: the continuous region is not computed
    texts = [t.get_text() for t in ex._legend.get_texts()]
    assert "sampled" in texts and "continuous" not in texts
    assert all(ax.get_legend() is None for ax in ex.axes)  # one legend, below the panels


# ----------------------------------------------------------------------------- feedback during work
def watch(ex, monkeypatch):
    """What the explorer shows while its update computes (readout, view classes, progress)."""
    seen = {}
    refresh = ex._refresh

    def spy():
        seen["readout"] = ex.readout.value
        seen["view"] = list(ex._view._dom_classes)
        seen["computing"] = ex.computing
        values = []
        bar = ex.progress
        if bar is not None:
            bar.observe(lambda ch: values.append((ch["new"], bar.max)), names="value")
        refresh()
        seen["progress"] = values

    monkeypatch.setattr(ex, "_refresh", spy)
    return seen


def test_08_marks_a_new_batch_as_computing_and_moves_its_progress_bar(monkeypatch):
    ex = widgets.RobustnessExplorer(pole_set=1, k_f=0.002, n=200, t_end=3.0)
    ex.auto_draw = False
    try:
        assert ex.widget is not None  # the view the marks go on
        seen = watch(ex, monkeypatch)
        ex.controls["k_f"].value = 0.001
        assert seen["computing"] and "fp-computing" in seen["view"]
        assert "computing…" in seen["readout"] and "k_f (m/N) = 0.001" in seen["readout"]
        # 200 runs in chunks of 100 (at least 100 a chunk: a batch runs faster whole): the bar
        # at 100, then 200 of 200
        moved = [v for v in seen["progress"] if v[0]]
        assert moved == [(100, 200), (200, 200)]
        assert not ex.computing and "fp-computing" not in ex._view._dom_classes
        assert "computing…" not in ex.readout.value
        assert ex.progress.layout.visibility == "hidden"
        # fewer runs of the same setting come from the cache: no mark
        ex.controls["n"].value = 100
        assert not seen["computing"] and "computing…" not in seen["readout"]
    finally:
        ex.close()


def test_07_marks_a_new_map_as_computing(monkeypatch):
    ex = widgets.DigitalExplorer()
    ex.auto_draw = False
    try:
        assert ex.widget is not None
        seen = watch(ex, monkeypatch)
        ex.controls["T"].value = 0.02
        assert seen["computing"] and "computing…" in seen["readout"]
        assert "T (s) = 0.02" in seen["readout"] and "fp-computing" in seen["view"]
        assert "computing…" not in ex.readout.value and ex.last_error is None
        ex.controls["k_f"].value = 0.01  # the map is cached: no mark
        assert not seen["computing"]
    finally:
        ex.close()


def test_06_lays_out_again_when_a_rescale_widens_the_k_i_ticks(explorers):
    """A k_i range of 1e-4 m/(N s) puts wider tick labels on the region's axis than the
    layout was made for: the layout is redone, so its label is not clipped."""
    ex = explorers["06"]
    ax = ex.axes[0]
    ex.controls["k_i"].value = 1e-4
    ex.controls["k_f"].value = 1e-5
    ex.figure.canvas.draw()
    label = ax.yaxis.label.get_window_extent()
    assert label.x0 >= 0, label  # inside the figure
    assert ex._laid_widths == ex._tick_widths()


def _label_gaps(ax, renderer):
    """The gaps (px) between each axis label and its axis's tick labels (or the axes' edge)."""
    ax.figure.canvas.draw()

    def shown(axis):  # the tick labels drawn: of the ticks within the view
        lo, hi = sorted(axis.get_view_interval())
        ticks = zip(axis.get_majorticklocs(), axis.get_majorticklabels())
        return [t.get_window_extent(renderer) for v, t in ticks if lo <= v <= hi and t.get_text()]

    xticks, yticks = shown(ax.xaxis), shown(ax.yaxis)
    box = ax.get_window_extent(renderer)
    bottom = min([box.y0, *(b.y0 for b in xticks)])
    left = min([box.x0, *(b.x0 for b in yticks)])
    x_label = ax.xaxis.label.get_window_extent(renderer)
    y_label = ax.yaxis.label.get_window_extent(renderer)
    return bottom - x_label.y1, left - y_label.x1


@pytest.mark.parametrize("name", ["02", "06"])
@pytest.mark.parametrize("dpi", [100.0, 200.0])
def test_axis_labels_stay_labelpad_from_their_tick_labels(explorers, name, dpi):
    """The explorers place the axis labels once per layout (matplotlib measures every tick label
    to place them at each draw): each label sits its labelpad (4 pt) from its axis's tick
    labels, as matplotlib places it, after moves and at a doubled resolution (ipympl's device
    pixel ratio 2) too."""
    ex = explorers[name]
    fig = ex.figure
    old = fig.dpi
    try:
        fig.set_dpi(dpi)
        renderer = fig.canvas.get_renderer()
        ex.controls["k_f"].value = ex.controls["k_f"].value * 1.5
        ex.controls["p1"].value = ex.controls["p1"].value * 1.1
        for ax in ex.axes:
            for axis, gap in zip((ax.xaxis, ax.yaxis), _label_gaps(ax, renderer)):
                if axis.label.get_text() and axis.get_visible():
                    # matplotlib's placement: labelpad points below (left of) the tick labels;
                    # a label may only end up farther if the tick labels narrowed since
                    assert gap >= axis.labelpad * dpi / 72 - 1.0, (name, ax.get_title(), gap)
                    assert gap <= axis.labelpad * dpi / 72 + 0.25 * fig.dpi, (name, gap)
    finally:
        fig.set_dpi(old)

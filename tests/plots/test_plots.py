"""Tests of forcepos.plots: the artists hold exactly the data of the core's objects, with units on every axis."""

import re

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.colors import to_hex  # noqa: E402

import forcepos  # noqa: E402
from forcepos import plots  # noqa: E402
from forcepos.study import paper  # noqa: E402

# Pole set #1 moved so that Go is unstable in contact at k_E = 1e5: max_force_gain is 0.
UNSTABLE_IN_CONTACT = (-14.61, -2.09, -0.62, -0.55, -37.18)


@pytest.fixture(scope="module")
def loci():
    return {s: forcepos.root_locus(paper.controller(s), 1e5) for s in paper.POLE_SETS}


@pytest.fixture(scope="module")
def fig8():
    sc = paper.FIG8
    return forcepos.simulate(sc.controller(), **sc)


def xy(line):
    return np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)


def assert_points(line, points):
    x, y = xy(line)
    points = np.asarray(points, complex).ravel()
    np.testing.assert_array_equal(x, points.real)
    np.testing.assert_array_equal(y, points.imag)


# ----------------------------------------------------------------------------- figures
def test_new_figure_is_not_registered_and_changes_no_global_state():
    before = dict(matplotlib.rcParams)
    nums = plt.get_fignums()
    fig, axes = plots.new_figure(1, 3, figsize=(9.0, 3.0))
    assert plt.get_fignums() == nums  # a plain Figure: nothing for pyplot to keep alive
    assert len(axes) == 3 and all(ax.figure is fig for ax in axes)
    assert tuple(fig.get_size_inches()) == (9.0, 3.0)
    fig.canvas.draw()  # a real Agg canvas, not FigureCanvasBase
    assert fig.canvas.get_renderer() is not None
    assert dict(matplotlib.rcParams) == before


def test_plot_functions_create_no_figures_and_never_show(monkeypatch, loci, fig8):
    def fail(*args, **kwargs):
        raise AssertionError("plots must not call plt.show()")

    monkeypatch.setattr(plt, "show", fail)
    monkeypatch.setattr(plt, "figure", fail)
    before = dict(matplotlib.rcParams)
    fig, axes = plots.new_figure(2, 3, figsize=(18.0, 9.0))  # room for the legends outside
    plots.plot_root_locus(axes[0, 0], loci[1])
    plots.plot_root_locus_zoom(axes[0, 1], loci[1])
    plots.plot_pole_map(axes[0, 2], {"z": [0.5]}, plane="z")
    plots.plot_time_response(axes[1], fig8)
    plots.add_verdict(fig, "verdict")
    fig.canvas.draw()
    assert dict(matplotlib.rcParams) == before


# ----------------------------------------------------------------------------- root locus
def test_root_locus_artists_hold_the_locus(loci, pole_set):
    rl = loci[pole_set]
    ctl = paper.controller(pole_set)
    current = forcepos.force_loop_poles(ctl, 1e5, 0.02)
    fig, ax = plots.new_figure()
    art = plots.plot_root_locus(ax, rl, current=current)
    assert len(art.branches) == rl.roots.shape[1] == 5
    for j, line in enumerate(art.branches):
        assert_points(line, rl.roots[:, j])
    assert_points(art.poles, rl.poles)
    assert_points(art.zeros, rl.zeros)
    # The zero of Go is -k_s/c_s = -3000/5 = -600 1/s.
    assert xy(art.zeros)[0] == pytest.approx([-600.0], rel=1e-12)
    assert art.poles.get_marker() == "x" and art.zeros.get_marker() == "o"
    assert_points(art.current, current)
    # The stability crossing: s = +-j omega at g_max (12.06 rad/s for set #1, 29.18 for set #2).
    x, y = xy(art.crossing)
    np.testing.assert_array_equal(x, [0.0, 0.0])
    np.testing.assert_array_equal(y, [rl.bound.omega, -rl.bound.omega])
    assert rl.bound.omega == pytest.approx({1: 12.059, 2: 29.176}[pole_set], abs=1e-3)
    assert ax.get_xlabel() == "Re s (1/s)" and ax.get_ylabel() == "Im s (1/s)"


def test_root_locus_default_view_holds_the_whole_locus_and_names_the_zero(loci):
    rl = loci[1]
    fig, ax = plots.new_figure()
    art = plots.plot_root_locus(ax, rl)
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    assert x0 < np.min(rl.roots.real) and x1 > max(0.0, np.max(rl.roots.real))
    assert y0 < -226.4 and y1 > 226.4  # the fast pair +-j226.5 is in view
    assert (x0, x1) == pytest.approx(plots.root_locus_limits(rl)[0])
    # The zero at -600 is far left of the locus (-62): off the view, named in a note.
    assert x0 > -600.0
    assert art.zero_note.get_visible() and "-600 1/s" in art.zero_note.get_text()


def test_zoom_shows_the_slow_branches(loci, pole_set):
    rl = loci[pole_set]
    fig, ax = plots.new_figure()
    art = plots.plot_root_locus_zoom(ax, rl)
    extent = plots.root_locus_zoom_extent(rl)
    # The slow branches start at the two smallest poles of Go (-0.0343, -2.14 for set #1;
    # -0.00313, -11.4 for set #2) and reach past the crossing; the fast pair (226 1/s) and the
    # pole near -60 are outside.
    start = np.abs(rl.roots[0])
    slow = np.argsort(start)[:2]
    assert extent == pytest.approx(1.15 * np.max(np.abs(rl.roots[:, slow])), rel=1e-12)
    assert ax.get_ylim() == pytest.approx((-extent, extent))
    assert ax.get_xlim()[0] == pytest.approx(-extent)
    assert rl.bound.omega < extent < 60.0
    for line in art.branches:  # same data as the full view
        assert len(line.get_xdata()) == len(rl.gains)


def test_zoom_reaches_right_half_plane_poles():
    ctl = forcepos.design_position_controller(paper.PLANT, UNSTABLE_IN_CONTACT)
    rl = forcepos.root_locus(ctl, 1e5)
    assert rl.bound.g_max == 0.0
    fig, ax = plots.new_figure()
    art = plots.plot_root_locus_zoom(ax, rl)
    unstable = rl.poles[rl.poles.real > 1.0].real  # 12.11 1/s
    assert unstable == pytest.approx([12.1146], abs=1e-3)
    assert ax.get_xlim()[1] > unstable[0]
    # No crossing: the loop is unstable already at g = 0.
    assert len(art.crossing.get_xdata()) == 0


def test_root_locus_rejects_an_unknown_view(loci):
    fig, ax = plots.new_figure()
    with pytest.raises(ValueError, match="view must be one of 'full', 'zoom'; got None"):
        plots.plot_root_locus(ax, loci[1], view=None)


def test_update_root_locus_reuses_the_artists(loci):
    fig, ax = plots.new_figure()
    art = plots.plot_root_locus(ax, loci[1])
    lines = list(ax.lines)
    current = forcepos.force_loop_poles(paper.controller(2), 1e5, 0.02)
    same = plots.update_root_locus(art, loci[2], current=current)
    assert same is art and list(ax.lines) == lines
    for j, line in enumerate(art.branches):
        assert_points(line, loci[2].roots[:, j])
    assert_points(art.poles, loci[2].poles)
    assert_points(art.current, current)
    assert xy(art.crossing)[1] == pytest.approx([29.176, -29.176], abs=1e-3)
    assert ax.get_xlim() == pytest.approx(plots.root_locus_limits(loci[2], current)[0])
    poles = forcepos.force_loop_poles(paper.controller(2), 1e5, 0.002)
    plots.update_root_locus_marker(art, poles)
    assert_points(art.current, poles)
    plots.update_root_locus_marker(art, None)
    assert len(art.current.get_xdata()) == 0


# ----------------------------------------------------------------------------- time responses
def test_time_response_artists_hold_the_run(fig8):
    run = fig8
    t, x_e, f_e = run.dense()
    fig, axes = plots.new_figure(3, 1, sharex=True)
    art = plots.plot_time_response(axes, run)
    # u: the held controller output, a step function of run.u on the samples.
    np.testing.assert_array_equal(art.u.get_xdata(), run.t)
    np.testing.assert_array_equal(art.u.get_ydata(), run.u)
    assert art.u.get_drawstyle() == "steps-post"
    v = art.u.get_path().vertices
    assert len(v) == 2 * len(run.t) - 1
    np.testing.assert_array_equal(v[0::2, 1], run.u)  # u[k] at t_k ...
    np.testing.assert_array_equal(v[1::2, 0], run.t[1:])  # ... held until t_{k+1}
    np.testing.assert_array_equal(v[1::2, 1], run.u[:-1])
    # x_e (mm) and f_e (N) from the dense output between samples.
    np.testing.assert_array_equal(art.x_e.get_xdata(), t)
    np.testing.assert_allclose(art.x_e.get_ydata(), x_e * 1e3, rtol=0, atol=0)
    np.testing.assert_array_equal(art.f_e.get_xdata(), t)
    np.testing.assert_array_equal(art.f_e.get_ydata(), f_e)
    assert len(t) > 10 * (len(run.t) - 1)
    # The bouncing happens between the samples: the force peaks the controller never sees.
    assert np.max(art.f_e.get_ydata()) > 1.2 * np.max(run.f_e)
    # The force the controller samples, where it is in contact.
    touching = run.f_e > 0
    np.testing.assert_array_equal(art.f_samples.get_xdata(), run.t[touching])
    np.testing.assert_array_equal(art.f_samples.get_ydata(), run.f_e[touching])
    # Reference lines: barrier x_E = 200 mm and the steady state of eqs. (19), (24).
    ss = run.expected
    assert art.x_E.get_ydata() == pytest.approx([200.0, 200.0], rel=1e-15)
    assert art.x_ss.get_ydata() == pytest.approx([ss.y * 1e3] * 2, rel=1e-15)
    assert ss.y * 1e3 == pytest.approx(200.0 + 2.0 / 2001.0, rel=1e-12)  # delta/(1 + k_f k_E)
    assert art.f_ss.get_ydata() == pytest.approx([ss.f_e] * 2)
    assert ss.f_e == pytest.approx(1e5 * 0.002 / 2001.0, rel=1e-9)  # eq. (24): 0.09995 N
    # Contact instants on the barrier line.
    kinds = np.array(run.contact_kinds)
    np.testing.assert_array_equal(art.makes.get_xdata(), run.contact_times[kinds == "make"])
    np.testing.assert_array_equal(art.breaks.get_xdata(), run.contact_times[kinds == "break"])
    assert len(art.makes.get_xdata()) + len(art.breaks.get_xdata()) == 52
    np.testing.assert_array_equal(art.makes.get_ydata(), 200.0)
    assert [ax.get_ylabel() for ax in axes] == ["u (N)", "x_e (mm)", "f_e (N)"]
    assert axes[-1].get_xlabel() == "t (s)"
    assert axes[0].get_xlim() == pytest.approx((0.0, 5.0))


def test_time_response_in_metres_and_a_given_dense_output(fig8):
    dense = fig8.dense(3)
    fig, axes = plots.new_figure(3, 1)
    art = plots.plot_time_response(axes, fig8, dense=dense, x_unit="m", contacts=False)
    np.testing.assert_array_equal(art.x_e.get_ydata(), dense[1])
    assert art.x_scale == 1.0 and axes[1].get_ylabel() == "x_e (m)"
    assert art.x_E.get_ydata() == pytest.approx([0.2, 0.2])
    assert not art.makes.get_visible()


def test_update_time_response_reuses_the_artists(fig8):
    fig, axes = plots.new_figure(3, 1)
    art = plots.plot_time_response(axes, fig8)
    lines = [list(ax.lines) for ax in axes]
    sc = paper.FIG13  # pure force: x_E = 0, f_d = 100 N
    run = forcepos.simulate(sc.controller(), **sc)
    assert plots.update_time_response(art, run) is art
    assert [list(ax.lines) for ax in axes] == lines
    t, x_e, f_e = run.dense()
    np.testing.assert_array_equal(art.f_e.get_ydata(), f_e)
    np.testing.assert_array_equal(art.u.get_ydata(), run.u)
    assert art.x_E.get_ydata() == pytest.approx([0.0, 0.0])
    # eq. (20): f_e = k_E k_f f_d / (1 + k_E k_f) = 2000 * 100 / 2001 N.
    assert art.f_ss.get_ydata() == pytest.approx([200000.0 / 2001.0] * 2, rel=1e-12)
    # The axes follow the new data (f_e around 100 N now).
    assert axes[2].get_ylim()[1] >= np.max(f_e)


def test_time_response_of_the_continuous_controller_is_not_held():
    sc = paper.FIG9
    run = forcepos.simulate(sc.controller(), **{**sc, "T": None, "t_end": 1.0})
    fig, axes = plots.new_figure(3, 1)
    art = plots.plot_time_response(axes, run)
    assert art.u.get_drawstyle() == "default"
    np.testing.assert_array_equal(art.u.get_ydata(), run.u)


def test_sampled_force_markers_come_back_after_a_continuous_run(fig8):
    sc = paper.FIG8
    continuous = forcepos.simulate(sc.controller(), **{**sc, "T": None, "t_end": 1.0})
    fig, axes = plots.new_figure(3, 1)
    art = plots.plot_time_response(axes, fig8)
    assert art.samples and art.f_samples.get_visible()
    plots.update_time_response(art, continuous)
    assert not art.f_samples.get_visible()  # a continuous controller samples nothing
    plots.update_time_response(art, fig8)
    assert art.f_samples.get_visible()  # sampled again: the markers are back
    # Turned off by the caller: they stay off for every run.
    art = plots.plot_time_response(plots.new_figure(3, 1)[1], fig8, samples=False)
    assert not art.samples and not art.f_samples.get_visible()
    for run in (continuous, fig8):
        plots.update_time_response(art, run)
        assert not art.f_samples.get_visible()


def test_time_response_rejects_an_unknown_unit(fig8):
    fig, axes = plots.new_figure(3, 1)
    with pytest.raises(ValueError, match="x_unit must be one of 'mm', 'm'; got 'km'"):
        plots.plot_time_response(axes, fig8, x_unit="km")


# ----------------------------------------------------------------------------- other plots
def test_step_response_artists():
    t = np.linspace(0.0, 2.0, 11)
    y = 1.0 - np.exp(-3.0 * t)
    fig, ax = plots.new_figure()
    art = plots.plot_step_response(ax, t, y)
    np.testing.assert_array_equal(art.line.get_xdata(), t)
    np.testing.assert_array_equal(art.line.get_ydata(), y)
    assert art.final.get_ydata() == pytest.approx([1.0, 1.0])
    assert ax.get_xlabel() == "t (s)" and "(m/m)" in ax.get_ylabel()
    t2, y2 = t * 2, y * 0.5
    plots.update_step_response(art, t2, y2, final=0.5)
    np.testing.assert_array_equal(art.line.get_ydata(), y2)
    assert art.final.get_ydata() == pytest.approx([0.5, 0.5])
    assert ax.get_xlim() == pytest.approx((0.0, 4.0))


def test_mode_frequency_artists():
    k_E = np.geomspace(1e2, 1e6, 7)
    omega = np.vstack([np.sqrt(k_E / 20.0), np.sqrt(k_E / 2.0)])
    fig, ax = plots.new_figure()
    art = plots.plot_mode_frequencies(ax, k_E, omega, current=(1e5, [12.05, 227.2]))
    for line, row in zip(art.lines, omega):
        np.testing.assert_array_equal(line.get_xdata(), k_E)
        np.testing.assert_array_equal(line.get_ydata(), row)
    assert list(art.current.get_xdata()) == [1e5, 1e5] and art.current.get_visible()
    np.testing.assert_array_equal(art.points.get_ydata(), [12.05, 227.2])
    assert ax.get_xscale() == "log"
    assert ax.get_xlabel() == "k_E (N/m)" and ax.get_ylabel() == "|eigenvalue| (1/s)"
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == list(plots.MODE_LABELS[:2])
    plots.update_mode_marker(art, 1e3)
    assert list(art.current.get_xdata()) == [1e3, 1e3] and len(art.points.get_xdata()) == 0


def test_z_plane_pole_map():
    ctl = paper.controller(1)
    z = forcepos.force_loop_poles(ctl, 1e5, 0.02, T=0.01)
    fig, ax = plots.new_figure()
    art = plots.plot_pole_map(ax, {"sampled loop": z, "other": None}, plane="z")
    assert_points(art.sets["sampled loop"], z)
    assert len(art.sets["other"].get_xdata()) == 0
    circle = np.hypot(*xy(art.boundary))
    np.testing.assert_allclose(circle, 1.0, rtol=1e-15)
    # Fig. 8's loop as sampled at 10 ms: spectral radius 1.004502 > 1, outside the circle.
    assert np.max(np.abs(z)) == pytest.approx(1.004502, abs=1e-6)
    assert ax.get_xlim() == pytest.approx((-1.12, 1.12)) and ax.get_ylim() == ax.get_xlim()
    assert ax.get_xlabel() == "Re z (-)" and ax.get_ylabel() == "Im z (-)"
    big = np.array([-1.5, 0.2 + 0.1j])
    plots.update_pole_map(art, {"other": big})
    assert_points(art.sets["other"], big)
    assert_points(art.sets["sampled loop"], z)  # untouched
    assert ax.get_xlim()[1] == pytest.approx(1.05 * 1.5)


def test_s_plane_pole_map():
    fig, ax = plots.new_figure()
    poles = np.array([-5.0, -9.0, -2.0 + 30.0j, -2.0 - 30.0j])
    art = plots.plot_pole_map(ax, {"Gp": poles}, plane="s")
    assert_points(art.sets["Gp"], poles)
    assert ax.get_xlabel() == "Re s (1/s)" and ax.get_ylabel() == "Im s (1/s)"
    x0, x1 = ax.get_xlim()
    assert x0 < -9.0 and x1 > 0.0 and ax.get_ylim()[1] > 30.0
    with pytest.raises(ValueError, match="plane must be one of 's', 'z'; got 'w'"):
        plots.plot_pole_map(ax, {}, plane="w")


def test_verdict_text_and_stale_artists(loci):
    fig, ax = plots.new_figure()
    text = plots.add_verdict(ax, "stable: largest real part -0.0207 1/s", ok=True)
    assert text.get_text() == "stable: largest real part -0.0207 1/s"
    assert to_hex(text.get_color()) == plots.VERDICT_COLORS[True]
    plots.update_verdict(text, "unstable: largest real part +0.3 1/s", ok=False)
    assert text.get_text() == "unstable: largest real part +0.3 1/s"
    assert to_hex(text.get_color()) == plots.VERDICT_COLORS[False]
    title = plots.add_verdict(fig, "a\nb")
    assert fig._suptitle is title and title.get_text() == "a\nb"
    art = plots.plot_root_locus(ax, loci[1])
    plots.set_stale(art, True)
    assert all(line.get_alpha() == plots.STALE_ALPHA for line in art.branches)
    assert art.poles.get_alpha() == plots.STALE_ALPHA
    plots.set_stale(art, False)
    assert all(line.get_alpha() is None for line in (*art.branches, art.current))


# ----------------------------------------------------------------------------- documentation
def documented_parameters(doc):
    """Names in the numpydoc ``Parameters`` section of ``doc`` (``a, b : type`` counts both)."""
    lines = (doc or "").splitlines()
    names, inside = set(), False
    for i, line in enumerate(lines):
        text = line.strip()
        if i + 1 < len(lines) and set(lines[i + 1].strip()) == {"-"}:
            inside = text == "Parameters"
            continue
        if inside and text and not line.startswith(" " * 8) and set(text) != {"-"}:
            head = text.split(" : ")[0]
            names.update(n.strip().lstrip("*") for n in head.split(","))
    return names


def public_callables():
    import inspect

    from forcepos import widgets

    for module in (plots, widgets):
        for name in module.__all__:
            obj = getattr(module, name)
            if inspect.isfunction(obj):
                yield f"{module.__name__}.{name}", obj, obj
            elif inspect.isclass(obj) and obj.__init__ is not object.__init__:
                if "Parameters" in (obj.__doc__ or ""):
                    yield f"{module.__name__}.{name}", obj.__init__, obj


@pytest.mark.parametrize("name, fn, owner", [pytest.param(*c, id=c[0]) for c in public_callables()])
def test_every_argument_is_documented(name, fn, owner):
    import inspect

    params = [
        p
        for p in inspect.signature(fn).parameters.values()
        if p.name not in ("self",) and not p.name.startswith("_")
    ]
    doc = owner.__doc__
    assert doc and doc.strip().splitlines()[0], f"{name} has no docstring"
    documented = documented_parameters(doc)
    # A wrapper may say "Parameters and return value as for :func:`other`" (the zoom view):
    # its arguments are then those documented for `other` in the same module.
    same_as = re.search(r"Parameters and return value as for :func:`(\w+)`", doc)
    if same_as:
        other = getattr(inspect.getmodule(fn), same_as.group(1))
        documented |= documented_parameters(other.__doc__)
    missing = {p.name for p in params} - documented
    assert not missing, f"{name}: undocumented arguments {sorted(missing)}"


def test_near_barrier_draws_the_gap_in_micrometres():
    run = forcepos.simulate(paper.FIG9.controller(), **paper.FIG9)
    fig, ax = plots.new_figure(interactive=False)
    dense = run.dense()
    art = plots.plot_near_barrier(ax, run, dense=dense)
    np.testing.assert_array_equal(art.gap.get_xdata(), dense[0])
    np.testing.assert_allclose(art.gap.get_ydata(), (dense[1] - 0.2) * 1e6, rtol=0, atol=1e-9)
    assert art.e_y.get_ydata()[0] == pytest.approx(0.002 / 2001 * 1e6)  # eq. (23), 0.9995 µm
    assert len(art.makes.get_xdata()) == run.contact_kinds.count("make")
    lo, hi = ax.get_ylim()
    assert lo == -hi and hi < 1e3  # the approach from -200 mm does not squeeze the bounces
    assert ax.get_ylabel() == "x_e - x_E (µm)"


def test_compared_responses_one_colour_per_run():
    sc = paper.FIG12
    runs = {
        "10 ms": forcepos.simulate(sc.controller(), **sc),
        "continuous": forcepos.simulate(sc.controller(), **{**sc, "T": None}),
    }
    fig, axes = plots.new_figure(2, 1, sharex=True, interactive=False)
    art = plots.plot_compared_responses(axes, runs, title="Fig. 12")
    assert set(art.f_e) == set(runs)
    assert art.f_e["10 ms"].get_color() != art.f_e["continuous"].get_color()
    np.testing.assert_array_equal(art.f_e["continuous"].get_ydata(), runs["continuous"].dense()[2])
    assert [t.get_text() for t in axes[0].get_legend().get_texts()] == ["10 ms", "continuous"]


def test_compared_responses_take_precomputed_dense_output_and_share_the_gap_view():
    sc = paper.FIG12
    runs = {
        "10 ms": forcepos.simulate(sc.controller(), **sc),
        "continuous": forcepos.simulate(sc.controller(), **{**sc, "T": None}),
    }
    coarse = runs["10 ms"].dense(3)
    fig, axes = plots.new_figure(2, 1, interactive=False)
    art = plots.plot_compared_responses(axes, runs, dense={"10 ms": coarse})
    np.testing.assert_array_equal(art.f_e["10 ms"].get_xdata(), coarse[0])
    np.testing.assert_array_equal(art.f_e["10 ms"].get_ydata(), coarse[2])
    np.testing.assert_array_equal(art.f_e["continuous"].get_ydata(), runs["continuous"].dense()[2])
    # The gap view: 1.1 times the largest |x_e - x_E| of any run from its first contact on.
    reach = 0.0
    for label, run in runs.items():
        t, gap = xy(art.gap[label])
        dense = coarse if label == "10 ms" else run.dense()
        np.testing.assert_allclose(gap, (dense[1] - 0.2) * 1e6, rtol=0, atol=1e-9)
        first = run.contact_times[np.array(run.contact_kinds) == "make"][0]
        reach = max(reach, np.max(np.abs(gap[t >= first])))
    assert axes[1].get_ylim() == pytest.approx((-1.1 * reach, 1.1 * reach), rel=1e-15)


def test_plot_run_draws_both_plots_from_one_dense_output(monkeypatch, fig8):
    calls = []
    dense = type(fig8).dense

    def counted(run, *args, **kwargs):
        calls.append((args, kwargs))
        return dense(run, *args, **kwargs)

    monkeypatch.setattr(type(fig8), "dense", counted)
    fig, art, near = plots.plot_run(fig8, title=paper.FIG8.title)
    assert calls == [((), {})]  # computed once, for both plots
    assert repr(fig) == "<Figure size 850x900 with 4 Axes>"
    axes = fig.axes
    assert art.axes == (axes[0], axes[1], axes[3]) and near.ax is axes[2]
    assert all(ax.get_shared_x_axes().joined(axes[0], ax) for ax in axes)
    assert axes[0].get_title() == paper.FIG8.title
    # The same artists as the two plots drawn on their own.
    t, x_e, f_e = dense(fig8)
    np.testing.assert_array_equal(art.f_e.get_ydata(), f_e)
    np.testing.assert_allclose(art.x_e.get_ydata(), x_e * 1e3, rtol=0, atol=0)
    np.testing.assert_array_equal(near.gap.get_xdata(), t)
    fig1, ax1 = plots.new_figure(interactive=False)
    plots.plot_near_barrier(ax1, fig8, dense=(t, x_e, f_e))
    assert axes[2].get_ylim() == ax1.get_ylim()
    assert [ax.get_ylabel() for ax in axes] == ["u (N)", "x_e (mm)", "x_e - x_E (µm)", "f_e (N)"]
    assert tuple(plots.plot_run(fig8, figsize=(6.0, 7.0))[0].get_size_inches()) == (6.0, 7.0)


def test_root_locus_grid_puts_each_zoom_under_its_locus(loci):
    columns = [("first", loci[1], None), ("second", loci[2], [-1.0 + 2.0j])]
    fig, artists = plots.plot_root_locus_grid(columns)
    assert repr(fig) == "<Figure size 1300x800 with 4 Axes>"
    assert len(artists) == 2
    for j, ((heading, rl, current), (full, zoom)) in enumerate(zip(columns, artists)):
        assert full.ax is fig.axes[j] and zoom.ax is fig.axes[2 + j]  # row-major 2 x 2
        assert full.view == "full" and zoom.view == "zoom"
        assert full.ax.get_title() == (
            f"{heading}, k_E = 100,000 N/m\nk_f k_E = 0 - {rl.gains[-1]:,.0f}"
        )
        assert zoom.ax.get_title() == "near the origin"
        assert full.ax.get_legend() is None  # one legend for the grid, below it
        assert full.ax.get_xlim() == pytest.approx(plots.root_locus_limits(rl, current)[0])
        extent = plots.root_locus_zoom_extent(rl)
        assert zoom.ax.get_ylim() == pytest.approx((-extent, extent))
        assert_points(full.current, current if current is not None else [])
    (legend,) = fig.legends
    labels = [t.get_text() for t in legend.get_texts()]
    assert labels[:2] == ["critical branch (crosses at the bound)", "open-loop poles (g = 0)"]
    assert "stability bound" in labels and "closed loop at current g" in labels
    fig, artists = plots.plot_root_locus_grid([("one", loci[1], None)], figsize=(4.0, 8.0))
    assert len(fig.axes) == 2 and len(artists) == 1


# ----------------------------------------------------------------------------- frequency view
@pytest.fixture(scope="module")
def fig8_responses():
    ctl = paper.controller(1)
    return {
        "continuous": forcepos.Loop(ctl, k_E=1e5, k_f=0.02).frequency_response(),
        "10 ms": forcepos.Loop(ctl, k_E=1e5, k_f=0.02, T=0.01).frequency_response(),
    }


def test_bode_artists_hold_the_response_and_the_margins(fig8_responses):
    fig, axes = plots.new_figure(2, 1, sharex=True, figsize=(9, 7), interactive=False)
    art = plots.plot_bode(axes, fig8_responses)
    for label, fr in fig8_responses.items():
        m = fr.margins
        np.testing.assert_array_equal(art.magnitude[label].get_xdata(), fr.omega)
        np.testing.assert_allclose(
            art.magnitude[label].get_ydata(), 20 * np.log10(np.abs(fr.response))
        )
        np.testing.assert_array_equal(art.phase[label].get_ydata(), fr.phase_deg)
        # the gain margin: from |L| at the phase crossover (the bound's frequency) up to 0 dB
        x, y = xy(art.gain_margin[label])
        assert list(x) == [m.phase_crossover] * 2
        assert y == pytest.approx([-m.gain_margin_db, 0.0], abs=1e-9)
        # the phase margin: from -180 deg to the phase at the gain crossover
        x, y = xy(art.phase_margin[label])
        assert list(x) == [m.gain_crossover] * 2
        assert y[1] - y[0] == pytest.approx(m.phase_margin, abs=1e-9) and y[0] == -180.0
        assert list(art.phase_crossover[label].get_ydata()) == [-180.0]
        assert [v.get_xdata()[0] for v in art.bound_frequency[label]] == [m.phase_crossover] * 2
    assert xy(art.phase_crossover["continuous"])[0] == pytest.approx([12.059], abs=1e-3)
    assert xy(art.phase_crossover["10 ms"])[0] == pytest.approx([9.917], abs=1e-3)
    (legend,) = fig.legends  # below the axes, outside the data
    texts = [t.get_text() for t in legend.get_texts()]
    assert "10 ms: gain margin -3.18 dB at 9.917 rad/s (the bound)" in texts
    assert "continuous: phase margin 0.204 deg at 11.94 rad/s" in texts
    assert axes[1].get_xlabel() == "omega (rad/s)" and axes[0].get_ylabel() == "|L| (dB)"
    fig.canvas.draw()


def test_nyquist_marks_the_crossovers(fig8_responses):
    fig, ax = plots.new_figure(interactive=False)
    art = plots.plot_nyquist(ax, fig8_responses, radius=0.5)
    for label, fr in fig8_responses.items():
        x, y = xy(art.curves[label])
        np.testing.assert_array_equal(x + 1j * y, fr.response)
        px, py = xy(art.phase_crossover[label])
        assert px == pytest.approx([-1.0 / fr.margins.gain_margin]) and list(py) == [0.0]
        gx, gy = xy(art.gain_crossover[label])
        assert abs(complex(gx[0], gy[0])) == pytest.approx(1.0, abs=1e-6)
    assert ax.get_xlim() == (-1.5, -0.5) and ax.get_ylim() == (-0.5, 0.5)


def test_phase_lag_against_the_hold():
    from forcepos.analysis import sampling_phase_lag

    loop = forcepos.Loop(paper.controller(1), k_E=1e5, k_f=0.02, T=0.01)
    w, lag = sampling_phase_lag(loop)
    fig, ax = plots.new_figure(interactive=False)
    art = plots.plot_phase_lag(ax, w, lag, 0.01, bounds={"sampled bound": 9.917})
    np.testing.assert_array_equal(art.lag.get_ydata(), lag)
    np.testing.assert_allclose(art.hold.get_ydata(), -np.degrees(w * 0.005))
    assert list(art.bounds["sampled bound"].get_xdata()) == [9.917, 9.917]


# ----------------------------------------------------------------------------- sampling period
def test_period_limits_and_run_checks_are_drawn_at_their_nominal_period():
    # Fig. 8 (k_f k_E = 2000, above the 10 ms bound 1386): an open marker at its own period,
    # the tick at T_max, the run titled with its label and both verdicts
    from forcepos import sampling

    sc = paper.FIG8
    ctl = sc.controller()
    sweep = sampling.bound_against_period(ctl, sc.k_E, [0.001, 0.01], label="set #1")
    lim = sampling.stabilizing_period(ctl, sc.k_E, sc.k_f, T=sc.T, label=sc.figure)
    assert (lim.T_nominal, lim.stable_at_nominal) == (0.01, False)
    fig, axes = plots.new_figure(1, 2, interactive=False)
    art = plots.plot_bound_against_period(axes[0], [sweep], limits=[(lim, 1, sc.k_E)])
    (point,) = art["points"]
    assert xy(point)[0].tolist() == [10.0] and xy(point)[1].tolist() == [2000.0]
    assert point.get_markerfacecolor() == "white"
    assert [t.get_text() for t in axes[0].texts] == ["Fig. 8"]
    check = sampling.confirm(ctl, sc, sc.T, t_end=1.0, label=sc.figure)
    plots.plot_scenario_runs(axes[1:], [check])
    assert axes[1].get_title().startswith("Fig. 8, T = 10 ms: unstable, ")
    plt.close(fig)


# ----------------------------------------------------------------------------- z-plane locus
def test_z_plane_locus_artists():
    ctl = paper.controller(1)
    rl = forcepos.root_locus(ctl, 1e5, 2100.0, T=0.01)
    now = forcepos.force_loop_poles(ctl, 1e5, 0.02, T=0.01)
    fig, (ax, az) = plots.new_figure(1, 2, interactive=False)
    full = plots.plot_root_locus(ax, rl, current=now, legend=False)
    zoom = plots.plot_root_locus_zoom(az, rl, current=now)
    for j, line in enumerate(full.branches):
        assert_points(line, rl.roots[:, j])
        assert_points(zoom.branches[j], rl.roots[:, j])
    assert_points(full.current, now)
    assert full.plane == "z" and ax.get_xlabel() == "Re z (-)"
    bx, by = xy(full.boundary)
    assert np.allclose(np.hypot(bx, by), 1.0)  # the unit circle
    # The critical branches, traced, and the crossing at exp(+-j 9.917 T).
    cx, cy = xy(full.critical)
    crit = np.concatenate([np.append(rl.roots[:, j], np.nan) for j in rl.critical_branches])
    np.testing.assert_array_equal(cx, crit.real)
    assert np.sort(xy(full.crossing)[1]) == pytest.approx(np.sin([-0.09917, 0.09917]), abs=1e-5)
    # The zoom near z = 1 holds the slow branches whole.
    assert az.get_title() == "near z = 1"
    extent = plots.root_locus_zoom_extent(rl)
    assert az.get_ylim() == pytest.approx((-extent, extent))
    assert az.get_xlim()[0] == pytest.approx(1.0 - extent)
    slow = rl.roots[:, list(rl.critical_branches)]
    assert np.all(np.abs(slow - 1.0) <= extent)
    assert "zeros off view: -4.61" in full.zero_note.get_text()
    fig.canvas.draw()


def test_s_plane_critical_branch_is_traced(loci):
    rl = loci[1]
    fig, ax = plots.new_figure(interactive=False)
    art = plots.plot_root_locus(ax, rl)
    x, _ = xy(art.critical)
    assert np.count_nonzero(np.isnan(x)) == 2 and len(x) == 2 * (len(rl.gains) + 1)
    assert art.critical.get_label() == "critical branch (crosses at the bound)"
    assert ax.get_legend() is not None  # to the right of the axes, outside the data
    assert ax.get_legend().get_bbox_to_anchor().x0 >= ax.get_window_extent().x1 - 1


# ----------------------------------------------------------------------------- impacts
def test_impact_pulse_and_contact_rate_artists():
    from forcepos.analysis import impact

    sc = paper.FIG8
    run = forcepos.simulate(sc.controller(), **sc)
    im = impact.first_impact(run)
    fig, (ax_i, ax_r) = plots.new_figure(1, 2, figsize=(12, 4), interactive=False)
    art = plots.plot_impacts(ax_i, {"Fig. 8": run}, {"Fig. 8": im}, points=101)
    x, y = xy(art.pulse["Fig. 8"])
    t = np.linspace(im.time, im.time + im.duration, 101)
    np.testing.assert_allclose(x, (t - im.time) * 1e3)
    np.testing.assert_array_equal(y, run.f_e_at(t))
    assert list(art.elastic["Fig. 8"].get_ydata()) == [im.elastic_force] * 2
    assert list(art.half_period["Fig. 8"].get_xdata()) == [im.half_period * 1e3] * 2
    sx, sy = xy(art.samples["Fig. 8"])
    on = (run.t >= im.time) & (run.t <= im.time + im.duration)
    np.testing.assert_array_equal(sy, run.f_e[on])
    assert len(sx) == 2  # the controller sees the 14 ms contact at two samples
    edges, rate = impact.contact_rate(run, 0.5)
    art_r = plots.plot_contact_rate(ax_r, {"Fig. 8": (edges, rate)}, title="5 s")
    rx, ry = xy(art_r.rate["Fig. 8"])
    np.testing.assert_array_equal(rx, edges)
    np.testing.assert_array_equal(ry[:-1], rate)
    assert ax_r.get_xlim() == (0.0, 5.0)


# ----------------------------------------------------------------------------- labels
def test_steady_state_labels_name_the_equation():
    runs = {
        sc.figure: forcepos.simulate(sc.controller(), **{**sc, "t_end": 0.5})
        for sc in (paper.FIG8, paper.FIG13)
    }
    assert plots.steady_state_labels(runs["Fig. 8"]) == (
        "steady state, eq. (19)",
        "steady state, eq. (24)",
        "steady state, eq. (23)",
    )
    assert plots.steady_state_labels(runs["Fig. 13"])[1:] == (
        "steady state, eq. (20)",
        "steady state, eq. (19)",
    )
    fig, axes = plots.new_figure(3, 1, figsize=(9, 8), interactive=False)
    art = plots.plot_time_response(axes, runs["Fig. 8"])
    texts = [t.get_text() for t in axes[2].get_legend().get_texts()]
    assert "steady state, eq. (24)" in texts
    plots.update_time_response(art, runs["Fig. 13"])  # the legend follows
    texts = [t.get_text() for t in axes[2].get_legend().get_texts()]
    assert "steady state, eq. (20)" in texts and "steady state, eq. (24)" not in texts


def test_near_barrier_view_of_fig13_holds_the_contact_not_the_flight():
    sc = paper.FIG13
    run = forcepos.simulate(sc.controller(), **sc)
    fig, axes = plots.new_figure(2, 1, interactive=False)
    art = plots.plot_near_barrier(axes[1], run)
    t, x_e, _ = run.dense()
    gap = (x_e - run.x_E) * 1e6
    first_break = run.contact_times[0]
    penetration = np.max(gap[t <= first_break])  # 2.1 mm before the first break
    lo, hi = axes[1].get_ylim()
    assert hi == pytest.approx(1.1 * plots.FLIGHT_CLIP * penetration, rel=1e-12) and lo == -hi
    assert np.min(gap) < lo  # the 35 cm flight is clipped; the mm plot shows it
    assert art.e_y.get_label() == "steady state, eq. (19)"


def test_two_step_responses_two_colours_one_final_value():
    fig, ax = plots.new_figure(interactive=False)
    t = np.linspace(0, 1, 5)
    a = plots.plot_step_response(ax, t, 1 - np.exp(-t), label="one")
    b = plots.plot_step_response(ax, t, 1 - np.exp(-2 * t), label="two")
    assert a.line.get_color() != b.line.get_color() and a.final is b.final
    texts = [x.get_text() for x in ax.get_legend().get_texts()]
    assert texts == ["one", "final value 1", "two"]


def test_figure_legend_lists_each_label_once(loci):
    fig, axes = plots.new_figure(1, 2, interactive=False)
    plots.plot_root_locus(axes[0], loci[1], legend=False)
    plots.plot_root_locus(axes[1], loci[2], legend=False)
    legend = plots.figure_legend(fig, *axes)
    texts = [t.get_text() for t in legend.get_texts()]
    assert len(texts) == len(set(texts)) and "open-loop poles (g = 0)" in texts


def test_rescale_y_fits_the_limits_as_relim_and_autoscale_do():
    fig, ax = plt.subplots()
    t = np.linspace(0.0, 5.0, 2001)
    ax.plot(t, 0.2 + 0.01 * np.sin(7 * t) * np.exp(-t))
    ax.axhline(0.215, ls="--")
    hidden = ax.axhline(9.0)
    hidden.set_visible(False)  # a hidden line does not stretch the axes
    flat_fig, flat = plt.subplots()
    flat.plot([0.0, 1.0], [2.0, 2.0])  # a constant: matplotlib's nonsingular widening
    for a, x_end in ((ax, 5.0), (flat, None)):
        plots.rescale_y(a, x_end=x_end)
        got = a.get_ylim()
        for line in a.get_lines():
            if not line.get_visible():
                line.remove()
        a.relim()
        a.autoscale_view()
        assert got == pytest.approx(a.get_ylim(), rel=1e-15)
    assert ax.get_xlim() == (0.0, 5.0)
    plt.close(fig)
    plt.close(flat_fig)

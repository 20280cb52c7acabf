"""Tests of the robustness explorer and its plots: every control moved, the histograms and readout checked against monte_carlo."""

import matplotlib

matplotlib.use("Agg")

import html  # noqa: E402
import re  # noqa: E402

import ipywidgets  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from forcepos import plots, stability  # noqa: E402
from forcepos.montecarlo import bouncing_map, monte_carlo  # noqa: E402
from forcepos.study import paper  # noqa: E402
from forcepos.widgets import RobustnessExplorer  # noqa: E402
from forcepos.widgets import robustness as module  # noqa: E402

SMALL = dict(n=20, t_end=5.0, seed=3)


def span(ex, css):
    found = re.findall(f'<span class="{css}">([^<]*)</span>', ex.readout.value)
    assert len(found) == 1, (css, ex.readout.value)
    return html.unescape(found[0])


def reference(pole_set, k_f, lo, hi, spread, n, t_end=5.0, seed=3):
    """The same Monte Carlo, called directly."""
    return monte_carlo(
        paper.controller(pole_set),
        paper.FIG8,
        n=n,
        seed=seed,
        k_f=k_f,
        k_E=(lo, hi),
        x_E=(0.2 - spread, 0.2 + spread),
        t_end=t_end,
        progress=False,
    )


def assert_shows(ex, mc):
    """The histograms, quantile lines and readout are those of ``mc``."""
    t = mc.table
    art = ex.artists["stiffness"]
    counts, edges = art.runs.get_data().values, art.runs.get_data().edges
    np.testing.assert_array_equal(counts, np.histogram(t["k_E"], edges)[0])
    bouncing = art.bouncing.get_data().values
    np.testing.assert_array_equal(bouncing, np.histogram(t.loc[t["bouncing"], "k_E"], edges)[0])
    assert counts.sum() == len(t)
    fe = ex.artists["force_error"]
    # the force error is of the runs stable in contact that stopped bouncing: an unstable loop's
    # last sample is no steady error (issue: "stopped" runs unstable in contact made the bars)
    settled = t["completed"] & ~t["bouncing"] & t["stable"]
    quiet = t.loc[settled, "final_force_error"].to_numpy() * 1e3
    values, edges = fe.bars.get_data().values, fe.bars.get_data().edges
    np.testing.assert_array_equal(values, np.histogram(quiet, edges)[0])
    shown = span(ex, "fp-quantiles")
    assert " N " not in shown + " " and " N)" not in shown  # one unit: mN, as on the axis
    exact = not ((t["contact_count"] > 0) & ~t["diverged"]).any()
    approx = "" if exact else "≈"
    for q in (0.05, 0.5, 0.95):
        line = fe.quantiles[q]
        if len(quiet):
            value = np.quantile(quiet, q)
            assert line.get_xdata()[0] == pytest.approx(value, rel=1e-12)
            assert f"{q:.0%}: {approx}{round(value, 3) + 0.0:.2g} mN" in shown
        else:
            assert not line.get_visible()
    if not len(quiet):
        assert shown == "none: no run is stable in contact and stopped bouncing"
    assert "inf" not in shown
    k, n = int(t["bouncing"].sum()), len(t)
    assert f"{approx}{k} of {n} runs)" in span(ex, "fp-p-bouncing")
    assert f"= {approx}{k / n:.3f} (95 % CI" in span(ex, "fp-p-bouncing")
    assert span(ex, "fp-unstable") == f"{int((~t['stable']).sum())} of {len(t)} runs"


@pytest.fixture(scope="module")
def ex():
    e = RobustnessExplorer(k_E_range=(1e4, 1e6), **SMALL)
    e.auto_draw = False
    return e


def test_the_first_setting_is_the_monte_carlo_of_its_values(ex):
    assert_shows(ex, reference(1, 0.02, 1e4, 1e6, 1e-3, 20))
    # pole set #1 at k_f = 0.02 is sampled-unstable at the stiffest barrier (the bound's readout)
    st = stability(paper.controller(1), 1e6, 0.02, T=paper.T)
    assert span(ex, "fp-verdict") == st.message and not st.stable
    assert span(ex, "fp-g") == f"{0.02 * 1e6:.6g}"


@pytest.mark.parametrize(
    ("key", "value", "expected"),
    [
        ("k_f", 0.002, (1, 0.002, 1e4, 1e6, 1e-3, 20)),
        ("pole_set", 2, (2, 0.002, 1e4, 1e6, 1e-3, 20)),
        ("k_E_low", 1e5, (2, 0.002, 1e5, 1e6, 1e-3, 20)),
        ("k_E_high", 1e7, (2, 0.002, 1e5, 1e7, 1e-3, 20)),
        ("x_E_spread", 2.0, (2, 0.002, 1e5, 1e7, 2e-3, 20)),
        ("n", 30, (2, 0.002, 1e5, 1e7, 2e-3, 30)),
    ],
)
def test_every_control_updates_the_histograms(ex, key, value, expected):
    ex.controls[key].value = value
    assert ex.last_error is None
    pole_set, k_f, lo, hi, spread, n = expected
    c = ex.controls
    assert (c["k_E_low"].value, c["k_E_high"].value) == pytest.approx((lo, hi), rel=1e-12)
    mc = reference(pole_set, k_f, c["k_E_low"].value, c["k_E_high"].value, spread, n)
    assert mc.table["k_E"].between(lo * (1 - 1e-12), hi * (1 + 1e-12)).all()
    assert_shows(ex, mc)


def test_fewer_runs_come_from_the_cache(ex, monkeypatch):
    ex.controls["n"].value = 40
    calls = []
    monkeypatch.setattr(module, "monte_carlo", lambda *a, **k: calls.append(1))
    ex.controls["n"].value = 10
    assert calls == [] and len(ex.state.result) == 10
    c = ex.controls
    mc = reference(
        int(c["pole_set"].value),
        c["k_f"].value,
        c["k_E_low"].value,
        c["k_E_high"].value,
        c["x_E_spread"].value * 1e-3,
        10,
    )
    assert_shows(ex, mc)


def test_a_reversed_range_is_swapped_in_words_and_the_explorer_recovers():
    e = RobustnessExplorer(k_E_range=(1e4, 1e5), **SMALL)
    e.auto_draw = False
    e.controls["k_E_low"].value = 1e6
    assert e.last_error is None
    assert span(e, "fp-k-E-range") == (
        "k_E low is above k_E high: the runs draw k_E in [1e+05, 1e+06] N/m"
    )
    assert e.state.k_E_range == pytest.approx((1e5, 1e6), rel=1e-12)
    assert_shows(e, reference(1, 0.02, e.controls["k_E_high"].value, 1e6, 1e-3, 20))
    e.controls["k_E_high"].value = 1e7
    assert "fp-k-E-range" not in e.readout.value
    assert_shows(e, reference(1, 0.02, 1e6, 1e7, 1e-3, 20))


def test_one_figure_whose_artists_are_moved_not_made():
    e = RobustnessExplorer(**SMALL)
    e.auto_draw = False
    fig = e.figure
    counts = [(len(ax.lines), len(ax.patches), len(ax.texts)) for ax in fig.axes]
    e.controls["k_f"].value = 0.005
    e.controls["n"].value = 10
    assert e.figure is fig
    assert [(len(ax.lines), len(ax.patches), len(ax.texts)) for ax in fig.axes] == counts
    fig.canvas.draw()
    assert isinstance(e.widget, ipywidgets.VBox)
    assert e.png()[:4] == b"\x89PNG"


def test_sliders_update_on_release():
    e = RobustnessExplorer(**SMALL)
    sliders = [c for c in e.controls.values() if hasattr(c, "continuous_update")]
    assert len(sliders) == 6 and not any(c.continuous_update for c in sliders)
    for c in e.controls.values():
        assert "(" in c.description or c.description in ("pole set", "runs")


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"pole_set": 3}, "pole_set must be 1 or 2; got 3"),
        ({"k_f": 0.0}, r"k_f must lie in \[1e-05, 1\] m/N; got 0.0"),
        ({"k_E_range": (1e6, 1e4)}, "k_E_range must have low <= high"),
        ({"k_E_range": (1e4, 1e9)}, r"k_E_range must lie in \[100, 1e\+08\] N/m"),
        ({"x_E_spread": 0.01}, r"x_E_spread must lie in \[0, 0.005\] m"),
        ({"n": 5}, "n must be an integer >= 10; got 5"),
        ({"n": 2000}, r"n must be an integer in \[10, 1000\]; got 2000"),
        ({"t_end": 1.0}, r"t_end must lie in \[3, 30\] s"),
    ],
)
def test_bad_arguments_are_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        RobustnessExplorer(**{**SMALL, **kwargs})


def test_the_bouncing_map_plot_shows_each_cell():
    bmap = bouncing_map(
        paper.controller(1),
        paper.FIG8,
        k_f=[0.002, 0.02],
        k_E=[1e4, 1e5, 1e6],
        n=2,
        seed=0,
        x_E=(0.199, 0.201),
        t_end=5.0,
        progress=False,
    )
    fig, ax = plots.new_figure(interactive=False)
    art = plots.plot_bouncing_map(ax, bmap, marks=[(1e5, 0.02)])
    np.testing.assert_array_equal(art.mesh.get_array().reshape(2, 3), bmap.p)
    # unstable in contact: set #1 at k_f = 0.02 (bound k_f < 0.0139 m/N at 10 ms), every k_E
    x, y = art.unstable.get_data()
    assert sorted(zip(y, x)) == [(0.02, 1e4), (0.02, 1e5), (0.02, 1e6)]
    assert ax.get_xlabel() == "barrier stiffness k_E (N/m)"
    assert ax.get_ylabel() == "force gain k_f (m/N)"
    fig.canvas.draw()

"""Tests of forcepos.widgets: every control moved programmatically, artists and readout checked against the core."""

import matplotlib

matplotlib.use("Agg")

import html  # noqa: E402
import math  # noqa: E402
import os  # noqa: E402
import re  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402

import control  # noqa: E402
import ipywidgets  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from scipy.linalg import eigh  # noqa: E402

import forcepos  # noqa: E402
from forcepos import plots, widgets  # noqa: E402
from forcepos.study import paper  # noqa: E402
from forcepos.widgets import (  # noqa: E402
    ForceLoopExplorer,
    PositionDesignExplorer,
    SimulationExplorer,
)
from forcepos.widgets.controls import control_key, control_label  # noqa: E402

PLANT = paper.PLANT
# Pole set #1 moved so that Go is unstable in contact at k_E = 1e5: max_force_gain is 0.
UNSTABLE_IN_CONTACT = (-14.61, -2.09, -0.62, -0.55, -37.18)
# Far too fast and spread for the placement to be verified: design_position_controller raises.
ILL_CONDITIONED = (-1000.0, -2000.0, -3000.0, -4000.0, -5000.0)
EXPLORERS = (ForceLoopExplorer, PositionDesignExplorer, SimulationExplorer)


def span(ex, css):
    """Text of ``<span class="css">`` in the readout (the browser tests' contract)."""
    found = re.findall(f'<span class="{css}">([^<]*)</span>', ex.readout.value)
    assert len(found) == 1, (css, ex.readout.value)
    return html.unescape(found[0])


def assert_readout(ex, ctl, k_E, k_f, T, integrator="forward"):
    """The four spans equal what the core computes for these values."""
    assert span(ex, "fp-g") == f"{k_f * k_E:.6g}"
    assert span(ex, "fp-g-max") == f"{forcepos.max_force_gain(ctl, k_E):.6g}"
    how = {} if T is None else {"integrator": integrator}
    sampled = "n/a" if T is None else f"{forcepos.max_force_gain(ctl, k_E, T=T, **how):.6g}"
    assert span(ex, "fp-g-max-sampled") == sampled
    assert span(ex, "fp-verdict") == forcepos.stability(ctl, k_E, k_f, T=T, **how).message


def set_poles(ex, poles):
    for i, p in enumerate(poles):
        ex.controls[f"p{i + 1}"].value = -p


def xy(line):
    return np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)


def assert_points(line, points, rtol=0.0):
    x, y = xy(line)
    points = np.asarray(points, complex).ravel()
    np.testing.assert_allclose(x, points.real, rtol=rtol, atol=0)
    np.testing.assert_allclose(y, points.imag, rtol=rtol, atol=0)


def quiet(ex):
    """No canvas draw per control change: the tests check data, one test renders."""
    ex.auto_draw = False
    return ex


@pytest.fixture
def force():
    return quiet(ForceLoopExplorer())


@pytest.fixture
def design():
    return quiet(PositionDesignExplorer())


@pytest.fixture
def sim():
    return quiet(SimulationExplorer(paper.FIG8))


# ----------------------------------------------------------------------------- common contract
@pytest.mark.parametrize("cls", EXPLORERS)
def test_readout_contract_at_the_reports_setting(cls):
    ex = cls()
    # Fig. 8 / section 5: pole set #1, k_E = 1e5, k_f = 0.02 (k_f k_E = 2000), T = 10 ms.
    assert span(ex, "fp-g") == "2000"
    assert span(ex, "fp-g-max") == "2041.34"
    assert span(ex, "fp-g-max-sampled") == "1386.12"
    assert span(ex, "fp-verdict") == "unstable: spectral radius 1.004502 (growth rate +0.449 1/s)"
    assert_readout(ex, paper.controller(1), 1e5, 0.02, 0.01)
    assert "fp-readout" in ex.readout._dom_classes
    for name, widget in ex.controls.items():  # each control shows its quantity and unit
        assert widget.description == control_label(name)
        assert control_key(widget.description) == name
    labels = {name: ex.controls[name].description for name in ("p1", "k_E", "k_f", "T")}
    assert labels == {"p1": "|p1| (1/s)", "k_E": "k_E (N/m)", "k_f": "k_f (m/N)", "T": "T (s)"}
    assert ex.controls["integrator"].value == "forward"
    assert ex.last_error is None


@pytest.mark.parametrize("cls", EXPLORERS)
def test_widget_container_and_static_rendering(cls):
    ex = cls()
    box = ex.widget
    assert isinstance(box, ipywidgets.VBox) and ex.readout in box.children
    # Under Agg there is no ipympl canvas: the figure is shown as a PNG image, kept current.
    view = box.children[-1]
    assert isinstance(view, ipywidgets.Image) and view.value[:8] == b"\x89PNG\r\n\x1a\n"
    first = view.value
    ex.controls["k_f"].value = 0.002
    assert view.value != first and view.value[:8] == b"\x89PNG\r\n\x1a\n"
    png = ex.png()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    controls = [c for row in box.children[0].children for c in row.children]
    flat = [w for c in controls for w in (c.children if isinstance(c, ipywidgets.HBox) else [c])]
    assert set(ex.controls.values()) <= set(flat)
    assert ex.widget is box  # built once


@pytest.mark.parametrize("cls", EXPLORERS)
def test_sliders_update_while_dragged(cls):
    ex = cls()
    sliders = [c for c in ex.controls.values() if hasattr(c, "continuous_update")]
    # poles, their pair's damping, k_E, k_f, T (+ f_d, delta, run length in the simulation)
    assert len(sliders) == (12 if cls is SimulationExplorer else 9)
    assert all(c.continuous_update for c in sliders)


@pytest.mark.parametrize("cls", EXPLORERS)
def test_one_persistent_figure(cls):
    ex = quiet(cls())
    fig = ex.figure
    counts = [(len(ax.lines), len(ax.texts)) for ax in fig.axes]
    for v in (0.01, 0.03, 0.005):
        ex.controls["k_f"].value = v
    ex.controls["k_E"].value = 2e4
    ex.controls["pole_set"].value = 2
    assert ex.figure is fig and fig.axes == list(ex.axes)
    assert [(len(ax.lines), len(ax.texts)) for ax in fig.axes] == counts
    assert ex.last_update_ms > 0
    fig.canvas.draw()


@pytest.mark.parametrize("cls", EXPLORERS)
def test_ill_conditioned_design_is_a_verdict(cls):
    ex = quiet(cls())
    with pytest.raises(ValueError, match="ill-conditioned"):
        forcepos.design_position_controller(PLANT, ILL_CONDITIONED)
    set_poles(ex, ILL_CONDITIONED)
    assert ex.last_error is None
    assert ex.controls["pole_set"].value == "custom"
    verdict = span(ex, "fp-verdict")
    assert verdict.startswith("no design: poles: the placement is too ill-conditioned to verify")
    assert span(ex, "fp-g") == "2000"
    assert span(ex, "fp-g-max") == "n/a" and span(ex, "fp-g-max-sampled") == "n/a"
    # The figure says so too, in red, and the last valid curves stay, faded.
    text = ex.figure._suptitle.get_text()
    assert "no design: poles: the placement is too ill-conditioned" in text
    assert text.count("\n") == 1
    faded = [a for ax in ex.axes for a in ax.lines if a.get_alpha() == plots.STALE_ALPHA]
    assert len(faded) >= 2
    ex.figure.canvas.draw()
    # Back to a valid design: everything current again.
    ex.controls["pole_set"].value = 1
    assert_readout(ex, paper.controller(1), 1e5, 0.02, 0.01)
    assert all(a.get_alpha() is None for ax in ex.axes for a in ax.lines)


@pytest.mark.parametrize("cls", EXPLORERS)
def test_unstable_in_contact_is_a_verdict(cls):
    ex = quiet(cls())
    set_poles(ex, UNSTABLE_IN_CONTACT)
    ctl = forcepos.design_position_controller(PLANT, UNSTABLE_IN_CONTACT)
    assert forcepos.max_force_gain(ctl, 1e5) == 0.0
    assert ex.last_error is None
    assert_readout(ex, ctl, 1e5, 0.02, 0.01)
    assert span(ex, "fp-g-max") == "0" and span(ex, "fp-g-max-sampled") == "0"
    assert span(ex, "fp-verdict").startswith("unstable: spectral radius 1.12368")
    assert "unstable" in ex.figure._suptitle.get_text()
    ex.figure.canvas.draw()


@pytest.mark.parametrize("cls", EXPLORERS)
def test_a_failing_update_leaves_the_explorer_usable(cls, monkeypatch):
    ex = quiet(cls())

    def broken():
        raise RuntimeError("boom")

    monkeypatch.setattr(ex, "_refresh", broken)
    ex.controls["k_f"].value = 0.01  # no exception escapes the callback
    assert isinstance(ex.last_error, RuntimeError)
    assert span(ex, "fp-verdict") == "internal error (RuntimeError): boom"
    monkeypatch.undo()
    ex.controls["k_f"].value = 0.02
    assert_readout(ex, paper.controller(1), 1e5, 0.02, 0.01)


@pytest.mark.parametrize("cls", EXPLORERS)
def test_pole_set_preset_updates_once(cls, monkeypatch):
    ex = quiet(cls())
    calls = []
    refresh = ex._refresh
    monkeypatch.setattr(ex, "_refresh", lambda: (calls.append(ex.poles()), refresh())[1])
    ex.controls["pole_set"].value = 2
    assert calls == [(-2.0, -4.0, -20.0, -25.0, -30.0)]  # five sliders moved, one update
    assert [ex.controls[f"p{i}"].value for i in range(1, 6)] == [2.0, 4.0, 20.0, 25.0, 30.0]
    assert_readout(ex, paper.controller(2), 1e5, 0.02, 0.01)
    assert span(ex, "fp-g-max") == "27542.4"
    ex.controls["p1"].value = 2.5
    assert ex.controls["pole_set"].value == "custom"
    ctl = forcepos.design_position_controller(PLANT, [-2.5, -4, -20, -25, -30])
    assert_readout(ex, ctl, 1e5, 0.02, 0.01)
    ex.controls["p1"].value = 2.0
    assert ex.controls["pole_set"].value == 2


# ----------------------------------------------------------------------------- force loop
def test_force_loop_explorer_follows_every_control(force):
    ex = force
    ctl = paper.controller(1)
    a = ex.artists
    # k_f only: markers and verdict move, the locus stays.
    locus = ex.state.rl
    ex.controls["k_f"].value = 0.015
    assert ex.state.rl is locus
    assert_readout(ex, ctl, 1e5, 0.015, 0.01)
    assert_points(a["locus"].current, forcepos.force_loop_poles(ctl, 1e5, 0.015))
    assert_points(a["zoom"].current, forcepos.force_loop_poles(ctl, 1e5, 0.015))
    z = forcepos.force_loop_poles(ctl, 1e5, 0.015, T=0.01)
    assert_points(a["z"].current, z)
    assert_points(a["z_zoom"].current, z)
    # The z-plane locus over the s-plane locus's range, its crossing at the sampled bound.
    rl_z = forcepos.root_locus(ctl, 1e5, g_max=locus.gains[-1], T=0.01, rel_step=0.05)
    for j, line in enumerate(a["z"].branches):
        assert_points(line, rl_z.roots[:, j])
        assert_points(a["z_zoom"].branches[j], rl_z.roots[:, j])
    theta = 9.917 * 0.01  # the sampled bound's crossing, 9.917 rad/s
    assert np.sort(xy(a["z"].crossing)[1]) == pytest.approx(
        [-np.sin(theta), np.sin(theta)], abs=1e-5
    )
    assert a["z_zoom"].ax.get_title() == "z-plane near z = 1, T = 10 ms"
    assert ex.z_inset is a["z"].ax and a["z"].ax.get_title() == ""  # the whole circle, inset
    assert a["z_zoom"].ax.get_xlim()[0] < 1.0 < a["z_zoom"].ax.get_xlim()[1]
    assert a["z_zoom"].ax.get_xlim()[1] - a["z_zoom"].ax.get_xlim()[0] < 0.5
    # k_f k_E = 1500: inside the continuous bound 2041.34, above the sampled 1386.12.
    assert span(ex, "fp-verdict").startswith("unstable: spectral radius")
    # k_E: a new locus, the tables' bound for k_E = 1e4 (185.769, printed 185).
    ex.controls["k_E"].value = 1e4
    rl = forcepos.root_locus(ctl, 1e4)
    for j, line in enumerate(a["locus"].branches):
        assert_points(line, rl.roots[:, j])
        assert_points(a["zoom"].branches[j], rl.roots[:, j])
    assert_points(a["locus"].poles, forcepos.open_loop_poles(ctl, 1e4))
    assert_readout(ex, ctl, 1e4, 0.015, 0.01)
    assert span(ex, "fp-g-max") == "185.769"
    assert xy(a["locus"].crossing)[1] == pytest.approx([11.349, -11.349], abs=1e-3)
    # T: the sampled bound and verdict.
    ex.controls["T"].value = 0.005
    assert_readout(ex, ctl, 1e4, 0.015, 0.005)
    assert_points(a["z"].current, forcepos.force_loop_poles(ctl, 1e4, 0.015, T=0.005))
    assert a["z_zoom"].ax.get_title() == "z-plane near z = 1, T = 5 ms"
    rl_z = forcepos.root_locus(ctl, 1e4, g_max=ex.state.rl.gains[-1], T=0.005, rel_step=0.05)
    assert_points(a["z"].branches[0], rl_z.roots[:, 0])
    # The analog integrator: its (scanned) bound and verdict; z-plane poles, no locus.
    ex.controls["integrator"].value = "analog"
    assert_readout(ex, ctl, 1e4, 0.015, 0.005, "analog")
    assert_points(
        a["z"].current, forcepos.force_loop_poles(ctl, 1e4, 0.015, T=0.005, integrator="analog")
    )
    assert not a["z"].branches[0].get_visible()
    assert a["z_zoom"].ax.get_title() == "z-plane, T = 5 ms, analog integral: poles only"
    assert "analog integrator" in ex.readout.value
    ex.controls["integrator"].value = "forward"
    assert a["z"].branches[0].get_visible()
    # continuous: no sampled bound, continuous verdict, no z-plane poles.
    ex.controls["continuous"].value = True
    assert ex.controls["T"].disabled
    assert_readout(ex, ctl, 1e4, 0.015, None)
    assert span(ex, "fp-g-max-sampled") == "n/a"
    assert span(ex, "fp-verdict") == "stable: largest real part -0.222 1/s"
    assert len(a["z"].current.get_xdata()) == 0 and not a["z"].branches[0].get_visible()
    assert ex.controls["integrator"].disabled
    ex.controls["continuous"].value = False
    assert not ex.controls["T"].disabled
    assert_readout(ex, ctl, 1e4, 0.015, 0.005)


def test_force_loop_locus_follows_a_gain_beyond_its_range(force):
    ex = force
    ctl = paper.controller(1)
    ex.controls["k_f"].value = 0.01
    ex.controls["k_E"].value = 1e4  # k_f k_E = 100: inside the default locus
    default = ex.state.rl
    assert default.gains[-1] == pytest.approx(1.05 * 185.769, rel=1e-5)
    # k_f k_E = 300 > 195: the locus is extended to the next octave, 2^ceil(log2(330)) = 512.
    ex.controls["k_f"].value = 0.03
    assert ex.state.rl.gains[-1] == 512.0
    wide = forcepos.root_locus(ctl, 1e4, g_max=512.0)
    for j, line in enumerate(ex.artists["locus"].branches):
        assert_points(line, wide.roots[:, j])
    # The bound shown stays the tables' one, not the wider locus's.
    assert span(ex, "fp-g-max") == "185.769"
    assert_readout(ex, ctl, 1e4, 0.03, 0.01)
    # Unstable even in continuous time: the markers lie right of the imaginary axis.
    assert np.max(xy(ex.artists["locus"].current)[0]) > 0
    first = ex.state.rl
    ex.controls["k_f"].value = 0.031  # 341 < 512: the same wide locus, not recomputed
    assert ex.state.rl is first


def test_moving_k_f_does_not_recompute_the_locus(force, monkeypatch):
    ex = force
    calls = []
    real = widgets.force_loop.root_locus

    def counting(*args, **kwargs):
        calls.append(args[1])
        return real(*args, **kwargs)

    monkeypatch.setattr(widgets.force_loop, "root_locus", counting)
    for v in (0.001, 0.005, 0.01, 0.019):
        ex.controls["k_f"].value = v
    assert calls == []
    ex.controls["T"].value = 0.02  # the sampled loop's z-plane locus only
    assert calls == [1e5]
    ex.controls["k_E"].value = 5e4  # both loci
    assert calls == [1e5, 5e4, 5e4]
    ex.controls["k_E"].value = 1e5  # cached
    assert calls == [1e5, 5e4, 5e4]


def test_a_gain_beyond_the_default_range_computes_one_locus_and_one_bound(force, monkeypatch):
    ex = force
    ex.controls["k_f"].value = 0.03
    loci, bounds = [], []
    real_rl, real_bound = widgets.force_loop.root_locus, widgets.base.force_gain_bound

    def counting_rl(*args, **kwargs):
        loci.append((args[1], kwargs.get("g_max"), kwargs.get("bound")))
        return real_rl(*args, **kwargs)

    def counting_bound(*args, **kwargs):
        bounds.append((args[1], kwargs.get("T")))
        return real_bound(*args, **kwargs)

    monkeypatch.setattr(widgets.force_loop, "root_locus", counting_rl)
    monkeypatch.setattr(widgets.base, "force_gain_bound", counting_bound)
    ex.controls["k_E"].value = 1e4  # k_f k_E = 300, beyond the default 1.05 * 185.769
    assert bounds == [(1e4, None), (1e4, 0.01)]
    assert [(k_E, g_max) for k_E, g_max, _ in loci] == [(1e4, 512.0), (1e4, 512.0)]
    assert loci[0][2] is ex.state.bound  # the bound is not computed again inside root_locus
    assert loci[1][2] is ex.state.bound_sampled  # nor the sampled one for the z-plane locus
    assert ex.state.rl.gains[-1] == 512.0
    assert ex.state.rl.bound is ex.state.bound


def test_force_loop_explorer_continuous_from_the_start():
    ex = quiet(ForceLoopExplorer(pole_set=2, k_E=1e3, k_f=0.05, T=None))
    ctl = paper.controller(2)
    assert ex.controls["continuous"].value and ex.controls["T"].disabled
    assert ex.controls["pole_set"].value == 2
    assert_readout(ex, ctl, 1e3, 0.05, None)
    assert span(ex, "fp-g-max") == "79.6798"  # printed 79 (truncated)
    assert span(ex, "fp-g") == "50"


def test_force_loop_explorer_with_custom_poles():
    poles = (-3.0, -6.0, -12.0, -24.0, -48.0)
    ex = quiet(ForceLoopExplorer(pole_set=poles))
    assert ex.controls["pole_set"].value == "custom"
    assert ex.poles() == poles
    assert_readout(ex, forcepos.design_position_controller(PLANT, poles), 1e5, 0.02, 0.01)


def test_force_loop_explorer_starting_on_a_failing_design():
    ex = quiet(ForceLoopExplorer(pole_set=ILL_CONDITIONED))
    assert span(ex, "fp-verdict").startswith("no design:")
    assert ex.artists["locus"].branches[0].get_alpha() == plots.STALE_ALPHA
    ex.controls["pole_set"].value = 1
    assert_readout(ex, paper.controller(1), 1e5, 0.02, 0.01)


# ----------------------------------------------------------------------------- position design
def test_gp_step_response_is_exact(pole_set):
    ctl = paper.controller(pole_set)
    t, y = forcepos.gp_step_response(ctl)
    # Default span: 10 / slowest |pole| (5 1/s for set #1, 2 1/s for set #2).
    assert t[-1] == pytest.approx(10.0 / {1: 5.0, 2: 2.0}[pole_set])
    assert len(t) == 501 and y[0] == 0.0
    ref = control.step_response(forcepos.Gp(ctl), T=t).outputs
    np.testing.assert_allclose(y, ref, rtol=0, atol=1e-10)
    assert y[-1] == pytest.approx(1.0, abs=3e-4)  # Gp(0) = 1


def test_plant_natural_frequencies_solve_the_eigenproblem():
    M = np.diag([PLANT.m_r, PLANT.m_e])
    k_E = np.array([0.0, 1e3, 1e4, 1e5, 1e6])
    omega = PLANT.natural_frequencies(k_E)
    assert omega.shape == (2, 5)
    for i, k in enumerate(k_E):
        K = np.array([[PLANT.k_s, -PLANT.k_s], [-PLANT.k_s, PLANT.k_s + k]])
        ref = np.sqrt(np.maximum(eigh(K, M, eigvals_only=True), 0.0))
        np.testing.assert_allclose(omega[:, i], ref, rtol=1e-9, atol=1e-6)
    # Free motion: the rigid-body mode and sqrt(k_s (1/m_r + 1/m_e)) = sqrt(1650) rad/s.
    assert omega[:, 0] == pytest.approx([0.0, math.sqrt(1650.0)], rel=1e-14)
    # k_E = 1e5: the fast mode near the +-j226.5 of the tables, the slow one near 12 rad/s.
    assert omega[:, 3] == pytest.approx([12.0673, 226.9458], abs=1e-4)
    assert PLANT.natural_frequencies(1e5).shape == (2,)


def test_position_design_explorer_follows_every_control(design):
    ex = design
    a = ex.artists
    ctl = paper.controller(1)
    t, y = forcepos.gp_step_response(ctl)
    np.testing.assert_array_equal(a["step"].line.get_xdata(), t)
    np.testing.assert_array_equal(a["step"].line.get_ydata(), y)
    assert span(ex, "fp-gains") == (
        "k1 = -356.138 N/m, k2 = 765 N s/m, k3 = 1827.1 N/m, k4 = -1002.54 N s/m, k5 = 3024 N/(m s)"
    )
    assert_points(a["poles"].sets["Gp: designed poles"], ctl.poles)
    assert_points(a["poles"].sets["Go: poles in contact"], forcepos.open_loop_poles(ctl, 1e5))
    assert list(a["modes"].current.get_xdata()) == [1e5, 1e5]
    # Pole set #2: its gains (section 5: 12276, 1065, -10881, -1211.3, 1600).
    ex.controls["pole_set"].value = 2
    ctl2 = paper.controller(2)
    gains = [float(g.split()[2]) for g in span(ex, "fp-gains").split(", ")]
    np.testing.assert_allclose(gains, ctl2.gains, rtol=1e-5)
    np.testing.assert_array_equal(a["step"].line.get_ydata(), forcepos.gp_step_response(ctl2)[1])
    assert a["step"].ax.get_xlim() == pytest.approx((0.0, 5.0))
    assert_readout(ex, ctl2, 1e5, 0.02, 0.01)
    # A pole slider.
    ex.controls["p3"].value = 15.0
    ctl3 = forcepos.design_position_controller(PLANT, [-2, -4, -15, -25, -30])
    np.testing.assert_allclose(a["step"].line.get_ydata(), forcepos.gp_step_response(ctl3)[1])
    assert_points(a["poles"].sets["Gp: designed poles"], ctl3.poles)
    assert_readout(ex, ctl3, 1e5, 0.02, 0.01)
    # k_E: Go's poles and the mode marker move; the step of Gp does not depend on k_E.
    ex.controls["k_E"].value = 1e3
    assert_points(a["poles"].sets["Go: poles in contact"], forcepos.open_loop_poles(ctl3, 1e3))
    assert list(a["modes"].current.get_xdata()) == [1e3, 1e3]
    np.testing.assert_allclose(a["modes"].points.get_ydata(), PLANT.mode_magnitudes(1e3))
    # The verdict is the force loop's, introduced in notebook 3: shown, not coloured.
    assert ex.figure._suptitle.get_color() == "black"
    assert 'style="color:black"' in ex.readout.value
    assert "preview of the force loop (notebook 3)" in ex.figure._suptitle.get_text()
    assert_readout(ex, ctl3, 1e3, 0.02, 0.01)
    # k_f, T and the continuous controller.
    ex.controls["k_f"].value = 0.01
    assert_readout(ex, ctl3, 1e3, 0.01, 0.01)
    assert span(ex, "fp-g") == "10"
    ex.controls["T"].value = 0.002
    assert_readout(ex, ctl3, 1e3, 0.01, 0.002)
    ex.controls["continuous"].value = True
    assert_readout(ex, ctl3, 1e3, 0.01, None)
    assert span(ex, "fp-placement") == f"{ctl3.placement_error:.2g}"


def test_position_design_redraws_the_step_only_for_new_poles(design, monkeypatch):
    ex = design
    steps, maps = [], []
    real_step, real_map = plots.update_step_response, plots.update_pole_map
    monkeypatch.setattr(
        plots, "update_step_response", lambda *a, **k: (steps.append(1), real_step(*a, **k))[1]
    )
    monkeypatch.setattr(
        plots, "update_pole_map", lambda *a, **k: (maps.append(1), real_map(*a, **k))[1]
    )
    ex.controls["k_E"].value = 1e4  # Go's poles move, the step of Gp does not
    assert (len(steps), len(maps)) == (0, 1)
    assert_points(
        ex.artists["poles"].sets["Go: poles in contact"],
        forcepos.open_loop_poles(paper.controller(1), 1e4),
    )
    ex.controls["k_f"].value = 0.01  # neither
    ex.controls["T"].value = 0.02
    assert (len(steps), len(maps)) == (0, 1)
    ex.controls["p1"].value = 6.0  # both
    assert (len(steps), len(maps)) == (1, 2)
    ctl = forcepos.design_position_controller(PLANT, [-6, -9, -14, -18, -20])
    np.testing.assert_array_equal(
        ex.artists["step"].line.get_ydata(), forcepos.gp_step_response(ctl)[1]
    )


def test_position_design_failure_keeps_the_modes_current(design):
    ex = design
    set_poles(ex, ILL_CONDITIONED)
    ex.controls["k_E"].value = 1e4
    assert span(ex, "fp-verdict").startswith("no design:")
    # The plant's modes do not depend on the design: still drawn, not faded.
    assert list(ex.artists["modes"].current.get_xdata()) == [1e4, 1e4]
    assert ex.artists["modes"].lines[0].get_alpha() is None
    assert ex.artists["step"].line.get_alpha() == plots.STALE_ALPHA


# ----------------------------------------------------------------------------- simulation
def expected_run(
    ctl, *, k_E, k_f, T, f_d, delta, x_E, t_end=5.0, x0=None, pps=None, integrator="forward"
):
    run = forcepos.simulate(
        ctl,
        k_E=k_E,
        k_f=k_f,
        x_E=x_E,
        x_d=x_E + delta,
        f_d=f_d,
        T=T,
        integrator=integrator,
        t_end=t_end,
        x0=x0,
        output_step=1e-3 if T is None else None,
    )
    n = len(run.t) - 1
    return run, run.dense(pps or max(1, min(20, 5000 // n)))


def assert_run_drawn(ex, run, dense):
    a = ex.artists
    np.testing.assert_array_equal(a.u.get_xdata(), run.t)
    np.testing.assert_array_equal(a.u.get_ydata(), run.u)
    np.testing.assert_array_equal(a.f_e.get_xdata(), dense[0])
    np.testing.assert_array_equal(a.f_e.get_ydata(), dense[2])
    np.testing.assert_array_equal(a.x_e.get_ydata(), dense[1] * 1e3)
    assert a.x_ss.get_ydata() == pytest.approx([run.expected.y * 1e3] * 2, rel=1e-15)
    assert a.f_ss.get_ydata() == pytest.approx([run.expected.f_e] * 2, rel=1e-15)
    # The near-barrier panel: x_e - x_E in micrometres, from the same dense output.
    near = ex.near_barrier
    np.testing.assert_array_equal(near.gap.get_xdata(), dense[0])
    np.testing.assert_allclose(near.gap.get_ydata(), (dense[1] - run.x_E) * 1e6, rtol=0, atol=1e-9)
    assert near.ax.get_ylabel() == "x_e - x_E (µm)"
    assert span(ex, "fp-run") == run.message


def test_simulation_explorer_draws_fig8(sim):
    ex = sim
    ctl = paper.controller(1)
    run, dense = expected_run(ctl, k_E=1e5, k_f=0.02, T=0.01, f_d=0.0, delta=0.002, x_E=0.2)
    assert len(dense[0]) >= 5001  # 10 points per 10 ms sample, plus the contact instants
    assert_run_drawn(ex, run, dense)
    assert span(ex, "fp-run") == "completed: 5 s, 52 contact events"
    # Fig. 8's loop is unstable in contact (spectral radius 1.0045 at T = 10 ms): eqs. (19)-(24)
    # give a rest it never reaches, so the readout gives none, and the figure draws none
    verdict = forcepos.stability(ctl, 1e5, 0.02, T=0.01)
    assert not verdict.stable
    assert span(ex, "fp-steady-state") == f"none: the loop in contact is {verdict.message}"
    assert not ex.artists.x_ss.get_visible() and not ex.artists.f_ss.get_visible()
    assert ex.controls["scenario"].value == 8
    assert ex.artists.u.get_drawstyle() == "steps-post"


def test_simulation_explorer_gives_the_steady_state_of_a_stable_loop():
    """k_f = 0.002 m/N (below set #1's sampled bound 0.0139 m/N): eqs. (19)-(24) with f_d = 0
    give f_e = delta / (k_f + 1/k_E) = 0.002 / 0.00201 = 0.995025 N, x_e = x_E + f_e / k_E."""
    ex = widgets.SimulationExplorer(scenario=paper.FIG8)
    ex.auto_draw = False
    ex.controls["k_f"].value = 0.002
    f_e = 0.002 / (0.002 + 1e-5)
    text = span(ex, "fp-steady-state")
    assert f"x_e = {(0.2 + f_e / 1e5) * 1e3:.6g} mm (on the barrier), f_e = {f_e:.6g} N" in text
    assert ex.artists.x_ss.get_visible()
    ex.close()


def test_simulation_explorer_follows_every_control(sim):
    ex = sim
    ctl = paper.controller(1)
    # k_f = 0.002 is Fig. 10: the scenario selector follows.
    ex.controls["k_f"].value = 0.002
    assert ex.controls["scenario"].value == 10
    run, dense = expected_run(ctl, k_E=1e5, k_f=0.002, T=0.01, f_d=0.0, delta=0.002, x_E=0.2)
    assert_run_drawn(ex, run, dense)
    assert_readout(ex, ctl, 1e5, 0.002, 0.01)
    # k_E = 1e4 with k_f = 0.02 is Fig. 11.
    ex.controls["k_f"].value = 0.02
    ex.controls["k_E"].value = 1e4
    assert ex.controls["scenario"].value == 11
    assert_run_drawn(
        ex, *expected_run(ctl, k_E=1e4, k_f=0.02, T=0.01, f_d=0.0, delta=0.002, x_E=0.2)
    )
    # f_d and delta.
    ex.controls["f_d"].value = 50.0
    ex.controls["delta"].value = 1.0  # mm
    assert ex.controls["scenario"].value == "custom"
    run, dense = expected_run(ctl, k_E=1e4, k_f=0.02, T=0.01, f_d=50.0, delta=0.001, x_E=0.2)
    assert_run_drawn(ex, run, dense)
    # eq. (19): y = (x_d + k_f f_d + k_E k_f x_E) / (1 + k_E k_f).
    y = (0.201 + 0.02 * 50.0 + 200.0 * 0.2) / 201.0
    assert run.expected.y == pytest.approx(y, rel=1e-14)
    # T = 13.7 ms: the duration becomes a whole number of periods, 365 T = 5.0005 s.
    ex.controls["T"].value = 0.0137
    assert ex.t_end() == pytest.approx(365 * 0.0137)
    run, dense = expected_run(
        ctl, k_E=1e4, k_f=0.02, T=0.0137, f_d=50.0, delta=0.001, x_E=0.2, t_end=365 * 0.0137
    )
    assert len(run.t) == 366
    assert_run_drawn(ex, run, dense)
    assert_readout(ex, ctl, 1e4, 0.02, 0.0137)
    # The continuous controller: u is not held, 1 ms output steps.
    ex.controls["continuous"].value = True
    run, dense = expected_run(ctl, k_E=1e4, k_f=0.02, T=None, f_d=50.0, delta=0.001, x_E=0.2)
    assert len(run.t) == 5001
    assert_run_drawn(ex, run, dense)
    assert ex.artists.u.get_drawstyle() == "default"
    assert_readout(ex, ctl, 1e4, 0.02, None)
    # A pole slider and a pole set.
    ex.controls["continuous"].value = False
    ex.controls["T"].value = 0.01
    ex.controls["pole_set"].value = 2
    ctl2 = paper.controller(2)
    run, dense = expected_run(ctl2, k_E=1e4, k_f=0.02, T=0.01, f_d=50.0, delta=0.001, x_E=0.2)
    assert_run_drawn(ex, run, dense)
    ex.controls["p2"].value = 5.0
    ctl3 = forcepos.design_position_controller(PLANT, [-2, -5, -20, -25, -30])
    run, dense = expected_run(ctl3, k_E=1e4, k_f=0.02, T=0.01, f_d=50.0, delta=0.001, x_E=0.2)
    assert_run_drawn(ex, run, dense)
    assert_readout(ex, ctl3, 1e4, 0.02, 0.01)


def test_simulation_explorer_loads_a_pure_force_scenario(sim):
    ex = sim
    ex.controls["scenario"].value = 14
    sc = paper.FIG14
    assert ex.base is sc
    values = {n: ex.controls[n].value for n in ("pole_set", "k_E", "k_f", "f_d", "delta")}
    assert values == {"pole_set": 2, "k_E": 1e5, "k_f": 0.02, "f_d": 100.0, "delta": 0.0}
    run, dense = expected_run(
        sc.controller(), k_E=1e5, k_f=0.02, T=0.01, f_d=100.0, delta=0.0, x_E=0.0
    )
    assert_run_drawn(ex, run, dense)
    # Fig. 14 is stable as sampled: the force settles at eq. (20)'s 99.95 N.
    assert span(ex, "fp-verdict").startswith("stable:")
    assert run.f_e[-1] == pytest.approx(200000.0 / 2001.0, abs=1e-3)
    assert ex.artists.x_E.get_ydata() == pytest.approx([0.0, 0.0])


def test_simulation_explorer_run_length_integrator_and_units(sim):
    ex = sim
    ctl = paper.controller(1)
    assert ex.controls["delta"].description == "δ (mm)" and ex.controls["delta"].value == 2.0
    assert ex.controls["t_end"].description == "run (s)" and ex.controls["t_end"].value == 5.0
    # A 60 s run: Fig. 8's loop keeps bouncing to the end (the last break near 59.8 s).
    ex.controls["t_end"].value = 60.0
    assert ex.controls["scenario"].value == "custom" and ex.t_end() == pytest.approx(60.0)
    run, dense = expected_run(
        ctl, k_E=1e5, k_f=0.02, T=0.01, f_d=0.0, delta=0.002, x_E=0.2, t_end=60.0
    )
    assert_run_drawn(ex, run, dense)
    assert ex.artists.u.axes.get_xlim() == pytest.approx((0.0, 60.0))
    breaks = run.contact_times[np.array(run.contact_kinds) == "break"]
    assert 59.0 < breaks[-1] <= 60.0  # still bouncing at the end (unstable as sampled)
    assert "run of 60 s" in ex.figure._suptitle.get_text()
    # The analog integrator in the 10 ms loop: its run, bound and verdict.
    ex.controls["t_end"].value = 5.0
    assert ex.controls["scenario"].value == 8
    ex.controls["integrator"].value = "analog"
    run, dense = expected_run(
        ctl, k_E=1e5, k_f=0.02, T=0.01, f_d=0.0, delta=0.002, x_E=0.2, integrator="analog"
    )
    assert_run_drawn(ex, run, dense)
    assert_readout(ex, ctl, 1e5, 0.02, 0.01, "analog")
    assert "analog integral" in ex.figure._suptitle.get_text()
    # Continuous: the integrator choice does not apply.
    ex.controls["continuous"].value = True
    assert ex.controls["integrator"].disabled and ex.state.integrator == "forward"
    # Loading a scenario brings its run length back.
    ex.controls["t_end"].value = 12.5
    ex.controls["scenario"].value = 13
    assert ex.controls["t_end"].value == 5.0 and ex.controls["delta"].value == 0.0


def test_the_near_barrier_panel_of_fig13_is_not_the_mm_panel(sim):
    # Fig. 13 flies 35 cm off the barrier: the µm panel holds the contact, not the flight.
    ex = sim
    ex.controls["scenario"].value = 13
    low, high = ex.near_barrier.ax.get_ylim()
    x_low = ex.artists.x_e.axes.get_ylim()[0]  # mm
    assert x_low < -300.0  # the flight, whole, in mm
    assert -60e3 < low < -2e3 and high == -low  # µm: the first contact's 2 mm, clipped flights


def test_the_figure_names_the_scenario_the_controls_match(sim):
    ex = sim
    ex.controls["k_f"].value = 0.002  # Fig. 10's setting
    assert ex.controls["scenario"].value == 10
    assert ex.figure._suptitle.get_text().startswith("Fig. 10: ")
    ex.controls["f_d"].value = 5.0
    assert ex.controls["scenario"].value == "custom"
    assert ex.figure._suptitle.get_text().startswith("custom: ")


def test_loading_a_scenario_enables_T_again(sim):
    ex = sim
    ex.controls["continuous"].value = True
    assert ex.controls["T"].disabled and ex.T() is None
    ex.controls["scenario"].value = 12  # sampled at 10 ms
    assert not ex.controls["continuous"].value and not ex.controls["T"].disabled
    assert ex.T() == 0.01
    assert_readout(ex, paper.FIG12.controller(), paper.FIG12.k_E, paper.FIG12.k_f, 0.01)


def test_a_cached_run_keeps_its_verdict(sim, monkeypatch):
    from forcepos.simulation import result

    ex = sim
    calls = []
    real_loop, real = result.loop_verdict, forcepos.stability

    def counting_loop(loop):
        calls.append((loop.k_E, loop.k_f))
        return real_loop(loop)

    def counting(*args, **kwargs):
        calls.append(args[1:3])
        return real(*args, **kwargs)

    monkeypatch.setattr(result, "loop_verdict", counting_loop)
    monkeypatch.setattr(widgets.base, "stability", counting)
    ex.controls["k_f"].value = 0.002  # a new run: one verdict, the run's
    assert calls == [(1e5, 0.002)]
    expected = real(paper.controller(1), 1e5, 0.002, T=0.01)
    assert ex.state.verdict.message == expected.message
    np.testing.assert_array_equal(ex.state.verdict.poles, expected.poles)
    ex.controls["k_f"].value = 0.02  # Fig. 8 again: the cached run and its verdict
    assert calls == [(1e5, 0.002)]
    assert_readout(ex, paper.controller(1), 1e5, 0.02, 0.01)


def test_simulation_explorer_from_a_figure_number():
    ex = quiet(SimulationExplorer(15))
    assert ex.controls["scenario"].value == 15 and ex.controls["k_f"].value == 0.002
    assert_readout(ex, paper.controller(1), 1e5, 0.002, 0.01)


def test_simulation_explorer_unstable_run_is_a_result(sim):
    ex = sim
    set_poles(ex, UNSTABLE_IN_CONTACT)
    ctl = forcepos.design_position_controller(PLANT, UNSTABLE_IN_CONTACT)
    run, dense = expected_run(ctl, k_E=1e5, k_f=0.02, T=0.01, f_d=0.0, delta=0.002, x_E=0.2)
    assert_run_drawn(ex, run, dense)
    assert_readout(ex, ctl, 1e5, 0.02, 0.01)
    assert ex.last_error is None


# ----------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"pole_set": 3}, "pole_set must be 1, 2 or a sequence of 5 negative real poles"),
        ({"pole_set": (-1, -2, -3)}, "pole_set must be 1, 2 or a sequence of 5 real poles"),
        ({"pole_set": (-1, -2, -3, -4, 5)}, "pole_set must be 1, 2 or a sequence of 5 real poles"),
        ({"pole_set": "fast"}, "pole_set must be 1, 2 or a sequence"),
        ({"k_E": 10.0}, r"k_E must lie in \[100, 1e\+06\] N/m; got 10.0"),
        ({"k_E": float("nan")}, "k_E must be a finite real number"),
        ({"k_f": 2.0}, r"k_f must lie in \[1e-05, 1\] m/N; got 2.0"),
        ({"T": 0.5}, r"T must lie in \[0.001, 0.05\] s; got 0.5"),
        ({"plant": "PLANT"}, r"plant must be a forcepos.Plant \(.*\); got str"),
    ],
)
@pytest.mark.parametrize("cls", [ForceLoopExplorer, PositionDesignExplorer])
def test_bad_arguments_are_rejected(cls, kwargs, message):
    with pytest.raises(ValueError, match=message):
        cls(**kwargs)


@pytest.mark.parametrize(
    "pole_set",
    [
        "fast",
        (-1, -2, -3),
        (-1, -2, -3, -4, 5),
        (-1, -2, -3, -4, float("nan")),
        (-1, -2, -3, -4, -1e5),
        (-1, -2, -3, -4, True),
        [[-1, -2, -3, -4, -5]],
        None,
    ],
)
def test_a_bad_pole_sequence_gets_the_sliders_range(pole_set):
    message = (
        "pole_set must be 1, 2 or a sequence of 5 real poles p_i with 0.01 <= -p_i <= 10000 "
        f"1/s (the sliders' range); got {pole_set!r}"
    )
    with pytest.raises(ValueError) as err:
        ForceLoopExplorer(pole_set=pole_set)
    assert str(err.value) == message


def test_force_loop_rejects_a_bad_rel_step():
    with pytest.raises(ValueError, match="rel_step must be > 0"):
        ForceLoopExplorer(rel_step=0.0)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (
            {"scenario": 99},
            r"scenario must be a forcepos.study.paper.Scenario or a figure number in \[8",
        ),
        ({"scenario": "Fig. 8"}, "scenario must be a forcepos.study.paper.Scenario"),
        ({"max_points": 10}, "max_points must be an integer >= 100; got 10"),
        ({"max_points": 1e4}, "max_points must be an integer >= 100; got 10000.0"),
    ],
)
def test_simulation_explorer_rejects_bad_arguments(kwargs, message):
    with pytest.raises(ValueError, match=message):
        SimulationExplorer(**kwargs)


@pytest.mark.parametrize(
    "change, message",
    [
        ({"k_E": 10.0}, r"k_E must lie in \[100, 1e\+06\] N/m; got 10.0"),
        ({"k_f": 2.0}, r"k_f must lie in \[1e-05, 1\] m/N; got 2.0"),
        ({"T": 0.5}, r"T must lie in \[0.001, 0.05\] s; got 0.5"),
        ({"f_d": 600.0}, r"f_d must lie in \[0, 500\] N; got 600.0"),
        ({"x_d": 0.3}, r"delta must lie in \[-5, 10\] mm; got 100.0"),
    ],
)
def test_simulation_explorer_rejects_a_scenario_beyond_the_sliders(change, message):
    import dataclasses

    with pytest.raises(ValueError, match=message):
        SimulationExplorer(dataclasses.replace(paper.FIG8, **change))


def test_the_states_share_the_settings_and_the_bounds(force, design, sim):
    for ex in (force, design, sim):
        st = ex.state
        assert (st.poles, st.k_E, st.k_f, st.T) == (ex.poles(), 1e5, 0.02, 0.01)
        assert st.g == 2000.0 and st.error is None
        assert st.bound.g_max == forcepos.max_force_gain(st.ctl, 1e5)
        assert st.bound_sampled.g_max == forcepos.max_force_gain(st.ctl, 1e5, T=0.01)
        assert st.verdict.message == forcepos.stability(st.ctl, 1e5, 0.02, T=0.01).message


@pytest.mark.parametrize(
    "args, message",
    [
        (("ctl",), r"controller must be a forcepos.PositionController \(.*\); got str"),
        ((None, None, 1), "n must be an integer >= 2; got 1"),
        ((None, -1.0), "t_end must be > 0 s; got -1.0"),
    ],
)
def test_gp_step_response_rejects_bad_arguments(args, message):
    args = tuple(paper.controller(1) if a is None and i == 0 else a for i, a in enumerate(args))
    with pytest.raises(ValueError, match=message):
        forcepos.gp_step_response(*args)


def test_plant_natural_frequencies_reject_bad_arguments():
    with pytest.raises(ValueError, match="k_E must be finite and >= 0 N/m"):
        PLANT.natural_frequencies([1e3, -1.0])


# ----------------------------------------------------------------------------- under ipympl
@pytest.mark.slow
@pytest.mark.parametrize("backend", ["widget", "module://ipympl.backend_nbagg"])
def test_explorers_under_ipympl_without_a_frontend(backend):
    # As in a notebook with %matplotlib widget executed by nbconvert: the canvas is a widget.
    code = f"""
import matplotlib
matplotlib.use({backend!r})
import ipywidgets, matplotlib.pyplot as plt
from forcepos import widgets
for cls in (widgets.ForceLoopExplorer, widgets.PositionDesignExplorer, widgets.SimulationExplorer,
            widgets.BeyondExplorer):
    ex = cls()
    canvas = ex.figure.canvas
    assert isinstance(canvas, ipywidgets.DOMWidget), type(canvas)
    assert ex.widget.children[-1] is canvas and not canvas.header_visible
    # No frontend: the image saved with the widget state is the figure, kept current.
    first = canvas._data_url
    assert first.startswith("data:image/png;base64,iVBORw0KGgo")
    ex.controls["k_f"].value = 0.01
    assert canvas._data_url.startswith("data:image/png;base64,") and canvas._data_url != first
    assert '<span class="fp-g">1000</span>' in ex.readout.value
    assert "image/png" in str(canvas._repr_mimebundle_())
    ex.close()
print("ok", len(plt.get_fignums()))
"""
    env = {**os.environ, "MPLBACKEND": backend}
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["ok", "0"]


# ----------------------------------------------------------------------------- robustness
def test_a_core_error_on_the_way_is_a_verdict(force, monkeypatch):
    ex = force

    def singular(*args, **kwargs):
        raise np.linalg.LinAlgError("Singular matrix")

    monkeypatch.setattr(widgets.base, "stability", singular)
    ex.controls["k_f"].value = 0.01
    assert ex.last_error is None  # an expected kind of failure, shown, not an internal error
    assert span(ex, "fp-verdict") == "cannot compute this setting: Singular matrix"
    assert span(ex, "fp-g") == "1000"
    assert ex.artists["locus"].branches[0].get_alpha() == plots.STALE_ALPHA
    monkeypatch.undo()
    ex.controls["k_f"].value = 0.011
    assert_readout(ex, paper.controller(1), 1e5, 0.011, 0.01)
    assert ex.artists["locus"].branches[0].get_alpha() is None


def test_the_explorer_displays_as_its_widget(force):
    bundle = force._repr_mimebundle_()
    assert bundle["application/vnd.jupyter.widget-view+json"]["model_id"] == force.widget.model_id
    # What a saved notebook (no widget state) shows in place of the sliders.
    assert bundle["text/plain"] == (
        "ForceLoopExplorer: live sliders; run this cell in JupyterLab to use them"
    )


def random_moves(ex, rng, count):
    """Move randomly chosen controls to random values within their ranges."""
    # The analog integrator's sampled bound is a scan (tenths of a second): tested on its own.
    names = [n for n in ex.controls if n not in ("scenario", "pole_set", "integrator")]
    ranges = {
        "k_E": widgets.K_E_RANGE,
        "k_f": widgets.K_F_RANGE,
        "T": widgets.T_RANGE,
        "f_d": widgets.F_D_RANGE,
        "delta": tuple(1e3 * d for d in widgets.DELTA_RANGE),  # the slider shows mm
        "t_end": widgets.controls.T_END_RANGE,
    }
    for _ in range(count):
        name = str(rng.choice(names))
        if name in ("continuous", "pair"):
            value = bool(rng.random() < 0.5)
        elif name == "zeta":
            value = float(rng.uniform(*widgets.controls.PAIR_DAMPING_RANGE))
        elif name in ("f_d", "delta", "t_end"):
            value = float(rng.uniform(*ranges[name]))
        else:
            lo, hi = ranges.get(name, (0.3, 60.0))  # poles: around the report's sets (1/s)
            value = float(10 ** rng.uniform(math.log10(lo), math.log10(hi)))
        ex.controls[name].value = value
        yield name, value


@pytest.mark.parametrize("cls", [ForceLoopExplorer, PositionDesignExplorer])
def test_random_settings_match_the_core(cls):
    ex = quiet(cls())
    rng = np.random.default_rng(20261214)
    for _ in random_moves(ex, rng, 25):
        assert ex.last_error is None
        k_E, k_f = ex.controls["k_E"].value, ex.controls["k_f"].value
        try:
            ctl = forcepos.design_position_controller(PLANT, ex.poles())
        except ValueError as err:
            assert span(ex, "fp-verdict") == f"no design: {err}"
            continue
        assert_readout(ex, ctl, k_E, k_f, ex.T())


def test_random_settings_match_the_core_in_simulation():
    ex = quiet(SimulationExplorer(paper.FIG9))
    rng = np.random.default_rng(7)
    for _ in random_moves(ex, rng, 8):
        assert ex.last_error is None
        c = ex.controls
        ctl = forcepos.design_position_controller(PLANT, ex.poles())
        run, dense = expected_run(
            ctl,
            k_E=c["k_E"].value,
            k_f=c["k_f"].value,
            T=ex.T(),
            f_d=c["f_d"].value,
            delta=ex.delta(),
            x_E=0.2,
            t_end=ex.t_end(),
        )
        assert_run_drawn(ex, run, dense)
        assert_readout(ex, ctl, c["k_E"].value, c["k_f"].value, ex.T())


def verdict_clear_of_axes(fig):
    """Whether the verdict (suptitle) lies above every axes, titles and labels included."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    top = fig._suptitle.get_window_extent(renderer)
    return all(ax.get_tightbbox(renderer).y1 <= top.y0 + 1.0 for ax in fig.axes)


@pytest.mark.parametrize("cls", EXPLORERS)
def test_frozen_layout_and_relayout_on_resize(cls):
    from matplotlib.backend_bases import ResizeEvent
    from matplotlib.layout_engine import ConstrainedLayoutEngine

    ex = quiet(cls())
    fig = ex.figure
    assert not isinstance(fig.get_layout_engine(), ConstrainedLayoutEngine)  # laid out once
    assert verdict_clear_of_axes(fig)
    before = [ax.get_position().bounds for ax in fig.axes]
    ex.controls["k_f"].value = 0.001  # updates do not move the axes
    assert [ax.get_position().bounds for ax in fig.axes] == before
    fig.set_size_inches(8.0, 6.0)
    ResizeEvent("resize_event", fig.canvas)._process()
    assert [ax.get_position().bounds for ax in fig.axes] != before
    assert verdict_clear_of_axes(fig)


@pytest.mark.parametrize("cls", EXPLORERS)
def test_the_reports_values_are_slider_grid_points(cls):
    # A browser's slider snaps its handle to min + k step (in the exponent) and sends that value
    # back: every value of the report must be a grid point, or it would silently change.
    ex = cls()
    values = {f"p{i + 1}": [-paper.POLE_SETS[s][i] for s in paper.POLE_SETS] for i in range(5)}
    values |= {"k_E": paper.K_E_VALUES, "k_f": paper.K_F_VALUES, "T": [paper.T]}
    for name, wanted in values.items():
        c = ex.controls[name]
        assert 0.004 <= c.step <= 0.011
        for v in wanted:
            k = (math.log10(v) - c.min) / c.step
            assert abs(k - round(k)) < 1e-9, (name, v, k)
    lo, hi = widgets.POLE_RANGE
    assert ex.controls["p1"].min <= math.log10(lo) and ex.controls["p1"].max >= math.log10(hi)
    assert 10 ** ex.controls["k_f"].min <= widgets.K_F_RANGE[0]
    assert 10 ** ex.controls["k_E"].max >= widgets.K_E_RANGE[1]


# ----------------------------------------------------------------------------- beyond the report
def beyond_expected(ex):
    """What the BeyondExplorer must show, recomputed from the core for its control values."""
    c = ex.controls
    values = ex.values()
    options = widgets.beyond_options(values)
    ctl = forcepos.design_position_controller(PLANT, ex.poles())
    k_E, k_f, T = c["k_E"].value, c["k_f"].value, ex.T()
    sc = ex.base
    loop = forcepos.Loop(
        ctl,
        k_E=k_E,
        k_f=k_f,
        x_E=sc.x_E,
        x_d=sc.x_E + c["delta"].value * 1e-3,  # the slider shows mm
        f_d=c["f_d"].value,
        T=T,
        **options,
    )
    step = T or 1e-3
    run = loop.simulate(t_end=max(1, round(ex.duration / step)) * step, x0=sc.x0)
    structure = {k: v for k, v in options.items() if k not in ("k_i", "f_res")}
    return ctl, options, structure, loop, run


def assert_beyond_readout(ex):
    ctl, options, structure, loop, run = beyond_expected(ex)
    c = ex.controls
    k_E, k_f, T = c["k_E"].value, c["k_f"].value, ex.T()
    assert span(ex, "fp-g") == f"{k_f * k_E:.6g}"
    assert span(ex, "fp-g-max") == f"{forcepos.max_force_gain(ctl, k_E, **options):.6g}"
    sampled = "n/a" if T is None else f"{forcepos.max_force_gain(ctl, k_E, T=T, **options):.6g}"
    assert span(ex, "fp-g-max-sampled") == sampled
    assert span(ex, "fp-verdict") == forcepos.stability(ctl, k_E, k_f, T=T, **options).message
    k_i_max = forcepos.integral_gain_bound(ctl, k_E, k_f, T=T, **structure)
    assert span(ex, "fp-k-i-max") == k_i_max.describe()
    assert span(ex, "fp-run") == run.message
    # the region drawn is the core's (of the controller shown), the marker at (k_f, k_i)
    region = forcepos.integral_region(ctl, k_E, T=T, points=64, **structure)
    edge = ex.artists["region"].edges["continuous" if T is None else "sampled"]
    other = ex.artists["region"].edges["sampled" if T is None else "continuous"]
    assert len(other.get_xdata()) == 0
    x, y = region.outline()
    np.testing.assert_array_equal(edge.get_xdata(), x)
    np.testing.assert_array_equal(edge.get_ydata(), y)
    cur = ex.artists["region"].current
    assert list(cur.get_xdata()) == [k_f] and list(cur.get_ydata()) == [options["k_i"]]
    # the run drawn is the core's
    n = len(run.t) - 1
    dense = run.dense(max(1, min(20, 2000 // n)))
    art = ex.artists["run"]
    np.testing.assert_array_equal(art.x_e.get_ydata(), dense[1] * 1e3)
    np.testing.assert_array_equal(art.f_e.get_ydata(), dense[2])
    return ctl, options, loop, run


@pytest.fixture
def beyond():
    return quiet(widgets.BeyondExplorer())


def test_beyond_explorer_starts_from_fig14_with_integral_action(beyond):
    ex = beyond
    ctl, options, loop, run = assert_beyond_readout(ex)
    assert ex.base is paper.FIG14 and options["k_i"] == 0.05
    assert options["observer"].switching and options["observer"].k_E == 1e5
    assert_points(ex.artists["region"].points, [0.02, 0.002])
    # integral action: the predicted rest has no force error, and the run ends there
    rest = span(ex, "fp-rest")
    assert rest.startswith("x_e = 1 mm on the barrier, f_m = 100 N")
    assert run.f_e[-1] == pytest.approx(100.0, rel=1e-6)
    rest_line = ex.artists["run"].x_rest.get_ydata()
    assert rest_line == pytest.approx([loop.contact_equilibrium().x_e * 1e3] * 2)
    assert "max k_i = 0.161177 m/(N s) at k_f = 0.02 m/N" in span(ex, "fp-k-i-max")
    assert "largest k_i = 0.4307 m/(N s)" in span(ex, "fp-region-sampled")
    assert "switching with the measured contact" in span(ex, "fp-observer")


@pytest.mark.parametrize(
    "name, value",
    [
        ("k_i", 0.12),
        ("k_i", 0.3),  # beyond the sampled edge at k_f = 0.02 (0.161): unstable, shown
        ("integral", False),
        ("f_res", 5.0),
        ("sensor", "wrist"),
        ("observer", "contact model"),
        ("observer", "free-motion model"),
        ("observer", "none"),
        ("obs_a", 120.0),
        ("obs_k_E", 0.5),
        ("tau", 0.005),
        ("k_f", 0.01),
        ("k_E", 1e4),
        ("p1", 3.0),
        ("f_d", 50.0),
        ("delta", 2.0),  # mm
        ("continuous", True),
        ("T", 0.02),
    ],
)
def test_beyond_explorer_follows_every_control(beyond, name, value):
    ex = beyond
    ex.controls[name].value = value
    assert ex.last_error is None
    assert_beyond_readout(ex)
    if name == "k_i" and value == 0.3:
        assert span(ex, "fp-verdict").startswith("unstable")
    if name == "sensor":
        assert span(ex, "fp-free-bound") == (
            forcepos.free_motion_force_bound(
                paper.controller(2),
                T=paper.T,
                k_i=0.05,
                observer=widgets.beyond_options(ex.values())["observer"],
            ).describe()
        )
    ex.figure.canvas.draw()


def test_beyond_explorer_shows_the_undesired_equilibrium():
    # Fig. 9 with k_i = 0.1 and no observer: it bounces off and rests 2.1 mm from the barrier,
    # where the readout's closed form puts it; f_res = 1 N brings it back (tested in
    # test_equilibria against the runs)
    ex = quiet(widgets.BeyondExplorer(paper.FIG9, k_i=0.1, observer="none", t_end=20.0))
    ctl, options, loop, run = assert_beyond_readout(ex)
    w = run.states[-1, run.state_names.index("w")]
    rest = loop.free_equilibrium(w=w)
    assert rest.consistent and rest.x_e < paper.FIG9.x_E - 2e-3
    assert span(ex, "fp-rest").startswith(f"x_e = {rest.x_e * 1e3:.6g} mm off the barrier")
    ex.controls["f_res"].value = 1.0
    assert span(ex, "fp-rest").startswith("none: no equilibrium off the barrier") or (
        "on the barrier" in span(ex, "fp-rest")
    )


def test_beyond_explorer_caches_what_a_control_does_not_change(beyond, monkeypatch):
    calls = []
    real = widgets.beyond.integral_region
    monkeypatch.setattr(
        widgets.beyond, "integral_region", lambda *a, **k: (calls.append(1), real(*a, **k))[1]
    )
    for v in (1.0, 2.0, 3.0):
        beyond.controls["f_res"].value = v
    beyond.controls["k_i"].value = 0.1
    beyond.controls["k_f"].value = 0.01
    assert calls == []  # the region does not depend on k_i, f_res or k_f
    beyond.controls["tau"].value = 0.002
    assert len(calls) == 1  # the sampled loop's, once


def test_beyond_options_are_the_controls_meaning():
    values = {
        "integral": True,
        "k_i": 0.05,
        "f_res": 2.0,
        "sensor": "wrist",
        "observer": "contact model",
        "obs_a": 80.0,
        "obs_k_E": 0.5,
        "tau": 0.003,
        "k_E": 1e4,
    }
    opts = widgets.beyond_options(values)
    assert {k: opts[k] for k in ("k_i", "f_res", "sensor", "actuator_lag")} == {
        "k_i": 0.05,
        "f_res": 2.0,
        "sensor": "wrist",
        "actuator_lag": 0.003,
    }
    obs = opts["observer"]
    np.testing.assert_array_equal(obs.poles, -80.0 * np.array([1.0, 1.2, 1.4, 1.6]))
    assert obs.k_E == 5e3 and not obs.switching
    assert widgets.beyond_options({**values, "integral": False})["k_i"] == 0.0
    assert "observer" not in widgets.beyond_options({**values, "observer": "none"})
    free = widgets.beyond_options({**values, "observer": "free-motion model"})["observer"]
    assert free.k_E == 0.0


def test_beyond_explorer_container_figure_and_layout(beyond):
    ex = beyond
    box = ex.widget
    controls = [c for row in box.children[0].children for c in row.children]
    flat = [w for c in controls for w in (c.children if isinstance(c, ipywidgets.HBox) else [c])]
    assert set(ex.controls.values()) <= set(flat)
    for name, widget in ex.controls.items():
        assert widget.description == control_label(name)
    fig = ex.figure
    counts = [(len(ax.lines), len(ax.texts), len(ax.patches)) for ax in fig.axes]
    for name, v in (("k_i", 0.02), ("observer", "none"), ("sensor", "wrist"), ("k_E", 2e4)):
        ex.controls[name].value = v
    assert ex.figure is fig and set(fig.axes) == set(ex.axes)
    assert [(len(ax.lines), len(ax.texts), len(ax.patches)) for ax in fig.axes] == counts
    assert verdict_clear_of_axes(fig)
    # disabled while unused (observer "none" now)
    assert ex.controls["obs_a"].disabled and ex.controls["obs_k_E"].disabled
    ex.controls["integral"].value = False
    assert ex.controls["k_i"].disabled
    # the k_i slider's grid holds the values the notebook names
    c = ex.controls["k_i"]
    for v in (0.05, 0.1):
        k = (math.log10(v) - c.min) / c.step
        assert abs(k - round(k)) < 1e-9, (v, k)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"scenario": 9}, "scenario must be a forcepos.study.paper.Scenario"),
        ({"k_i": 2.0}, r"k_i must lie in \[0.0001, 1\] m/\(N s\)"),
        ({"sensor": "elbow"}, "sensor must be one of 'tip', 'wrist'"),
        ({"observer": "kalman"}, "observer must be one of 'none', 'switching'"),
        ({"observer_speed": 1.0}, r"observer_speed must lie in \[5, 2000\] 1/s"),
        ({"actuator_lag": 0.5}, r"tau must lie in \[0, 0.02\] s"),
        ({"f_res": -1.0}, r"f_res must lie in \[0, 20\] N"),
        ({"t_end": 0.0}, r"t_end must lie in \[0.1, 60\] s"),
    ],
)
def test_beyond_explorer_rejects_bad_arguments(kwargs, message):
    with pytest.raises(ValueError, match=message):
        widgets.BeyondExplorer(**kwargs)


@pytest.mark.parametrize(
    "make",
    [
        widgets.PositionDesignExplorer,
        widgets.ForceLoopExplorer,
        widgets.SimulationExplorer,
    ],
    ids=lambda m: m.__name__,
)
def test_a_complex_pole_pair_with_a_damping_slider(make):
    # p1, p2 -> -zeta w +- j w sqrt(1 - zeta^2), w = |p1|: the readout is the core's for the
    # design of those poles (computed here from the formula), and a preset turns the pair off
    ex = make()
    c = ex.controls
    c["pair"].value = True
    c["zeta"].value = 0.4
    w = c["p1"].value
    pair = complex(-0.4 * w, w * math.sqrt(1 - 0.16))
    poles = (pair, pair.conjugate(), *(-c[f"p{i}"].value for i in range(3, 6)))
    assert ex.poles() == pytest.approx(poles, rel=1e-15) and ex.last_error is None
    assert c["p2"].disabled and not c["zeta"].disabled and c["pole_set"].value == "custom"
    assert c["zeta"].description == "damping ζ" and c["pair"].description == "complex pair"
    ctl = forcepos.design_position_controller(PLANT, poles)
    assert_readout(ex, ctl, c["k_E"].value, c["k_f"].value, ex.T(), ex.integrator())
    c["zeta"].value = 1.0  # critically damped: a double real pole
    assert ex.poles()[:2] == (-w, -w) and ex.last_error is None
    c["pole_set"].value = 2
    assert not c["pair"].value and ex.poles() == tuple(paper.POLE_SETS[2])
    assert c["p2"].disabled is False and c["zeta"].disabled

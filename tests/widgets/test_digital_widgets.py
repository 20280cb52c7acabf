"""Tests of the digital-controller explorer: every control moved, readout and artists recomputed from the core."""

import matplotlib

matplotlib.use("Agg")

import re  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402

import forcepos  # noqa: E402
from forcepos import search  # noqa: E402
from forcepos.study import paper  # noqa: E402
from forcepos.widgets import DigitalExplorer  # noqa: E402
from forcepos.widgets.digital import (  # noqa: E402
    COMPLEX_SPREADS,
    MAP_BANDWIDTHS,
    MAP_SPREADS,
)

PLANT = paper.PLANT


def span(ex, css):
    found = re.findall(f'<span class="{css}">([^<]*)</span>', ex.readout.value)
    assert len(found) == 1, (css, ex.readout.value)
    return found[0]


@pytest.fixture(scope="module")
def ex():
    e = DigitalExplorer()
    e.auto_draw = False
    yield e
    e.close()


def core_choice(k_E, T, delay, spec, domain="continuous", damping=None):
    """The design the explorer should choose, from tradeoff_map directly."""
    maps = [
        search.tradeoff_map(
            PLANT, k_E, bandwidths=MAP_BANDWIDTHS, spreads=MAP_SPREADS, T=T, delay=delay,
            domain=domain,
        )
    ]  # fmt: skip
    if damping is not None:
        maps.append(
            search.tradeoff_map(
                PLANT, k_E, bandwidths=MAP_BANDWIDTHS, spreads=COMPLEX_SPREADS, damping=damping,
                T=T, delay=delay, domain=domain,
            )
        )  # fmt: skip
    best = [(m, m.best(spec)) for m in maps]
    m, i = max(((m, i) for m, i in best if i is not None), key=lambda mi: mi[0].g_max[mi[1]])
    return m.poles[i], m.g_max[i]


def check_against_core(ex, k_E, k_f, T, delay, spec, domain="continuous", damping=None):
    poles, g = core_choice(k_E, T, delay, spec, domain, damping)
    st = ex.state
    assert st.error is None
    np.testing.assert_array_equal(np.asarray(st.poles), poles)
    assert ex.chosen_bound() == g
    ctl = search.design(PLANT, poles, domain=domain, T=T)
    kw = {} if T is None else {"delay": delay}
    bound = forcepos.force_gain_bound(ctl, k_E, T=T, **kw)
    shown = span(ex, "fp-g-max-sampled" if T is not None else "fp-g-max")
    assert shown == f"{bound.g_max:.6g}"
    verdict = forcepos.stability(ctl, k_E, k_f, T=T, **kw)
    assert span(ex, "fp-verdict") == verdict.message
    perf = search.step_performance(ctl, T=T, **kw)
    assert span(ex, "fp-step") == perf.describe()
    assert perf.settling_time <= spec
    # the step panel shows the chosen design's response
    t, y = search.step_response(ctl, T=T, **kw)
    line = ex.artists["steps"][0]
    np.testing.assert_array_equal(line.get_ydata(), y)
    # the contact run is simulate's
    run = forcepos.simulate(
        ctl, k_E=k_E, k_f=k_f, T=T, **kw, x_E=0.2, x_d=0.202, f_d=0.0, t_end=3.0
    )
    # drawn from the exact trajectory between samples: the samples' forces are among its points,
    # and its peak is the run's exact first-impact peak (analysis.impact.peak_force) to 1e-3
    drawn_t, drawn_f = ex.artists["run"].get_xdata(), ex.artists["run"].get_ydata()
    at = np.searchsorted(drawn_t, run.t)
    np.testing.assert_allclose(drawn_f[at], run.f_e, rtol=1e-9, atol=1e-12)  # dense: Taylor tables
    if len(run.contact_times):
        peak, _ = forcepos.analysis.impact.peak_force(run, 0.0, run.t_end)
        assert drawn_f.max() == pytest.approx(peak, rel=1e-3)


def test_initial_state_is_the_core_choice(ex):
    check_against_core(ex, 1e5, 0.02, paper.T, 0, 1.2)


def test_every_control_recomputes(ex):
    c = ex.controls
    c["k_f"].value = 0.005
    check_against_core(ex, 1e5, 0.005, paper.T, 0, 1.2)
    c["settling"].value = 2.0
    check_against_core(ex, 1e5, 0.005, paper.T, 0, 2.0)
    c["delay"].value = 1
    check_against_core(ex, 1e5, 0.005, paper.T, 1, 2.0)
    c["k_E"].value = 1e4
    check_against_core(ex, 1e4, 0.005, paper.T, 1, 2.0)
    c["complex"].value = True
    c["damping"].value = 0.6
    check_against_core(ex, 1e4, 0.005, paper.T, 1, 2.0, damping=0.6)
    c["complex"].value = False
    c["domain"].value = "discrete"
    check_against_core(ex, 1e4, 0.005, paper.T, 1, 2.0, domain="discrete")
    c["domain"].value = "continuous"
    c["continuous"].value = True
    assert c["delay"].disabled
    check_against_core(ex, 1e4, 0.005, None, 0, 2.0)
    c["continuous"].value = False
    c["delay"].value = 0
    c["k_E"].value = 1e5
    assert ex.last_error is None


def test_the_map_panel_is_the_map(ex):
    st = ex.state
    offsets = ex.artists["map"].points.get_offsets()
    np.testing.assert_array_equal(np.asarray(offsets)[:, 0], st.tmap.settling_time)
    front = st.tmap.pareto()
    np.testing.assert_array_equal(ex.artists["map"].front.get_xdata(), st.tmap.settling_time[front])
    set1 = ex.artists["map"].marks[0]
    perf = search.step_performance(paper.controller(1), T=st.T, delay=st.delay)
    assert set1.get_xdata()[0] == perf.settling_time
    assert set1.get_ydata()[0] == paper.bound(1, st.k_E, st.T).g_max


def test_an_impossible_spec_is_a_verdict_not_an_exception(ex):
    ex.controls["settling"].value = 0.2
    assert ex.state.error is not None and "relax the spec" in ex.state.error
    assert "relax the spec" in span(ex, "fp-verdict")
    assert ex.last_error is None
    ex.controls["settling"].value = 1.2
    assert ex.state.error is None


def test_a_discrete_design_without_a_period_is_a_verdict(ex):
    ex.controls["domain"].value = "discrete"
    ex.controls["continuous"].value = True
    assert "sampling period" in span(ex, "fp-verdict")
    ex.controls["continuous"].value = False
    ex.controls["domain"].value = "continuous"
    assert ex.state.error is None


def test_bad_arguments_are_refused_by_name():
    with pytest.raises(ValueError, match="settling_time"):
        DigitalExplorer(settling_time=100.0)
    with pytest.raises(ValueError, match="delay"):
        DigitalExplorer(delay=7)
    with pytest.raises(ValueError, match="domain"):
        DigitalExplorer(domain="hybrid")

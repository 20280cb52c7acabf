"""Tests of forcepos.designs: the batched exact bounds equal the single-design ones.

The oracle is the single-design path, ``force_gain_bound(design_position_controller(plant, p),
k_E, T=..., delay=...)``, itself tested against the report's tables and against hand-written
loops (tests/analysis/test_analysis.py, tests/analysis/test_delay.py), on random pole sets.
"""

import numpy as np
import pytest

import forcepos
from forcepos import Plant, design_position_controller
from forcepos.designs import UNSTABLE_AT_ZERO, analog_gain_bound, force_gain_bounds
from forcepos.shortcuts import force_gain_bound
from forcepos.study import paper

PLANT = Plant()


def random_poles(n, seed, pairs=False):
    """``n`` pole sets, magnitudes log-uniform in 1..50 1/s; with ``pairs``, one complex pair."""
    rng = np.random.default_rng(seed)
    poles = -np.exp(rng.uniform(0.0, np.log(50.0), (n, 5))).astype(complex)
    if pairs:
        im = rng.uniform(0.2, 2.0, n) * np.abs(poles[:, 0])
        poles[:, 1] = poles[:, 0] - 1j * im
        poles[:, 0] = poles[:, 0] + 1j * im
    return poles


def single(p, k_E, **kw):
    try:
        b = force_gain_bound(design_position_controller(PLANT, p), k_E, **kw)
    except ValueError as err:
        return 0.0, str(err)
    return b.g_max, ("" if b.stable_at_zero else UNSTABLE_AT_ZERO)


@pytest.mark.parametrize("k_E", [1e3, 1e5])
@pytest.mark.parametrize(
    "period", [{}, {"T": paper.T}, {"T": paper.T, "delay": 1}], ids=["analog", "10ms", "delay"]
)
@pytest.mark.parametrize("pairs", [False, True], ids=["real", "pairs"])
def test_batched_bounds_equal_the_single_designs(k_E, period, pairs):
    poles = random_poles(30, seed=int(k_E) + 7 * pairs + len(period), pairs=pairs)
    poles[:2] = [paper.POLE_SETS[1], paper.POLE_SETS[2]]
    g, why = force_gain_bounds(PLANT, poles, k_E, reasons=True, **period)
    expected = [single(p, k_E, **period) for p in poles]
    g_ref = np.array([e[0] for e in expected])
    np.testing.assert_allclose(g, g_ref, rtol=1e-9, atol=0.0)
    assert why.tolist() == [e[1] for e in expected]
    assert np.any(g > 0) and np.any(why == UNSTABLE_AT_ZERO)  # both kinds of row are exercised
    assert not np.any(np.isnan(g))


@pytest.mark.parametrize("k_E", [1e3, 1e5])
def test_batched_bounds_of_discrete_designs_equal_the_single_designs(k_E):
    poles = random_poles(30, seed=3 + int(k_E), pairs=True)
    poles[:2] = [paper.POLE_SETS[1], paper.POLE_SETS[2]]
    kw = {"T": paper.T, "delay": 1}
    g, why = force_gain_bounds(PLANT, poles, k_E, design_period=paper.T, reasons=True, **kw)
    expected = []
    for p in poles:
        try:
            ctl = design_position_controller(PLANT, p, T=paper.T)
            b = force_gain_bound(ctl, k_E, **kw)
            expected.append((b.g_max, "" if b.stable_at_zero else UNSTABLE_AT_ZERO))
        except ValueError as err:
            expected.append((0.0, str(err)))
    np.testing.assert_allclose(g, [e[0] for e in expected], rtol=1e-9, atol=0.0)
    assert why.tolist() == [e[1] for e in expected]
    assert g[0] == 0.0 and g[1] > 0.0  # set 1 designed at 10 ms is unstable in contact
    with pytest.warns(forcepos.ControllerPeriodWarning, match="run at T = 0.02 s"):
        force_gain_bounds(PLANT, poles[:3], k_E, T=0.02, design_period=paper.T)


def test_the_reports_bounds_come_out_of_the_batch():
    # report, section 5: max k_f k_E = 16, 185, 2041 (set 1) and 79, 1981, 27540 (set 2), truncated
    poles = np.array([paper.POLE_SETS[1], paper.POLE_SETS[2]], dtype=float)
    printed = {1e3: (16, 79), 1e4: (185, 1981), 1e5: (2041, 27540)}
    for k_E, values in printed.items():
        g = analog_gain_bound(PLANT, poles, k_E)
        printed = np.array(values, dtype=float)
        assert np.all((printed <= g) & (g < printed * 1.001 + 1.0))  # truncated, SPEC


def test_rows_the_batch_cannot_settle_are_computed_one_by_one():
    poles = np.array(
        [
            [-5, -9, -14, -18, -20],
            [-5, -9, 14, -18, -20],  # right half-plane: the design's message
            [-10, -10, -10, -10, -10],  # repeated: verified by the design itself
            [-5, -9 + 3j, -9 - 2j, -18, -20],  # no conjugate partner
        ],
        dtype=complex,
    )
    for kw in ({}, {"T": paper.T}):
        g, why = force_gain_bounds(PLANT, poles, 1e5, reasons=True, **kw)
        expected = [single(p, 1e5, **kw) for p in poles]
        np.testing.assert_allclose(g, [e[0] for e in expected], rtol=1e-9)
        assert why.tolist() == [e[1] for e in expected]
        assert "open left half-plane" in why[1] and "conjugate" in why[3]
        assert g[1] == 0.0 and g[3] == 0.0
    # the analog integrator: refused designs get their reasons as well
    g, why = force_gain_bounds(
        PLANT, poles[[1, 3]], 1e5, T=paper.T, integrator="analog", reasons=True
    )
    assert g.tolist() == [0.0, 0.0] and "open left half-plane" in why[0] and "conjugate" in why[1]
    # no barrier: no force loop, stable for every k_f
    g = force_gain_bounds(PLANT, poles[:1], 0.0)
    assert g[0] == np.inf == forcepos.max_force_gain(paper.controller(1), 0.0)


def test_bad_batch_arguments_are_refused():
    with pytest.raises(ValueError, match=r"poles must have shape \(N, 5\)"):
        force_gain_bounds(PLANT, [-5, -9, -14, -18, -20], 1e5)
    with pytest.raises(ValueError, match="poles must contain only finite numbers"):
        force_gain_bounds(PLANT, [[-5, -9, np.nan, -18, -20]], 1e5)
    with pytest.raises(ValueError, match="delay = 1 samples applies to a sampled controller only"):
        force_gain_bounds(PLANT, [[-5, -9, -14, -18, -20]], 1e5, delay=1)
    with pytest.raises(ValueError, match="k_E must be >= 0"):
        force_gain_bounds(PLANT, [[-5, -9, -14, -18, -20]], -1.0)
    assert force_gain_bounds(PLANT, np.zeros((0, 5)), 1e5).shape == (0,)


def test_analog_batch_equals_the_single_scan():
    # the single bound by the scan (method="scan", about 4,000 spectral radii and Brent) is
    # the reference; rows: two stable in contact, one unstable at k_f = 0 (T = 50 ms)
    from forcepos.analysis.bounds import loop_gain_bound

    poles = np.array([paper.POLE_SETS[1], paper.POLE_SETS[2]], dtype=float)
    for T in (paper.T, 0.05):
        g, why = force_gain_bounds(PLANT, poles, 1e4, T=T, integrator="analog", reasons=True)
        for i, p in enumerate(poles):
            loop = forcepos.Loop(
                design_position_controller(PLANT, p), 1e4, T=T, integrator="analog"
            )
            ref = loop_gain_bound(loop, method="scan")
            assert g[i] == pytest.approx(ref.g_max, rel=1e-9, abs=0.0)
            assert why[i] == ("" if ref.stable_at_zero else UNSTABLE_AT_ZERO)

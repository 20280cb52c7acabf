"""Tests of forcepos.analysis.margins: the force loop's open loop, continuous and sampled, and its margins.

Oracles: python-control's ``stability_margins`` on the same transfer function (continuous:
``k_f k_E Go``; sampled: a z-domain transfer function built in the test from SPEC's sampled-data
semantics (:func:`reference.spec_sample_matrix`), ``L(z) = det(zI - M(g)) / det(zI - M(0)) - 1``),
and a direct evaluation of that z-domain transfer.
"""

import math

import control
import numpy as np
import pytest
from reference import spec_sample_matrix

import forcepos
from forcepos.analysis.margins import open_loop, rank_one_factors, sampling_phase_lag
from forcepos.shortcuts import force_loop_frequency_response, force_loop_margins
from forcepos.study import paper

PLANT = paper.PLANT
CASES = [(1, 1e5, 0.02), (2, 1e5, 0.02), (1, 1e5, 0.002), (1, 1e4, 0.02), (2, 1e3, 0.05)]


def spec_open_loop(ctl, k_E, g, T, z):
    """``L(z) = det(zI - M(g)) / det(zI - M(0)) - 1``, evaluated directly."""
    M0, Mg = spec_sample_matrix(ctl, k_E, 0.0, T), spec_sample_matrix(ctl, k_E, g, T)
    eye = np.eye(5)
    return np.array([np.linalg.det(x * eye - Mg) / np.linalg.det(x * eye - M0) - 1 for x in z])


@pytest.mark.parametrize("pole_set, k_E, k_f", CASES)
def test_continuous_margins_agree_with_python_control(pole_set, k_E, k_f):
    ctl = paper.controller(pole_set)
    m = force_loop_margins(ctl, k_E, k_f)
    L = k_f * k_E * forcepos.Go(ctl, k_E)
    gm, pm, _, wpc, wgc, _ = control.stability_margins(L)
    assert m.gain_margin == pytest.approx(gm, rel=1e-9)
    assert m.phase_margin == pytest.approx(pm, rel=1e-7, abs=1e-9)
    assert m.phase_crossover == pytest.approx(wpc, rel=1e-9)
    assert m.gain_crossover == pytest.approx(wgc, rel=1e-9)
    # The gain margin is the bound over g, at the bound's crossing frequency, exactly.
    bound = forcepos.force_gain_bound(ctl, k_E)
    assert m.gain_margin == bound.g_max / (k_f * k_E)
    assert m.phase_crossover == bound.omega
    assert m.bound == bound and m.T is None


def test_the_report_loop_of_fig8_has_almost_no_margin():
    # Fig. 8 / 13: k_f k_E = 2000 on pole set #1; the tables' bound is 2041.34 at 12.06 rad/s.
    m = force_loop_margins(paper.controller(1), 1e5, 0.02)
    assert m.gain_margin == pytest.approx(2041.338 / 2000, rel=1e-6)
    assert m.gain_margin_db == pytest.approx(20 * math.log10(2041.338 / 2000), rel=1e-5)
    assert m.phase_margin == pytest.approx(0.2044, abs=1e-4)
    assert m.describe() == (
        "k_f k_E = 2000 (continuous): gain margin 1.021 (+0.18 dB) at 12.06 rad/s, "
        "phase margin 0.204 deg at 11.94 rad/s"
    )


@pytest.mark.parametrize("pole_set, k_E, k_f", CASES)
def test_sampled_open_loop_is_the_z_domain_transfer(pole_set, k_E, k_f):
    ctl = paper.controller(pole_set)
    T = 0.01
    ol = open_loop(forcepos.Loop(ctl, k_E=k_E, k_f=k_f, T=T))
    omega = np.array([0.05, 1.0, 5.0, 9.917, 12.0, 50.0, 226.9, 300.0])
    direct = spec_open_loop(ctl, k_E, k_f * k_E, T, np.exp(1j * omega * T))
    np.testing.assert_allclose(ol(omega), direct, rtol=1e-8)
    # The rank-one factors rebuild the change in g of SPEC's matrix.
    b, c = ol.b, ol.c
    dM = spec_sample_matrix(ctl, k_E, 0.0, T) - spec_sample_matrix(ctl, k_E, 1.0, T)
    np.testing.assert_allclose(np.outer(b, c), dM, rtol=0, atol=1e-15)


@pytest.mark.filterwarnings("ignore::scipy.signal.BadCoefficients")  # see the frd note below
@pytest.mark.parametrize("pole_set, k_E, k_f", CASES)
def test_sampled_margins_agree_with_python_control(pole_set, k_E, k_f):
    ctl = paper.controller(pole_set)
    T, g = 0.01, k_f * k_E
    m = force_loop_margins(ctl, k_E, k_f, T=T)
    M0, Mg = spec_sample_matrix(ctl, k_E, 0.0, T), spec_sample_matrix(ctl, k_E, g, T)
    den = np.poly(M0).real
    num = np.poly(Mg).real - den
    num = num[np.argmax(np.abs(num) > 1e-12 * np.max(np.abs(num))) :]  # its leading zeros
    L = control.tf(num, den, dt=T)
    # python-control checks its z-polynomial result on a frequency grid ("frd"): the
    # coefficients near z = 1 are ill-conditioned, which it says (and the tolerance allows).
    with pytest.warns(UserWarning, match="Falling back to 'frd'"):
        gm, pm, _, wpc, wgc, _ = control.stability_margins(L)
    # z-domain coefficients near z = 1 keep fewer digits than the loop itself: 1e-5.
    assert m.gain_margin == pytest.approx(gm, rel=1e-5)
    assert m.phase_margin == pytest.approx(pm, rel=1e-5, abs=1e-5)
    assert m.phase_crossover == pytest.approx(wpc, rel=1e-5)
    assert m.gain_crossover == pytest.approx(wgc, rel=1e-5)
    bound = forcepos.force_gain_bound(ctl, k_E, T=T)
    assert m.gain_margin == bound.g_max / g and m.phase_crossover == bound.omega
    for w, pm_w in m.crossovers:  # every gain crossover has |L| = 1 and its phase margin
        L_w = spec_open_loop(ctl, k_E, g, T, [np.exp(1j * w * T)])[0]
        assert abs(L_w) == pytest.approx(1.0, abs=1e-8)
        assert pm_w == pytest.approx(np.degrees(np.angle(-L_w)), abs=1e-6)


def test_sampled_fig8_loop_is_unstable_by_its_margins():
    m = force_loop_margins(paper.controller(1), 1e5, 0.02, T=0.01)
    assert m.gain_margin == pytest.approx(1386.121 / 2000, rel=1e-6)
    assert m.phase_crossover == pytest.approx(9.917, abs=5e-4)
    assert m.phase_margin == pytest.approx(-4.522, abs=1e-3)
    assert m.gain_margin_db < 0 and m.phase_margin < 0


def test_a_zero_gain_has_infinite_margins():
    m = force_loop_margins(paper.controller(1), 1e5, 0.0)
    assert m.gain_margin == math.inf and m.phase_margin == math.inf
    assert math.isnan(m.gain_crossover) and m.crossovers == ()


def test_an_unstable_go_has_zero_gain_margin():
    ctl = forcepos.design_position_controller(PLANT, (-14.61, -2.09, -0.62, -0.55, -37.18))
    m = force_loop_margins(ctl, 1e5, 0.02)
    assert m.gain_margin == 0.0 and m.gain_margin_db == -math.inf


def test_frequency_response_holds_the_margins_points():
    ctl = paper.controller(1)
    fr = force_loop_frequency_response(ctl, 1e5, 0.02, T=0.01)
    m = fr.margins
    assert fr.omega[-1] == pytest.approx(math.pi / 0.01)
    assert m.phase_crossover in fr.omega and m.gain_crossover in fr.omega
    np.testing.assert_allclose(fr.magnitude_db, 20 * np.log10(np.abs(fr.response)))
    i = int(np.flatnonzero(fr.omega == m.phase_crossover)[0])
    assert fr.phase_deg[i] == pytest.approx(-180.0, abs=1e-6)  # unwrapped from 0 deg
    assert fr.magnitude_db[i] == pytest.approx(-m.gain_margin_db, abs=1e-9)
    direct = spec_open_loop(ctl, 1e5, 2000.0, 0.01, np.exp(1j * fr.omega[::97] * 0.01))
    np.testing.assert_allclose(fr.response[::97], direct, rtol=1e-8)


def test_sampling_phase_lag_is_the_ratio_of_the_two_open_loops():
    ctl = paper.controller(1)
    loop = forcepos.Loop(ctl, k_E=1e5, k_f=0.02, T=0.01)
    w = np.array([1e-3, 1.0, 9.917, 12.06])
    omega, lag = sampling_phase_lag(loop, w)
    cont = 2000 * np.array([complex(forcepos.Go(ctl, 1e5)(1j * x)) for x in w])
    direct = spec_open_loop(ctl, 1e5, 2000.0, 0.01, np.exp(1j * w * 0.01))
    np.testing.assert_allclose(lag, np.degrees(np.angle(direct / cont)), atol=1e-7)
    assert abs(lag[0]) < 1e-3  # no lag at low frequency
    # At the sampled bound's crossing Go's phase plus the lag is -180 deg.
    go = np.degrees(np.angle(cont[2]))
    assert go + lag[2] == pytest.approx(-180.0, abs=1e-3)
    with pytest.raises(ValueError, match="needs a sampled loop"):
        sampling_phase_lag(forcepos.Loop(ctl, k_E=1e5, k_f=0.02))


def test_rank_one_factors_and_their_refusals():
    rng = np.random.default_rng(3)
    b, c = rng.normal(size=4), rng.normal(size=4)
    M0 = rng.normal(size=(4, 4))
    bb, cc = rank_one_factors(M0, M0 - np.outer(b, c))
    np.testing.assert_allclose(np.outer(bb, cc), np.outer(b, c), atol=1e-14)
    with pytest.raises(ValueError, match="not rank one"):
        rank_one_factors(M0, M0 - np.outer(b, c) - np.outer(c, b))
    with pytest.raises(ValueError, match="g does not enter"):
        rank_one_factors(M0, M0)


def test_the_analog_integrator_has_no_open_loop_in_this_form():
    loop = forcepos.Loop(paper.controller(1), k_E=1e5, k_f=0.02, T=0.01, integrator="analog")
    with pytest.raises(ValueError, match="integrator='forward'"):
        loop.margins()

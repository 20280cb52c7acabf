"""Tests of forcepos.analysis.integral: integral force control H = k_f + k_i/s, the (k_f, k_i) region.

Oracles: the 6-state loop [x_r, v_r, x_e, v_e, q, w] written here from SPEC's equations (eq. 9
and x_i = x_d + k_f (f_d - f_e) + k_i w, w' = f_d - f_e), continuous and sampled (expm), and the
exact simulation's own samples.
"""

import math

import numpy as np
import pytest
from reference import is_stable as stable
from reference import plant_rows_by_hand

import forcepos
from forcepos.analysis.integral import gain_plane_matrices, gain_plane_polynomials
from forcepos.loop import Loop
from forcepos.shortcuts import integral_gain_bound, integral_region
from forcepos.study import paper

T = paper.T


def six_state(ctl, k_E, k_f, k_i, T=None):
    """The report's loop with H = k_f + k_i/s, by hand: homogeneous part (x_d = f_d = x_E = 0).

    u = k5 q - k_1..4 x, q' = x_i - x_e, x_i = -k_f k_E x_e + k_i w, w' = -k_E x_e. Sampled
    (SPEC, forward rectangle): x+ = Phi x + Gamma u, q+ = q + T (x_i - x_e), w+ = w - T k_E x_e.
    """
    X, b = plant_rows_by_hand(ctl, k_E, T)
    M = np.zeros((6, 6)) if T is None else np.eye(6)
    M[:4, :4], M[:4, 4] = X, b
    step = 1.0 if T is None else T  # q' and w' (continuous) or the sums' increments
    M[4, 2], M[4, 5] = -step * (1.0 + k_f * k_E), step * k_i
    M[5, 2] = -step * k_E
    return M


@pytest.fixture(scope="module", params=[1, 2], ids=["set1", "set2"])
def ctl(request):
    return paper.controller(request.param)


# ----------------------------------------------------------------------------- poles
@pytest.mark.parametrize("k_E", paper.K_E_VALUES)
@pytest.mark.parametrize("sampled", [False, True], ids=["continuous", "sampled"])
def test_poles_with_k_i_are_the_eigenvalues_of_the_six_state_loop(ctl, k_E, sampled):
    Ts = T if sampled else None
    for k_f, k_i in ((0.002, 0.003), (0.01, 0.05), (0.02, 0.2)):
        got = np.sort_complex(forcepos.force_loop_poles(ctl, k_E, k_f, T=Ts, k_i=k_i))
        want = np.sort_complex(np.linalg.eigvals(six_state(ctl, k_E, k_f, k_i, Ts)))
        assert len(got) == 6
        scale = np.abs(want).max()
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-10 * scale)
        assert forcepos.stability(ctl, k_E, k_f, T=Ts, k_i=k_i).stable == stable(
            six_state(ctl, k_E, k_f, k_i, Ts), sampled
        )


def test_the_sampled_integral_is_the_forward_rectangle_sum():
    # SPEC's semantics extended: w[k+1] = w[k] + T (f_d - f_m[k]) with f_m the sampled force
    sc = paper.FIG14
    run = forcepos.simulate(sc.controller(), **sc, k_i=0.1)
    w = run.states[:, run.state_names.index("w")]
    # to the rounding of the stepped state (|w| ~ 1 N s, |f_e| ~ 100 N): 1e-12 N s per sample
    np.testing.assert_allclose(np.diff(w), T * (sc.f_d - run.f_e[:-1]), rtol=1e-12, atol=1e-12)
    assert w[0] == 0.0
    # analog: w integrates the continuous contact force, no longer the sampled sum
    analog = forcepos.simulate(sc.controller(), **sc, k_i=0.1, integrator="analog")
    wa = analog.states[:, analog.state_names.index("w")]
    assert np.max(np.abs(np.diff(wa) - T * (sc.f_d - analog.f_e[:-1]))) > 1e-4


# ----------------------------------------------------------------------------- the gain plane
@pytest.mark.parametrize("options", [{}, {"sensor": "wrist"}, {"actuator_lag": 5e-3}])
def test_the_loop_is_affine_in_k_f_k_E_and_k_i_k_E(ctl, options):
    k_E = 1e4
    base = Loop(ctl, k_E=k_E, **options)
    P0, N_g, N_h = gain_plane_polynomials(base)
    for k_f, k_i in ((0.004, 0.01), (0.02, 0.3)):
        poly = Loop(ctl, k_E=k_E, k_f=k_f, k_i=k_i, **options).polynomials()
        char = np.polyadd(poly.P, k_f * k_E * poly.N)
        want = np.polyadd(np.polyadd(P0, k_f * k_E * N_g), k_i * k_E * N_h)
        np.testing.assert_allclose(char, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())
    M0, M_g, M_h = gain_plane_matrices(Loop(ctl, k_E=k_E, T=T, **options))
    for k_f, k_i in ((0.004, 0.01), (0.02, 0.3)):
        M = Loop(ctl, k_E=k_E, k_f=k_f, k_i=k_i, T=T, **options).sample_matrix()
        want = M0 + k_f * k_E * M_g + k_i * k_E * M_h
        np.testing.assert_allclose(M, want, rtol=1e-10, atol=1e-12 * np.abs(M).max())
        assert np.linalg.matrix_rank(M_g) == 1 and np.linalg.matrix_rank(M_h) == 1


# ----------------------------------------------------------------------------- the region
@pytest.mark.parametrize("sampled", [False, True], ids=["continuous", "sampled"])
@pytest.mark.parametrize("k_E", paper.K_E_VALUES)
def test_the_region_edge_is_the_stability_boundary(ctl, k_E, sampled):
    Ts = T if sampled else None
    region = integral_region(ctl, k_E, T=Ts)
    assert region.method.startswith("exact edge")
    # the edge meets k_i = 0 at the k_i = 0 loop's bound, starts at k_f = 0
    assert region.k_f_end == pytest.approx(forcepos.max_force_gain(ctl, k_E, T=Ts) / k_E, rel=1e-12)
    assert region.k_f[0] == 0.0 and region.k_i[-1] == 0.0
    assert region.k_i[0] > 0.0
    # every tested edge point: the hand-written loop is stable just below it, unstable above
    for j in np.linspace(1, len(region.k_f) - 2, 9).astype(int):
        k_f, k_i = region.k_f[j], region.k_i[j]
        assert stable(six_state(ctl, k_E, k_f, k_i * (1 - 1e-5), Ts), sampled)
        assert not stable(six_state(ctl, k_E, k_f, k_i * (1 + 1e-5), Ts), sampled)
        assert integral_gain_bound(ctl, k_E, k_f, T=Ts).k_i_max == pytest.approx(k_i, rel=1e-6)
    # the top: the highest stable k_i over every k_f, attained at k_f_top
    assert region.k_i_top >= region.k_i.max() * (1 - 1e-12)
    top = integral_gain_bound(ctl, k_E, region.k_f_top, T=Ts)
    assert top.k_i_max == pytest.approx(region.k_i_top, rel=1e-6)
    for dk in (-1e-3, 1e-3):  # a maximum: lower on either side
        assert integral_gain_bound(ctl, k_E, region.k_f_top * (1 + dk), T=Ts).k_i_max < top.k_i_max
    # inside / outside the region by the hand-written matrix
    mid = len(region.k_f) // 2
    assert stable(six_state(ctl, k_E, region.k_f[mid], 0.5 * region.k_i[mid], Ts), sampled)
    assert not stable(six_state(ctl, k_E, region.k_f_end * 1.01, 1e-6, Ts), sampled)


@pytest.mark.parametrize("sampled", [False, True], ids=["continuous", "sampled"])
def test_the_curve_and_the_per_k_f_bounds_give_the_same_region(ctl, sampled):
    loop = Loop(ctl, k_E=1e5, T=T if sampled else None)
    curve = loop.integral_region()
    bounds = loop.integral_region(method="bounds", points=24)
    assert "D-decomposition" in curve.method and "at each k_f" in bounds.method
    assert bounds.k_i_top == pytest.approx(curve.k_i_top, rel=1e-7)
    assert bounds.k_f_top == pytest.approx(curve.k_f_top, rel=1e-3)  # a flat maximum
    assert bounds.k_f_end == curve.k_f_end
    # the curve's edge through the bounds' points (the edge is a graph over k_f)
    assert np.all(np.diff(curve.k_f) > 0)
    inner = slice(1, -1)
    np.testing.assert_allclose(
        np.interp(bounds.k_f[inner], curve.k_f, curve.k_i), bounds.k_i[inner], rtol=2e-3
    )


def test_the_paper_s_largest_stable_k_i():
    # the numbers notebook 06 prints (closing note of issue 11): the top of each region and the
    # largest k_i at the paper's k_f = 0.02 m/N, k_E = 1e5 N/m
    want = {  # pole set: (continuous top, sampled top, continuous at 0.02, sampled at 0.02)
        1: (0.010754, 0.0072714, 0.00085138, 0.0),
        2: (0.67279, 0.43070, 0.18256, 0.16118),
    }
    for s, (top_c, top_s, at_c, at_s) in want.items():
        ctl = paper.controller(s)
        assert integral_region(ctl, 1e5).k_i_top == pytest.approx(top_c, rel=1e-4)
        assert integral_region(ctl, 1e5, T=T).k_i_top == pytest.approx(top_s, rel=1e-4)
        assert integral_gain_bound(ctl, 1e5, 0.02).k_i_max == pytest.approx(at_c, rel=1e-4)
        got = integral_gain_bound(ctl, 1e5, 0.02, T=T).k_i_max
        assert got == pytest.approx(at_s, rel=1e-4, abs=0.0)


def test_integral_action_removes_the_steady_force_error():
    # Fig. 14 (pole set #2, k_f = 0.02, f_d = 100 N) with k_i inside the sampled region: the
    # force error ends at 0, not at f_d/(1 + k_f k_E) = 0.04998 N
    sc = paper.FIG14
    ctl = sc.controller()
    k_i = 0.05
    assert forcepos.stability(ctl, sc.k_E, sc.k_f, T=T, k_i=k_i).stable
    for Ts in (T, None):
        run = forcepos.simulate(ctl, **{**sc, "t_end": 20.0, "T": Ts}, k_i=k_i)
        assert abs(sc.f_d - run.f_e[-1]) < 1e-9
        plain = forcepos.simulate(ctl, **{**sc, "t_end": 20.0, "T": Ts})
        assert sc.f_d - plain.f_e[-1] == pytest.approx(sc.f_d / (1 + sc.k_f * sc.k_E), rel=1e-6)


def test_bad_region_arguments_are_refused():
    ctl = paper.controller(1)
    with pytest.raises(ValueError, match="k_E must be > 0 N/m for the"):
        integral_region(ctl, 0.0)
    with pytest.raises(ValueError, match="with integrator = 'analog' the gains enter"):
        integral_region(ctl, 1e5, T=T, integrator="analog")
    with pytest.raises(ValueError, match="method must be one of 'curve', 'bounds'"):
        Loop(ctl, k_E=1e5).integral_region(method="scan")
    # an empty region is a result: the sampled loop of pole set #2 at T = 50 ms is unstable
    # at k_f = 0 already
    empty = integral_region(paper.controller(2), 1e5, T=0.05)
    assert len(empty.k_f) == 0 and "no stable" in empty.describe()
    assert not math.isfinite(integral_gain_bound(paper.controller(2), 1e5, 0.0, T=0.05).omega)

"""Tests of forcepos.analysis.robust: the largest k_f stable over a range of barriers, and the stable region.

Oracles: the report's loop in permanent contact written by hand from SPEC's equations
(tests/reference.py: the plant's rows of eqs. (1)-(9), the zero-order hold by scipy's expm, the
forward-rectangle integral with x_i = -k_f k_E x_e), its stability read from numpy's
eigenvalues, and the single bound at each k_E found from them by bisection on a fine grid of
2000 log-spaced barrier stiffnesses.
"""

import math
from dataclasses import dataclass, field, replace

import control
import numpy as np
import pytest
from reference import is_stable, plant_rows_by_hand, spec_sample_matrix

import forcepos
from forcepos.analysis.robust import affine_polynomials
from forcepos.study import paper

RANGES = [(1e4, 1e6), (1e3, 1e7)]


def contact_matrix(ctl, k_E, g, T):
    """The report's loop in permanent contact at g = k_f k_E, by hand (state [x, q])."""
    if T is not None:
        return spec_sample_matrix(ctl, k_E, g, T)
    X, b = plant_rows_by_hand(ctl, k_E)
    M = np.zeros((5, 5))
    M[:4, :4], M[:4, 4] = X, b
    M[4, 2] = -(1.0 + g)  # q' = x_i - x_e with x_i = -k_f k_E x_e
    return M


def stable(ctl, k_E, k_f, T):
    return is_stable(contact_matrix(ctl, k_E, k_f * k_E, T), T is not None)


def stable_stack(M0, ks, k_f, T):
    """Stability of the hand-written loops ``M0`` (at g = 0, one per k_E of ``ks``) at force
    gains ``k_f`` (m/N, one each): g enters only q's row, at x_e (``-T g`` sampled, ``-g``
    continuous)."""
    M = M0.copy()
    M[:, 4, 2] -= (1.0 if T is None else T) * k_f * ks
    e = np.linalg.eigvals(M)
    return np.max(np.abs(e), axis=1) < 1.0 if T is not None else np.max(e.real, axis=1) < 0.0


def reference_bounds(ctl, ks, T, guess):
    """The first unstable k_f (m/N) at each k_E of ``ks`` from the hand-written loop's
    eigenvalues: stable at 0, guess/4 and guess/2, then doubling and bisection to 1e-11
    relative (all barriers at once)."""
    ks = np.asarray(ks, dtype=float)
    M0 = np.stack([contact_matrix(ctl, k, 0.0, T) for k in ks])
    lo = np.full(len(ks), 0.5 * guess)
    for x in (0.0, 0.25, 0.5):
        assert stable_stack(M0, ks, np.full(len(ks), x * guess), T).all()
    hi = 2.0 * lo
    while (up := stable_stack(M0, ks, hi, T)).any():
        lo, hi = np.where(up, hi, lo), np.where(up, 2.0 * hi, hi)
    while np.max((hi - lo) / hi) > 1e-11:
        mid = 0.5 * (lo + hi)
        ok = stable_stack(M0, ks, mid, T)
        lo, hi = np.where(ok, mid, lo), np.where(ok, hi, mid)
    return 0.5 * (lo + hi), M0


def reference_min(ctl, rng, T, guess, n=2000):
    """The least first-unstable k_f over ``n`` log-spaced k_E, refined on 201 points around the
    grid's least (so the grid step's error is below 1e-8)."""
    ks = np.geomspace(*rng, n)
    vals, M0 = reference_bounds(ctl, ks, T, guess)
    i = int(np.argmin(vals))
    fine = np.geomspace(ks[max(i - 1, 0)], ks[min(i + 1, n - 1)], 201)
    fine_vals, _ = reference_bounds(ctl, fine, T, guess)
    j = int(np.argmin(fine_vals))
    if fine_vals[j] < vals[i]:
        return fine_vals[j], fine[j], ks, M0
    return vals[i], ks[i], ks, M0


@pytest.fixture(scope="module", params=[1, 2], ids=["set1", "set2"])
def ctl(request):
    return paper.controller(request.param)


# ----------------------------------------------------------------------------- (a) one barrier
@pytest.mark.parametrize("T", [None, paper.T], ids=["continuous", "T=10ms"])
@pytest.mark.parametrize("k_E", [1e3, 1e5, 1e7])
def test_one_barrier_is_the_single_bound(ctl, T, k_E):
    r = forcepos.robust_gain_bound(ctl, (k_E, k_E), T=T)
    single = forcepos.Loop(ctl, k_E=k_E, T=T).gain_bound()
    assert r.k_f == pytest.approx(single.k_f_max, rel=1e-9)
    assert r.k_E_worst == k_E
    assert "m/N" in r.describe() and "N/m" in r.describe()


# ----------------------------------------------------------------------------- (b) dense grids
@pytest.mark.parametrize("rng", RANGES, ids=["1e4-1e6", "1e3-1e7"])
@pytest.mark.parametrize("T", [None, paper.T], ids=["continuous", "T=10ms"])
def test_robust_bound_against_a_dense_grid_of_single_bounds(ctl, T, rng):
    r = forcepos.robust_gain_bound(ctl, rng, T=T)
    assert r.stable_at_zero and 0.0 < r.k_f < math.inf
    ref, k_ref, ks, M0 = reference_min(ctl, rng, T, r.k_f)
    # never above the least single bound of the grid, and within 1e-6 of it
    assert r.k_f <= ref * (1 + 1e-9)
    assert r.k_f == pytest.approx(ref, rel=1e-6)
    assert rng[0] <= r.k_E_worst <= rng[1]
    # stable at 0.999 k_f on all 2000 barriers, unstable at 1.001 k_f at the worst one
    assert stable_stack(M0, ks, np.full(len(ks), 0.999 * r.k_f), T).all()
    assert not stable(ctl, r.k_E_worst, 1.001 * r.k_f, T)
    # and the stated tolerance at the worst barrier
    assert stable(ctl, r.k_E_worst, r.k_f * (1 - r.rtol), T)
    assert not stable(ctl, r.k_E_worst, r.k_f * (1 + r.rtol), T)
    assert "rad/s" in r.reason


def test_the_least_bound_of_set_1_is_inside_the_range():
    # pole set #1's single bound is not monotone in k_E below 1e4 N/m: its least over
    # [1e3, 1e7] N/m lies near 1.7e3 N/m (continuous) and 2.6e3 N/m (T = 10 ms), not at an end
    ctl = paper.controller(1)
    for T, (a, b) in ((None, (1.6e3, 1.8e3)), (paper.T, (2.5e3, 2.7e3))):
        r = forcepos.robust_gain_bound(ctl, (1e3, 1e7), T=T)
        assert a < r.k_E_worst < b
        for end in (1e3, 1e7):
            assert r.k_f < forcepos.Loop(ctl, k_E=end, T=T).gain_bound().k_f_max * (1 - 1e-3)


def test_wrist_sensor_is_affine_in_k_f_and_bounded_below_its_grid():
    # with the wrist sensor g N(s) is not affine in k_E but k_f k_E N(s) is: the exact method
    # applies; checked against 300 single bounds
    ctl = paper.controller(1)
    rng = (1e3, 1e6)
    r = forcepos.robust_gain_bound(ctl, rng, sensor="wrist")
    grid = [
        forcepos.Loop(ctl, k_E=k, sensor="wrist").gain_bound().k_f_max
        for k in np.geomspace(*rng, 300)
    ]
    assert r.k_f <= min(grid) * (1 + 1e-9)
    assert r.k_f == pytest.approx(min(grid), rel=1e-4)


# ----------------------------------------------------------------------------- (c) Go unstable
#: best_poles' design for k_E = 1e5 N/m at T = 10 ms within pole set #2's settling time (2.405 s),
#: its poles to 9 digits (forcepos.study.robustness.best_poles_case)
BEST_POLES = [-189.92430349, -18.76951327, -3.99085616, -3.4344648, -2.54445779]


def test_a_range_where_go_is_unstable_gives_zero():
    ctl = forcepos.design_position_controller(paper.PLANT, BEST_POLES)
    T = paper.T
    r = forcepos.robust_gain_bound(ctl, (1e4, 1e6), T=T)
    assert r.k_f == 0.0 and not r.stable_at_zero
    assert r.reason.startswith("unstable at k_f = 0 for k_E in [")
    assert "0 m/N" in r.describe()
    # the hand-written loop at k_f = 0: unstable at the worst barrier, and at the stretch's ends
    assert not is_stable(contact_matrix(ctl, r.k_E_worst, 0.0, T), True)
    a, b = r.unstable_k_E

    def go_stable(k):
        return is_stable(contact_matrix(ctl, k, 0.0, T), True)

    assert not go_stable(a * (1 + 1e-6)) and go_stable(a * (1 - 1e-6))
    assert not go_stable(b * (1 - 1e-6)) and go_stable(b * (1 + 1e-6))
    assert 1.4e5 < a < 1.5e5 and 3.0e5 < b < 3.1e5
    # the contact mode sqrt((k_s + k_E)/m_e) reaches pi/T inside the range, and is flagged
    k_pi = paper.PLANT.m_e * (math.pi / T) ** 2 - paper.PLANT.k_s
    assert r.contact_mode_k_E == pytest.approx(k_pi, rel=1e-12)
    assert "pi/T" in r.reason
    # below the unstable stretch the same design has a bound
    below = forcepos.robust_gain_bound(ctl, (1e4, 1.2e5), T=T)
    assert below.k_f > 0.0 and below.contact_mode_k_E is None
    assert "contact mode" not in below.reason


def test_continuous_set_is_not_flagged_for_the_sampling_mode(ctl):
    r = forcepos.robust_gain_bound(ctl, (1e4, 1e6))
    assert r.contact_mode_k_E is None and "pi/T" not in r.reason


# ----------------------------------------------------------------------------- stable region
@pytest.mark.parametrize("T", [None, paper.T], ids=["continuous", "T=10ms"])
def test_stable_region_edges_against_the_hand_written_loop(ctl, T):
    region = forcepos.stable_region(ctl, (1e3, 1e7), T=T, points=9)
    assert region.k_E.shape == (9,) and region.lower.shape[0] == 9
    assert region.k_E[0] == 1e3 and region.k_E[-1] == 1e7
    reference, _ = reference_bounds(ctl, region.k_E, T, np.min(region.k_f_max))
    assert np.allclose(region.k_f_max, reference, rtol=1e-6)
    assert np.allclose(region.g_upper, region.upper * region.k_E[:, None], equal_nan=True)
    robust = forcepos.robust_gain_bound(ctl, (1e3, 1e7), T=T)
    assert robust.k_f <= np.min(region.k_f_max) * (1 + 1e-9)
    assert "points" in region.describe()


# ----------------------------------------------------------------------------- (d) bad input
@pytest.mark.parametrize(
    "k_E, words",
    [
        ((1e6, 1e4), "lo <= hi"),
        ((-1.0, 1e4), "lo > 0"),
        ((0.0, 1e4), "lo > 0"),
        ((1e4, 1e11), "k_E[1] (hi) = 1e+11 N/m is outside the validity envelope"),
        ((1e4, float("nan")), "k_E[1] (hi)"),
        (1e4, "pair (lo, hi)"),
        ((1e3, 1e4, 1e5), "pair (lo, hi)"),
        ("ab", "pair (lo, hi)"),
    ],
)
def test_bad_ranges_are_refused(k_E, words):
    ctl = paper.controller(1)
    with pytest.raises(ValueError) as err:
        forcepos.robust_gain_bound(ctl, k_E)
    assert words in str(err.value)
    with pytest.raises(ValueError):
        forcepos.stable_region(ctl, k_E)


def test_bad_values_name_the_value():
    ctl = paper.controller(1)
    with pytest.raises(ValueError, match=r"lo = 1e\+06 > hi = 10000"):
        forcepos.robust_gain_bound(ctl, (1e6, 1e4))
    with pytest.raises(ValueError, match="lo = -1.0"):
        forcepos.robust_gain_bound(ctl, (-1.0, 1e4), T=paper.T)
    with pytest.raises(ValueError, match="points"):
        forcepos.stable_region(ctl, (1e3, 1e4), points=1)


@dataclass(frozen=True)
class _QuadraticLoop:
    """A stand-in loop whose P(s) has a k_E^2 term (not the plant's one row)."""

    k_E: float = 1.0
    k_f: float = 0.0
    T: float | None = None
    extra: tuple = field(default=())

    def polynomials(self):
        k = self.k_E

        @dataclass
        class Poly:
            P: np.ndarray
            N: np.ndarray

        return Poly(np.array([1.0, 3.0, 2.0 + k + 1e-3 * k * k]), np.array([1.0]))


def test_a_loop_not_affine_in_k_E_is_refused():
    with pytest.raises(ValueError, match="not affine in k_E"):
        affine_polynomials(_QuadraticLoop(), 1e3, 1e5)
    # the report's loop is affine: the form reproduces its polynomials at another k_E
    loop = forcepos.Loop(paper.controller(2), k_E=1e4)
    aff = affine_polynomials(loop, 1e3, 1e6)
    k = 3.3e4
    poly = replace(loop, k_E=k).polynomials()
    powers = aff.scale ** np.arange(len(aff.A))
    P = (aff.A + k * aff.B) / powers
    M = (aff.C + k * aff.D) / powers
    assert np.allclose(P / P[-1], poly.P[::-1] / poly.P[0], rtol=1e-10)
    N = np.pad(k * poly.N[::-1], (0, len(M) - len(poly.N)))
    assert np.allclose(M / P[-1], N / poly.P[0], rtol=1e-10)


def test_the_narrow_dip_where_the_contact_mode_aliases_to_minus_one_is_found():
    # a design best_poles finds at set #2's spec: its sampled bound dips over about 2.5 % of
    # k_E around k_1 = m_e (pi/T)^2 - k_s = 194,392 N/m (the contact mode's pair meets at
    # z = -1), narrower than the 24-a-decade grid's 10 % step; the grid alone reported
    # 0.294653 m/N (worst at 1e4 N/m). The reference: the hand-written loop's first unstable
    # k_f on 600 log-spaced barriers (a 1.2 % step) and 201 around their least
    ctl = forcepos.design_position_controller(
        paper.PLANT, [-89.7035, -25.8633, -9.99821, -5.1211, -1.94706]
    )
    r = forcepos.robust_gain_bound(ctl, (1e4, 1e7), T=paper.T)
    ref, k_ref, _, _ = reference_min(ctl, (1e4, 1e7), paper.T, r.k_f, n=600)
    # never above the reference's least, within its fine grid's step (4e-6 here) of it
    assert r.k_f <= ref * (1 + 1e-9)
    assert r.k_f == pytest.approx(ref, rel=1e-5)
    assert r.k_f == pytest.approx(0.103859, rel=1e-5)
    assert 0.98 * 194392 < r.k_E_worst < 194392 and r.k_E_worst == pytest.approx(k_ref, rel=2e-3)
    assert "z = -1" in r.reason and "dip" in r.method
    assert not stable(ctl, r.k_E_worst, 1.001 * r.k_f, paper.T)


@pytest.mark.parametrize("T", [None, paper.T], ids=["continuous", "T=10ms"])
def test_robust_bound_with_a_phase_margin_over_the_range(ctl, T):
    # the largest k_f keeping 45 deg of phase margin on every barrier of [1e4, 1e7] N/m: never
    # above the least of 200 single margin-limited bounds, and within 1e-6 of it
    r = forcepos.robust_gain_bound(ctl, (1e4, 1e7), T=T, phase_margin=45.0)
    ks = np.geomspace(1e4, 1e7, 200)
    singles = [forcepos.Loop(ctl, k_E=k, T=T).margin_gain_bound(phase_margin=45.0).k_f for k in ks]
    assert r.k_f <= min(singles) * (1 + 1e-9)
    assert r.k_f == pytest.approx(min(singles), rel=1e-4)
    assert 1e4 <= r.k_E_worst <= 1e7 and r.phase_margin == 45.0
    assert "phase margin >= 45 deg" in r.describe()
    if T is None:  # python-control's margins of g Go (eq. 14) at 0.999 k_f on 40 barriers
        for k in np.geomspace(1e4, 1e7, 40):
            pm = control.stability_margins(0.999 * r.k_f * k * forcepos.Go(ctl, k))[1]
            assert pm >= 45.0 - 1e-6
    # the margin is what limits it: far below the stability bound over the same range
    assert r.k_f < 0.5 * forcepos.robust_gain_bound(ctl, (1e4, 1e7), T=T).k_f

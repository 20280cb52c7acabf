"""Tests of the root loci's critical branches and asymptotes (s-plane) and of the sampled loop's z-plane locus.

Oracles: eigenvalues of SPEC's sample-to-sample matrix built in the test
(:func:`reference.spec_sample_matrix`), and the poles and zero of ``Go`` from SPEC's closed-loop
matrix for the asymptotes.
"""

import math

import numpy as np
import pytest
from reference import spec_sample_matrix

import forcepos
from forcepos.analysis.locus import refine_branches, transmission_zeros
from forcepos.study import paper


def same_roots(a, b, tol):
    """Whether two sets of complex roots agree (each root of a within tol of one of b)."""
    a, b = np.sort_complex(np.asarray(a)), np.sort_complex(np.asarray(b))
    return np.max(np.abs(a - b)) <= tol


@pytest.mark.parametrize("pole_set, k_E", [(1, 1e5), (2, 1e5), (1, 1e4)])
def test_z_plane_locus_is_the_eigenvalues_of_the_sample_matrix(pole_set, k_E):
    ctl = paper.controller(pole_set)
    T = 0.01
    rl = forcepos.root_locus(ctl, k_E, T=T)
    assert rl.plane == "z" and rl.T == T
    bound = forcepos.force_gain_bound(ctl, k_E, T=T)
    assert rl.bound == bound and bound.g_max in rl.gains
    assert rl.gains[-1] == pytest.approx(1.05 * bound.g_max)
    for k in np.linspace(0, len(rl.gains) - 1, 12).astype(int):
        ref = np.linalg.eigvals(spec_sample_matrix(ctl, k_E, rl.gains[k], T))
        assert same_roots(rl.roots[k], ref, 1e-9)
    assert same_roots(rl.poles, np.linalg.eigvals(spec_sample_matrix(ctl, k_E, 0.0, T)), 1e-12)
    # Smooth: no root moves more than 3 % of its distance to z = 1 between gains.
    step = np.abs(np.diff(rl.roots, axis=0))
    assert np.all(step <= 0.03 * np.maximum(np.abs(rl.roots[:-1] - 1.0), 1e-9) + 1e-12)
    # The critical branches reach the unit circle at the bound, at exp(+-j omega T).
    k = int(np.flatnonzero(rl.gains == bound.g_max)[0])
    crit = rl.roots[k, list(rl.critical_branches)]
    assert len(crit) == 2 and np.allclose(np.abs(crit), 1.0, atol=1e-9)
    assert np.sort(np.abs(np.angle(crit))) == pytest.approx([bound.omega * T] * 2, abs=1e-9)
    assert same_roots(rl.crossing_points(), np.exp(np.array([1j, -1j]) * bound.omega * T), 1e-12)


def test_z_plane_zeros_do_not_move_with_the_gain():
    # At a zero of L(z) = c^T (zI - M0)^-1 b, det(zI - M(g)) = det(zI - M0) (1 + g L) for every g.
    ctl = paper.controller(1)
    rl = forcepos.root_locus(ctl, 1e5, 2100.0, T=0.01)
    eye = np.eye(5)
    for z in rl.zeros:
        d0 = np.linalg.det(z * eye - spec_sample_matrix(ctl, 1e5, 0.0, 0.01))
        d1 = np.linalg.det(z * eye - spec_sample_matrix(ctl, 1e5, 1000.0, 0.01))
        assert abs(d1 - d0) <= 1e-9 * max(1.0, abs(d0))
    assert len(rl.zeros) == 3 and rl.asymptotes.count == 2
    # transmission_zeros on a known system: (z - 0.5)/((z - 0.1)(z - 0.2)) in companion form.
    A = np.array([[0.3, -0.02], [1.0, 0.0]])
    z = transmission_zeros(A, np.array([1.0, 0.0]), np.array([1.0, -0.5]))
    assert z == pytest.approx([0.5])


@pytest.mark.slow
def test_the_analog_z_plane_locus_has_the_analog_bound():
    ctl = paper.controller(1)
    rl = forcepos.root_locus(ctl, 1e5, 2100.0, T=0.01, integrator="analog")
    bound = forcepos.force_gain_bound(ctl, 1e5, T=0.01, integrator="analog")
    assert rl.bound.g_max == bound.g_max == pytest.approx(1805.84, abs=0.01)
    k = int(np.flatnonzero(rl.gains == bound.g_max)[0])
    assert np.max(np.abs(rl.roots[k])) == pytest.approx(1.0, abs=1e-8)
    loop = forcepos.Loop(ctl, k_E=1e5, k_f=0.0, T=0.01, integrator="analog")
    ref = np.linalg.eigvals(loop.sample_matrix_at(rl.gains[-1]))
    assert same_roots(rl.roots[-1], ref, 1e-10)


def test_s_plane_critical_branches_start_at_the_two_slowest_poles(pole_set):
    ctl = paper.controller(pole_set)
    rl = forcepos.root_locus(ctl, 1e5)
    start = np.sort(rl.roots[0, list(rl.critical_branches)].real)
    poles = forcepos.open_loop_poles(ctl, 1e5)
    slowest = np.sort(poles[np.argsort(np.abs(poles))[:2]].real)  # the two smallest |p|: real
    assert start == pytest.approx(slowest, rel=1e-12)
    k = int(np.flatnonzero(rl.gains == rl.bound.g_max)[0])
    crit = rl.roots[k, list(rl.critical_branches)]
    assert np.max(np.abs(crit.real)) < 1e-6
    assert np.sort(np.abs(crit.imag)) == pytest.approx([rl.bound.omega] * 2, rel=1e-9)
    # The breakaway point where they meet lies between them.
    (brk,) = rl.breakaway
    assert slowest[0] < brk < slowest[1]


def test_asymptotes_of_the_report_loci():
    # 5 poles of Go, 1 zero at -k_s/c_s = -600 1/s: 4 asymptotes at 45, 135, 225, 315 deg from
    # (sum of poles - zero) / 4; the poles' sum is minus the second coefficient of P.
    ctl = paper.controller(1)
    rl = forcepos.root_locus(ctl, 1e5)
    a = rl.asymptotes
    assert (a.poles, a.zeros, a.count) == (5, 1, 4)
    assert a.angles == (45.0, 135.0, 225.0, 315.0)
    P, _ = forcepos.force_loop_polynomials(ctl, 1e5)
    assert a.centroid == pytest.approx((-P[1] / P[0] + 600.0) / 4, rel=1e-12)
    assert a.centroid == pytest.approx(133.5, abs=1e-9)  # 2 asymptotes in the right half-plane
    assert rl.leading_sign == 1.0


def test_refine_branches_on_a_known_family():
    # Roots of z^2 - g: +-sqrt(g); refined against |z| they stay on the real axis, matched.
    def solve(g):
        return np.stack([np.sqrt(g) + 0j, -np.sqrt(g) + 0j], axis=1)

    gains, roots = refine_branches(
        solve, np.array([1.0, 4.0]), lambda r: np.abs(r), rel_step=0.01, max_points=1000
    )
    assert gains[0] == 1.0 and gains[-1] == 4.0 and len(gains) > 50
    np.testing.assert_allclose(roots[:, 0], np.sqrt(gains))
    assert np.all(np.abs(np.diff(roots[:, 0])) <= 0.01 * np.abs(roots[:-1, 0]) + 1e-15)
    assert math.isclose(roots[-1, 1].real, -2.0)

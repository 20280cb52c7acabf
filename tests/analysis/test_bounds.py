"""Tests of the analog-integrator bound (forcepos.analysis.bounds): guarded steps on the eigenvalues against an independent matrix exponential and against the scan."""

import numpy as np
import pytest
import scipy.linalg

import forcepos
from forcepos.analysis.bounds import SCAN_RTOL, first_unit_circle_crossing, loop_gain_bound
from forcepos.study import paper


def reference_radius(loop, g):
    """Spectral radius of the loop's sample map at ``g = k_f k_E``, independently of the code
    under test: scipy's exponential of the flow the loop wires at ``k_f = g / k_E``, times its
    jump, over every state but the constant 1 (the held command, read by no jump, adds an
    eigenvalue 0)."""
    at = loop.with_gain(g / loop.k_E)
    G, J = at.flow_matrix(contact=True), at.hybrid().jump[1]
    M = scipy.linalg.expm(G[:-1, :-1] * loop.T) @ J[:-1, :-1]
    return np.max(np.abs(np.linalg.eigvals(M)))


@pytest.mark.parametrize(
    ("pole_set", "k_E", "T", "delay"),
    [(1, 1e5, 0.01, 0), (2, 1e6, 0.001, 1), (1, 1e4, 0.05, 1), (2, 1e3, 0.01, 0)],
)
def test_analog_bound_changes_stability_of_an_independent_sample_map(pole_set, k_E, T, delay):
    loop = forcepos.Loop(paper.controller(pole_set), k_E, T=T, integrator="analog", delay=delay)
    b = loop.gain_bound()
    assert "Newton" in b.method and b.stable_at_zero
    assert b.intervals == ((0.0, b.g_max),)
    assert (
        reference_radius(loop, b.g_max * (1 - 1e-6))
        < 1.0
        < reference_radius(loop, b.g_max * (1 + 1e-6))
    )
    # and on the loop's own sample map, to the tolerance of the refinement
    rho = [np.max(np.abs(np.linalg.eigvals(loop.sample_matrix_at(b.g_max * (1 + s)))))
           for s in (-10 * SCAN_RTOL, 10 * SCAN_RTOL)]  # fmt: skip
    assert rho[0] < 1.0 < rho[1]


def test_steps_and_scan_agree():
    # the scan (about 4,000 spectral radii on a logarithmic grid, Brent) is the reference
    loop = forcepos.Loop(paper.controller(1), 1e5, T=0.01, integrator="analog")
    step, scan = loop_gain_bound(loop), loop_gain_bound(loop, method="scan")
    assert "Brent" in scan.method
    assert step.g_max == pytest.approx(scan.g_max, rel=1e-9)
    assert step.omega == pytest.approx(scan.omega, rel=1e-9)
    assert len(step.intervals) == len(scan.intervals) == 1
    assert step.intervals[0] == pytest.approx(scan.intervals[0], rel=1e-9)


def test_a_loop_unstable_at_zero_keeps_the_scans_windows():
    # pole set 1 at T = 50 ms, k_E = 1e3 N/m: unstable in contact already at k_f = 0
    loop = forcepos.Loop(paper.controller(1), 1e3, T=0.05, integrator="analog")
    b = loop.gain_bound()
    assert b.g_max == 0.0 and not b.stable_at_zero and "Brent" in b.method
    assert reference_radius(loop, 0.0) > 1.0


def test_bad_method_is_refused():
    loop = forcepos.Loop(paper.controller(1), 1e5, T=0.01, integrator="analog")
    with pytest.raises(ValueError, match=r"method must be one of \('step', 'scan'\); got 'grid'"):
        loop_gain_bound(loop, method="grid")


def rotation_maps(hump_at, width, peak, slope):
    """A 3x3 ``M(g)``: a complex pair of modulus ``0.9 + (peak - 0.9) exp(-((g - hump_at) /
    width)^2)`` (outside the unit circle on a window around ``hump_at`` when ``peak > 1``) and
    a real eigenvalue ``0.5 + slope g``; with its exact derivative."""

    def maps(g, rows):
        g = np.asarray(g, float)
        e = np.exp(-(((g - hump_at) / width) ** 2))
        m, dm = 0.9 + (peak - 0.9) * e, (peak - 0.9) * e * (-2.0 * (g - hump_at) / width**2)
        c, s = np.cos(0.3), np.sin(0.3)
        M, dM = np.zeros((len(g), 3, 3)), np.zeros((len(g), 3, 3))
        M[:, :2, :2] = m[:, None, None] * [[c, -s], [s, c]]
        dM[:, :2, :2] = dm[:, None, None] * [[c, -s], [s, c]]
        M[:, 2, 2], dM[:, 2, 2] = 0.5 + slope * g, slope
        return M, dM

    return maps


@pytest.mark.parametrize(
    ("hump_at", "width", "peak"),
    [
        (5.0, 1.5, 1.05),
        (40.0, 8.0, 1.01),
        (2.0, 0.5, 1.2),
        (150.0, 30.0, 1.001),
        (100.0, 5.0, 1.05),
        (100.0, 2.0, 1.05),
    ],
)
def test_the_first_of_several_crossings_is_found(hump_at, width, peak):
    # stable at 0; the pair leaves the unit disk on a window around hump_at and comes back;
    # the real eigenvalue crosses for good at g = 250: the bound is the window's left end,
    # hump_at - width sqrt(ln((peak - 0.9) / 0.1)), not 250. (A hump narrower than about
    # 1 % of its g, flat at both ends of a step, is not seen: first_unit_circle_crossing's
    # docstring states the resolution.)
    maps = rotation_maps(hump_at, width, peak, 0.5 / 250.0)
    g, lam = first_unit_circle_crossing(maps, np.array([10.0]), np.array([1e4]))
    expected = hump_at - width * np.sqrt(np.log((peak - 0.9) / 0.1))
    assert g[0] == pytest.approx(expected, rel=1e-9)
    assert (
        abs(lam[0]) == pytest.approx(1.0, abs=1e-9)
        and np.angle(lam[0]) == pytest.approx(0.3, rel=1e-9)
        or np.angle(lam[0]) == pytest.approx(-0.3, rel=1e-9)
    )
    # without the window, the real eigenvalue's crossing
    g, lam = first_unit_circle_crossing(
        rotation_maps(hump_at, width, 0.95, 0.5 / 250.0), np.array([10.0]), np.array([1e4])
    )
    assert g[0] == pytest.approx(250.0, rel=1e-9) and lam[0] == pytest.approx(1.0, rel=1e-9)
    # nothing crosses below the end of the search: inf
    g, _ = first_unit_circle_crossing(
        rotation_maps(hump_at, width, 0.95, 0.5 / 250.0), np.array([10.0]), np.array([200.0])
    )
    assert g[0] == np.inf

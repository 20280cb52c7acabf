"""Tests of forcepos.analysis.margins.margin_gain_bound: the largest k_f that keeps a phase and a gain margin, exactly.

Oracles, independent of the code under test: SPEC's hand-written loops in contact
(:func:`reference.spec_contact_matrix`, :func:`reference.spec_sample_matrix`), affine in
``g = k_f k_E``; on them the definition itself (the eigenvalues of the loop whose gain is
rotated by ``exp(j psi)``), the classical margins on a dense frequency grid of
``L = det(xI - M(g)) / det(xI - M(0)) - 1`` and the bounds :func:`reference.spec_continuous_bound`,
:func:`reference.spec_sampled_bound` (scan + brentq); python-control's ``stability_margins`` on
``g Go`` (eq. 14 of the report) for the continuous loop.
"""

import math

import control
import numpy as np
import pytest
from reference import (
    spec_contact_matrix,
    spec_continuous_bound,
    spec_sample_matrix,
    spec_sampled_bound,
)

import forcepos
from forcepos.analysis.margins import MarginBound, margin_gain_bound

#: The report's pole set #1 (Table 1) and #2.
SET1 = (-5.0, -9.0, -14.0, -18.0, -20.0)
SET2 = (-2.0, -4.0, -20.0, -25.0, -30.0)


@pytest.fixture(scope="module")
def ctl1():
    return forcepos.design_position_controller(forcepos.Plant(), SET1)


@pytest.fixture(scope="module")
def ctl2():
    return forcepos.design_position_controller(forcepos.Plant(), SET2)


def spec_matrices(ctl, k_E, T):
    """``(M0, dM)``: SPEC's loop in contact ``M(g) = M0 + g dM`` (continuous ``ds/dt = M x``,
    or the sample-to-sample matrix), written by hand in tests/reference.py."""
    if T is None:
        M0, M1 = spec_contact_matrix(ctl, k_E, 0.0), spec_contact_matrix(ctl, k_E, 1.0)
    else:
        M0, M1 = spec_sample_matrix(ctl, k_E, 0.0, T), spec_sample_matrix(ctl, k_E, 1.0, T)
    return M0, M1 - M0


def rotated_instability(ctl, k_E, T, g, psi_deg):
    """For each rotation ``psi`` (degrees): the SPEC loop at the complex gain ``g exp(j psi)``,
    its largest real part (1/s, continuous) or spectral radius minus 1 (sampled); > 0 is
    unstable."""
    M0, dM = spec_matrices(ctl, k_E, T)
    rot = g * np.exp(1j * np.radians(np.asarray(psi_deg, dtype=float)))
    lam = np.linalg.eigvals(M0[None] + rot[:, None, None] * dM[None])
    return np.max(lam.real, axis=1) if T is None else np.max(np.abs(lam), axis=1) - 1.0


def spec_open_loop(ctl, k_E, T, g, omega):
    """``L = det(xI - M(g)) / det(xI - M(0)) - 1`` at ``x = j omega`` or ``exp(j omega T)``."""
    M0, dM = spec_matrices(ctl, k_E, T)
    omega = np.asarray(omega, dtype=float)
    x = 1j * omega if T is None else np.exp(1j * omega * T)
    eye = np.eye(len(M0))
    A = x[:, None, None] * eye - M0
    return np.linalg.det(A - g * dM) / np.linalg.det(A) - 1.0


def grid_crossovers(ctl, k_E, T, g, n=200_000):
    """Every gain crossover ``|L| = 1`` on ``n`` log-spaced frequencies (1e-3 rad/s to 1e4
    rad/s, or to ``pi/T``), the crossing interpolated linearly in ``log omega``, and the phase
    margin there, ``angle(-L)`` (degrees): ``[(omega, phase margin), ...]``."""
    top = 1e4 if T is None else math.pi / T * (1 - 1e-9)
    w = np.geomspace(1e-3, top, n)
    m = np.log(np.abs(spec_open_loop(ctl, k_E, T, g, w)))
    i = np.flatnonzero(np.sign(m[:-1]) != np.sign(m[1:]))
    lw = np.log(w)
    wc = np.exp(lw[i] - m[i] * (lw[i + 1] - lw[i]) / (m[i + 1] - m[i]))
    L = spec_open_loop(ctl, k_E, T, g, wc)
    return list(zip(wc, np.degrees(np.angle(-L))))


# ----------------------------------------------------------------------------- 1. no margin
@pytest.mark.parametrize(
    "T, delay", [(None, 0), (0.01, 0), (0.01, 1)], ids=["continuous", "T=10ms", "delay=1"]
)
def test_no_margin_is_the_stability_bound(ctl1, T, delay):
    loop = forcepos.Loop(ctl1, k_E=1e5, T=T, delay=delay)
    bound = loop.gain_bound()
    r = margin_gain_bound(loop)
    assert isinstance(r, MarginBound)
    assert r.g == pytest.approx(bound.g_max, rel=1e-9)
    # the phase limit alone, from the polynomials' band edges psi = 0, is the bound too
    assert r.g_phase == pytest.approx(bound.g_max, rel=1e-9)
    assert r.k_f == pytest.approx(bound.g_max / 1e5, rel=1e-9)
    assert r.limit == "stability" and r.omega == bound.omega
    assert (r.phase_margin, r.gain_margin, r.T) == (0.0, 1.0, T)
    if delay == 0:  # the tables' bounds (2041.34 continuous, 1386.12 at T = 10 ms), by SPEC
        ref = spec_continuous_bound(ctl1, 1e5) if T is None else spec_sampled_bound(ctl1, 1e5, T)
        assert r.g == pytest.approx(ref, rel=1e-9)
        assert r.g == pytest.approx(2041.34 if T is None else 1386.12, abs=0.005)


def test_a_bound_at_z_minus_1_is_the_band_end():
    # A design with a slow complex pair (poles -2 +- 5j, -20, -25, -30 1/s) at k_E = 1e4 N/m
    # sampled at T = 30 ms crosses the unit circle at z = -1 (omega = pi/T), a real crossing:
    # the end (c) of the band, which stays the least up to about 1 deg.
    ctl = forcepos.design_position_controller(forcepos.Plant(), (-2 + 5j, -2 - 5j, -20, -25, -30))
    loop = forcepos.Loop(ctl, k_E=1e4, T=0.03)
    ref = spec_sampled_bound(ctl, 1e4, 0.03)
    assert ref == pytest.approx(203.983, abs=1e-3)
    for pm in (0.0, 0.5, 1.0):
        r = loop.margin_gain_bound(phase_margin=pm)
        assert r.g == pytest.approx(ref, rel=1e-9) and r.g_phase == pytest.approx(ref, rel=1e-9)
        assert r.limit == "stability" and r.omega == pytest.approx(math.pi / 0.03, rel=1e-12)
    psi = np.linspace(-1.0, 1.0, 201)
    assert np.max(rotated_instability(ctl, 1e4, 0.03, ref * (1 - 1e-6), psi)) < 0.0
    assert rotated_instability(ctl, 1e4, 0.03, ref * (1 + 1e-4), [0.0])[0] > 0.0
    # at 2 deg an edge of the band binds, below the bound
    r2 = loop.margin_gain_bound(phase_margin=2.0)
    assert r2.limit == "phase margin" and r2.g < ref * 0.99
    psi = np.linspace(-2.0, 2.0, 401)
    assert np.max(rotated_instability(ctl, 1e4, 0.03, r2.g * (1 - 1e-6), psi)) < 0.0
    assert np.max(rotated_instability(ctl, 1e4, 0.03, r2.g * (1 + 1e-4), psi)) > 0.0


# ----------------------------------------------------------------------------- 2. phase margin
@pytest.mark.parametrize("T", [None, 0.01], ids=["continuous", "T=10ms"])
def test_45_degrees_against_the_rotated_loop_and_the_classical_margins(ctl1, T):
    loop = forcepos.Loop(ctl1, k_E=1e5, T=T)
    r = margin_gain_bound(loop, phase_margin=45.0)
    assert r.limit == "phase margin" and r.g == r.g_phase
    # the values this code gives (checked below against SPEC's loop): 84.627 and 80.981
    assert r.g == pytest.approx(84.6266 if T is None else 80.9811, rel=1e-5)
    g_in, g_out = r.g * (1 - 1e-6), r.g * (1 + 1e-4)

    # The definition: every rotation |psi| <= 45 deg of the loop gain g' <= g is stable (the
    # largest g' is the worst: at g' = 0 every rotated loop is Go, stable), and some rotation
    # is unstable just above (at an edge of the band, psi = -45 deg here).
    psi = np.linspace(-45.0, 45.0, 901)
    assert np.max(rotated_instability(ctl1, 1e5, T, g_in, psi)) < 0.0
    assert np.max(rotated_instability(ctl1, 1e5, T, g_out, psi)) > 0.0
    assert rotated_instability(ctl1, 1e5, T, g_out, [-45.0])[0] > 0.0

    # The classical margins on a dense grid: every crossover keeps 45 deg at g_in and one
    # loses it at g_out, where the limit is reached (r.omega).
    inside, outside = grid_crossovers(ctl1, 1e5, T, g_in), grid_crossovers(ctl1, 1e5, T, g_out)
    assert inside and min(abs(p) for _, p in inside) >= 45.0 - 1e-5
    worst = min(outside, key=lambda c: abs(c[1]))
    assert abs(worst[1]) < 45.0 - 1e-3
    assert worst[0] == pytest.approx(r.omega, rel=1e-4)
    # ... and the gain margin there is far above 1 (the phase margin binds)
    assert r.g < r.bound.g_max / 10

    if T is None:  # python-control on g Go (H = k_f: Go is eq. (14) of the report)
        Go = forcepos.Go(ctl1, 1e5)
        gm, pm, _, _, wgc, _ = control.stability_margins(g_in * Go)
        assert 45.0 <= pm < 45.0 + 1e-4 and wgc == pytest.approx(r.omega, rel=1e-5)
        assert gm == pytest.approx(r.bound.g_max / g_in, rel=1e-9)
        _, pm, _, _, _, _ = control.stability_margins(g_out * Go)
        assert 45.0 - 1e-2 < pm < 45.0 - 1e-3


def test_an_interior_stationary_point_of_the_band():
    # A lightly damped design (poles -1 +- 10j, -5, -6, -50 1/s) on a soft barrier (100 N/m):
    # at 89 deg the least |1/G| of the band is a minimum of |1/G| inside it, not an edge.
    ctl = forcepos.design_position_controller(forcepos.Plant(), (-1 + 10j, -1 - 10j, -5, -6, -50))
    loop = forcepos.Loop(ctl, k_E=100.0)
    r = loop.margin_gain_bound(phase_margin=89.0)
    assert r.limit == "phase margin"
    # the band's least |1/G| on a dense grid of SPEC's loop (G = L at g = 1)
    w = np.geomspace(1e-2, 1e3, 400_000)
    inv = -1.0 / spec_open_loop(ctl, 100.0, None, 1.0, w)
    band = np.abs(np.degrees(np.angle(inv))) <= 89.0
    i = int(np.argmin(np.where(band, np.abs(inv), np.inf)))
    assert abs(np.degrees(np.angle(inv[i]))) < 88.0  # inside the band, away from its edges
    assert r.g <= np.abs(inv[i]) <= r.g * (1 + 1e-8)  # a minimum: the grid is second order
    assert r.omega == pytest.approx(w[i], rel=1e-4)
    psi_star = np.degrees(np.angle(inv[i]))
    assert (
        rotated_instability(ctl, 100.0, None, r.g * (1 - 1e-6), np.linspace(-89, 89, 1781)).max()
        < 0
    )
    assert rotated_instability(ctl, 100.0, None, r.g * (1 + 1e-4), [psi_star])[0] > 0


def _own_rotated_instability(loop, g, psi_deg):
    """:func:`rotated_instability` on the loop's own exact description, for the options SPEC's
    loops do not have: the roots of ``P(s) + g exp(j psi) N(s)`` (continuous,
    :meth:`forcepos.Loop.polynomials`) or the eigenvalues of ``M0 + g exp(j psi) (M1 - M0)``
    (sampled, :meth:`forcepos.Loop.sample_matrices_in_g`); no frequency response in either."""
    rot = g * np.exp(1j * np.radians(np.asarray(psi_deg, dtype=float)))
    if loop.T is None:
        poly = loop.polynomials()
        n = len(poly.P)
        N = np.concatenate([np.zeros(n - len(poly.N)), poly.N])
        return np.array([np.max(np.roots(poly.P + r * N).real) for r in rot])
    M0, M1 = loop.sample_matrices_in_g()
    lam = np.linalg.eigvals(M0[None] + rot[:, None, None] * (M1 - M0)[None])
    return np.max(np.abs(lam), axis=1) - 1.0


OBSERVER_POLES = (-40.0, -45.0, -50.0, -55.0)


@pytest.mark.parametrize(
    "options",
    [
        {"k_i": 1e-5},
        {"k_i": 1e-5, "T": 0.01},
        {"observer": "contact"},
        {"observer": "contact", "T": 0.005},
        {"actuator_lag": 0.02, "T": 0.01, "delay": 2},
        {"sensor": "wrist", "T": 0.001, "delay": 3},
    ],
    ids=["k_i", "k_i-sampled", "observer", "observer-sampled", "lag-delay2", "wrist-delay3"],
)
def test_the_loop_options_against_their_rotated_loops(ctl1, options):
    if options.get("observer") == "contact":  # an observer of the model in contact
        obs = forcepos.design_observer(forcepos.Plant(), OBSERVER_POLES, k_E=1e5)
        options = {**options, "observer": obs}
    loop = forcepos.Loop(ctl1, k_E=1e5, **options)
    bound = loop.gain_bound()
    assert bound.stable_at_zero
    assert loop.margin_gain_bound().g_phase == pytest.approx(bound.g_max, rel=1e-9)
    r = loop.margin_gain_bound(phase_margin=30.0)
    assert r.limit == "phase margin" and 0.05 * bound.g_max < r.g < 0.2 * bound.g_max
    psi = np.linspace(-30.0, 30.0, 601)
    assert np.max(_own_rotated_instability(loop, r.g * (1 - 1e-6), psi)) < 0.0
    assert np.max(_own_rotated_instability(loop, r.g * (1 + 1e-4), psi)) > 0.0


# ----------------------------------------------------------------------------- 3. gain margin
@pytest.mark.parametrize("T", [None, 0.01], ids=["continuous", "T=10ms"])
def test_a_gain_margin_of_2_halves_the_bound(ctl1, T):
    loop = forcepos.Loop(ctl1, k_E=1e5, T=T)
    ref = spec_continuous_bound(ctl1, 1e5) if T is None else spec_sampled_bound(ctl1, 1e5, T)
    for pm in (0.0, 5.0):  # 5 deg alone would allow 1247.9 (continuous), 925.3 (sampled)
        r = margin_gain_bound(loop, phase_margin=pm, gain_margin=2.0)
        assert r.limit == "gain margin" and r.omega == r.bound.omega
        assert r.k_f == pytest.approx(ref / 2 / 1e5, rel=1e-9)
        assert r.g_phase > r.g
    # the classical margins at that gain: gain margin 2, every crossover above 5 deg
    assert min(abs(p) for _, p in grid_crossovers(ctl1, 1e5, T, r.g)) > 5.0
    if T is None:
        gm, pm, *_ = control.stability_margins(r.g * forcepos.Go(ctl1, 1e5))
        assert gm == pytest.approx(2.0, rel=1e-9) and pm > 5.0
    # with 45 deg the phase binds: the gain margin changes nothing
    r45 = margin_gain_bound(loop, phase_margin=45.0, gain_margin=2.0)
    assert r45.limit == "phase margin"
    assert r45.g == margin_gain_bound(loop, phase_margin=45.0).g


def test_describe_and_the_loop_method(ctl1):
    loop = forcepos.Loop(ctl1, k_E=1e5, T=0.01)
    r = loop.margin_gain_bound(phase_margin=45.0, gain_margin=2.0)
    assert r == margin_gain_bound(loop, phase_margin=45.0, gain_margin=2.0)
    assert r.describe() == (
        "k_f <= 0.0008098 m/N (g = 80.98) for phase margin >= 45 deg and gain margin >= 2 "
        "(x2, 6.02 dB): limited by the phase margin at 2.016 rad/s (sampled, T = 10 ms)"
    )
    c = forcepos.Loop(ctl1, k_E=1e5).margin_gain_bound(gain_margin=2.0)
    assert c.describe() == (
        "k_f <= 0.01021 m/N (g = 1021) for phase margin >= 0 deg and gain margin >= 2 "
        "(x2, 6.02 dB): limited by the gain margin at 12.06 rad/s (continuous)"
    )


def test_an_unstable_go_allows_no_gain():
    # tests/analysis/test_margins.py: this design's Go is unstable in contact at 1e5 N/m
    ctl = forcepos.design_position_controller(
        forcepos.Plant(), (-14.61, -2.09, -0.62, -0.55, -37.18)
    )
    r = margin_gain_bound(forcepos.Loop(ctl, k_E=1e5), phase_margin=30.0)
    assert (r.k_f, r.g, r.limit) == (0.0, 0.0, "stability") and math.isnan(r.omega)
    assert "unstable already at k_f = 0" in r.describe()


# ----------------------------------------------------------------------------- 4. bad inputs
@pytest.mark.parametrize(
    "kwargs, match",
    [
        (
            {"phase_margin": -1.0},
            r"phase_margin must be in degrees, 0 <= phase_margin < 90; got -1\.0",
        ),
        ({"phase_margin": 90.0}, r"phase_margin must be .*; got 90\.0"),
        ({"phase_margin": math.nan}, r"phase_margin must be .*; got nan"),
        ({"phase_margin": "45"}, r"phase_margin must be .*; got '45'"),
        ({"gain_margin": 0.5}, r"gain_margin must be a finite factor >= 1 .*; got 0\.5"),
        ({"gain_margin": math.inf}, r"gain_margin must be a finite factor >= 1 .*; got inf"),
    ],
)
def test_bad_margins_are_refused(ctl1, kwargs, match):
    with pytest.raises(ValueError, match=match):
        margin_gain_bound(forcepos.Loop(ctl1, k_E=1e5), **kwargs)


def test_the_analog_integrator_and_a_non_loop_are_refused(ctl1):
    loop = forcepos.Loop(ctl1, k_E=1e5, T=0.01, integrator="analog")
    with pytest.raises(ValueError, match="integrator='forward'.*got integrator='analog'"):
        loop.margin_gain_bound(phase_margin=45.0)
    with pytest.raises(TypeError, match="loop must be a forcepos.Loop"):
        margin_gain_bound("loop")

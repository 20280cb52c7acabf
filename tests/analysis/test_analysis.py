"""Tests of forcepos.analysis: transfer functions, poles, stability bounds, root loci, steady states."""

import math

import control
import numpy as np
import pytest
from reference import A_cl, B_z, C_z, D_z

import forcepos
from forcepos import design_position_controller, steady_state
from forcepos.analysis import SCAN_RTOL
from forcepos.shortcuts import (
    G_E,
    Gl,
    Go,
    Gp,
    force_gain_bound,
    force_loop_poles,
    max_force_gain,
    open_loop_poles,
    root_locus,
    sampled_loop_matrix,
    stability,
)
from forcepos.study import paper

K_E = paper.K_E_VALUES
# A design that is fine in free motion but whose Go(s) is unstable in contact (found by a search
# over random real pole sets; see test_unstable_in_contact_already_at_zero_gain).
UNSTABLE_IN_CONTACT = (-14.61, -2.09, -0.62, -0.55, -37.18)


def force_loop_matrix(ctl, k_E, k_f):
    """Independent state-space form of the continuous force loop, state [x; q].

    q' = x_i - x_e with x_i = -k_f k_E x_e (homogeneous part), u = k5 q - k_1..4 x (eq. 9).
    """
    p = ctl.plant
    K4, k5 = ctl.gains[:4], ctl.gains[4]
    M = np.zeros((5, 5))
    M[:4, :4] = p.A(k_E) - p.B @ K4[None, :]
    M[:4, 4] = p.B[:, 0] * k5
    M[4, 2] = -(1.0 + k_f * k_E)
    return M


def evaluate(tf, s):
    return complex(np.polyval(tf.num[0][0], s) / np.polyval(tf.den[0][0], s))


# ----------------------------------------------------------------------------- transfer functions
def test_dc_gains_are_exact(controllers, pole_set):
    ctl = controllers[pole_set]
    # Eq. (10) and section 4: Gp(0) = 1 and Go(0) = 1 (the 1/s cancelled), G_E(0) = 0.
    # Exact: the constant terms of numerator and denominator are the same float, k5 k_s/(m_r m_e).
    for tf in [Gp(ctl)] + [Go(ctl, k_E) for k_E in K_E]:
        num, den = tf.num[0][0], tf.den[0][0]
        assert num[-1] == den[-1] == ctl.k5 * ctl.plant.k_s / (ctl.plant.m_r * ctl.plant.m_e)
        assert num[-1] / den[-1] == 1.0
        # python-control evaluates through numpy's complex division, good to one ulp here.
        assert tf.dcgain() == pytest.approx(1.0, abs=2.3e-16)
    for k_E in K_E:
        assert G_E(ctl, k_E).num[0][0][-1] == 0.0
        assert G_E(ctl, k_E).dcgain() == 0.0
    # The cancellation is performed: fifth-order denominators, no pole at s = 0.
    assert len(Gp(ctl).den[0][0]) == 6
    assert np.min(np.abs(Gp(ctl).poles())) > 1.0


@pytest.mark.parametrize("k_E", K_E)
def test_transfer_functions_match_the_state_space(controllers, pole_set, k_E):
    ctl = controllers[pole_set]
    p = ctl.plant
    for s in (0.7j, 3 + 10j, 226j, -1 + 0.01j):
        Rc = np.linalg.inv(s * np.eye(5) - A_cl(ctl, k_E))
        Ru = np.linalg.inv(s * np.eye(5) - A_cl(ctl, 0.0))
        go = ctl.k5 * (C_z() @ Rc @ B_z(p))[0, 0] / s  # eq. (14)
        ge = (C_z() @ Rc @ D_z(p))[0, 0] * k_E  # eq. (15)
        gl = (C_z() @ Ru @ D_z(p))[0, 0] * k_E  # eq. (18)
        gp = ctl.k5 * (C_z() @ Ru @ B_z(p))[0, 0] / s  # eq. (10)
        assert evaluate(Go(ctl, k_E), s) == pytest.approx(go, rel=1e-8)
        assert evaluate(G_E(ctl, k_E), s) == pytest.approx(ge, rel=1e-8)
        assert evaluate(Gl(ctl, k_E), s) == pytest.approx(gl, rel=1e-8)
        assert evaluate(Gp(ctl), s) == pytest.approx(gp, rel=1e-8)
        # Fig. 4b, eq. (17): Y = Gp X_i + Gl (X_E - Y) gives Go = Gp/(1 + Gl), G_E = Gl/(1 + Gl).
        assert go == pytest.approx(gp / (1 + gl), rel=1e-8)
        assert ge == pytest.approx(gl / (1 + gl), rel=1e-8)


def test_transfer_functions_are_python_control_objects(controllers):
    for tf in (
        Gp(controllers[1]),
        Go(controllers[1], 1e5),
        G_E(controllers[1], 1e5),
        Gl(controllers[1], 1e5),
    ):
        assert isinstance(tf, control.TransferFunction)


# ----------------------------------------------------------------------------- tables of section 5
@pytest.mark.parametrize("k_E", K_E)
def test_go_poles_reproduce_the_tables(controllers, pole_set, k_E):
    # Tables of section 5: "poles of Go(s)" for pole sets #1 and #2.
    computed = open_loop_poles(controllers[pole_set], k_E)
    for row in paper.compare_tables(pole_set):
        if f"k_E = {k_E:,.0f} N/m: Go" in row.quantity:
            assert row.reproduced, (row.quantity, row.paper.text, row.computed)
    # Independent: eigenvalues of A_cz - B_z k^T.
    eig = np.linalg.eigvals(A_cl(controllers[pole_set], k_E))
    np.testing.assert_allclose(np.sort_complex(computed), np.sort_complex(eig), rtol=1e-9)


def test_the_one_pole_printed_rounded_twice(controllers):
    # Table of pole set #1, k_E = 100,000: printed -2.15; computed -2.14456, which rounds to
    # -2.14 once, and to -2.145 then -2.15 twice. The eigenvalue is not sensitive enough to the
    # gains' rounding to explain it (the printed gains give -2.14459).
    poles = open_loop_poles(controllers[1], 1e5)
    real = poles[np.abs(poles.imag) == 0].real
    pole = real[np.argmin(np.abs(real + 2.15))]
    assert pole == pytest.approx(-2.14456, abs=5e-6)
    assert paper.Printed("-2.15").how(pole) == "rounded twice"


@pytest.mark.parametrize(
    "pole_set, k_E, printed",
    [
        # Tables of section 5, column "max k_f k_E"; SPEC: printed truncated, not rounded.
        (1, 1e3, 16),
        (1, 1e4, 185),
        (1, 1e5, 2041),
        (2, 1e3, 79),
        (2, 1e4, 1981),
        (2, 1e5, 27540),
    ],
)
def test_max_force_gain_reproduces_the_tables(controllers, pole_set, k_E, printed):
    g = max_force_gain(controllers[pole_set], k_E)
    digits = 4 if printed >= 10000 else len(str(printed))  # 27540: four significant figures
    scale = 10 ** (len(str(int(g))) - digits)
    assert math.floor(g / scale) * scale == printed


@pytest.mark.parametrize("k_E", K_E)
def test_bound_agrees_with_brute_force_eigenvalues(controllers, pole_set, k_E):
    ctl = controllers[pole_set]
    b = force_gain_bound(ctl, k_E)
    below = np.linalg.eigvals(force_loop_matrix(ctl, k_E, b.g_max * (1 - 1e-7) / k_E))
    above = np.linalg.eigvals(force_loop_matrix(ctl, k_E, b.g_max * (1 + 1e-7) / k_E))
    at = np.linalg.eigvals(force_loop_matrix(ctl, k_E, b.g_max / k_E))
    assert np.max(below.real) < 0 < np.max(above.real)
    # At the bound a pair sits on the imaginary axis at the reported crossing frequency.
    crossing = at[np.argmax(at.real)]
    assert abs(crossing.real) < 1e-8 * abs(crossing)
    assert abs(crossing.imag) == pytest.approx(b.omega, rel=1e-8)
    assert b.stable_at_zero and b.intervals[0] == (0.0, b.g_max)


def test_crossing_frequencies(controllers):
    # Where the dominant pair of pole set #1 at k_E = 1e5 crosses the axis (computed, 12.06 rad/s);
    # at k_f = 0.02 (k_f k_E = 2000, just inside) the report's pair -0.021 +- j11.9 is nearby.
    b = force_gain_bound(controllers[1], 1e5)
    assert b.omega == pytest.approx(12.059, abs=1e-3)
    assert "crossing at 12.06 rad/s" in b.describe()


@pytest.mark.parametrize("key", list(paper.FORCE_LOOP_POLES))
def test_force_loop_poles_reproduce_section_5(controllers, key):
    # Section 5 text: closed-loop poles at k_E = 1e5 with k_f = 0.02 (both sets) and 0.002 (set #1).
    pole_set, k_E, k_f = key
    for row in paper.compare_force_loop_poles():
        if row.quantity.startswith(
            f"pole set #{pole_set}, k_E = {k_E:,.0f} N/m, k_f = {k_f:g} m/N"
        ):
            assert row.reproduced, (row.quantity, row.paper.text, row.computed)
    computed = force_loop_poles(controllers[pole_set], k_E, k_f)
    eig = np.linalg.eigvals(force_loop_matrix(controllers[pole_set], k_E, k_f))
    np.testing.assert_allclose(np.sort_complex(computed), np.sort_complex(eig), rtol=1e-9)


def test_near_origin_pole_is_accurate(controllers):
    # Pole set #2, k_E = 1e5: the slowest pole of Go is -0.00313 (table) beside +-j226.
    slow = open_loop_poles(controllers[2], 1e5)
    slow = slow[np.argmin(np.abs(slow))]
    # Independent: for the small root, P(s) ~ c1 s + c0 with Newton on the full polynomial.
    P, _ = forcepos.force_loop_polynomials(controllers[2], 1e5)
    assert abs(np.polyval(P, slow)) < 1e-10 * abs(P[-1])
    assert slow.real == pytest.approx(-0.00313464, rel=1e-6)


# ----------------------------------------------------------------------------- unstable designs
def test_unstable_in_contact_already_at_zero_gain():
    ctl = design_position_controller(paper.PLANT, UNSTABLE_IN_CONTACT)
    assert np.all(np.asarray(ctl.poles) < 0)  # fine in free motion
    b = force_gain_bound(ctl, 1e5)
    assert not b.stable_at_zero
    assert b.g_max == 0.0 and max_force_gain(ctl, 1e5) == 0.0
    assert math.isnan(b.omega)
    assert "unstable in contact already at k_f = 0" in b.describe()
    assert np.max(open_loop_poles(ctl, 1e5).real) > 0
    # A reachable unstable design is a result, not an exception.
    v = stability(ctl, 1e5, 0.01)
    assert not v.stable
    assert v.message.startswith("unstable: largest real part +")
    assert v.growth_rate == pytest.approx(np.max(force_loop_poles(ctl, 1e5, 0.01).real))


def test_stability_verdict_messages(controllers):
    v = stability(controllers[1], 1e5, 0.02)
    assert v.stable and v.message == "stable: largest real part -0.0207 1/s"
    v = stability(controllers[1], 1e5, 0.03)  # k_f k_E = 3000 > 2041
    assert not v.stable and v.message.startswith("unstable: largest real part +")
    v = stability(controllers[1], 1e5, 0.02, T=0.01)  # 2000 > 1386: unstable as sampled
    assert not v.stable
    assert v.spectral_radius > 1 and v.message.startswith("unstable: spectral radius 1.00")
    assert str(v) == v.message


# ----------------------------------------------------------------------------- sampled loop
@pytest.mark.parametrize("k_E", K_E)
def test_sampled_bound_is_exact(controllers, pole_set, k_E):
    ctl = controllers[pole_set]
    b = force_gain_bound(ctl, k_E, T=0.01)
    assert b.stable_at_zero and 0 < b.g_max < max_force_gain(ctl, k_E)

    def rho(g):
        return np.max(np.abs(np.linalg.eigvals(sampled_loop_matrix(ctl, k_E, g / k_E, 0.01))))

    assert rho(b.g_max * (1 - 1e-7)) < 1 < rho(b.g_max * (1 + 1e-7))
    assert rho(b.g_max) == pytest.approx(1.0, abs=1e-9)
    # Independent brute force: a scan finds the same first crossing to its resolution.
    grid = np.linspace(0, 1.2 * max_force_gain(ctl, k_E), 2001)
    first = grid[np.argmax([rho(g) >= 1 for g in grid])]
    assert first - (grid[1] - grid[0]) <= b.g_max <= first


def test_sampled_bound_tends_to_the_continuous_one(controllers):
    # The sampled bound approaches the continuous one linearly in T (0.45 % short at 0.1 ms).
    g_c = max_force_gain(controllers[2], 1e4)
    gaps = [1 - max_force_gain(controllers[2], 1e4, T=T) / g_c for T in (1e-3, 1e-4, 1e-5)]
    assert 0 < gaps[2] < gaps[1] < gaps[0]
    assert gaps[1] < 0.005 and gaps[2] < 0.0005
    assert gaps[0] / gaps[1] == pytest.approx(10, rel=0.2) and gaps[1] / gaps[2] == pytest.approx(
        10, rel=0.1
    )


def test_sampled_bounds_at_10_ms_are_below_the_papers(controllers):
    # The report's continuous-time bounds do not hold for its 10 ms controller: every sampled
    # bound is lower (1386 for set #1 at k_E = 1e5, below the k_f k_E = 2000 of Figs. 8, 13).
    expected = {
        (1, 1e3): 13.629,
        (1, 1e4): 132.79,
        (1, 1e5): 1386.12,
        (2, 1e3): 68.281,
        (2, 1e4): 1388.53,
        (2, 1e5): 17320.4,
    }
    for (s, k_E), g in expected.items():
        assert max_force_gain(controllers[s], k_E, T=0.01) == pytest.approx(g, rel=1e-4)
    assert max_force_gain(controllers[1], 1e5, T=0.01) < paper.FIG8.g


def test_analog_integrator_bound_to_scan_tolerance(controllers):
    ctl = controllers[1]
    b = force_gain_bound(ctl, 1e5, T=0.01, integrator="analog")
    assert "Newton" in b.method

    def rho(g):
        M = sampled_loop_matrix(ctl, 1e5, g / 1e5, 0.01, "analog")
        return np.max(np.abs(np.linalg.eigvals(M)))

    assert rho(b.g_max * (1 - 10 * SCAN_RTOL)) < 1 < rho(b.g_max * (1 + 10 * SCAN_RTOL))
    # The analog integrator sits between the forward sum and the continuous-time loop.
    assert max_force_gain(ctl, 1e5, T=0.01) < b.g_max < max_force_gain(ctl, 1e5)


def test_sampled_loop_matrix_matches_a_step_by_step_recursion(controllers):
    # One sample of the forward-rectangle semantics (SPEC), the plant integrated independently
    # by solve_ivp over the sample with the held input (not with the ZOH matrices under test).
    from scipy.integrate import solve_ivp

    ctl = controllers[1]
    k_E, k_f, T = 1e5, 0.02, 0.01
    p = ctl.plant
    x, q = np.array([1e-3, 0.02, 2e-3, -0.01]), 1e-4
    u = ctl.k5 * q - ctl.gains[:4] @ x
    x_i = -k_f * k_E * x[2]  # homogeneous part: x_d = f_d = x_E = 0
    A, B = p.A(k_E), p.B[:, 0]
    sol = solve_ivp(lambda t, y: A @ y + B * u, (0, T), x, method="DOP853", rtol=1e-13, atol=1e-16)
    x_next = sol.y[:, -1]
    q_next = q + T * (x_i - x[2])
    M = sampled_loop_matrix(ctl, k_E, k_f, T)
    np.testing.assert_allclose(
        M @ np.append(x, q), np.append(x_next, q_next), rtol=1e-9, atol=1e-15
    )
    z = force_loop_poles(ctl, k_E, k_f, T=T)
    np.testing.assert_allclose(
        np.sort_complex(z), np.sort_complex(np.linalg.eigvals(M)), rtol=1e-12
    )


def test_no_barrier_means_no_force_loop(controllers):
    # k_E = 0: g = k_f k_E = 0 whatever k_f; both bounds say so, the same way.
    ctl = controllers[1]
    for T in (None, 0.01):
        b = force_gain_bound(ctl, 0.0, T=T)
        assert b.g_max == math.inf and b.stable_at_zero and "force loop is open" in b.method
    with pytest.raises(
        ValueError, match="k_E must be > 0 N/m \\(at k_E = 0 there is no force loop"
    ):
        root_locus(ctl, 0.0)


# ----------------------------------------------------------------------------- root locus
def test_root_locus_is_smooth_and_contains_the_bound(controllers, pole_set):
    ctl = controllers[pole_set]
    rl = root_locus(ctl, 1e5)
    assert rl.gains[0] == 0.0 and rl.gains[-1] == pytest.approx(1.05 * rl.bound.g_max)
    assert np.all(np.diff(rl.gains) > 0)
    assert rl.bound.g_max in rl.gains
    np.testing.assert_allclose(np.sort_complex(rl.roots[0]), np.sort_complex(rl.poles), rtol=1e-9)
    # Smooth: every branch moves by at most 3 % of its magnitude per step (away from breakaway
    # points, where branches meet at right angles).
    step = np.abs(np.diff(rl.roots, axis=0)) / np.maximum(np.abs(rl.roots[:-1]), 1e-9)
    near_break = np.zeros(len(rl.gains) - 1, bool)
    for s in rl.breakaway:
        near_break |= np.any(np.abs(rl.roots[:-1] - s) < 0.05 * abs(s) + 1e-3, axis=1)
    assert np.max(step[~near_break]) <= 0.03 + 1e-12
    # Points agree with the independent state-space eigenvalues.
    for i in (1, len(rl.gains) // 3, len(rl.gains) - 1):
        eig = np.linalg.eigvals(force_loop_matrix(ctl, 1e5, rl.gains[i] / 1e5))
        np.testing.assert_allclose(
            np.sort_complex(rl.roots[i]), np.sort_complex(eig), rtol=1e-7, atol=1e-9
        )


def test_root_locus_resolves_the_near_origin_branch_better_than_root_locus_map(controllers):
    # Pole set #2, k_E = 1e5: poles from -0.00313 to +-j226.
    ctl = controllers[2]
    rl = root_locus(ctl, 1e5)
    slow = np.argmin(np.abs(rl.roots[0]))
    ours = np.count_nonzero(np.abs(rl.roots[:, slow]) < 0.1)
    theirs = control.root_locus_map(forcepos.Go(ctl, 1e5))
    near = np.count_nonzero(np.abs(theirs.loci) < 0.1)
    assert ours >= 30
    assert ours > 5 * max(near, 1)


def test_root_locus_ranges_of_figs_6c_and_7a(controllers):
    # Fig. 6c: "k_f k_E = 0-2100, case 1, k_E = 100,000"; Fig. 7a: "0-80, case 2, k_E = 1,000".
    rl = root_locus(controllers[1], 1e5, 2100.0)
    assert rl.gains[-1] == 2100.0 and np.max(rl.roots[-1].real) > 0
    rl = root_locus(controllers[2], 1e3, 80.0)
    assert rl.gains[-1] == 80.0 and np.max(rl.roots[-1].real) > 0


# ----------------------------------------------------------------------------- steady state
def test_steady_state_combined_eqs_22_to_24():
    # Section 5: delta = 2 mm, k_f k_E = 2000: e_y = delta/(1 + k_f k_E) ~ 0.001 mm (eq. 23).
    ss = steady_state(x_d=0.202, f_d=0.0, x_E=0.2, k_E=1e5, k_f=0.02)
    assert ss.in_contact
    assert ss.e_y == pytest.approx(0.002 / 2001, rel=1e-9)
    assert (
        paper.TEXT["combined: steady-state position error (mm), delta/(1 + k_f k_E)"].how(
            ss.e_y * 1e3
        )
        != "neither"
    )
    assert ss.y == pytest.approx(0.2 + 0.002 / 2001, rel=1e-12)  # eq. (22)
    assert ss.f_e == pytest.approx(1e5 * 0.002 / 2001, rel=1e-9)  # eq. (24)
    # Fig. 10 vs Fig. 8: k_f = 0.002 gives a contact force about 10x larger (eq. 24).
    ss10 = steady_state(x_d=0.202, f_d=0.0, x_E=0.2, k_E=1e5, k_f=0.002)
    assert ss10.f_e / ss.f_e == pytest.approx(2001 / 201, rel=1e-9)
    assert paper.TEXT["Fig. 10 vs Fig. 8: contact force ratio"].how(ss10.f_e / ss.f_e) != "neither"


def test_steady_state_pure_force_eqs_20_21():
    # Section 5: f_d = 100 N: e_f ~ 0.05 N with k_f = 0.02 and ~ 0.5 N with k_f = 0.002 (eq. 21).
    ss = steady_state(x_d=0.0, f_d=100.0, x_E=0.0, k_E=1e5, k_f=0.02)
    assert ss.f_e == pytest.approx(1e5 * 0.02 * 100 / 2001, rel=1e-12)  # eq. (20)
    assert ss.e_f == pytest.approx(100 / 2001, rel=1e-9)  # eq. (21)
    assert round(ss.e_f, 2) == 0.05
    ss = steady_state(x_d=0.0, f_d=100.0, x_E=0.0, k_E=1e5, k_f=0.002)
    assert round(ss.e_f, 1) == 0.5


def test_steady_state_off_the_barrier_is_honest():
    # x_d short of the barrier and no force demand: the loop rests off the barrier at x_d,
    # where eq. (19) would wrongly put it inside the barrier's reach.
    ss = steady_state(x_d=0.198, f_d=0.0, x_E=0.2, k_E=1e5, k_f=0.02)
    assert not ss.in_contact and ss.y == 0.198 and ss.f_e == 0.0
    # A residual force demand f_res (Discussion) keeps it on the barrier: x_d + k_f f_res >= x_E.
    ss = steady_state(x_d=0.198, f_d=1.0, x_E=0.2, k_E=1e5, k_f=0.02)
    assert ss.in_contact  # 0.198 + 0.02 m/N * 1 N = 0.218 m >= 0.2 m
    assert ss.f_e == pytest.approx(1e5 * (0.218 - 0.2) / 2001, rel=1e-9)  # eq. (19)
    ss = steady_state(x_d=0.198, f_d=0.5, x_E=0.2, k_E=1e5, k_f=0.002)
    assert not ss.in_contact and ss.y == pytest.approx(0.199)  # 0.198 + 0.001 < 0.2


# ----------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "call, match",
    [
        (lambda c: open_loop_poles(c, -1.0), "k_E must be >= 0 N/m; got -1.0"),
        (lambda c: open_loop_poles(c, float("nan")), "k_E must be a finite real number"),
        (lambda c: force_loop_poles(c, 1e5, -0.1), "k_f must be >= 0 m/N; got -0.1"),
        (lambda c: force_loop_poles(c, 1e5, float("nan")), "k_f must be a finite real number"),
        (lambda c: max_force_gain(c, -5.0), "k_E must be >= 0"),
        (lambda c: max_force_gain(c, 1e5, T=0.0), "T must be > 0 s; got 0.0"),
        (lambda c: max_force_gain(c, 1e5, T=-0.01), "T must be > 0 s"),
        (lambda c: max_force_gain(c, 1e5, T=float("nan")), "T must be a finite real number"),
        (
            lambda c: max_force_gain(c, 1e5, T=0.01, integrator="trapezoid"),
            "integrator must be one of 'forward', 'analog'; got 'trapezoid'",
        ),
        (
            lambda c: max_force_gain("ctl", 1e5),
            r"controller must be a forcepos.PositionController \(.*\); got str",
        ),
        (lambda c: Go(c, -1.0), "k_E must be >= 0"),
        (lambda c: root_locus(c, 1e5, g_max=-1.0), "g_max must be > 0"),
        (lambda c: root_locus(c, 1e5, max_points=0), "max_points must be an integer >= 2; got 0"),
        (lambda c: root_locus(c, 1e5, max_points=2.5), "max_points must be an integer >= 2"),
        (
            lambda c: force_loop_poles(c, 1e5, 0.02, integrator="analog"),
            "applies to a sampled controller only",
        ),
        (
            lambda c: max_force_gain(c, 1e5, integrator="analog"),
            "applies to a sampled controller only",
        ),
        (
            lambda c: max_force_gain(c, 1e5, T=0.01, integrator="continuous"),
            "integrator must be one of 'forward', 'analog'; got 'continuous' \\('continuous' "
            "names the continuous-time controller, T=None",
        ),
        (
            lambda c: forcepos.closed_loop_polynomial(c.plant, [1.0, 2.0, 3.0]),
            "gains must have shape \\(5,\\); got shape \\(3,\\)",
        ),
        (
            lambda c: forcepos.closed_loop_polynomial(c.plant, [1, 2, 3, 4, float("nan")]),
            "gains must contain only finite numbers",
        ),
        (
            lambda c: forcepos.closed_loop_polynomial(None, c.gains),
            r"plant must be a forcepos.Plant \(.*\); got NoneType",
        ),
        (
            lambda c: steady_state(x_d=float("nan"), f_d=0.0, x_E=0.2, k_E=1e5, k_f=0.02),
            "x_d must be a finite real number",
        ),
        (lambda c: steady_state(x_d=0.2, f_d=0.0, x_E=0.2, k_E=1e5, k_f=-1.0), "k_f must be >= 0"),
    ],
)
def test_bad_input_is_refused(controllers, call, match):
    with pytest.raises(ValueError, match=match):
        call(controllers[1])


def test_the_bound_takes_the_g_term_from_the_loop_matrix(controllers):
    # The exact bound writes M(g) = M0 + g (M1 - M0) with M0, M1 the builder's own matrices at
    # g = 0 and g = 1; for the forward sum that is the matrix at every g, to rounding.
    ctl, k_E, T = controllers[1], 1e5, 0.01
    M0, M1 = forcepos.Loop(ctl, k_E=k_E, T=T).sample_matrices_in_g()
    np.testing.assert_array_equal(M0, sampled_loop_matrix(ctl, k_E, 0.0, T))
    for k_f in (0.002, 0.02):
        M = sampled_loop_matrix(ctl, k_E, k_f, T)
        affine = M0 + k_f * k_E * (M1 - M0)
        np.testing.assert_allclose(M, affine, rtol=1e-15, atol=1e-15 * np.abs(M).max())


def test_root_locus_poles_are_the_open_loop_poles(controllers):
    for ctl in controllers.values():
        rl = root_locus(ctl, 1e4)
        np.testing.assert_array_equal(rl.poles, open_loop_poles(ctl, 1e4))

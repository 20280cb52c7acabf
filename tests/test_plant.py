"""Tests of forcepos.plant: the plant's parameters, state-space matrices and polynomials."""

import math

import numpy as np
import pytest
from reference import A_z as report_A_z
from reference import B_z, C_z, D_z, spec_A
from scipy.integrate import solve_ivp

from forcepos import Plant, design_position_controller
from forcepos.linalg import zoh
from forcepos.loop import Loop
from forcepos.study import paper


def test_defaults_are_the_reports_values():
    # Report, section 5: m_r = 20 kg, m_e = 2 kg, c_r = 500 N s/m, c_s = 5 N s/m, k_s = 3000 N/m.
    p = Plant()
    assert (p.m_r, p.m_e, p.c_r, p.c_s, p.k_s) == (20.0, 2.0, 500.0, 5.0, 3000.0)


def test_plant_is_frozen():
    with pytest.raises(AttributeError):
        Plant().m_r = 3.0


def test_state_matrix_matches_eq_1():
    p = Plant()
    k_E = 1e5
    expected = np.array(
        [
            [0, 1, 0, 0],
            [-3000 / 20, -505 / 20, 3000 / 20, 5 / 20],
            [0, 0, 0, 1],
            [3000 / 2, 5 / 2, -(3000 + 1e5) / 2, -5 / 2],
        ]
    )
    np.testing.assert_array_equal(p.A(k_E), expected)
    np.testing.assert_array_equal(p.A_c(k_E), expected)
    np.testing.assert_array_equal(p.A_u, p.A(0.0))
    np.testing.assert_array_equal(p.B.ravel(), [0, 1 / 20, 0, 0])
    np.testing.assert_array_equal(p.C.ravel(), [0, 0, 1, 0])
    np.testing.assert_array_equal(p.D.ravel(), [0, 0, 0, 1 / 2])


def test_augmented_matrices_eq_7_and_11():
    # the tests' oracle of the report's integral-augmented system (z5 = integral of x_e), built
    # from SPEC's A (the library has no z5 form): the plant's A, B, D with the z5 row
    p = Plant()
    np.testing.assert_array_equal(spec_A(p, 1e4), p.A(1e4))
    Az = report_A_z(p, 1e4)
    np.testing.assert_array_equal(Az[:4, :4], p.A(1e4))
    np.testing.assert_array_equal(Az[4], [0, 0, 1, 0, 0])
    np.testing.assert_array_equal(Az[:, 4], 0)
    np.testing.assert_array_equal(B_z(p).ravel(), [0, 1 / 20, 0, 0, 0])
    np.testing.assert_array_equal(C_z().ravel(), [0, 0, 1, 0, 0])
    np.testing.assert_array_equal(D_z(p).ravel(), [0, 0, 0, 1 / 2, 0])
    np.testing.assert_array_equal(B_z(p)[:4], p.B)
    np.testing.assert_array_equal(D_z(p)[:4], p.D)


@pytest.mark.parametrize("k_E", [0.0, 1e3, 1e4, 1e5])
def test_polynomials_match_the_state_space(k_E):
    p = Plant()
    pp = p.polynomials(k_E)
    # det = m_r m_e det(sI - A): compare with the characteristic polynomial from eigenvalues.
    np.testing.assert_allclose(
        pp.det / (p.m_r * p.m_e), np.poly(p.A(k_E)).real, rtol=1e-10, atol=1e-9
    )
    # Transfer functions evaluated directly, C (sI - A)^-1 B, at a few complex frequencies.
    for s in (0.3 + 2j, 5j, -1 + 40j, 200j):
        resolvent = np.linalg.solve(s * np.eye(4) - p.A(k_E), np.eye(4))
        det = np.polyval(pp.det, s)
        assert resolvent[2] @ p.B[:, 0] == pytest.approx(np.polyval(pp.n, s) / det, rel=1e-10)
        assert resolvent[0] @ p.B[:, 0] == pytest.approx(np.polyval(pp.a_e, s) / det, rel=1e-10)
        assert resolvent[2] @ p.D[:, 0] * p.m_e == pytest.approx(
            np.polyval(pp.a_r, s) / det * p.m_e, rel=1e-10
        )


def test_free_plant_has_a_rigid_body_mode_and_contact_removes_it():
    p = Plant()
    assert np.min(np.abs(p.eigenvalues(0.0))) == pytest.approx(0.0, abs=1e-12)
    # In contact with k_E = 1e5 N/m the end effector rings at about sqrt((k_s + k_E)/m_e).
    eig = p.eigenvalues(1e5)
    assert np.max(eig.imag) == pytest.approx(math.sqrt(103000 / 2), rel=0.01)
    assert np.all(eig.real < 0)


def test_zoh_matches_an_independent_integration():
    p = Plant()
    k_E, T, u, w = 1e5, 0.01, 3.0, 1e5 * 0.2
    Phi, Gammas = zoh(p.A(k_E), np.hstack([p.B, p.D]), T)
    Gamma, Gamma_D = Gammas[:, :1], Gammas[:, 1:]
    x0 = np.array([0.1, -0.2, 0.2, 0.5])
    A, B, D = p.A(k_E), p.B[:, 0], p.D[:, 0]
    ref = solve_ivp(
        lambda t, x: A @ x + B * u + D * w, (0, T), x0, method="DOP853", rtol=1e-12, atol=1e-14
    )
    np.testing.assert_allclose(
        Phi @ x0 + Gamma[:, 0] * u + Gamma_D[:, 0] * w, ref.y[:, -1], rtol=1e-9, atol=1e-12
    )


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"m_r": 0.0}, "m_r must be > 0 kg; got 0.0"),
        ({"m_r": -1.0}, "m_r must be > 0"),
        ({"m_e": float("inf")}, "m_e must be a finite real number"),
        ({"m_e": float("nan")}, "m_e must be a finite real number"),
        ({"c_r": -0.1}, "c_r must be >= 0 N s/m"),
        ({"c_s": -5.0}, "c_s must be >= 0"),
        ({"k_s": -1.0}, "k_s must be >= 0 N/m"),
        ({"k_s": float("nan")}, "k_s must be a finite real number"),
        ({"m_r": "20"}, "m_r must be a finite real number; got '20'"),
        ({"c_s": True}, "c_s must be a finite real number"),
    ],
)
def test_bad_plant_parameters_are_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Plant(**kwargs)


@pytest.mark.parametrize("k_E", [-1.0, float("nan"), float("inf")])
def test_bad_barrier_stiffness_is_refused(k_E):
    with pytest.raises(ValueError, match="k_E"):
        Plant().A(k_E)


def test_bad_sampling_period_is_refused():
    ctl = design_position_controller(Plant(), paper.POLE_SETS[1])
    with pytest.raises(ValueError, match="T must be > 0 s"):
        Loop(ctl, k_E=1e5, T=0.0)
    with pytest.raises(ValueError, match="T must be > 0 s"):
        Loop(ctl, k_E=1e5).sampled(0.0)


def test_modes_free_and_in_contact():
    p = Plant()
    free = p.modes(0.0)
    assert [m.kind for m in free] == ["rigid body", "real", "oscillatory"]
    assert free[1].omega_n == pytest.approx(23.307, abs=1e-3)
    assert free[2].omega_n == pytest.approx(40.112, abs=1e-3) and free[2].zeta == pytest.approx(
        0.0554, abs=1e-4
    )
    contact = p.modes(1e5)
    assert [m.kind for m in contact] == ["real", "real", "oscillatory"]
    # the ringing stiffens like sqrt((k_s + k_E)/m_e) (the robot side adds a little)
    assert contact[-1].omega_n == pytest.approx(226.94, abs=0.01)
    for m in contact:
        lam = m.eigenvalue
        assert abs(np.linalg.det(lam * np.eye(4) - p.A(1e5))) < 1e-6 * max(1.0, abs(lam)) ** 4


def test_mode_magnitudes_are_the_eigenvalues_of_A():
    from reference import spec_A

    plant = Plant()
    k_E = np.array([1e2, 1e3, 1e4, 1e5, 1e6])
    got = plant.mode_magnitudes(k_E)
    assert got.shape == (3, 5)
    for i, k in enumerate(k_E):
        eig = np.linalg.eigvals(spec_A(plant, k))
        real = np.sort(np.abs(eig[np.abs(eig.imag) < 1e-9].real))
        pair = np.abs(eig[eig.imag > 1e-9])
        np.testing.assert_allclose(got[:, i], [*real, *pair], rtol=1e-12)
    # k_E = 1e5: the overdamped robot pair -8.93 and -16.3 1/s, the contact mode 226.94 rad/s.
    assert plant.mode_magnitudes(1e5) == pytest.approx([8.9337, 16.3002, 226.9436], abs=1e-4)
    with pytest.raises(ValueError, match="k_E must be finite and >= 0 N/m"):
        plant.mode_magnitudes([1e3, -1.0])

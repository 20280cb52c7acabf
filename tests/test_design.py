"""Tests of forcepos.design: pole placement with integral action (eqs. 7-10)."""

import control
import numpy as np
import pytest
from reference import A_cl, A_z, B_z
from scipy.optimize import linear_sum_assignment

from forcepos import Plant, design_position_controller
from forcepos.controller import PositionController
from forcepos.design import free_motion_matrix
from forcepos.loop import Loop
from forcepos.reduction import closed_loop_polynomial
from forcepos.study import paper


@pytest.mark.parametrize(
    "pole_set, printed",
    [
        # Report, section 5, pole set #1: k = -356.1, 765, 1827.1, -1002.5, 3024.
        (1, [-356.1, 765.0, 1827.1, -1002.5, 3024.0]),
        # Report, section 5, pole set #2: k = 12276, 1065, -10881, -1211.3, 1600.
        (2, [12276.0, 1065.0, -10881.0, -1211.3, 1600.0]),
    ],
)
def test_gains_reproduce_section_5(pole_set, printed):
    ctl = design_position_controller(Plant(), paper.POLE_SETS[pole_set])
    decimals = [1 if p != round(p) else 0 for p in printed]
    assert [round(k, d) for k, d in zip(ctl.gains, decimals)] == printed
    # The printed values are the rounded ones (to their last digit).
    np.testing.assert_allclose(ctl.gains, printed, atol=0.5)


def test_gains_agree_with_python_control_place(pole_set):
    # Independent computation: python-control's place (Tits-Yang) on the augmented system.
    p = Plant()
    poles = paper.POLE_SETS[pole_set]
    ctl = design_position_controller(p, poles)
    K = control.place(A_z(p, 0.0), B_z(p), poles)
    np.testing.assert_allclose(ctl.gains, K.ravel(), rtol=1e-9)


def test_controller_holds_plant_poles_gains(pole_set):
    p = Plant()
    ctl = design_position_controller(p, paper.POLE_SETS[pole_set])
    assert ctl.plant is p
    np.testing.assert_array_equal(ctl.poles, paper.POLE_SETS[pole_set])
    assert isinstance(ctl.gains, np.ndarray) and ctl.gains.shape == (5,)
    assert ctl.k5 == ctl.gains[4]
    with pytest.raises(ValueError):
        ctl.gains[0] = 1.0  # read-only
    assert ctl.placement_error < 1e-10
    assert "PositionController(poles=[-" in repr(ctl)


@pytest.mark.parametrize(
    "poles",
    [
        [-10.0] * 5,  # five-fold repeated: control.place refuses this
        [-3.0, -3.0, -7.0, -7.0, -12.0],
        [-2 + 3j, -2 - 3j, -2 + 3j, -2 - 3j, -6.0],  # a repeated complex pair
        [-1.0, -1.0, -1.0, -50.0, -50.0],
    ],
)
def test_repeated_poles_are_placed(poles):
    p = Plant()
    with pytest.raises(ValueError):  # the library this replaces, for the record
        control.place(A_z(p, 0.0), B_z(p), poles)
    ctl = design_position_controller(p, poles)
    # The characteristic polynomial is what a repeated pole pins down well.
    np.testing.assert_allclose(
        closed_loop_polynomial(p, ctl.gains, 0.0), np.poly(poles).real, rtol=1e-10
    )
    np.testing.assert_allclose(np.poly(A_cl(ctl, 0.0)).real, np.poly(poles).real, rtol=1e-6)
    eig = np.linalg.eigvals(A_cl(ctl, 0.0))
    rows, cols = linear_sum_assignment(np.abs(np.asarray(poles)[:, None] - eig[None, :]))
    # A pole of multiplicity m is determined to about eps**(1/m): 2e-2 relative covers m = 5.
    np.testing.assert_allclose(eig[cols], np.asarray(poles, complex)[rows], rtol=2e-2)


def test_complex_poles_in_any_order_and_with_rounding_noise():
    p = Plant()
    ctl = design_position_controller(p, [-4 - 2j, -9, -4 + 2j, -15 + 1e-15j, -20])
    assert ctl.poles.dtype == complex
    assert -15 in ctl.poles.real
    np.testing.assert_allclose(
        np.sort_complex(np.linalg.eigvals(A_cl(ctl))), np.sort_complex(ctl.poles), rtol=1e-9
    )


def test_from_gains_wraps_printed_gains():
    # The printed (rounded) gains of set #1 do not quite place the requested poles: rounding k1
    # by 0.04 and k4 by 0.045 moves -18 to -16.97 and -20 to -20.46 (eigenvalues of the matrix).
    ctl = PositionController.from_gains(Plant(), [-356.1, 765, 1827.1, -1002.5, 3024])
    np.testing.assert_allclose(
        np.sort(ctl.poles.real), np.sort(np.linalg.eigvals(A_cl(ctl)).real), rtol=1e-9
    )
    np.testing.assert_allclose(
        np.sort(ctl.poles.real), [-20.4578, -16.9699, -14.6789, -8.8836, -5.0098], atol=1e-4
    )


@pytest.mark.parametrize(
    "poles, match",
    [
        ([-1, -2, -3], "exactly 5 poles .* got 3"),
        ([-1, -2, -3, -4, -5, -6], "exactly 5 poles .* got 6"),
        ([], "exactly 5 poles"),
        (-3.0, "exactly 5 poles .* got 1"),
        ([-1, -2, -3, -4, float("nan")], "finite"),
        ([-1, -2, -3, -4, float("-inf")], "finite"),
        ([-1, -2, -3, -4, 0.5], "open left half-plane .* 0.5 in the right half-plane"),
        ([-1, -2, -3, -4, 0.0], "open left half-plane .* on the imaginary axis"),
        ([-1, -2, -3, 2j, -2j], "open left half-plane .* on the imaginary axis"),
        ([-1, -2, -3, -4, -1 + 2j], "conjugate .* -1\\+2j has no conjugate partner"),
        ([-1, -2, -3, -1 + 2j, -1 - 2.1j], "conjugate"),
        (["a", -2, -3, -4, -5], "5 real or complex numbers"),
        ([[-1, -2], [-3, -4]], "exactly 5 poles"),
    ],
)
def test_bad_poles_are_refused(poles, match):
    with pytest.raises(ValueError, match=match):
        design_position_controller(Plant(), poles)


def test_bad_plant_argument_and_uncontrollable_plant():
    with pytest.raises(ValueError, match=r"plant must be a forcepos.Plant \(.*\); got dict"):
        design_position_controller({"m_r": 20}, [-1, -2, -3, -4, -5])
    with pytest.raises(ValueError, match="k_s must be > 0 to design"):
        design_position_controller(Plant(k_s=0.0), [-1, -2, -3, -4, -5])


def test_ill_conditioned_placement_says_so():
    # Poles a hundred times faster than the plant: rounding alone moves the eigenvalues of the
    # closed loop by more than can be verified, and the error says so instead of returning gains.
    with pytest.raises(
        ValueError,
        match="too ill-conditioned to verify: rounding alone .* moves the closed-loop poles near -4000 by up to",
    ):
        design_position_controller(Plant(), [-1e3, -2e3, -3e3, -4e3, -5e3])


def test_repeated_poles_are_verified_through_their_mean():
    # Five poles at -1: individually only good to about 1 % (an m-fold pole moves like the m-th
    # root of a perturbation), but their mean, the trace of A_cl / 5, is exact to rounding.
    ctl = design_position_controller(Plant(), [-1.0] * 5)
    eig = np.linalg.eigvals(A_cl(ctl))
    assert 1e-4 < ctl.placement_error < 0.05
    assert np.mean(eig) == pytest.approx(-1.0, abs=1e-10)


def test_every_entry_point_refuses_a_non_plant_alike():
    gains = [-356.1, 765, 1827.1, -1002.5, 3024]
    for call in (
        lambda: design_position_controller("plant", [-1, -2, -3, -4, -5]),
        lambda: PositionController.from_gains("plant", gains),
        lambda: closed_loop_polynomial("plant", gains),
    ):
        with pytest.raises(
            ValueError, match=r"^plant must be a forcepos.Plant \(.*\); got str \('plant'\)$"
        ):
            call()


def test_a_cl_is_the_matrix_the_placement_was_verified_on():
    ctl = design_position_controller(Plant(), paper.POLE_SETS[1])
    eig = np.sort_complex(np.linalg.eigvals(free_motion_matrix(ctl)))
    deviation = np.abs(eig - np.sort_complex(ctl.poles.astype(complex))) / np.abs(ctl.poles).max()
    assert np.max(deviation) <= 1e-8 and ctl.placement_error <= 1e-8
    # the report's A_z(k_E) - B_z k^T (eqs. 10, 11), written out: the loop's matrix with the
    # sign of its integral state flipped (q = -z5), free and in contact
    np.testing.assert_array_equal(free_motion_matrix(ctl), A_cl(ctl, 0.0))
    S = np.diag([1.0, 1.0, 1.0, 1.0, -1.0])
    np.testing.assert_array_equal(S @ Loop(ctl, k_E=1e5).closed_loop_matrix() @ S, A_cl(ctl, 1e5))

"""Tests of the discrete-time position controller design (``design_position_controller(..., T=)``).

The oracle is written here from SPEC: the free-motion sample matrix of the zero-order-hold
plant (scipy's ``expm`` of ``[[A, B], [0, 0]] T``), the forward-rectangle integral and the law
of eq. (9) (``reference.spec_sample_matrix`` at ``k_E = 0``, ``g = 0``).
"""

import warnings

import numpy as np
import pytest
from reference import spec_sample_matrix
from scipy.optimize import linear_sum_assignment

import forcepos
from forcepos import Plant, design_position_controller
from forcepos.controller import ControllerPeriodWarning
from forcepos.design import PLACEMENT_RTOL
from forcepos.study import paper

POLES = {
    "set1": [-5, -9, -14, -18, -20],  # report, section 5
    "set2": [-2, -4, -20, -25, -30],
    "pairs": [-6 + 8j, -6 - 8j, -14, -18 - 30j, -18 + 30j],  # two complex-conjugate pairs
}


def matched(a, b):
    """``b`` reordered to match ``a`` by least total distance."""
    rows, cols = linear_sum_assignment(np.abs(a[:, None] - b[None, :]))
    return b[cols[np.argsort(rows)]]


@pytest.mark.parametrize("name", POLES)
@pytest.mark.parametrize("T", [0.05, 0.01, 1e-3])
def test_the_sampled_free_motion_eigenvalues_are_exp_pT(name, T):
    poles = np.asarray(POLES[name], dtype=complex)
    ctl = design_position_controller(Plant(), POLES[name], T=T)
    assert ctl.T == T
    z = np.exp(poles * T)
    eig = matched(z, np.linalg.eigvals(spec_sample_matrix(ctl, 0.0, 0.0, T)))
    # the stated tolerance: T max(1, |(z - 1)/T|) PLACEMENT_RTOL
    tolerance = T * np.maximum(1.0, np.abs((z - 1.0) / T)) * PLACEMENT_RTOL
    assert np.all(np.abs(eig - z) <= tolerance)
    assert ctl.placement_error <= PLACEMENT_RTOL


def test_the_discrete_gains_tend_to_the_continuous_ones_as_T_goes_to_0():
    for poles in POLES.values():
        analog = design_position_controller(Plant(), poles).gains
        error = [
            np.linalg.norm(design_position_controller(Plant(), poles, T=T).gains - analog)
            / np.linalg.norm(analog)
            for T in (1e-3, 1e-4, 1e-5)
        ]
        assert error[2] < 3e-3
        # first order in T: a tenth of T, a tenth of the difference
        assert 8.0 < error[0] / error[1] < 12.0 and 8.0 < error[1] / error[2] < 12.0


def test_a_discrete_design_differs_from_the_continuous_one_at_the_reports_period():
    # at 10 ms the continuous design's sampled free-motion poles are not exp(p T)
    ctl = paper.controller(1)
    z = np.exp(np.asarray(ctl.poles, complex) * paper.T)
    eig = matched(z, np.linalg.eigvals(spec_sample_matrix(ctl, 0.0, 0.0, paper.T)))
    assert np.max(np.abs(eig - z)) > 1e-3
    assert ctl.T is None


@pytest.mark.parametrize(
    "poles, T, message",
    [
        (POLES["set1"], 0.0, "T must be > 0 s; got 0.0"),
        (POLES["set1"], -0.01, "T must be > 0 s; got -0.01"),
        (POLES["set1"], 2.0, "T"),  # outside the envelope (1e-5 to 1 s)
        (POLES["set1"], "0.01", "T must be a finite real number"),
        ([-5, -1 + 400j, -1 - 400j, -18, -20], 0.01, "beyond the Nyquist frequency"),
        ([-1e-17 + 1j, -1e-17 - 1j, -14, -18, -20], 0.01, "not inside the unit circle"),
        ([-5, -9, 14, -18, -20], 0.01, "open left half-plane"),
    ],
)
def test_bad_discrete_designs_are_refused(poles, T, message):
    with pytest.raises(ValueError, match=message):
        design_position_controller(Plant(), poles, T=T)


def test_a_discrete_design_run_at_another_period_warns():
    ctl = design_position_controller(Plant(), POLES["set2"], T=paper.T)
    assert "T=0.01 s" in repr(ctl)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # at its own period: no warning
        bound = forcepos.force_gain_bound(ctl, 1e5, T=paper.T)
        forcepos.Go(ctl, 1e5)  # the continuous-time transfer functions are what they are
        forcepos.force_gain_bound(paper.controller(2), 1e5, T=0.02)  # a continuous design
    assert 0.0 < bound.g_max < forcepos.max_force_gain(paper.controller(2), 1e5, T=paper.T)
    with pytest.warns(ControllerPeriodWarning, match="designed for T = 0.01 s .* at T = 0.02 s"):
        forcepos.force_gain_bound(ctl, 1e5, T=0.02)
    with pytest.warns(ControllerPeriodWarning, match="as a continuous-time controller"):
        forcepos.stability(ctl, 1e5, 0.001)
    with pytest.warns(ControllerPeriodWarning, match="at T = 0.005 s") as record:
        forcepos.simulate(ctl, **{**paper.FIG9, "T": 0.005, "t_end": 0.05})
    assert record[0].filename == __file__  # points at the caller

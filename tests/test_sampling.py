"""Tests of forcepos.sampling: the bound against T, the period each figure needs, the delay cost.

Oracles: the spectral radius of SPEC's sampled loop written by hand (tests/reference.py's
``spec_sample_matrix``, from the plant of eqs. 1-6, its zero-order hold and the forward sum),
the continuous bound of the report's tables (its printed, truncated values), and the exact
simulation's bouncing.
"""

import numpy as np
import pytest
from reference import spec_sample_matrix

import forcepos
from forcepos import sampling
from forcepos.study import digital, paper


def radius(ctl, k_E, g, T):
    return float(np.max(np.abs(np.linalg.eigvals(spec_sample_matrix(ctl, k_E, g, T)))))


@pytest.mark.parametrize("k_E", paper.K_E_VALUES)
def test_the_sampled_bound_tends_to_the_continuous_one_as_T_goes_to_zero(pole_set, k_E):
    periods = np.array([1e-2, 1e-3, 1e-4, 1e-5])
    sw = sampling.bound_against_period(paper.controller(pole_set), k_E, periods)
    printed = paper.MAX_G[(pole_set, k_E)]
    gap = np.abs(sw.g_max / sw.g_max_continuous - 1.0)
    assert np.all(np.diff(gap) < 0)  # closer at every decade
    assert gap[-1] < 1e-3  # within 0.1 % at 10 us
    assert gap[-1] < gap[-2] / 5  # and converging (about linearly in T)
    assert printed.truncated(sw.g_max_continuous) == printed.value  # the tables, truncated


@pytest.mark.slow
def test_the_analog_integrator_bound_tends_to_the_continuous_one_too():
    sw = sampling.bound_against_period(paper.controller(1), 1e5, [1e-2, 1e-4], "analog")
    gap = np.abs(sw.g_max / sw.g_max_continuous - 1.0)
    assert gap[1] < gap[0] and gap[1] < 2e-3


@pytest.mark.parametrize("fig", [8, 9, 10, 13, 14, 15])
def test_each_figure_is_stable_below_its_period_and_unstable_above(fig):
    sc = paper.SCENARIOS[fig]
    lim = sampling.stabilizing_period(sc.controller(), sc.k_E, sc.k_f, T=sc.T)
    ctl = sc.controller()
    below, above = lim.T_max * (1 - 1e-6), lim.T_max * (1 + 1e-6)
    assert radius(ctl, sc.k_E, sc.g, below) < 1.0 < radius(ctl, sc.k_E, sc.g, above)
    assert lim.stable_at_nominal == (radius(ctl, sc.k_E, sc.g, paper.T) < 1.0)
    assert lim.stable_at_nominal == (lim.T_max > paper.T)


@pytest.mark.parametrize("fig", [11, 12])
def test_figures_above_the_continuous_bound_are_stable_at_no_period(fig):
    lim = digital.period_limit(paper.SCENARIOS[fig])
    assert lim.T_max == 0.0 and lim.g > lim.g_max_continuous
    assert "no sampling period" in lim.describe()


def test_the_figures_periods():
    """Figs. 8 and 13 (k_f k_E = 2000 on set #1) need T < 0.43 ms; Figs. 9 and 14 stay stable
    up to 39 ms, 10 and 15 up to 64 ms."""
    T = {f: digital.period_limit(paper.SCENARIOS[f]).T_max for f in (8, 9, 10, 13)}
    assert T[8] == T[13] and 4.2e-4 < T[8] < 4.3e-4
    assert 0.039 < T[9] < 0.0391 and 0.0639 < T[10] < 0.064


@pytest.mark.parametrize("fig", [8, 9, 12, 14])
def test_short_runs_confirm_the_verdicts(fig):
    check = digital.confirm(paper.SCENARIOS[fig], paper.T, t_end=10.0)
    assert check.agrees
    assert check.stable == paper.stable_sampled(paper.SCENARIOS[fig])


def test_delay_cost_is_the_delayed_bound():
    cost = sampling.delay_cost(paper.controller(1), 1e5, paper.T, delays=(0, 1))
    assert cost.g_max[0] == paper.bound(1, 1e5, paper.T).g_max
    delayed = forcepos.force_gain_bound(paper.controller(1), 1e5, T=paper.T, delay=1)
    assert cost.g_max[1] == delayed.g_max
    assert 0.0 < cost.loss[1] < 1.0


def test_refusals_name_the_argument():
    with pytest.raises(ValueError, match="controller"):
        sampling.bound_against_period(3, 1e5)
    with pytest.raises(ValueError, match="integrator"):
        sampling.bound_against_period(paper.controller(1), 1e5, integrator="tustin")
    with pytest.raises(ValueError, match="setting"):
        sampling.confirm(paper.controller(1), "Fig. 8", paper.T)

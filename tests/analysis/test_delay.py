"""Tests of a one-sample computation delay (``delay=1``): bounds, poles, verdicts and runs.

The oracles are written here from SPEC's equations: the plant ``A(k_E)``, ``B``, ``D`` of
eqs. (1)-(6), its zero-order hold by scipy's ``expm``, the law ``u = k5 q - k.x`` (eq. 9), the
forward-rectangle integral ``q[k+1] = q[k] + T (x_i[k] - x_e[k])`` and the delay's state (the
command computed at ``t_k`` waits one sample and is applied over ``[t_(k+1), t_(k+2))``).
"""

import numpy as np
import pytest
from reference import spec_A
from scipy.linalg import expm

import forcepos
from forcepos.designs import force_gain_bounds
from forcepos.study import paper

T = paper.T  # 10 ms, section 5


def zoh(plant, k_E, x_E=0.0, period=T):
    """``(Phi, Gamma, c)``: ``x[k+1] = Phi x[k] + Gamma u[k] + c`` for a held ``u`` in a contact
    mode (``k_E = 0``: free motion), from ``expm([[A, B, D k_E x_E], [0, 0, 0], [0, 0, 0]] T)``."""
    F = np.zeros((6, 6))
    F[:4, :4] = spec_A(plant, k_E)
    F[1, 4] = 1.0 / plant.m_r  # B
    F[3, 5] = k_E * x_E / plant.m_e  # D k_E x_E
    E = expm(F * period)
    return E[:4, :4], E[:4, 4], E[:4, 5]


def delayed_sample_matrix(ctl, k_E, g, delay=1, period=T):
    """The delayed loop's sample matrix in permanent contact, state ``[x, q, p_1 .. p_d]`` by
    hand (set points and ``x_E`` zero, so ``x_i = -g x_e``; ``p_i`` the command applied ``i``
    samples from now): ``x+ = Phi x + Gamma p_1``, ``q+ = q - T (1 + g) x_e``,
    ``p_i+ = p_(i+1)``, ``p_d+ = k5 q - k_1..4 x`` (for one sample, ``p_1`` is ``u_next``)."""
    Phi, Gamma, _ = zoh(ctl.plant, k_E, period=period)
    k = np.asarray(ctl.gains)
    n = 5 + delay
    M = np.zeros((n, n))
    M[:4, :4] = Phi
    M[:4, 5] = Gamma
    M[4, 2] = -period * (1.0 + g)
    M[4, 4] = 1.0
    M[np.arange(5, n - 1), np.arange(6, n)] = 1.0  # the command moves one sample closer
    M[n - 1, :4] = -k[:4]
    M[n - 1, 4] = k[4]
    return M


def radius(M):
    return float(np.max(np.abs(np.linalg.eigvals(M))))


@pytest.fixture(params=[1, 2], ids=["set1", "set2"])
def ctl(request):
    return paper.controller(request.param)


@pytest.mark.parametrize("k_E", [1e3, 1e4, 1e5])
def test_the_delayed_sampled_bound_is_where_the_hand_written_loop_goes_unstable(ctl, k_E):
    bound = forcepos.force_gain_bound(ctl, k_E, T=T, delay=1)
    g = bound.g_max
    assert bound.stable_at_zero and 0.0 < g < np.inf
    assert radius(delayed_sample_matrix(ctl, k_E, g * (1 - 1e-6))) < 1.0
    assert radius(delayed_sample_matrix(ctl, k_E, g * (1 + 1e-6))) > 1.0
    assert forcepos.max_force_gain(ctl, k_E, T=T, delay=1) == g
    # one sample of delay costs stability margin: the bound is below the undelayed one
    assert g < forcepos.max_force_gain(ctl, k_E, T=T)


@pytest.mark.parametrize("k_E", [1e3, 1e5])
def test_delayed_poles_and_verdicts_are_the_hand_written_loops(ctl, k_E):
    g = 0.5 * forcepos.max_force_gain(ctl, k_E, T=T, delay=1)
    M = delayed_sample_matrix(ctl, k_E, g)
    poles = forcepos.force_loop_poles(ctl, k_E, g / k_E, T=T, delay=1)
    np.testing.assert_allclose(
        np.sort_complex(poles), np.sort_complex(np.linalg.eigvals(M)), rtol=1e-10, atol=1e-12
    )
    assert forcepos.stability(ctl, k_E, g / k_E, T=T, delay=1).stable
    assert not forcepos.stability(ctl, k_E, 2.5 * g / k_E, T=T, delay=1).stable
    assert radius(delayed_sample_matrix(ctl, k_E, 2.5 * g)) > 1.0


def hand_run(ctl, *, k_E, k_f, x_E, x_d, f_d, n, x0, contact):
    """The delayed run's samples by hand in one contact mode (the test checks it stays there):
    ``f_e[k] = k_E (x_e[k] - x_E)`` in contact, ``x_i[k] = x_d + k_f (f_d - f_e[k])``,
    ``u_cmd[k] = k5 q[k] - k.x[k]``, ``q[k+1] = q[k] + T (x_i[k] - x_e[k])``, the applied
    ``u[k] = u_cmd[k-1]`` (0 at the start), ``x[k+1] = Phi x[k] + Gamma u[k] (+ c in contact)``."""
    Phi, Gamma, c = zoh(ctl.plant, k_E if contact else 0.0, x_E)
    k = np.asarray(ctl.gains)
    x, q, pending = np.asarray(x0, dtype=float), 0.0, 0.0
    xs, qs, us = [], [], []
    for _ in range(n + 1):
        f_e = k_E * (x[2] - x_E) if contact else 0.0
        x_i = x_d + k_f * (f_d - f_e)
        u_cmd = k[4] * q - k[:4] @ x
        xs.append(x), qs.append(q), us.append(pending)
        x = Phi @ x + Gamma * pending + c
        q = q + T * (x_i - xs[-1][2])
        pending = u_cmd
    return np.array(xs), np.array(qs), np.array(us)


@pytest.mark.parametrize(
    "setting, contact",
    [
        # free motion: the barrier 1 m away, a 5 cm step of the set point (stable in free motion)
        (dict(k_E=1e5, k_f=0.02, x_E=1.0, x_d=0.05, f_d=0.0, x0=[0, 0, 0, 0]), False),
        # permanent contact: pressed 1 mm into a soft barrier, asked for 50 N
        (dict(k_E=1e3, k_f=0.002, x_E=0.0, x_d=0.0, f_d=50.0, x0=[1e-3, 0, 1e-3, 0]), True),
    ],
    ids=["free", "contact"],
)
def test_a_delayed_run_is_the_hand_written_recursion(setting, contact):
    ctl = paper.controller(1)
    n = 300  # 3 s
    run = forcepos.simulate(ctl, **setting, T=T, t_end=n * T, delay=1)
    xs, qs, us = hand_run(ctl, **setting, n=n, contact=contact)
    assert len(run.contact_times) == 0  # one mode throughout, as the recursion assumes
    assert np.all((xs[:, 2] >= setting["x_E"]) == contact)
    scale = np.max(np.abs(xs), axis=0)
    np.testing.assert_allclose(run.x, xs, rtol=1e-12, atol=1e-12 * np.max(scale))
    np.testing.assert_allclose(run.q, qs, rtol=1e-12, atol=1e-12 * np.max(np.abs(qs)))
    np.testing.assert_allclose(run.u, us, rtol=1e-12, atol=1e-12 * np.max(np.abs(us)))
    # nothing is applied over the first sample; over the second, the command computed at t_0
    assert run.u[0] == 0.0
    assert run.u[1] == pytest.approx(
        -ctl.gains[:4] @ np.asarray(setting["x0"]), rel=1e-12, abs=1e-12
    )


def test_a_delay_without_a_sampling_period_is_refused():
    ctl = paper.controller(1)
    msg = "delay = 1 samples applies to a sampled controller only; give T"
    with pytest.raises(ValueError, match=msg):
        forcepos.force_gain_bound(ctl, 1e5, delay=1)
    with pytest.raises(ValueError, match=msg):
        forcepos.stability(ctl, 1e5, 0.02, delay=1)
    with pytest.raises(ValueError, match=msg):
        forcepos.force_loop_poles(ctl, 1e5, 0.02, delay=1)
    with pytest.raises(ValueError, match=msg):
        forcepos.simulate(ctl, **{**paper.FIG8, "T": None}, delay=1)


# Long delays inside the envelope (delay <= 100 samples, T >= 10 us): the sample matrix has
# 5 + delay states and its characteristic polynomial in z degree 5 + delay, whose coefficients
# overflowed (LinAlgError from LAPACK before the Tustin variable was nu = tan(theta/2)).
LONG_DELAYS = [
    # (pole set, k_E (N/m), T (s), delay (samples))
    (1, 1e5, 1e-3, 50),
    (2, 1e5, 1e-3, 50),
    (1, 1e5, 1e-5, 30),
    (2, 1e5, 1e-5, 30),
    (1, 1e3, 1e-5, 40),
    (2, 1e5, 1e-5, 100),
    (1, 1e10, 1e-5, 100),
    (1, 1e5, 0.01, 100),
    (2, 1e6, 1.0, 100),
]


@pytest.mark.parametrize(
    "pole_set, k_E, period, delay",
    LONG_DELAYS,
    ids=[f"set{c[0]}-kE{c[1]:g}-T{c[2]:g}-d{c[3]}" for c in LONG_DELAYS],
)
def test_bounds_with_long_delays_are_where_the_hand_written_loop_changes_stability(
    pole_set, k_E, period, delay
):
    ctl = paper.controller(pole_set)
    bound = forcepos.force_gain_bound(ctl, k_E, T=period, delay=delay)
    g = bound.g_max
    assert np.isfinite(g) and g >= 0.0

    def rho(gain):
        return radius(delayed_sample_matrix(ctl, k_E, gain, delay=delay, period=period))

    if bound.stable_at_zero:
        assert 0.0 < g < np.inf
        assert rho(0.999 * g) < 1.0 < rho(1.001 * g)
        # stable all the way from 0 to the bound
        assert all(rho(x) < 1.0 for x in np.geomspace(1e-6 * g, 0.99 * g, 8))
    else:
        # unstable already at k_f = 0: the position loop cannot wait that long
        assert g == 0.0 and rho(0.0) > 1.0
        windows = bound.intervals
        for x in np.geomspace(1e-3, 1e6, 10):
            inside = any(lo < x < hi for lo, hi in windows)
            assert (rho(x) < 1.0) == inside
    assert bound.stable_at_zero == forcepos.stability(ctl, k_E, 0.0, T=period, delay=delay).stable


@pytest.mark.parametrize("period, delay", [(1e-3, 50), (1e-5, 30)])
def test_batched_bounds_with_long_delays_are_the_hand_checked_single_ones(period, delay):
    # the batch runs the single bound's functions on stacks
    poles = np.array([paper.POLE_SETS[1], paper.POLE_SETS[2]])
    g = force_gain_bounds(paper.PLANT, poles, 1e5, T=period, delay=delay)
    single = [
        forcepos.force_gain_bound(paper.controller(s), 1e5, T=period, delay=delay).g_max
        for s in (1, 2)
    ]
    np.testing.assert_allclose(g, single, rtol=1e-9, atol=0.0)
    assert g[0] > 0.0

"""Tests of forcepos.search: the free-motion step as the controller runs, the map, best_poles.

The oracles are written here from SPEC's equations (plant ``A``, ``B`` of eqs. 1-6, the law
``u = k5 q - k.x`` of eq. 9 with ``dq/dt = x_d - x_e``): the continuous step by scipy's
``solve_ivp`` with events at the band's edges, the sampled one by the zero-order hold
(``expm``), the forward-rectangle sum and the delay state, read 400 times per sample between
the samples. The sampled bounds are checked against ``reference.spec_sampled_bound`` (the
spectral radius of SPEC's sample-to-sample matrix, scanned and refined).
"""

import math

import numpy as np
import pytest
from reference import A_cl, is_stable, spec_A, spec_sample_matrix, spec_sampled_bound
from scipy.integrate import solve_ivp
from scipy.linalg import expm
from scipy.optimize import brentq

import forcepos
from forcepos import search
from forcepos.study import paper

T = paper.T
PLANT = paper.PLANT


def continuous_step(ctl, t_end):
    """Settling time, overshoot and peak |u| (unit step) of the continuous loop by solve_ivp."""
    A, k = spec_A(ctl.plant, 0.0), np.asarray(ctl.gains)

    def rhs(t, s):
        x, q = s[:4], s[4]
        u = k[4] * q - k[:4] @ x
        dx = A @ x
        dx[1] += u / ctl.plant.m_r
        return [*dx, 1.0 - x[2]]

    events = [lambda t, s, b=b: s[2] - 1.0 - b for b in (search.BAND, -search.BAND)]
    sol = solve_ivp(
        rhs, (0, t_end), np.zeros(5), method="DOP853", rtol=1e-12, atol=1e-14,
        events=events, dense_output=True, max_step=0.002,
    )  # fmt: skip
    crossings = np.concatenate(sol.t_events)
    t = np.linspace(0, t_end, 200_001)
    s = sol.sol(t)
    u = k[4] * s[4] - k[:4] @ s[:4]
    return float(crossings.max()), max(0.0, s[2].max() - 1.0), float(np.abs(u).max())


def sampled_step(ctl, t_end, delay=0, per_sample=400):
    """The same for the sampled loop: ZOH, forward sum, ``delay`` samples of held commands."""
    A = spec_A(ctl.plant, 0.0)
    F = np.zeros((5, 5))
    F[:4, :4] = A
    F[1, 4] = 1.0 / ctl.plant.m_r
    k = np.asarray(ctl.gains)
    n = int(round(t_end / T))
    sub = np.array([expm(F * T * j / per_sample) for j in range(per_sample + 1)])
    x, q, pending, us = np.zeros(4), 0.0, [0.0] * delay, []
    xs, starts = [], []
    for _ in range(n):
        u_cmd = k[4] * q - k[:4] @ x
        us.append(u_cmd)
        q += T * (1.0 - x[2])
        pending.append(u_cmd)
        u = pending.pop(0)
        w = np.append(x, u)
        traj = sub @ w
        starts.append(w)
        xs.append(traj[:-1, 2])
        x = traj[-1, :4]
    x_e = np.concatenate(xs)
    out = np.flatnonzero(np.abs(x_e - 1.0) >= search.BAND)
    j = out[-1]
    i, w = j // per_sample, starts[j // per_sample]
    tau0 = (j % per_sample) * T / per_sample

    def excess(tau):
        return abs((expm(F * tau) @ w)[2] - 1.0) - search.BAND

    settle = i * T + brentq(excess, tau0, tau0 + T / per_sample, xtol=1e-12)
    return settle, max(0.0, x_e.max() - 1.0), float(np.abs(us).max())


COMPLEX = search.pole_family(10.0, 4.0, 0.5)  # a pair of damping 0.5: overshoots


@pytest.mark.parametrize("poles", [paper.POLE_SETS[1], paper.POLE_SETS[2], COMPLEX])
def test_continuous_step_matches_solve_ivp(poles):
    ctl = forcepos.design_position_controller(PLANT, poles)
    perf = search.step_performance(ctl)
    ts, over, u = continuous_step(ctl, 2.0 * perf.settling_time + 1.0)
    assert perf.settling_time == pytest.approx(ts, abs=1e-7)
    assert perf.overshoot == pytest.approx(over, abs=1e-7)
    assert perf.peak_force == pytest.approx(search.STEP * u, rel=1e-6)


@pytest.mark.parametrize("delay", [0, 1])
@pytest.mark.parametrize("poles", [paper.POLE_SETS[1], COMPLEX])
def test_sampled_step_matches_the_hand_written_loop(poles, delay):
    ctl = forcepos.design_position_controller(PLANT, poles)
    perf = search.step_performance(ctl, T=T, delay=delay)
    ts, over, u = sampled_step(ctl, 2.0 * perf.settling_time + 1.0, delay)
    assert perf.settling_time == pytest.approx(ts, abs=1e-7)
    assert perf.overshoot == pytest.approx(over, abs=1e-6)
    assert perf.peak_force == pytest.approx(search.STEP * u, rel=1e-9)


def test_a_loop_unstable_in_free_motion_is_a_result():
    ctl = forcepos.design_position_controller(PLANT, [-30, -50, -80, -120, -200])
    perf = search.step_performance(ctl, T=0.05)  # |p| T up to 10: the sampled loop diverges
    assert not perf.stable and math.isinf(perf.settling_time)
    assert "unstable" in perf.describe()


def test_pole_family():
    p = search.pole_family(10.0, 4.0)
    np.testing.assert_allclose(-p, [5, 10 / math.sqrt(2), 10, 10 * math.sqrt(2), 20])
    c = search.pole_family(10.0, 4.0, 0.6)
    w_n = math.sqrt(5 * 10 / math.sqrt(2))
    np.testing.assert_allclose(abs(c[0]), w_n)
    np.testing.assert_allclose(-c[0].real / abs(c[0]), 0.6)
    assert c[1] == np.conj(c[0])
    for kwargs, name in [
        ({"bandwidth": -1, "spread": 2}, "bandwidth"),
        ({"bandwidth": 1, "spread": 0.5}, "spread"),
        ({"bandwidth": 1, "spread": 2, "damping": 1.0}, "damping"),
    ]:
        with pytest.raises(ValueError, match=name):
            search.pole_family(**kwargs)


@pytest.fixture(scope="module")
def sampled_map():
    return search.tradeoff_map(
        PLANT, 1e5, bandwidths=np.geomspace(2, 60, 6), spreads=np.geomspace(1.5, 20, 4), T=T
    )


def assert_bound_is_the_reference(ctl, k_E, g_max):
    """``g_max`` is the sampled bound of SPEC's sample matrix (0.0 if Go is unstable)."""
    ref = spec_sampled_bound(ctl, k_E, T)
    assert g_max == (0.0 if ref == 0.0 else pytest.approx(ref, rel=1e-9)), (g_max, ref)


def test_the_map_holds_each_design_s_step_and_bound_and_its_front_is_not_dominated(sampled_map):
    m = sampled_map
    for i in (7, 12, 13, 16):  # settling in 6.0, 0.64, 0.76, 0.31 s; bound 0 (Go unstable) and not
        ctl = forcepos.design_position_controller(PLANT, m.poles[i])
        ts, over, _ = sampled_step(ctl, 2.0 * m.settling_time[i] + 1.0)
        assert m.settling_time[i] == pytest.approx(ts, abs=1e-7)
        assert_bound_is_the_reference(ctl, 1e5, m.g_max[i])
    front = m.pareto()
    ok = np.flatnonzero(m.feasible())
    assert front.size >= 2
    for i in front:  # brute force: nothing faster with a higher bound
        better = (m.settling_time[ok] <= m.settling_time[i]) & (m.g_max[ok] > m.g_max[i])
        assert not better.any()
    other = search.tradeoff_map(
        PLANT, 1e4, bandwidths=np.geomspace(2, 60, 6), spreads=np.geomspace(1.5, 20, 4), T=T,
        reuse=m,
    )  # fmt: skip
    np.testing.assert_array_equal(other.settling_time, m.settling_time)  # free motion: no k_E
    i = int(np.flatnonzero(np.isfinite(other.g_max))[3])
    ctl = forcepos.design_position_controller(PLANT, m.poles[i])
    assert_bound_is_the_reference(ctl, 1e4, other.g_max[i])
    with pytest.raises(ValueError, match="reuse"):
        search.tradeoff_map(PLANT, 1e4, bandwidths=[2, 3], spreads=[2], T=T, reuse=m)


def test_the_bound_has_an_interior_optimum_in_pole_speed(sampled_map):
    """At the spread of pole set #1 (4) the sampled bound rises and falls with the bandwidth:
    slow poles leave Go unstable in contact, fast ones a loop the 10 ms sampler cannot hold."""
    g = [
        forcepos.force_gain_bound(
            forcepos.design_position_controller(PLANT, search.pole_family(b, 4.0)), 1e5, T=T
        ).g_max
        for b in (10.0, 20.0, 40.0)
    ]
    assert g[1] > 1000.0 and g[0] == 0.0 and g[2] == 0.0


#: A small search: the global stage (a 12 x 8 grid and 64 draws) and one local refinement of
#: 60 evaluations, 220 designs in all (the default, 800, is what notebook 07 runs under nbval).
SEARCH = {"starts": 1, "iterations": 60}
#: Draws of the random search best_poles must beat.
RANDOM_DRAWS = 100


@pytest.fixture(scope="module")
def contest():
    """One small best_poles search and one random search, at pole set #1's own settling time
    and overshoot (10 ms, 1e5 N/m); notebook 07 runs both pole sets' full searches under nbval."""
    perf = search.step_performance(paper.controller(1), T=T)
    spec = {"settling_time": perf.settling_time, "overshoot": perf.overshoot, "T": T}
    best = search.best_poles(PLANT, 1e5, **spec, **SEARCH)
    rand = search.random_search(PLANT, 1e5, RANDOM_DRAWS, 7, **spec)
    return perf, best, rand


def test_best_poles_meets_its_spec_and_beats_the_paper_and_random_search(contest):
    perf, best, rand = contest
    paper_g = spec_sampled_bound(paper.controller(1), 1e5, T)  # 1386.12 (README)
    assert paper_g == pytest.approx(1386.12, abs=0.005)
    print(
        f"\npole set #1 (t_s = {perf.settling_time:.4g} s at 10 ms, 1e5 N/m): paper "
        f"{paper_g:.6g}, random search over {RANDOM_DRAWS} sets {rand.best.g_max:.6g}, "
        f"best_poles {best.g_max:.6g} ({best.evaluations} evaluations)"
    )
    assert best.g_max > paper_g
    assert best.g_max >= rand.best.g_max
    assert best.evaluations <= 96 + 64 + 60
    # the controller places the poles it reports: eigenvalues of eq. (10)'s A_uz - B_z k^T
    np.testing.assert_allclose(
        np.sort_complex(np.linalg.eigvals(A_cl(best.controller))),
        np.sort_complex(np.asarray(best.poles, dtype=complex)),
        rtol=1e-6,
    )
    # the spec, by the hand-written sampled loop
    ts, over, u = sampled_step(best.controller, 1.5 * perf.settling_time + 1.0)
    assert ts <= perf.settling_time + 1e-7
    assert over <= perf.overshoot + 1e-9
    # and by forcepos.simulate (the exact hybrid stepper)
    assert best.check.settling_time <= perf.settling_time + 1e-3
    assert best.check.stable_below_bound
    # the bound is where SPEC's sample matrix leaves the unit circle
    assert_bound_is_the_reference(best.controller, 1e5, best.g_max)
    assert is_stable(spec_sample_matrix(best.controller, 1e5, 0.999 * best.g_max, T), True)
    assert not is_stable(spec_sample_matrix(best.controller, 1e5, 1.001 * best.g_max, T), True)
    # the random search's winner: its spec and bound, by the same references
    ts, over, _ = sampled_step(rand.best.controller, 1.5 * perf.settling_time + 1.0)
    assert ts <= perf.settling_time + 1e-7 and over <= perf.overshoot + 1e-9
    assert_bound_is_the_reference(rand.best.controller, 1e5, rand.best.g_max)


def test_best_poles_with_a_force_limit():
    # one local refinement of 60 evaluations: the limit is a constraint of every candidate
    best = search.best_poles(
        PLANT, 1e5, settling_time=2.0, overshoot=0.05, T=T, u_max=150.0, starts=1, iterations=60
    )
    _, over, u = sampled_step(best.controller, 3.0)
    assert search.STEP * u <= 150.0 + 1e-9 and over <= 0.05 + 1e-9
    assert best.candidate.step.peak_force == pytest.approx(search.STEP * u, rel=1e-9)
    assert_bound_is_the_reference(best.controller, 1e5, best.g_max)


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"settling_time": 0.01}, "settling_time"),
        ({"settling_time": 1.2, "u_max": 5.0}, "u_max"),
        ({"settling_time": -1.0}, "settling_time"),
        ({"settling_time": 1.0, "overshoot": -0.1}, "overshoot"),
        ({"settling_time": 1.0, "domain": "hybrid"}, "domain"),
    ],
)
def test_best_poles_refuses_infeasible_specs_by_name(kwargs, name):
    with pytest.raises(ValueError, match=name):
        search.best_poles(PLANT, 1e5, T=T, **kwargs)


def test_random_search_is_seeded():
    a = search.random_search(PLANT, 1e5, 20, 3, settling_time=3.0, T=T)
    b = search.random_search(PLANT, 1e5, 20, 3, settling_time=3.0, T=T)
    np.testing.assert_array_equal(a.poles, b.poles)
    np.testing.assert_array_equal(a.g_max, b.g_max)
    assert a.best.meets(settling_time=3.0)


def test_discrete_design_places_the_sampled_free_motion_poles():
    ctl = search.design(PLANT, paper.POLE_SETS[1], domain="discrete", T=T)
    # free motion sampled (k_E = 0, no force loop): SPEC's sample matrix has the poles e^{pT}
    z = np.linalg.eigvals(spec_sample_matrix(ctl, 0.0, 0.0, T))
    np.testing.assert_allclose(
        np.sort(z.real), np.sort(np.exp(np.asarray(paper.POLE_SETS[1]) * T)), rtol=1e-7
    )
    assert np.abs(z.imag).max() < 1e-7
    # so its sampled step is close to the continuous design's continuous step (solve_ivp)
    cont = forcepos.design_position_controller(PLANT, paper.POLE_SETS[1])
    a, _, _ = sampled_step(ctl, 2.5)
    b, _, _ = continuous_step(cont, 2.5)
    assert a == pytest.approx(b, abs=0.01)  # 1.1552 and 1.1499 s
    with pytest.raises(ValueError, match="T"):
        search.design(PLANT, paper.POLE_SETS[1], domain="discrete")


def test_analog_bounds_of_given_controllers_are_batched_and_equal_the_single_bounds():
    # the analog integrator's rows go to forcepos.force_gain_bounds even with the controllers
    # given (the designs remade from the poles); each equals the single bound of its controller
    from forcepos.shortcuts import force_gain_bound as single_bound

    poles = search.pole_family(np.array([3.0, 8.0, 20.0, 60.0]), np.array([2.0, 3.0, 6.0, 12.0]))
    ctls = [search.design(paper.PLANT, p) for p in poles]
    g = search.bounds_of(paper.PLANT, poles, 1e5, T=paper.T, integrator="analog", controllers=ctls)
    expected = [single_bound(c, 1e5, T=paper.T, integrator="analog").g_max for c in ctls]
    np.testing.assert_allclose(g, expected, rtol=1e-9)
    assert np.count_nonzero(g) >= 1  # a stable design among them, not only zeros


# ----------------------------------------------------------------------------- against a range
#: The barrier range of the robust search (N/m): a barrier known only to lie in it.
RANGE = (1e4, 1e7)


def robust_reference(ctl, k_f, n=400):
    """Stability of SPEC's sample matrix at ``k_f`` (m/N) on ``n`` log-spaced barriers of
    :data:`RANGE` (the hand-written loop, not forcepos's)."""
    return [
        is_stable(spec_sample_matrix(ctl, k, k_f * k, T), True) for k in np.geomspace(*RANGE, n)
    ]


@pytest.mark.parametrize("pole_set", [1, 2])
def test_robust_best_poles_beats_the_paper_over_the_range(pole_set):
    # at the pole set's own spec (settling time and overshoot at 10 ms), the design for the
    # worst barrier of [1e4, 1e7] N/m against the paper's set over the same range
    perf = search.step_performance(paper.controller(pole_set), T=T)
    spec = {"settling_time": perf.settling_time, "overshoot": perf.overshoot, "T": T}
    best = search.best_poles(PLANT, RANGE, **spec, starts=1, iterations=20)
    paper_k_f = forcepos.robust_gain_bound(paper.controller(pole_set), RANGE, T=T).k_f
    # the paper's sets over [1e4, 1e7] N/m at 10 ms: 0.0132791 (#1), 0.138853 (#2) m/N, both
    # at 1e4 N/m; the reference's own grid agrees (stable at 0.999x everywhere)
    assert paper_k_f == pytest.approx({1: 0.0132791, 2: 0.138853}[pole_set], rel=1e-5)
    assert all(robust_reference(paper.controller(pole_set), 0.999 * paper_k_f))
    r = best.robust
    assert r is not None and best.k_E == RANGE and best.k_f == r.k_f
    assert best.k_f > paper_k_f
    # the spec, by the hand-written sampled loop
    ts, over, _ = sampled_step(best.controller, 1.5 * perf.settling_time + 1.0)
    assert ts <= perf.settling_time + 1e-7 and over <= perf.overshoot + 1e-9
    # stable at 0.999 k_f on 400 barriers of the range, unstable at 1.001 k_f at the worst
    assert all(robust_reference(best.controller, 0.999 * best.k_f))
    assert not is_stable(
        spec_sample_matrix(best.controller, r.k_E_worst, 1.001 * r.g_worst, T), True
    )
    assert best.check.stable_below_bound
    assert "N/m" in best.describe() and "worst barrier" in best.describe()


def test_best_poles_refuses_a_bad_range():
    with pytest.raises(ValueError, match="k_E"):
        search.best_poles(PLANT, (1e6, 1e4), settling_time=2.0, T=T)


@pytest.mark.slow
def test_robust_best_poles_finds_a_stable_design_where_every_seed_is_unstable():
    # one sample of delay at 10 ms: the 3 seeds that meet the spec (t_s <= 2.5 s, 2 %
    # overshoot, 150 N) all leave Go unstable somewhere in [1e4, 1e7] N/m; the search,
    # penalised by the share of the range where Go is unstable, reaches a design stable on all
    best = search.best_poles(
        PLANT, RANGE, settling_time=2.5, overshoot=0.02, u_max=150.0, T=T, delay=1,
        starts=1, iterations=120,
    )  # fmt: skip
    assert best.robust.stable_at_zero and best.k_f > 0
    assert best.candidate.step.settling_time <= 2.5 and best.candidate.step.peak_force <= 150.0
    # stable at 0.999 k_f on 200 barriers: numpy's eigenvalues of the delayed loop's sample
    # matrix (forcepos.Loop.poles), not the bound's crossing polynomials
    for k in np.geomspace(*RANGE, 200):
        loop = forcepos.Loop(best.controller, k_E=k, k_f=0.999 * best.k_f, T=T, delay=1)
        assert np.max(np.abs(loop.poles())) < 1.0

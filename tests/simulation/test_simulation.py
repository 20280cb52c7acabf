"""Tests of forcepos.simulation against an independent solve_ivp reference (tests/reference.py)."""

import math

import numpy as np
import pytest
from reference import LD, reference, reference_continuous, reference_extended
from scipy.integrate import solve_ivp
from scipy.optimize import minimize_scalar

import forcepos
from forcepos import design_position_controller, steady_state
from forcepos.loop import Loop
from forcepos.shortcuts import max_force_gain, simulate
from forcepos.simulation import DIVERGENCE_LIMIT, MAX_SAMPLES
from forcepos.simulation.run import bytes_per_sample
from forcepos.study import paper

SIM_KEYS = ("k_E", "k_f", "x_E", "x_d", "f_d", "T", "t_end")


def ref_args(sc):
    return {k: sc[k] for k in SIM_KEYS}


def agreeing_span(a, b, tol=1e-9):
    """Number of leading samples on which two reference runs agree to ``tol`` (m)."""
    bad = np.flatnonzero(np.abs(a - b) > tol)
    return len(a) if len(bad) == 0 else int(bad[0])


def assert_matches(run, t_ref, xe_ref, ev_ref, kinds_ref, span=None):
    """x_e at the samples to 1e-8 m and contact instants to 1e-7 s (the issue's tolerances)."""
    span = len(t_ref) if span is None else span
    np.testing.assert_allclose(run.t[:span], t_ref[:span], rtol=0, atol=1e-12)
    assert np.max(np.abs(run.x_e[:span] - xe_ref[:span])) <= 1e-8
    t_lim = t_ref[span - 1]
    ours = run.contact_times[run.contact_times <= t_lim - 1e-6]
    theirs = ev_ref[ev_ref <= t_lim - 1e-6]
    assert len(ours) == len(theirs)
    if len(ours):
        assert np.max(np.abs(ours - theirs)) <= 1e-7
    assert list(run.contact_kinds[: len(ours)]) == list(kinds_ref[: len(ours)])


@pytest.mark.skipif(np.finfo(LD).eps > 1e-18, reason="long double is not extended precision here")
def test_fig9_matches_the_extended_precision_solution():
    """Rounding-level accuracy: against the exact piecewise solution in 80-bit arithmetic.

    reference_extended is self-consistent to 3e-17 m (changing its grid or its exponential's
    scaling); forcepos measured 1.0e-15 m and 2.2e-13 s on Fig. 9 (45 contact events), DOP853 at
    its tightest 2.1e-15 m and 8.5e-12 s.
    """
    sc = paper.FIG9
    ctl = sc.controller()
    t, xe, ev, kinds = reference_extended(ctl, **ref_args(sc))
    run = simulate(ctl, **sc)
    assert len(ev) == len(run.contact_times) == 45
    assert list(run.contact_kinds) == kinds
    assert np.max(np.abs(run.x_e - xe)) <= 1e-14
    assert np.max(np.abs(run.contact_times - ev.astype(float))) <= 2e-12
    # the extended solution itself agrees with the independent DOP853 reference (measured 4.9e-15)
    _, xe_ivp, ev_ivp, _ = reference(ctl, rtol=1e-13, atol=1e-15, **ref_args(sc))
    assert np.max(np.abs(xe_ivp - xe)) <= 1e-13
    assert np.max(np.abs(ev_ivp - ev.astype(float))) <= 1e-10


# ----------------------------------------------------------------------------- the paper's runs
# Loops that are stable as sampled at T = 10 ms (the sampled bound exceeds k_f k_E): the whole run
# is compared. Figs. 11 and 12 are unstable in contact but bounce in a bounded, reproducible way.
@pytest.mark.parametrize("fig", [9, 10, 11, 12, 14, 15])
def test_paper_scenarios_match_the_reference(fig):
    sc = paper.SCENARIOS[fig]
    ctl = sc.controller()
    run = simulate(ctl, **sc)
    t, xe, ev, kinds = reference(ctl, **ref_args(sc))
    assert run.message.startswith("completed: 5 s")
    assert_matches(run, t, xe, ev, kinds)


# Figs. 8 and 13 run k_f k_E = 2000 on pole set #1, above the sampled bound of 1386: the loop is
# unstable as sampled and amplifies rounding differences, so the reference is compared over the
# span where it agrees with itself at two tolerances (rtol 1e-12 and 1e-10).
@pytest.mark.parametrize("fig", [8, 13])
def test_sampled_unstable_scenarios_match_where_the_reference_is_reproducible(fig):
    sc = paper.SCENARIOS[fig]
    ctl = sc.controller()
    run = simulate(ctl, **sc)
    t, xe, ev, kinds = reference(ctl, **ref_args(sc))
    _, xe2, _, _ = reference(ctl, rtol=1e-10, atol=1e-13, **ref_args(sc))
    span = agreeing_span(xe, xe2)
    assert span >= 100  # at least the first second, through the first impacts
    assert_matches(run, t, xe, ev, kinds, span=span)


def test_fig8_has_about_fifty_contact_events_and_alternates():
    run = simulate(paper.FIG8.controller(), **paper.FIG8)
    assert 40 <= len(run.contact_times) <= 60
    assert np.all(np.diff(run.contact_times) > 0)
    assert all(k == ("make" if i % 2 == 0 else "break") for i, k in enumerate(run.contact_kinds))
    # every crossing is on the barrier, exactly
    np.testing.assert_allclose(run.x_e_at(run.contact_times), 0.2, rtol=0, atol=1e-15)


# ----------------------------------------------------------------------------- random designs
def random_cases(count=5, seed=7):
    rng = np.random.default_rng(seed)
    cases = []
    while len(cases) < count:
        poles = -np.exp(rng.uniform(np.log(1.0), np.log(40.0), 5))
        try:
            ctl = design_position_controller(paper.PLANT, poles)
        except ValueError:
            continue
        k_E = float(rng.choice([1e3, 1e4, 1e5]))
        g_max = max_force_gain(ctl, k_E, T=0.01)
        if not 0 < g_max < math.inf:
            continue
        k_f = 0.5 * g_max / k_E  # stable as sampled
        cases.append(
            (
                ctl,
                dict(
                    k_E=k_E,
                    k_f=k_f,
                    x_E=0.1,
                    x_d=0.1 + rng.uniform(1e-4, 5e-3),
                    f_d=float(rng.uniform(0, 5)),
                    T=0.01,
                    t_end=3.0,
                ),
            )
        )
    return cases


@pytest.mark.parametrize(
    "case", random_cases(), ids=lambda c: f"poles{np.round(c[0].poles, 1).tolist()}"
)
def test_random_stable_designs_match_the_reference(case):
    ctl, kw = case
    run = simulate(ctl, **kw)
    t, xe, ev, kinds = reference(ctl, **kw)
    assert_matches(run, t, xe, ev, kinds)


# ----------------------------------------------------------------------------- options
def test_analog_integrator_matches_the_reference():
    sc = paper.FIG10
    ctl = sc.controller()
    run = simulate(ctl, **sc, integrator="analog")
    t, xe, ev, kinds = reference(ctl, integrator="analog", **ref_args(sc))
    assert_matches(run, t, xe, ev, kinds)


def test_continuous_controller_matches_the_reference():
    # T=None: the continuous-time controller of the report's analysis (Fig. 9 set-up, 3 s).
    sc = paper.FIG9
    ctl = sc.controller()
    kw = dict(k_E=sc.k_E, k_f=sc.k_f, x_E=sc.x_E, x_d=sc.x_d, f_d=sc.f_d, t_end=3.0)
    run = simulate(ctl, T=None, output_step=0.005, **kw)
    t, xe, ev, kinds = reference_continuous(ctl, output_step=0.005, **kw)
    assert len(run.t) == 601
    assert_matches(run, t, xe, ev, kinds)


def test_scenarios_unpack_into_simulate():
    run = simulate(paper.FIG12.controller(), **paper.FIG12)
    assert run.k_E == 1e3 and run.T == 0.01 and len(run.t) == 501


# ----------------------------------------------------------------------------- steady states
@pytest.mark.parametrize("fig", [9, 10, 14, 15])
def test_stable_runs_end_at_the_steady_state(fig):
    # Eqs. (19)-(24): combined e_y = delta/(1 + k_f k_E); pure force e_f = f_d/(1 + k_f k_E).
    sc = paper.SCENARIOS[fig]
    run = simulate(sc.controller(), **{**sc, "t_end": 40.0})
    ss = steady_state(x_d=sc.x_d, f_d=sc.f_d, x_E=sc.x_E, k_E=sc.k_E, k_f=sc.k_f)
    assert run.expected == ss
    g = sc.k_f * sc.k_E
    if sc.f_d == 0:
        assert ss.e_y == pytest.approx((sc.x_d - sc.x_E) / (1 + g), rel=1e-12)  # eq. (23)
    else:
        assert ss.e_f == pytest.approx(sc.f_d / (1 + g), rel=1e-9)  # eq. (21)
    assert run.x_e[-1] == pytest.approx(ss.y, abs=1e-12)
    assert run.f_e[-1] == pytest.approx(ss.f_e, abs=1e-6)


def test_sampled_unstable_run_does_not_settle():
    # Fig. 8 as sampled: the force keeps dropping to zero (bouncing) instead of settling at eq. (24).
    run = simulate(paper.FIG8.controller(), **{**paper.FIG8, "t_end": 20.0})
    late = run.f_e[run.t > 15.0]
    assert np.min(late) == 0.0 and np.max(late) > 10 * run.expected.f_e


# ----------------------------------------------------------------------------- dense output
def test_dense_output_between_samples():
    sc = paper.FIG9
    run = simulate(sc.controller(), **sc)
    np.testing.assert_allclose(run.state_at(run.t), run.x, rtol=0, atol=1e-13)
    # Between samples the state is continuous and the bounces (shorter than a sample) show up.
    t, x_e, f_e = run.dense(points_per_sample=40)
    assert np.all(np.diff(t) > 0) and np.all(np.isin(run.contact_times, t))
    assert np.max(np.abs(np.diff(x_e))) < 1e-4
    # The first contact starts and ends between sample instants; the dense output shows it.
    a, b = run.contact_times[:2]
    assert a % 0.01 > 1e-4 and b % 0.01 > 1e-4 and b - a < 0.02
    assert run.f_e_at([(a + b) / 2])[0] > 0
    assert np.all(run.f_e_at([a - 1e-4, b + 1e-4]) == 0)
    assert np.all(run.f_e[(run.t > a) & (run.t < b)] > 0)


def test_dense_output_matches_the_reference_mid_sample():
    # At t = 2.765 s, between samples and inside a contact of Fig. 9: integrate the plant from
    # the sample before with the held input, switching at the run's contact instants.
    sc = paper.FIG9
    ctl = sc.controller()
    run = simulate(ctl, **sc)
    t_mid = 2.765
    p = ctl.plant
    k = int(t_mid // 0.01)
    x0 = run.x[k]
    u = run.u[k]
    s = 1 if run.x_e_at([k * 0.01 + 1e-9])[0] >= 0.2 else 0
    events = run.contact_times[(run.contact_times > k * 0.01) & (run.contact_times < t_mid)]

    def rhs(_t, x, s):
        return p.A(s * sc.k_E) @ x + p.B[:, 0] * u + s * p.D[:, 0] * sc.k_E * sc.x_E

    t0, x = k * 0.01, x0
    for te in [*events, t_mid]:
        x = solve_ivp(rhs, (t0, te), x, args=(s,), method="DOP853", rtol=1e-13, atol=1e-15).y[:, -1]
        t0, s = te, 1 - s
    np.testing.assert_allclose(run.state_at([t_mid])[0], x, rtol=0, atol=1e-11)


# ----------------------------------------------------------------------------- contact corner cases
def test_resting_contact_with_zero_force_neither_hangs_nor_chatters():
    # At rest on the barrier with nothing to do: x_d = x_E, f_d = 0.
    ctl = paper.controller(2)
    run = simulate(ctl, k_E=1e5, k_f=0.02, x_E=0.0, x_d=0.0, f_d=0.0, T=0.01, t_end=2.0)
    assert len(run.contact_times) == 0
    assert np.all(run.x == 0.0) and np.all(run.f_e == 0.0)
    # Pulling away from a resting contact: one break at t = 0+, then free motion.
    run = simulate(ctl, k_E=1e5, k_f=0.02, x_E=0.0, x_d=-0.001, f_d=0.0, T=0.01, t_end=8.0)
    assert run.contact_kinds == ("break",) and run.contact_times[0] < 0.02
    assert run.x_e[-1] == pytest.approx(-0.001, abs=1e-7)


def test_grazing_touch_changes_nothing():
    # Free motion without barrier (k_E = 0), then a barrier exactly at the apex of an overshoot
    # (a lightly damped pair): the end effector only grazes it, so the run is the same.
    ctl = design_position_controller(paper.PLANT, [-2 + 6j, -2 - 6j, -8, -12, -15])
    free = simulate(ctl, k_E=0.0, k_f=0.0, x_E=10.0, x_d=0.2, f_d=0.0, T=0.01, t_end=2.0)
    t = np.linspace(0, 2.0, 200001)
    x_e = free.x_e_at(t)
    apex = float(np.max(x_e))
    i = int(np.argmax(x_e))
    # refine the apex on the exact dense output
    best = minimize_scalar(
        lambda tt: -free.x_e_at([tt])[0],
        bounds=(t[i - 1], t[i + 1]),
        method="bounded",
        options={"xatol": 1e-12},
    )
    apex = -best.fun
    assert 0.26 < apex < 0.27 and 0.8 < best.x < 1.0
    graze = simulate(ctl, k_E=1e5, k_f=0.0, x_E=apex, x_d=0.2, f_d=0.0, T=0.01, t_end=2.0)
    # at most a touch of no duration (within the apex's rounding), never chatter
    assert len(graze.contact_times) in (0, 2)
    if len(graze.contact_times) == 2:
        assert np.diff(graze.contact_times)[0] < 1e-5
    np.testing.assert_allclose(graze.x_e, free.x_e, rtol=0, atol=1e-10)
    # and just below the apex it is a real, short contact, found between samples
    touch = simulate(ctl, k_E=1e5, k_f=0.0, x_E=apex - 1e-6, x_d=0.2, f_d=0.0, T=0.01, t_end=2.0)
    assert touch.contact_kinds[:2] == ("make", "break")
    assert 0 < np.diff(touch.contact_times[:2])[0] < 0.01


def test_several_contact_events_in_one_sample():
    # A stiff barrier and a slow controller (T = 100 ms): the end effector bounces several times
    # within one held input.
    ctl = paper.controller(2)
    kw = dict(k_E=1e6, k_f=0.0, x_E=0.05, x_d=0.06, f_d=0.0, T=0.1, t_end=3.0)
    run = simulate(ctl, **kw)
    samples = np.floor(run.contact_times / 0.1)
    assert np.max(np.unique(samples, return_counts=True)[1]) >= 3
    t, xe, ev, kinds = reference(ctl, **kw)
    span = agreeing_span(xe, reference(ctl, rtol=1e-10, atol=1e-13, **kw)[1])
    assert_matches(run, t, xe, ev, kinds, span=span)


# ----------------------------------------------------------------------------- divergence
def test_unstable_loop_stops_cleanly():
    # Poles far too fast for a 50 ms controller: the sampled position loop diverges in free motion
    # (spectral radius 17.1); it swings through the barrier 100 m away and on.
    ctl = design_position_controller(paper.PLANT, [-30, -35, -40, -45, -50])
    run = simulate(ctl, k_E=1e5, k_f=0.02, x_E=100.0, x_d=0.1, f_d=0.0, T=0.05, t_end=60.0)
    free = forcepos.stability(ctl, 0.0, 0.0, T=0.05)
    assert not free.stable and free.spectral_radius == pytest.approx(17.1379, abs=1e-4)
    assert run.diverged and run.t_end < 1.0
    assert np.all(np.isfinite(run.x))
    limit = DIVERGENCE_LIMIT * 100.0  # the problem's scale: the start is 100 m from the barrier
    assert np.max(np.abs(run.x[:, [0, 2]] - 100.0)) <= limit
    assert run.message.startswith(f"diverged: stopped at t = {run.t_end:.6g} s")
    assert f"it was in free motion, where the position loop is {free.message}" in run.message


def test_divergence_in_contact_names_the_contact_loop():
    # The report's set #1 with k_f = 0.2 at k_E = 1e5 (k_f k_E = 20000, ten times its bound) and
    # a 1 ms controller, pressed into the barrier from the start: the loop in contact diverges.
    ctl = paper.controller(1)
    kw = dict(k_E=1e5, k_f=0.2, x_E=0.0, x_d=0.0, f_d=100.0, T=0.001)
    contact = forcepos.stability(ctl, kw["k_E"], kw["k_f"], T=kw["T"])
    assert not contact.stable
    run = simulate(ctl, **kw, t_end=20.0)
    if run.diverged:
        assert (
            "in contact, where the loop is unstable" in run.message
            or "in free motion" in run.message
        )
    else:  # the unilateral contact bounds it: it bounces instead
        assert len(run.contact_times) > 10


def test_a_one_sample_run():
    sc = paper.FIG9
    for kw in ({"T": 0.01, "t_end": 0.01}, {"T": None, "t_end": 0.001}, {"T": 0.2, "t_end": 0.2}):
        run = simulate(sc.controller(), **{**sc, **kw})
        assert len(run.t) == 2 and run.message.startswith("completed")
        assert np.all(np.isfinite(run.x))
    t, xe, _, _ = reference(sc.controller(), **{**ref_args(sc), "t_end": 0.01})
    run = simulate(sc.controller(), **{**sc, "t_end": 0.01})
    np.testing.assert_allclose(run.x_e, xe, rtol=0, atol=1e-12)


def test_a_start_far_from_the_barrier_is_not_a_divergence():
    # Fig. 10's loop (stable) with the barrier 1.5 km away, started at the origin: the transient
    # is kilometres long, the run is not stopped as diverged.
    sc = paper.FIG10
    run = simulate(sc.controller(), **{**sc, "x_E": 1500.0, "x_d": 1500.002, "t_end": 20.0})
    assert not run.diverged and run.message.startswith("completed: 20 s")
    assert run.x_e[-1] == pytest.approx(1500.0, abs=1e-3)


def test_starting_on_the_surface_and_leaving_matches_the_reference():
    # At rest on the barrier with the set point 2 mm beyond it: the controller first pulls back
    # (u = -(k1 + k3) x_E ... the loop is not translation invariant), a break at t = 0.
    ctl = paper.controller(1)
    kw = dict(k_E=1e5, k_f=0.02, x_E=0.2, x_d=0.202, f_d=0.0, T=0.01, t_end=1.0)
    x0 = [0.2, 0.0, 0.2, 0.0]
    run = simulate(ctl, **kw, x0=x0)
    t, xe, ev, kinds = reference(ctl, **kw, x0=x0)
    assert run.contact_kinds[:1] == ("break",) and run.contact_times[0] == 0.0
    assert_matches(run, t, xe, ev, kinds)


# ----------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "change, match",
    [
        ({"T": 0.0}, "T must be > 0 s; got 0.0"),
        ({"T": -0.01}, "T must be > 0 s"),
        ({"t_end": 0.0}, "t_end must be > 0 s"),
        ({"t_end": -1.0}, "t_end must be > 0 s"),
        (
            {"t_end": 1e9},
            "t_end = 1e\\+09 s is outside the validity envelope \\(t_end: > 0 .. 1e\\+06 s\\)",
        ),
        ({"t_end": 1e5}, "needs 10,000,000 samples; at most 4,000,000 fit in memory \\(2 GiB"),
        ({"x0": [0, 0, 1e12, 0]}, "x0\\[2\\] = 1e\\+12 m is outside the validity envelope"),
        ({"t_end": 0.015}, "t_end must be a whole number of steps of 0.01 s"),
        ({"t_end": 0.505}, "got t_end = 0.505 s \\(50.5 steps\\)"),
        ({"t_end": 0.50000001}, "got t_end = 5.0000001e-01 s|\\(50.000001 steps\\)"),
        ({"k_f": -0.02}, "k_f must be >= 0 m/N; got -0.02"),
        ({"k_E": -1.0}, "k_E must be >= 0 N/m"),
        ({"x_d": float("nan")}, "x_d must be a finite real number"),
        ({"x_E": float("inf")}, "x_E must be a finite real number"),
        ({"f_d": float("nan")}, "f_d must be a finite real number"),
        ({"k_E": float("nan")}, "k_E must be a finite real number"),
        ({"x0": [0, 0, 0]}, "x0 must have shape \\(4,\\); got shape \\(3,\\)"),
        ({"x0": [0, 0, float("nan"), 0]}, "x0 must contain only finite numbers"),
        ({"integrator": "euler"}, "integrator must be one of 'forward', 'analog'; got 'euler'"),
        ({"T": None, "output_step": 0.0}, "output_step must be > 0 s"),
        ({"output_step": 0.001}, "output_step applies to the continuous-time controller"),
        ({"T": None, "integrator": "analog"}, "applies to a sampled controller only"),
        ({"integrator": "continuous"}, "'continuous' names the continuous-time controller, T=None"),
        ({"x0": [True, 0, 0, 0]}, "x0 must be an array of finite real numbers"),
    ],
)
def test_bad_input_is_refused(change, match):
    kw = {**dict(paper.FIG9), **change}
    with pytest.raises(ValueError, match=match):
        simulate(paper.FIG9.controller(), **kw)


@pytest.mark.parametrize(
    "change, match",
    [
        ({"integrator": "euler"}, "integrator must be one of 'forward', 'analog'; got 'euler'"),
        ({"T": 0.0}, "T must be > 0 s; got 0.0"),
        ({"x_E": float("nan")}, "x_E must be a finite real number"),
        ({"k_f": -1.0}, "k_f must be >= 0 m/N; got -1.0"),
        ({"ctl": None}, r"controller must be a forcepos.PositionController \(.*\); got NoneType"),
    ],
)
def test_the_hybrid_loop_refuses_bad_input(change, match):
    kw = {
        "ctl": paper.FIG9.controller(),
        **{k: paper.FIG9[k] for k in ("k_E", "k_f", "x_E", "x_d", "f_d", "T")},
    }
    kw.update(change)
    with pytest.raises(ValueError, match=match):
        Loop(kw.pop("ctl"), **kw).hybrid()


def test_bad_controller_and_times_for_dense_output():
    with pytest.raises(ValueError, match=r"controller must be a forcepos.PositionController \("):
        simulate(None, **paper.FIG9)
    run = simulate(paper.FIG9.controller(), **{**paper.FIG9, "t_end": 0.1})
    with pytest.raises(ValueError, match="t must lie within the simulated span"):
        run.state_at([0.5])
    with pytest.raises(ValueError, match="t must be a number or a 1-D array of times"):
        run.state_at([[0.01, 0.02]])
    for bad in (["0.05"], [True], "0.05"):
        with pytest.raises(ValueError, match="t must be a number or a 1-D array of times"):
            run.state_at(bad)
    with pytest.raises(ValueError, match="points_per_sample must be an integer >= 1; got 2.5"):
        run.dense(2.5)
    assert MAX_SAMPLES == 4_000_000  # 2 GiB for the report's loop (issue 10)
    assert isinstance(run, forcepos.SimulationResult)


@pytest.mark.parametrize(
    "change", [{"T": None, "integrator": "analog"}, {"T": -1.0}, {"k_E": -1.0}]
)
def test_simulate_the_hybrid_loop_and_the_analysis_refuse_alike(change):
    # One checker: the same words from simulate, the loop's hybrid view and the analysis.
    ctl = paper.FIG9.controller()
    kw = {**{k: paper.FIG9[k] for k in ("k_E", "k_f", "x_E", "x_d", "f_d", "T")}, **change}
    integrator = kw.get("integrator", "forward")
    messages = []
    for call in (
        lambda: simulate(ctl, **kw, t_end=1.0),
        lambda: Loop(ctl, **kw).hybrid(),
        lambda: forcepos.stability(ctl, kw["k_E"], 0.02, T=kw["T"], integrator=integrator),
    ):
        with pytest.raises(ValueError) as err:
            call()
        messages.append(str(err.value))
    assert len(set(messages)) == 1, messages


def test_hybrid_loop_knows_whether_it_is_sampled():
    kw = {k: paper.FIG9[k] for k in ("k_E", "k_f", "x_E", "x_d", "f_d")}
    ctl = paper.FIG9.controller()
    assert Loop(ctl, **kw, T=0.01).hybrid().sampled
    assert Loop(ctl, **kw, T=0.01, integrator="analog").hybrid().sampled
    continuous = Loop(ctl, **kw, T=None).hybrid()
    assert not continuous.sampled and continuous.period == 1e-3


@pytest.mark.parametrize("integrator", ["forward", "analog"])
def test_the_simulated_loop_is_the_analysed_one(integrator):
    # Loop.hybrid (what simulate steps) and sampled_loop_matrix (what the bounds and verdicts
    # analyse) are built separately: in permanent contact, one sample of the first, jump then
    # flow (the stepper's sample map), must be the second on [x; q] (homogeneous: x_E = x_d =
    # f_d = 0).
    from scipy.linalg import expm

    ctl, k_E, k_f, T = paper.controller(1), 1e5, 0.02, 0.01
    loop = Loop(
        ctl, k_E=k_E, k_f=k_f, x_E=0.0, x_d=0.0, f_d=0.0, T=T, integrator=integrator
    ).hybrid()
    S = expm(loop.flow[1] * T) @ loop.jump[1]
    M = forcepos.sampled_loop_matrix(ctl, k_E, k_f, T, integrator)
    xq = [loop.index(n) for n in ("x_r", "v_r", "x_e", "v_e", "q")]
    np.testing.assert_allclose(S[np.ix_(xq, xq)], M, rtol=1e-12, atol=1e-12 * np.abs(M).max())
    assert np.all(S[np.ix_(xq, [loop.index("u"), loop.index("one")])] == 0)


# ----------------------------------------------------------------------------- stiff contact, memory
@pytest.mark.parametrize(
    "k_E",
    [1e8, pytest.param(1e9, marks=pytest.mark.slow), pytest.param(1e10, marks=pytest.mark.slow)],
)
def test_stiff_barrier_matches_both_references_at_the_contact_instants(k_E):
    # Fig. 8 with a steel-like barrier (k_f k_E = 2000 as in the report) through its first
    # impacts (the loop is unstable as sampled, so the bouncing that follows amplifies rounding
    # differences). Measured: 5.4e-14 to 5.8e-14 s against the extended-precision solution,
    # 1.3e-11 to 7.1e-11 s against DOP853 at rtol 1e-12.
    ctl = paper.controller(1)
    kw = dict(k_E=k_E, k_f=2000 / k_E, x_E=0.2, x_d=0.202, f_d=0.0, T=0.01, t_end=1.4)
    run = simulate(ctl, **kw)
    t, xe, ev, kinds = reference_extended(ctl, **kw)
    assert len(run.contact_times) == len(ev) == 4 and list(run.contact_kinds) == kinds
    assert np.max(np.abs(run.contact_times - ev.astype(float))) <= 1e-12
    assert np.max(np.abs(run.x_e - xe)) <= 1e-14
    _, xe_ivp, ev_ivp, kinds_ivp = reference(ctl, rtol=1e-12, atol=1e-15, **kw)
    assert kinds_ivp == kinds and np.max(np.abs(run.contact_times - ev_ivp)) <= 1e-9
    assert np.max(np.abs(run.x_e - xe_ivp)) <= 1e-11


def _peak_bytes(fn):
    import tracemalloc

    tracemalloc.start()
    try:
        out = fn()
        return out, tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def test_memory_is_bounded_whatever_the_stiffness():
    # Issue 10: k_E = 1e9 peaked at 790 MB and k_E = 1e10 ended in MemoryError (per-sub-step
    # tables growing with the stiffness). Now the tables take a few MB and the rest is
    # proportional to the samples and events returned (measured: 3.4 MB for k_E = 1e10).
    ctl = paper.controller(1)
    peaks = {}
    for k_E in (1e5, 1e10):
        run, peaks[k_E] = _peak_bytes(
            lambda k_E=k_E: simulate(ctl, **{**paper.FIG8, "k_E": k_E, "k_f": 2000 / k_E})
        )
        assert run.message.startswith("completed: 5 s")
        d = len(run.state_names) + 1
        outputs = bytes_per_sample(d) * (len(run.t) + len(run.contact_times))
        assert peaks[k_E] <= outputs + 8 * 2**20, (k_E, peaks[k_E], outputs)
    assert peaks[1e10] < 200 * 2**20
    # a long run: the peak follows the model of bytes_per_sample (50,000 samples)
    run, peak = _peak_bytes(lambda: simulate(ctl, **{**paper.FIG9, "t_end": 500.0}))
    assert len(run.t) == 50_001
    assert peak <= bytes_per_sample(7) * 50_001 + 4 * 2**20
    # a slow controller (T = 1 s, 3072 sub-steps per sample in contact at k_E = 1e8)
    run, peak = _peak_bytes(
        lambda: simulate(ctl, k_E=1e8, k_f=0.0, x_E=0.05, x_d=0.06, f_d=0.0, T=1.0, t_end=10.0)
    )
    assert peak < 16 * 2**20


def test_a_far_barrier_costs_no_digits():
    # Issue 10: x_E = 1e12 (never touched) shifted x_e by 1.2 mm through loss of precision (it
    # is now outside the envelope's positions, refused); at the envelope's edge, 1e4 m, the run
    # must be the free motion (k_E = 0) to rounding.
    ctl = paper.controller(1)
    with pytest.raises(ValueError, match="outside the validity envelope"):
        simulate(ctl, **{**paper.FIG8, "x_E": 1e12})
    far = simulate(ctl, **{**paper.FIG8, "x_E": 1e4})
    free = simulate(ctl, **{**paper.FIG8, "k_E": 0.0})
    assert len(far.contact_times) == 0 and np.all(far.f_e == 0)
    assert np.max(np.abs(far.x_e - free.x_e)) <= 1e-15
    assert far.loop.position_origin() == 0.202 and free.loop.position_origin() == 0.2


def test_the_python_fallback_is_the_compiled_kernel(monkeypatch):
    # Before numba has compiled the kernel (or without numba) the same functions run as plain
    # Python: the same numbers, to the last bit.
    from forcepos.simulation import jit

    sc = paper.FIG9
    assert jit.compiled(wait=True) is not None  # numba is a dependency: the kernel compiles
    compiled = simulate(sc.controller(), **{**sc, "t_end": 3.0})
    monkeypatch.setattr(jit, "compiled", lambda wait=True: None)
    plain = simulate(sc.controller(), **{**sc, "t_end": 3.0})
    np.testing.assert_array_equal(plain.states, compiled.states)
    np.testing.assert_array_equal(plain.contact_times, compiled.contact_times)


def test_a_run_prints_in_one_line():
    # not its arrays: a run typed in a notebook shows what it is
    run = forcepos.simulate(paper.FIG8.controller(), **paper.FIG8)
    assert repr(run) == (
        "SimulationResult(completed: 5 s, 52 contact events; 501 samples; k_E=100000 N/m, "
        "k_f=0.02 m/N, x_E=0.2 m, x_d=0.202 m, f_d=0 N, T=0.01 s, forward)"
    )


def test_the_flows_taylor_series_on_its_active_block_is_the_whole_sum():
    # The event states come from sum_k delta^k (G^k/k!) z summed over the rows and columns of
    # G^k that hold a nonzero (the held signals and the constant do not move): the products
    # left out are exact zeros, so the result is the whole matrices' sum, to the bit.
    from forcepos.simulation import kernel

    rng = np.random.default_rng(3)
    d, K1 = 7, kernel.TAYLOR_ORDER + 1
    for _ in range(20):
        G = rng.standard_normal((d, d))
        G[rng.choice(d, 3, replace=False)] = 0.0  # rows of states the flow does not move
        G[:, rng.choice(d, 2, replace=False)] = 0.0  # states the flow does not depend on
        powers = np.empty((2, K1, d, d))
        powers[:, 0] = np.eye(d)
        for k in range(1, K1):
            powers[:, k] = powers[:, k - 1] @ G / k
        rows, cols = np.empty((2, d), dtype=np.int64), np.empty((2, d), dtype=np.int64)
        n_rows, n_cols = kernel._active(powers, 1, rows, cols)
        assert n_rows == np.count_nonzero(np.any(G != 0, axis=1))
        block = np.zeros((2, K1, d, d))
        kernel._compact(powers, 1, rows, n_rows, cols, n_cols, block)
        z, delta = rng.standard_normal(d), rng.uniform(0, 0.3)
        out = np.empty(d)
        kernel._taylor_state(block, 1, z, delta, out, rows, n_rows, cols, n_cols, np.empty(d))
        whole = np.zeros(d)  # the dense sum, term by term in the kernel's order
        w = 1.0
        for k in range(K1):
            for i in range(d):
                acc = 0.0
                for j in range(d):
                    acc += powers[1, k, i, j] * z[j]
                whole[i] += w * acc
            w *= delta
        np.testing.assert_array_equal(out, whole)


def test_steady_force_is_steady_state_for_arrays():
    # eqs. (20)/(24) for many loops at once: the same numbers as steady_state, run by run
    from forcepos.analysis import steady_force

    rng = np.random.default_rng(5)
    N = 500
    k_E = np.exp(rng.uniform(0.0, np.log(1e8), N))
    k_E[:3] = 0.0
    k_f = rng.uniform(0.0, 0.1, N)
    x_E = rng.uniform(-0.5, 0.5, N)
    x_d = x_E + rng.uniform(-0.01, 0.01, N)  # some rest off the barrier
    f_d = rng.uniform(-10.0, 100.0, N)
    got = steady_force(x_d=x_d, f_d=f_d, x_E=x_E, k_E=k_E, k_f=k_f)
    want = [
        steady_state(x_d=a, f_d=b, x_E=c, k_E=e, k_f=g).f_e
        for a, b, c, e, g in zip(x_d, f_d, x_E, k_E, k_f)
    ]
    np.testing.assert_array_equal(got, want)
    assert np.count_nonzero(got == 0.0) > 3  # off the barrier as well as k_E = 0
    with pytest.raises(ValueError, match="k_E"):
        steady_force(x_d=x_d, f_d=f_d, x_E=x_E, k_E=-k_E, k_f=k_f)
    with pytest.raises(ValueError, match="x_E"):
        steady_force(x_d=x_d, f_d=f_d, x_E=np.where(x_E > 0, np.nan, x_E), k_E=k_E, k_f=k_f)

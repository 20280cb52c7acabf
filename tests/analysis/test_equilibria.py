"""Tests of forcepos.analysis.equilibria: the report's section IV on integral force control.

The undesired equilibrium (k_i > 0, f_d = 0: the end effector bounces off and rests off the
barrier), the barrier further than believed (x_d = x_E - delta), the remedy f_res and its cost.
Oracles: closed forms from SPEC's equations (eq. 9 at rest and at constant velocity), the run's
own samples, and free-motion responses written here (expm of the hand-written free loop).
"""

import numpy as np
import pytest
from reference import plant_rows_by_hand
from scipy.linalg import expm

import forcepos
from forcepos.loop import Loop
from forcepos.study import paper

T = paper.T
SC = paper.FIG9  # pole set #2, k_E = 1e5, k_f = 0.02, x_E = 0.2, x_d = 0.202, f_d = 0
K_I = 0.1  # inside the sampled region at k_f = 0.02 (largest 0.161 m/(N s))


def loop_of(sc, **options):
    setting = {k: sc[k] for k in ("k_E", "k_f", "x_E", "x_d", "f_d", "T")}
    return Loop(sc.controller(), **{**setting, **options})


# ----------------------------------------------------------------------------- in contact
@pytest.mark.parametrize("T_", [None, T], ids=["continuous", "sampled"])
@pytest.mark.parametrize("sensor", ["tip", "wrist"])
def test_in_contact_integral_action_leaves_no_force_error(T_, sensor):
    f_res = 2.0
    loop = loop_of(SC, T=T_, k_i=K_I, f_res=f_res, sensor=sensor)
    eq = loop.contact_equilibrium()
    # f_m = f_set exactly; at rest the wrist reads the tip force (no inertia force)
    assert eq.in_contact and eq.consistent
    assert eq.f_m == pytest.approx(f_res, rel=1e-10) and eq.f_e == pytest.approx(f_res, rel=1e-10)
    assert eq.x_e == pytest.approx(SC.x_E + f_res / SC.k_E, rel=1e-13)
    # x_i = x_e at rest (q' = 0), with no force error: x_d + k_i w = x_E + f_res/k_E
    assert eq.w == pytest.approx((SC.x_E + f_res / SC.k_E - SC.x_d) / K_I, rel=1e-9)
    # without integral action: eq. (19) with f_d replaced by the set point max(f_d, f_res)
    plain = loop_of(SC, T=T_, f_res=f_res, sensor=sensor).contact_equilibrium()
    ss = forcepos.steady_state(x_d=SC.x_d, f_d=f_res, x_E=SC.x_E, k_E=SC.k_E, k_f=SC.k_f)
    assert plain.x_e == pytest.approx(ss.y, rel=1e-12)
    assert plain.f_e == pytest.approx(ss.f_e, rel=1e-9)


# ----------------------------------------------------------------------------- the undesired equilibrium
@pytest.fixture(scope="module")
def bounced():
    """Fig. 9 with k_i = 0.1 m/(N s), 20 s: stable in contact, yet it bounces off for good."""
    loop = loop_of(SC, k_i=K_I)
    return loop, loop.simulate(t_end=20.0)


def test_the_loop_in_contact_is_stable_yet_the_run_rests_off_the_barrier(bounced):
    loop, run = bounced
    assert loop.verdict().stable
    assert run.contact_kinds[-1] == "break" and run.contact_times[-1] < 5.0
    assert run.x_e[-1] < SC.x_E - 1e-3 and run.f_e[-1] == 0.0
    # at rest: the last second moves less than 1e-12 m
    last = run.t > 19.0
    assert np.ptp(run.x_e[last]) < 1e-12 and np.max(np.abs(run.x[last, 3])) < 1e-11


def test_the_off_barrier_location_in_closed_form(bounced):
    loop, run = bounced
    w = run.states[:, run.state_names.index("w")]
    # w is the sampled controller's sum of the force error: w = -T sum_k f_e[k] (f_d = 0)
    np.testing.assert_allclose(w[1:], -T * np.cumsum(run.f_e[:-1]), rtol=1e-12, atol=1e-15)
    # frozen since the last break, so the command is wound down: x_i = x_d + k_i w < x_E
    after = run.t > run.contact_times[-1] + T
    # (to rounding: the stepper carries w through the exact flow map, whose w row is e_w to 1 ulp)
    assert np.ptp(w[after]) <= 1e-12 * np.max(np.abs(w))
    w_end = float(w[-1])
    x_i = SC.x_d + K_I * w_end
    assert x_i < SC.x_E
    # closed form: the end effector rests at x_i = x_d + k_i w (Gp(0) = 1), with x_r = x_e
    eq = loop.free_equilibrium(w=w_end)
    assert eq.x_e == pytest.approx(x_i, rel=1e-14) and eq.consistent and eq.f_e == 0.0
    assert eq.x_r == pytest.approx(x_i, rel=1e-12)
    k = SC.controller().gains  # u = k5 q - (k1 + k3) x = 0 at rest
    assert eq.states["q"] == pytest.approx((k[0] + k[2]) * x_i / k[4], rel=1e-10)
    # the run ends there
    assert run.x_e[-1] == pytest.approx(x_i, abs=1e-12)
    assert run.states[-1, run.state_names.index("q")] == pytest.approx(eq.states["q"], rel=1e-9)
    # the gap: the impulse beyond delta/k_i (delta = x_d - x_E) pulls it off the barrier
    impulse = T * run.f_e.sum()
    assert SC.x_E - run.x_e[-1] == pytest.approx(K_I * impulse - (SC.x_d - SC.x_E), rel=1e-10)


def test_a_barrier_further_than_believed():
    # x_d = x_E - delta (2 mm short): f_d = 0 never touches and rests at x_d, with or without
    # integral action; the residual force with k_i > 0 brings it to the barrier, at f_res
    delta = 2e-3
    for k_i in (0.0, K_I):
        loop = loop_of(SC, x_d=SC.x_E - delta, k_i=k_i)
        run = loop.simulate(t_end=20.0)
        assert len(run.contact_times) == 0
        eq = loop.free_equilibrium()
        assert eq.x_e == pytest.approx(SC.x_E - delta, rel=1e-14) and eq.consistent
        assert run.x_e[-1] == pytest.approx(eq.x_e, abs=1e-12)
    f_res = 2.0
    remedy = loop_of(SC, x_d=SC.x_E - delta, k_i=K_I, f_res=f_res)
    with pytest.raises(ValueError, match="no equilibrium off the barrier: with k_i = 0.1"):
        remedy.free_equilibrium()
    run = remedy.simulate(t_end=40.0)
    assert run.f_e[-1] == pytest.approx(f_res, rel=1e-9)
    assert run.x_e[-1] == pytest.approx(remedy.contact_equilibrium().x_e, rel=1e-12)
    # without integral action the residual force moves x_i by k_f f_res = 40 mm > delta: contact
    eq = loop_of(SC, x_d=SC.x_E - delta, f_res=f_res).contact_equilibrium()
    assert eq.consistent and eq.f_e == pytest.approx(
        SC.k_E * (SC.k_f * f_res - delta) / (1 + SC.k_f * SC.k_E), rel=1e-9
    )


def test_the_residual_force_keeps_the_bouncing_run_on_the_barrier(bounced):
    f_res = 1.0
    loop = loop_of(SC, k_i=K_I, f_res=f_res)
    run = loop.simulate(t_end=40.0)  # slowest poles -1.07 1/s
    assert run.f_e[-1] == pytest.approx(f_res, rel=1e-9)
    assert run.x_e[-1] == pytest.approx(SC.x_E + f_res / SC.k_E, rel=1e-12)
    assert loop.contact_equilibrium().x_e == pytest.approx(run.x_e[-1], rel=1e-12)


# ----------------------------------------------------------------------------- the cost of f_res
def free_loop(ctl, k_f, k_i, T=None):
    """The free-motion loop with the force set point f as an input, by hand: state
    [x_r, v_r, x_e, v_e, q, w], input column (f): w' = f, q' = x_d + k_f f + k_i w - x_e."""
    X, b = plant_rows_by_hand(ctl, 0.0, T)
    M = np.zeros((7, 7)) if T is None else np.eye(7)  # last column: f (held constant)
    M[:4, :4], M[:4, 4] = X, b
    step = 1.0 if T is None else T
    M[4, 2], M[4, 5], M[4, 6] = -step, step * k_i, step * k_f
    M[5, 6] = step
    return M


@pytest.mark.parametrize("T_", [None, T], ids=["continuous", "sampled"])
@pytest.mark.parametrize("k_i", [0.0, K_I])
def test_the_free_space_error_of_the_residual_force(T_, k_i):
    ctl = SC.controller()
    f_res = 1.0
    loop = loop_of(SC, T=T_, k_i=k_i, f_res=f_res)
    drift = loop.free_drift()
    k = ctl.gains
    rate = k_i * f_res  # the command ramps at k_i f_res; x_e trails it by rate (k1 + k3)/k5
    assert drift.rate == pytest.approx(rate, rel=1e-12, abs=1e-15)
    assert drift.lag == pytest.approx(rate * (k[0] + k[2]) / k[4], rel=1e-8, abs=1e-15)
    assert drift.offset == pytest.approx(SC.k_f * f_res - drift.lag, rel=1e-8)
    # before the first contact the runs with and without f_res differ by the free loop's
    # response to the set point f_res, written here
    run = loop.simulate(t_end=SC.t_end)
    base = loop_of(SC, T=T_, k_i=k_i).simulate(t_end=SC.t_end)
    before = run.t < min(run.contact_times[0], base.contact_times[0])
    z0 = np.r_[np.zeros(6), f_res]
    G = free_loop(ctl, SC.k_f, k_i, T_)
    if T_ is None:
        resp = np.array([expm(G * t) @ z0 for t in run.t[before]])[:, 2]
    else:
        resp = np.array([np.linalg.matrix_power(G, i) @ z0 for i in range(before.sum())])[:, 2]
    np.testing.assert_allclose(run.x_e[before] - base.x_e[before], resp, rtol=1e-9, atol=1e-13)
    # far from any barrier the run follows the asymptote x_d + offset + rate t
    far = loop_of(SC, T=T_, k_i=k_i, f_res=f_res, x_E=5.0).simulate(t_end=20.0)
    np.testing.assert_allclose(far.x_e[-1], drift.x_e(far.t[-1]), rtol=0, atol=1e-10)
    assert len(far.contact_times) == 0

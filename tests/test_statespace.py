"""Tests of forcepos.statespace: the plant and a loop as labelled python-control state spaces.

Oracles: the plant written from SPEC's eqs. (1)-(6) (tests/reference.py), the report's steady
states of eqs. (19)-(20) for the loop's static gains, SPEC's sample-to-sample matrix, the exact
polynomials of Go (eq. 14), and the exact hybrid simulation in permanent contact, against which
python-control's own forced_response of the exported system is run.
"""

import control
import numpy as np
import pytest
from reference import spec_A, spec_sample_matrix

import forcepos
from forcepos.study import paper

K_E, K_F, T = 1e5, 0.02, 0.01


@pytest.fixture(scope="module", params=[1, 2], ids=["set1", "set2"])
def ctl(request):
    return paper.controller(request.param)


@pytest.mark.parametrize("period", [None, T], ids=["continuous", "sampled"])
@pytest.mark.parametrize("contact", [True, False], ids=["contact", "free"])
def test_the_poles_are_the_loops(ctl, period, contact):
    loop = forcepos.Loop(ctl, k_E=K_E, k_f=K_F, T=period, x_E=0.2, x_d=0.202)
    ss = loop.to_statespace(contact=contact)
    want = loop.poles() if contact else loop.free_motion().poles()
    got = ss.poles()
    assert len(got) == len(want) == 5
    scale = np.maximum(1.0, np.abs(want))
    for p in want:  # each of the loop's poles has its eigenvalue, to 1e-10 relative
        assert np.min(np.abs(got - p)) <= 1e-10 * max(1.0, abs(p)) * np.max(scale)
    assert ss.dt == (0 if period is None else period)


def test_the_matrices_are_specs(ctl):
    # SPEC's sampled loop in permanent contact (tests/reference.py), state [x_r, v_r, x_e, v_e, q]
    ss = forcepos.Loop(ctl, k_E=K_E, k_f=K_F, T=T).to_statespace()
    assert ss.state_labels == ["x_r", "v_r", "x_e", "v_e", "q"]
    np.testing.assert_allclose(ss.A, spec_sample_matrix(ctl, K_E, K_F * K_E, T), atol=1e-12)


def test_the_static_gains_are_the_reports_steady_states(ctl):
    # eqs. (19), (20): y = (x_d + k_f f_d + k_E k_f x_E)/(1 + g), f_e = k_E (y - x_E)
    loop = forcepos.Loop(ctl, k_E=K_E, k_f=K_F)
    ss = loop.to_statespace(inputs=("x_d", "f_d", "x_E"), outputs=("x_e", "f_e"))
    g = K_E * K_F
    dy = np.array([1.0, K_F, g]) / (1.0 + g)
    df = K_E * (dy - np.array([0.0, 0.0, 1.0]))
    np.testing.assert_allclose(control.dcgain(ss), np.vstack([dy, df]), rtol=1e-9, atol=1e-12)
    # sampled: the same static gains (the integral action holds at any period)
    sampled = loop.sampled(T).to_statespace(inputs=("x_d", "f_d", "x_E"), outputs=("x_e", "f_e"))
    np.testing.assert_allclose(control.dcgain(sampled), np.vstack([dy, df]), rtol=1e-7, atol=1e-9)


def test_go_from_the_state_space_is_the_exact_go(ctl):
    # with k_f = 0 the loop's response of x_e to x_d is Go(s) of eq. (14)
    ss = forcepos.Loop(ctl, k_E=K_E).to_statespace(inputs="x_d", outputs="x_e")
    go = forcepos.Go(ctl, K_E)
    for w in (0.1, 1.0, 12.0, 226.0, 1e3):
        a, b = complex(ss(1j * w)), complex(go(1j * w))
        assert abs(a - b) <= 1e-9 * abs(b)


@pytest.mark.parametrize("period", [None, T], ids=["continuous", "sampled"])
def test_forced_response_in_permanent_contact_is_the_simulation(period):
    # Fig. 14: at rest on the barrier (x_E = 0), f_d = 100 N, set #2, k_f = 0.02 m/N: the
    # simulated run never leaves the barrier, so the loop in contact is the whole story
    sc = paper.FIG14
    ctl = sc.controller()
    t_end = 2.0
    step = 1e-3 if period is None else period
    run = forcepos.simulate(ctl, **{**sc, "T": period, "t_end": t_end})
    assert len(run.contact_times) == 0
    loop = forcepos.Loop(ctl, k_E=sc.k_E, k_f=sc.k_f, x_E=sc.x_E, x_d=sc.x_d, f_d=sc.f_d, T=period)
    ss = loop.to_statespace(inputs=("x_d", "f_d", "x_E"), outputs=("x_e", "f_e"))
    t = np.arange(round(t_end / step) + 1) * step
    U = np.tile(np.array([[sc.x_d], [sc.f_d], [sc.x_E]]), (1, len(t)))
    out = control.forced_response(ss, T=t, U=U, X0=np.zeros(ss.nstates))
    np.testing.assert_allclose(out.outputs[0], run.x_e, rtol=0, atol=1e-9)  # m
    np.testing.assert_allclose(out.outputs[1], run.f_e, rtol=0, atol=1e-9 * sc.k_E)  # N


def test_the_plant_is_specs():
    plant = paper.PLANT
    for k_E in (0.0, 1e4, 1e5):
        ss = plant.to_statespace(k_E)
        np.testing.assert_array_equal(ss.A, spec_A(plant, k_E))
        assert ss.input_labels == ["u", "x_E"]
        assert ss.output_labels == ["x_r", "v_r", "x_e", "v_e", "f_e", "f_s"]
    # in contact, statically: k_s (x_r - x_e) = u and k_s (x_r - x_e) = k_E (x_e - x_E):
    # x_e = x_E + u / k_E, x_r = x_e + u / k_s, f_e = f_s = u
    ss = plant.to_statespace(1e5)
    u = 3.0
    y = control.dcgain(ss) @ np.array([u, 0.2])
    np.testing.assert_allclose(y[[0, 2, 4, 5]], [0.2 + u / 1e5 + u / 3000, 0.2 + u / 1e5, u, u])


def test_bad_labels_are_refused_by_name():
    loop = forcepos.Loop(paper.controller(1), k_E=K_E, k_f=K_F, T=T)
    with pytest.raises(ValueError, match="inputs must be distinct names from x_d, f_d, x_E"):
        loop.to_statespace(inputs=("x_d", "k_f"))
    with pytest.raises(ValueError, match="outputs must be distinct names"):
        loop.to_statespace(outputs=("x_e", "x_e"))
    with pytest.raises(ValueError, match="outputs must be distinct names"):
        loop.to_statespace(outputs=("nothing",))


def test_a_state_space_where_a_plant_is_expected_is_refused_with_what_is_accepted():
    sys = control.ss([[0.0]], [[1.0]], [[1.0]], [[0.0]])
    with pytest.raises(TypeError, match=r"plant must be a forcepos.Plant .*got control.StateSpace"):
        forcepos.design_position_controller(sys, [-5, -9, -14, -18, -20])
    with pytest.raises(ValueError, match="controller must be a forcepos.PositionController"):
        forcepos.force_gain_bound(sys, 1e5)

"""Tests of the wrist sensor (Loop option sensor="wrist") and forcepos.analysis.sensor.

Oracles: Newton's law for the end effector, m_e x_e'' = f_s - f_e, checked along the exact run
by differentiating its dense output; the loop with x_i = x_d + k_f (f_d - f_s) written here.
"""

import math

import numpy as np
import pytest
from reference import is_stable as stable
from reference import plant_rows_by_hand

import forcepos
from forcepos.loop import Loop
from forcepos.shortcuts import free_motion_force_bound
from forcepos.study import paper

T = paper.T
PLANT = paper.PLANT


def wrist_loop(ctl, k_E, k_f, T=None, contact=True):
    """The report's loop reading the wrist force f_s = k_s (x_r - x_e) + c_s (v_r - v_e), by hand."""
    p = ctl.plant
    X, b = plant_rows_by_hand(ctl, k_E if contact else 0.0, T)
    f_s = np.array([p.k_s, p.c_s, -p.k_s, -p.c_s])
    q_row = -k_f * f_s - np.array([0.0, 0.0, 1.0, 0.0])  # q' = x_i - x_e, x_i = -k_f f_s
    M = np.zeros((5, 5)) if T is None else np.eye(5)
    M[:4, :4], M[:4, 4] = X, b
    M[4, :4] = q_row * (1.0 if T is None else T)
    return M


@pytest.fixture(scope="module", params=[1, 2], ids=["set1", "set2"])
def ctl(request):
    return paper.controller(request.param)


def test_wrist_minus_tip_force_is_the_inertia_force_along_a_run():
    # Fig. 8 with the wrist sensor: 48 contact events; Newton for the end effector at every
    # instant, the acceleration from the exact dense output (central differences of v_e)
    sc = paper.FIG8
    run = forcepos.simulate(sc.controller(), **sc, sensor="wrist")
    assert len(run.contact_times) > 20
    rng = np.random.default_rng(1)
    t = np.sort(rng.uniform(0.01, sc.t_end - 0.01, 400))
    # keep away from contact events and sample instants (where x_e''' jumps)
    events = np.r_[run.contact_times, run.t]
    h = 1e-6
    t = t[np.min(np.abs(t[:, None] - events[None, :]), axis=1) > 10 * h]
    x = run.state_at(t)
    f_s = PLANT.k_s * (x[:, 0] - x[:, 2]) + PLANT.c_s * (x[:, 1] - x[:, 3])
    f_e = run.f_e_at(t)
    a_e = (run.state_at(t + h)[:, 3] - run.state_at(t - h)[:, 3]) / (2 * h)
    inertia = PLANT.m_e * a_e
    scale = np.max(np.abs(inertia))
    assert scale > 10.0  # the impacts: tens of N of inertia force in the wrist reading
    np.testing.assert_allclose(f_s - f_e, inertia, rtol=0, atol=2e-6 * scale)
    # the force the loop read at the samples is f_s: it sets x_i through the integral q
    names = run.state_names
    q = run.states[:, names.index("q")]
    f_s_k = PLANT.k_s * (run.x[:, 0] - run.x[:, 2]) + PLANT.c_s * (run.x[:, 1] - run.x[:, 3])
    x_i = sc.x_d + sc.k_f * (sc.f_d - f_s_k)
    np.testing.assert_allclose(np.diff(q), T * (x_i - run.x_e)[:-1], rtol=1e-10, atol=1e-15)


@pytest.mark.parametrize("k_E", paper.K_E_VALUES)
@pytest.mark.parametrize("sampled", [False, True], ids=["continuous", "sampled"])
def test_the_wrist_loop_is_the_one_written_here(ctl, k_E, sampled):
    Ts = T if sampled else None
    for k_f in (0.002, 0.02):
        got = np.sort_complex(forcepos.force_loop_poles(ctl, k_E, k_f, T=Ts, sensor="wrist"))
        want = np.sort_complex(np.linalg.eigvals(wrist_loop(ctl, k_E, k_f, Ts)))
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-10 * np.abs(want).max())
    # both bounds, exact: the hand-written loop is stable just below them, unstable above
    g = forcepos.max_force_gain(ctl, k_E, T=Ts, sensor="wrist")
    assert stable(wrist_loop(ctl, k_E, g * (1 - 1e-7) / k_E, Ts), sampled)
    assert not stable(wrist_loop(ctl, k_E, g * (1 + 1e-7) / k_E, Ts), sampled)
    # and the wrist bound is not the tip's
    assert g != pytest.approx(forcepos.max_force_gain(ctl, k_E, T=Ts), rel=1e-3)


@pytest.mark.parametrize("sampled", [False, True], ids=["continuous", "sampled"])
def test_the_wrist_closes_the_force_loop_in_free_motion(ctl, sampled):
    Ts = T if sampled else None
    b = free_motion_force_bound(ctl, T=Ts)
    assert 0.0 < b.k_f_max < 1.0 and b.method.startswith("exact")
    assert stable(wrist_loop(ctl, 0.0, b.k_f_max * (1 - 1e-7), Ts, contact=False), sampled)
    assert not stable(wrist_loop(ctl, 0.0, b.k_f_max * (1 + 1e-7), Ts, contact=False), sampled)
    # the tip sensor reads nothing off the barrier: its free-motion loop ignores k_f
    tip = free_motion_force_bound(ctl, T=Ts, sensor="tip")
    assert math.isinf(tip.k_f_max) and "does not depend on k_f" in tip.describe()
    # k_f = 0.02 moves the free-motion poles away from the designed ones
    free = Loop(ctl, k_E=0.0, k_f=0.02, T=Ts, sensor="wrist")
    want = np.linalg.eigvals(wrist_loop(ctl, 0.0, 0.02, Ts, contact=False))
    np.testing.assert_allclose(
        np.sort_complex(free.poles()), np.sort_complex(want), rtol=1e-9, atol=1e-12
    )
    if not sampled:
        assert np.min(np.abs(want[:, None] - np.asarray(ctl.poles)[None, :])) > 0.1


def test_at_k_E_0_the_bound_in_k_f_k_E_is_refused_for_the_wrist():
    ctl = paper.controller(1)
    with pytest.raises(ValueError, match="k_E = 0 with sensor = 'wrist'.*free_motion_force_bound"):
        forcepos.max_force_gain(ctl, 0.0, sensor="wrist")
    assert math.isinf(forcepos.max_force_gain(ctl, 0.0))  # the tip: the force loop is open


def test_at_rest_in_contact_the_wrist_reads_the_tip_force():
    # Fig. 14 (pure force, stable): the same steady state, eq. (20), whichever sensor
    sc = paper.FIG14
    run = forcepos.simulate(sc.controller(), **{**sc, "t_end": 20.0}, sensor="wrist")
    want = sc.k_E * sc.k_f * sc.f_d / (1 + sc.k_E * sc.k_f)
    assert run.f_e[-1] == pytest.approx(want, rel=1e-9)
    x = run.x[-1]
    assert PLANT.k_s * (x[0] - x[2]) + PLANT.c_s * (x[1] - x[3]) == pytest.approx(want, rel=1e-7)


def test_a_bad_sensor_is_refused():
    with pytest.raises(ValueError, match="sensor must be one of 'tip', 'wrist'; got 'elbow'"):
        forcepos.simulate(paper.controller(1), **paper.FIG8, sensor="elbow")
    with pytest.raises(ValueError, match="f_res must be >= 0 N"):
        Loop(paper.controller(1), k_E=1e5, f_res=-1.0)

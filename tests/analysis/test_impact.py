"""Tests of forcepos.analysis.impact: the first impact, bouncing, the critical pair, contact rates.

Oracle: the first contact integrated by scipy's solve_ivp (DOP853, event location on
``x_e = x_E`` and on the end effector's velocity) from SPEC's sampled-data semantics, with the
plant matrices written in the test from SPEC's equations; eigenvalues of those matrices for the
contact mode and the critical pair.
"""

import math

import numpy as np
import pytest
from reference import spec_A
from scipy.integrate import solve_ivp

import forcepos
from forcepos.analysis import impact
from forcepos.study import paper

PLANT = paper.PLANT


def first_contact_reference(sc):
    """Impact time and velocity, peak force (and when), break time and velocity of ``sc``'s
    first contact from free space, by solve_ivp on SPEC's sampled loop."""
    ctl = sc.controller()
    k, k5 = np.asarray(ctl.gains[:4]), ctl.gains[4]
    A = (spec_A(PLANT, 0.0), spec_A(PLANT, sc.k_E))
    B = np.array([0.0, 1.0 / PLANT.m_r, 0.0, 0.0])
    D = np.array([0.0, 0.0, 0.0, 1.0 / PLANT.m_e])
    T, x, q, mode = sc.T, np.zeros(4), 0.0, 0
    out, peak = {}, (0.0, None)
    opts = {"method": "DOP853", "rtol": 1e-12, "atol": 1e-15}
    for n in range(int(round(sc.t_end / T))):
        f_e = sc.k_E * (x[2] - sc.x_E) if mode else 0.0
        u = k5 * q - k @ x
        q += T * (sc.x_d + sc.k_f * (sc.f_d - f_e) - x[2])
        t, t1 = n * T, (n + 1) * T
        while t < t1:

            def rhs(_t, y, m=mode, u=u):
                return A[m] @ y + B * u + m * D * sc.k_E * sc.x_E

            def surface(_t, y):
                return y[2] - sc.x_E

            def top(_t, y):  # the end effector's velocity: the force peaks where it is 0
                return y[3]

            surface.terminal, surface.direction = True, -1 if mode else 1
            top.direction = -1
            sol = solve_ivp(rhs, (t, t1), x, events=[surface, top], dense_output=True, **opts)
            if mode and len(sol.t_events[1]):
                tp = float(sol.t_events[1][0])
                fp = sc.k_E * (sol.sol(tp)[2] - sc.x_E)
                if fp > peak[0]:
                    peak = (fp, tp)
            if sol.status == 1:
                t = float(sol.t_events[0][0])
                x = sol.y_events[0][0].copy()
                if mode == 0:
                    out["impact"], out["velocity"] = t, x[3]
                else:
                    out["break"], out["rebound"] = t, x[3]
                    out["peak"], out["peak_time"] = peak
                    return out
                mode = 1 - mode
                x[2] = sc.x_E
                t += 1e-12  # off the surface, so that the same crossing is not found again
                x = sol.sol(t) if mode == 0 else x
                continue
            x, t = sol.y[:, -1], t1
    raise AssertionError("no first contact")


@pytest.fixture(scope="module")
def fig8():
    return forcepos.simulate(paper.FIG8.controller(), **paper.FIG8)


@pytest.mark.parametrize("sc", [paper.FIG8, paper.FIG9, paper.FIG11], ids=lambda s: s.figure)
def test_first_impact_against_solve_ivp(sc):
    run = forcepos.simulate(sc.controller(), **sc)
    im = impact.first_impact(run)
    ref = first_contact_reference(sc)
    assert im.time == pytest.approx(ref["impact"], abs=1e-9)
    assert im.velocity == pytest.approx(ref["velocity"], rel=1e-7)
    assert im.time + im.duration == pytest.approx(ref["break"], abs=1e-9)
    assert im.peak_force == pytest.approx(ref["peak"], rel=1e-7)
    assert im.peak_time == pytest.approx(ref["peak_time"], abs=1e-8)
    assert im.rebound_velocity == pytest.approx(ref["rebound"], rel=1e-6)
    assert im.restitution == pytest.approx(-ref["rebound"] / ref["velocity"], rel=1e-6)
    # The contact mode of SPEC's A(k_E), and the elastic estimate v sqrt(m_e k_E).
    omega_d = np.max(np.linalg.eigvals(spec_A(PLANT, sc.k_E)).imag)
    assert im.half_period == pytest.approx(math.pi / omega_d, rel=1e-12)
    assert im.elastic_force == pytest.approx(ref["velocity"] * math.sqrt(2.0 * sc.k_E), rel=1e-7)
    assert im.samples == pytest.approx(im.duration / 0.01)
    assert im.steady_force == pytest.approx(sc.k_E * 0.002 / (1 + sc.k_E * sc.k_f), rel=1e-12)


def test_fig8_impact_is_elastic_and_within_half_a_contact_period(fig8):
    # The numbers: about 8 mm/s, 14 ms (1.4 samples), 3.5 N against a steady 0.1 N.
    im = impact.first_impact(fig8)
    assert im.velocity == pytest.approx(7.852e-3, abs=1e-6)
    assert im.duration == pytest.approx(0.01421, abs=1e-5)
    assert im.half_period == pytest.approx(0.013843, abs=1e-6)
    assert im.samples == pytest.approx(1.42, abs=0.01)
    assert im.peak_force == pytest.approx(3.465, abs=1e-3)
    assert im.peak_force == pytest.approx(im.elastic_force, rel=0.015)
    assert im.peak_force / im.steady_force > 30


def test_a_run_that_never_touches_has_no_impact():
    sc = paper.FIG8
    run = forcepos.simulate(sc.controller(), **{**sc, "t_end": 1.0})  # contact at 1.29 s
    assert impact.first_impact(run) is None
    assert len(run.contact_times) == 0


def test_peak_force_is_where_the_velocity_vanishes(fig8):
    im = impact.first_impact(fig8)
    f, t = impact.peak_force(fig8, im.time, im.time + im.duration)
    assert (f, t) == (im.peak_force, im.peak_time)
    assert abs(fig8.state_at([t])[0, 3]) < 1e-12  # m/s
    grid = np.linspace(im.time, im.time + im.duration, 20001)
    assert f >= np.max(fig8.f_e_at(grid)) - 1e-12


def test_fig13_loses_contact_after_its_overshoot():
    sc = paper.FIG13
    run = forcepos.simulate(sc.controller(), **sc)
    loss = impact.first_contact_loss(run)
    breaks = run.contact_times[np.array(run.contact_kinds) == "break"]
    assert loss.time == breaks[0] == pytest.approx(0.4913, abs=1e-4)
    assert loss.peak_force == pytest.approx(211.82, abs=0.01)
    assert loss.overshoot == pytest.approx(loss.peak_force / 100.0 - 1.0)
    assert loss.min_force_after_peak == 0.0
    assert abs(run.state_at([loss.peak_time])[0, 3]) < 1e-12
    # The continuous-time controller stays on: its force dips to about 2.6 N.
    cont = impact.first_contact_loss(forcepos.simulate(sc.controller(), **{**sc, "T": None}))
    assert math.isnan(cont.time)
    assert cont.peak_force == pytest.approx(197.89, abs=0.01)
    assert cont.min_force_after_peak == pytest.approx(2.557, abs=0.01)


def test_critical_pair_of_the_report_loops():
    ctl = paper.controller(1)
    # Continuous: the report's -0.021 +- j11.9 (section 5); its growth rate is the verdict's.
    c = impact.critical_pair(forcepos.Loop(ctl, k_E=1e5, k_f=0.02))
    assert c.pole == pytest.approx(complex(-0.02066, 11.940), abs=1e-3)
    assert c.growth_rate == pytest.approx(c.pole.real) and c.omega == pytest.approx(c.pole.imag)
    assert c.period == pytest.approx(2 * math.pi / c.omega)
    s = impact.critical_pair(forcepos.Loop(ctl, k_E=1e5, k_f=0.02, T=0.01))
    v = forcepos.stability(ctl, 1e5, 0.02, T=0.01)
    assert s.growth_rate == pytest.approx(v.growth_rate, rel=1e-12)
    assert abs(s.pole) == pytest.approx(v.spectral_radius, rel=1e-12)
    assert s.omega == pytest.approx(np.angle(s.pole) / 0.01)


def test_dominant_period_of_known_signals():
    t = np.arange(0.0, 20.0, 0.01)
    assert impact.dominant_period(t, np.sin(2 * np.pi * t / 0.62)) == pytest.approx(0.62, abs=2e-3)
    # Two bounces per cycle of 0.63 s (as Fig. 11): the cycle, not the half.
    pulses = np.exp(-(((t % 0.63) - 0.1) ** 2) / 2e-4) + 0.6 * np.exp(
        -(((t % 0.63) - 0.34) ** 2) / 2e-4
    )
    assert impact.dominant_period(t, pulses) == pytest.approx(0.63, abs=5e-3)
    assert math.isnan(impact.dominant_period(t, np.ones_like(t)))


def test_bouncing_of_a_stable_and_an_unstable_loop():
    long = {
        sc.figure: forcepos.simulate(sc.controller(), **{**sc, "t_end": 20.0})
        for sc in (paper.FIG8, paper.FIG9)
    }
    b8, b9 = impact.bouncing(long["Fig. 8"]), impact.bouncing(long["Fig. 9"])
    assert b9.settled and b9.events == 45 and math.isnan(b9.period)
    assert b9.rate == 45 / 20.0  # the window (20 s) is the whole run here
    assert impact.bouncing(long["Fig. 9"], window=10.0).rate == 0.0
    assert b9.last_break == pytest.approx(3.6291, abs=1e-4)
    assert not b8.settled and b8.events == len(long["Fig. 8"].contact_times)
    assert b8.period == pytest.approx(0.62, abs=0.03)  # against its critical pair's 0.53 s
    assert b8.critical.period == pytest.approx(0.531, abs=1e-3)
    last = long["Fig. 8"].contact_times
    assert b8.rate == pytest.approx(np.count_nonzero(last >= 0.0) / 20.0)
    assert b8.horizon == 20.0


def test_contact_rate_counts_every_event(fig8):
    edges, rate = impact.contact_rate(fig8, 0.5)
    assert edges[0] == 0.0 and edges[-1] == pytest.approx(5.0) and len(rate) == 10
    assert np.sum(rate * 0.5) == len(fig8.contact_times) == 52
    assert rate[0] == 0.0  # nothing before the impact at 1.29 s

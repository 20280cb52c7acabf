"""Every result type's describe(): one line (or a few) with units, on real cases of the report.

Each test reads the numbers back out of the text (with their units) and compares them with the
object's attributes or with an independent computation (SPEC's equations, a run's own arrays):
a describe() that printed a stale, wrong or unit-less number fails here.
"""

import math
import re

import numpy as np
import pytest

import forcepos as fp
from forcepos import montecarlo, sampling, search
from forcepos.analysis import bouncing, critical_pair, first_impact
from forcepos.analysis.impact import first_contact_loss
from forcepos.analysis.integral import gain_plane
from forcepos.analysis.margins import open_loop
from forcepos.study import paper

_NUMBER = r"([-+]?(?:\d[\d,]*\.?\d*(?:e[-+]?\d+)?|inf|nan))"


def read(text: str, pattern: str) -> float:
    """The number at ``{}`` in ``pattern`` (the rest literal, units included) found in ``text``."""
    head, tail = pattern.split("{}")
    match = re.search(re.escape(head) + _NUMBER + re.escape(tail), text)
    assert match, f"{pattern!r} not in {text!r}"
    return float(match.group(1).replace(",", ""))


def near(x, digits: int = 4):
    """``pytest.approx`` to the ``digits`` significant digits a describe prints."""
    return pytest.approx(x, rel=0.6 * 10.0 ** (1 - digits), abs=1e-300)


@pytest.fixture(scope="module")
def fig8():
    """Fig. 8: set #1, sampled at 10 ms, unstable in contact, bouncing."""
    return fp.simulate(paper.FIG8.controller(), **paper.FIG8)


@pytest.fixture(scope="module")
def fig9():
    """Fig. 9: set #2, sampled at 10 ms, stable in contact, settles."""
    return fp.simulate(paper.FIG9.controller(), **paper.FIG9)


# ----------------------------------------------------------------------------- analysis
def test_verdict_is_its_message(fig8, fig9):
    for run in (fig8, fig9):
        v = run.verdict
        d = v.describe()
        assert d == v.message == str(v)
        assert read(d, "spectral radius {} (") == near(v.spectral_radius, 7)
        assert read(d, "growth rate {} 1/s") == near(v.growth_rate, 3)
        # ln(rho)/T, the s-plane equivalent, from the poles themselves
        rho = np.max(np.abs(v.poles))
        assert read(d, "growth rate {} 1/s") == near(math.log(rho) / run.T, 3)
    assert fig8.verdict.describe().startswith("unstable")
    assert fig9.verdict.describe().startswith("stable")


def test_steady_state_against_eqs_19_to_24(fig9):
    ss = fig9.expected
    d = ss.describe()
    k_E, k_f, x_E, x_d = fig9.k_E, fig9.k_f, fig9.x_E, fig9.x_d
    y = (x_d + k_E * k_f * x_E) / (1 + k_E * k_f)  # eq. (19) with f_d = 0
    assert d.startswith("in contact")
    assert read(d, "y = {} m") == near(y, 7)
    assert read(d, "e_y = {} m") == near((x_d - x_E) / (1 + k_E * k_f), 3)  # eq. (23)
    assert read(d, "f_e = {} N") == near(k_E * (x_d - x_E) / (1 + k_E * k_f), 6)  # eq. (24)
    assert read(d, "e_f = {} N") == near(ss.e_f, 3)
    off = fp.steady_state(x_d=0.1, f_d=0.0, x_E=0.2, k_E=1e5, k_f=0.02).describe()
    assert off.startswith("off the barrier") and read(off, "f_e = {} N") == 0.0
    assert read(off, "e_y = {} m") == near(-0.1, 3)


@pytest.fixture(scope="module")
def residual_loop():
    # section IV: integral force action and a residual force, set point x_d off the barrier
    return fp.Loop(paper.controller(1), k_E=1e5, k_f=0.002, x_E=0.2, x_d=0.19, k_i=0.01, f_res=1.0)


def test_equilibrium_with_integral_action(residual_loop):
    eq = residual_loop.contact_equilibrium()
    d = eq.describe()
    assert d.startswith("rest in contact")
    # with k_i > 0 the integral forces f_m = max(f_d, f_res) = 1 N, x_e = x_E + f_m/k_E
    assert read(d, "f_m = {} N") == near(1.0, 6)
    assert read(d, "f_e = {} N") == near(1.0, 6)
    assert read(d, "x_e = {} m") == near(0.2 + 1.0 / 1e5, 7)
    assert read(d, "gap {} m") == near(-1e-5, 3)
    assert read(d, "x_r = {} m") == near(eq.x_r, 7)
    assert read(d, "w = {} N s") == near(eq.w, 6)
    free = fp.Loop(paper.controller(1), k_E=1e5, k_f=0.002, x_E=0.2, x_d=0.19, k_i=0.01)
    rest = free.free_equilibrium(w=0.5).describe()
    # off the barrier x_e = x_d + k_i w = 0.19 + 0.005 m
    assert rest.startswith("rest off the barrier")
    assert read(rest, "x_e = {} m") == near(0.195, 7)
    assert read(rest, "w = {} N s") == near(0.5, 6)
    # computed off the barrier but beyond it: not a rest state of the unilateral contact
    beyond = free.free_equilibrium(w=2.0)
    assert not beyond.consistent
    assert beyond.describe().startswith("no rest state off the barrier")


def test_free_drift(residual_loop):
    drift = residual_loop.free_drift()
    d = drift.describe()
    # the command ramps at k_i f_set = 0.01 m/(N s) * 1 N
    assert read(d, "drift at {} m/s") == near(0.01)
    assert read(d, "x_d = {} m") == near(0.19, 7)
    assert read(d, "offset {} m") == near(drift.offset)
    assert read(d, "lag {} m") == near(drift.lag)
    # the offset is k_f f_set - lag (FreeDrift's own definition)
    assert read(d, "offset {} m") == near(0.002 * 1.0 - read(d, "lag {} m"), 3)
    still = fp.Loop(paper.controller(1), k_E=1e5, k_f=0.002, x_E=0.2, x_d=0.19).free_drift()
    assert read(still.describe(), "rests at x_d + {} m") == near(still.offset, 3)


def test_impact(fig8):
    imp = first_impact(fig8)
    d = imp.describe()
    assert read(d, "first impact at t = {} s") == near(fig8.contact_times[0], 6)
    assert read(d, "at {} m/s") == near(imp.velocity)
    # half the period of the contact mode: pi / omega_d of A(k_E), eq. (5)
    omega_d = max(np.linalg.eigvals(paper.PLANT.A(fig8.k_E)).imag)
    assert read(d, "half period {} ms") == near(1e3 * math.pi / omega_d)
    duration = fig8.contact_times[1] - fig8.contact_times[0]
    assert read(d, "first contact {} ms") == near(1e3 * duration)
    assert read(d, "ms, {} samples") == near(duration / fig8.T, 3)
    assert read(d, "peak force {} N") == near(imp.peak_force)
    # the elastic impact's peak: v sqrt(m_e k_E)
    assert read(d, "elastic impact {} N") == near(imp.velocity * math.sqrt(paper.PLANT.m_e * 1e5))
    assert read(d, "steady force {} N") == near(fig8.expected.f_e)
    assert read(d, "restitution {})") == near(-imp.rebound_velocity / imp.velocity, 3)


def test_contact_loss():
    leaves = first_contact_loss(fp.simulate(paper.FIG13.controller(), **paper.FIG13))
    d = leaves.describe()
    assert read(d, "leaves the barrier at t = {} s") == near(leaves.time, 6)
    assert read(d, "a peak of {} N") == near(leaves.peak_force)
    assert read(d, "f_d = {} N") == near(100.0)
    assert read(d, "overshoot {} %") == near(100 * (leaves.peak_force / 100.0 - 1), 3)
    stays = first_contact_loss(fp.simulate(paper.FIG14.controller(), **paper.FIG14))
    d = stays.describe()
    assert d.startswith("stays on the barrier") and math.isnan(stays.time)
    assert read(d, "least force after the peak {} N") == near(stays.min_force_after_peak)


def test_critical_pair_and_bouncing(fig8, fig9):
    pair = critical_pair(fig8.loop)
    d = pair.describe()
    # set #1 at 10 ms: the unstable pair is the loop's most unstable pole (the verdict's rate)
    assert read(d, "growth rate {} 1/s") == near(fig8.verdict.growth_rate, 3)
    assert d.endswith("unstable")
    z = complex(read(d, "z = {} +-"), read(d, "+- {}j"))
    assert read(d, "T = {} ms") == 10.0
    assert read(d, "): {} rad/s") == near(abs(np.angle(z)) / 0.01, 3)
    assert read(d, "period {} s") == near(2 * math.pi / pair.omega)
    s_pair = critical_pair(fig8.loop.continuous()).describe()
    assert " 1/s:" in s_pair and read(s_pair, "s = {} +-") < 0  # continuous: stable
    b8, b9 = bouncing(fig8), bouncing(fig9)
    d8, d9 = b8.describe(), b9.describe()
    assert d8.startswith("not settled after 5 s")
    assert read(d8, "s: {} contact events") == len(fig8.contact_times)
    late = np.count_nonzero(fig8.contact_times >= fig8.t_end - 20.0) / fig8.t_end
    assert read(d8, "events, {} events/s") == near(late, 3)
    assert read(d8, "period {} s") == near(b8.period)
    assert d8.splitlines()[1] == pair.describe()
    assert d9.startswith("settled on the barrier within 5 s")
    breaks = [t for t, k in zip(fig9.contact_times, fig9.contact_kinds) if k == "break"]
    assert read(d9, "the last break at t = {} s") == near(breaks[-1], 6)
    assert read(d9, "growth rate {} 1/s") == near(critical_pair(fig9.loop).growth_rate, 3)


def test_root_locus_and_frequency_response():
    loop = fp.Loop(paper.controller(1), k_E=1e5, k_f=0.02)
    rl = loop.root_locus()
    d = rl.describe()
    assert d.startswith("s-plane root locus at k_E = 100000 N/m")
    assert read(d, "N/m: {} branches") == rl.roots.shape[1] == 5
    assert read(d, "<= k_f k_E <= {} (") == near(rl.gains[-1], 6)
    assert read(d, "({} gains)") == len(rl.gains)
    # Go has 5 poles and the finite zero -k_s/c_s: 4 asymptotes at 45 + k 90 degrees
    assert read(d, "; {} asymptotes") == 4
    assert "at 45, 135, 225, 315 deg" in d
    assert read(d, "from {} 1/s") == near((np.sum(rl.poles) - np.sum(rl.zeros)).real / 4)
    assert d.splitlines()[1] == rl.bound.describe()
    z = loop.sampled(0.01).root_locus().describe()
    assert z.startswith("z-plane (T = 10 ms) root locus")
    fr = loop.frequency_response()
    d = fr.describe()
    assert read(d, "at {} frequencies") == len(fr.omega)
    assert read(d, "from {} to") == near(fr.omega[0])
    assert read(d, "to {} rad/s") == near(fr.omega[-1])
    assert read(d, "|L| from {} dB") == near(np.max(20 * np.log10(np.abs(fr.response))))
    assert d.splitlines()[1] == fr.margins.describe()


def test_the_loops_other_views():
    loop = fp.Loop(paper.controller(1), k_E=1e5, k_f=0.02, T=0.01)
    ol = open_loop(loop).describe()
    assert read(ol, "g = k_f k_E = {}:") == near(2000.0, 6) and "T = 10 ms" in ol
    cont = open_loop(loop.continuous()).describe()
    assert "degrees 1/5" in cont  # N = the finite zero's first-order factor, P of degree 5
    poly = loop.continuous().polynomials().describe()
    assert read(poly, "Go(0) = {})") == 1.0  # eq. (14): Go(0) = 1 exactly
    gp = gain_plane(loop).describe()
    assert read(gp, "k_E = {} N/m") == 1e5 and "T = 10 ms" in gp
    modes = paper.PLANT.modes(1e5)
    osc = [m for m in modes if m.kind == "oscillatory"][0].describe()
    # the contact mode rings at about 226.9 rad/s (eq. 5 at 1e5 N/m)
    assert read(osc, "omega_n = {} rad/s") == near(226.9)
    w = np.linalg.eigvals(paper.PLANT.A(1e5))
    assert read(osc, "omega_n = {} rad/s") == near(np.max(np.abs(w[w.imag > 0])))


# ----------------------------------------------------------------------------- simulation
def test_simulation_result(fig8, fig9):
    d = fig9.describe()
    assert d.startswith("completed: 5 s at T = 10 ms")
    assert read(d, "ms, {} contact events") == len(fig9.contact_times)
    assert read(d, "final x_e = {} mm") == near(1e3 * fig9.x_e[-1], 9)
    assert read(d, "f_e = {} N") == near(fig9.f_e[-1])
    # the contact force k_E (x_e - x_E) at the last sample, from the printed position
    x_e = read(d, "final x_e = {} mm") / 1e3
    assert read(d, "f_e = {} N") == pytest.approx(fig9.k_E * (x_e - fig9.x_E), rel=1e-3)
    assert "unstable" not in d
    d8 = fig8.describe()
    assert read(d8, "growth rate {} 1/s") == near(fig8.verdict.growth_rate, 3)
    ev = fig8.contacts[0]
    assert ev.describe() == f"contact made at t = {fig8.contact_times[0]:.9g} s"
    assert read(fig8.contacts[1].describe(), "contact broken at t = {} s") == near(
        fig8.contact_times[1], 9
    )


def test_a_diverged_run_says_what_grows():
    # poles far too fast for a 50 ms controller: the sampled free-motion loop diverges
    fast = fp.design_position_controller(paper.PLANT, [-30, -35, -40, -45, -50])
    run = fp.simulate(fast, k_E=1e5, k_f=0.02, x_E=100.0, x_d=0.1, f_d=0.0, T=0.05, t_end=60.0)
    d = run.describe()
    assert d.startswith("diverged") and "final" not in d
    assert read(d, "stopped at t = {} s") == near(run.t_end, 6)
    free = fp.stability(fast, 0.0, 0.0, T=0.05)
    assert "in free motion the loop is unstable" in d
    assert read(d, "growth rate {} 1/s") == near(math.log(free.spectral_radius) / 0.05, 3)


def test_batch_result():
    ctl = paper.controller(1)
    batch = fp.simulate_batch(
        ctl, k_E=[1e5, 1e4, 1e5], k_f=[0.02, 0.02, 0.002], x_E=0.2, x_d=0.202, f_d=0.0,
        T=0.01, t_end=5.0,
    )  # fmt: skip
    d = batch.describe()
    assert read(d, "{} runs of 5 s at T = 10 ms") == 3
    assert read(d, ": {} completed") == int(batch.completed.sum())
    assert read(d, "; {} settled") == int(batch.settled.sum())
    assert read(d, "{} loops unstable in contact") == int((~batch.stable).sum()) == 2
    # Fig. 11's loop (k_E = 1e4 N/m) grows fastest: spectral radius 1.005732 at 10 ms
    rho = max(
        fp.stability(ctl, k, f, T=0.01).spectral_radius for k, f in [(1e5, 0.02), (1e4, 0.02)]
    )
    assert read(d, "growth rates up to {} 1/s") == near(math.log(rho) / 0.01, 3)
    assert read(d, "at the samples {} N") == near(np.max(batch.f_e))
    fast = fp.design_position_controller(paper.PLANT, [-30, -35, -40, -45, -50])
    gone = fp.simulate_batch(
        fast, k_E=1e5, k_f=0.02, x_E=[100.0, 0.2], x_d=[0.1, 0.2], f_d=0.0, T=0.05, t_end=5.0
    ).describe()
    free = fp.stability(fast, 0.0, 0.0, T=0.05)
    assert read(gone, "{} diverged in free motion") == 2
    assert read(gone, "grow at up to {} 1/s") == near(math.log(free.spectral_radius) / 0.05, 3)


# ----------------------------------------------------------------------------- tools
def test_monte_carlo_and_its_estimates():
    ctl = paper.controller(2)
    mc = montecarlo.monte_carlo(
        ctl, paper.FIG9, n=8, seed=1, k_E=(1e4, 1e6), t_end=2.0, progress=False
    )
    d = mc.describe()
    s = mc.summary
    assert read(d, "{} runs of 2 s at T = 10 ms") == 8 and "drawn: k_E; seed 1" in d
    assert read(d, "): {} loops unstable") == int((~mc.table["stable"]).sum())
    assert read(d, "P(sustained bouncing) = {} (") == near(mc.table["bouncing"].mean(), 3)
    median = float(np.median(mc.table["final_force_error"][~mc.table["bouncing"]]))
    assert read(d, "median final force error {} N") == near(median, 2)
    q = s.force_error[0]
    dq = q.describe()
    assert read(dq, "{} % quantile") == 5
    errors = mc.table.loc[mc.table["completed"] & ~mc.table["bouncing"], "final_force_error"]
    assert read(dq, "quantile {} N") == near(float(np.quantile(errors, 0.05)))
    assert read(dq, "to {} N)") == near(q.high)
    bm = montecarlo.bouncing_map(
        ctl, paper.FIG9, k_f=[0.002, 0.03], k_E=[1e4, 1e5], n=2, seed=1, t_end=2.0,
        progress=False,
    )  # fmt: skip
    d = bm.describe()
    assert read(d, "on {} x 2 cells") == 2 and read(d, "), {} runs each") == 2
    assert read(d, "k_f {} to") == 0.002 and read(d, "to {} m/N") == 0.03
    assert read(d, "each: {} to") == near(bm.p.min(), 3)
    assert read(d, "; {} cells unstable") == int((~bm.stable).sum())


def test_sampling_results():
    ctl = paper.controller(2)
    sweep = sampling.bound_against_period(ctl, 1e5, [1e-3, 1e-2], label="set #2")
    d = sweep.describe()
    for T in (1e-3, 1e-2):
        g = fp.force_gain_bound(ctl, 1e5, T=T).g_max
        assert read(d, f"{{}} at T = {T * 1e3:g} ms") == near(g, 6)
    assert read(d, "(continuous {})") == near(fp.force_gain_bound(ctl, 1e5).g_max, 6)
    cost = sampling.delay_cost(ctl, 1e5, 0.01, label="set #2")
    d = cost.describe()
    g1 = fp.force_gain_bound(ctl, 1e5, T=0.01, delay=1).g_max
    assert read(d, "{} with 1 sample") == near(g1, 6)
    g0 = read(d, "{} with no delay")
    assert read(d, "1 sample ({} %)") == near(100 * (g1 / g0 - 1), 3)
    check = sampling.confirm(paper.controller(1), dict(paper.FIG8), 0.01, t_end=5.0, label="Fig. 8")
    d = check.describe()
    assert d.startswith("Fig. 8 at T = 10 ms: the bound says unstable") and "(agree)" in d
    assert read(d, "growth rate {} 1/s") == near(check.run.verdict.growth_rate, 3)


def test_search_results():
    plant = paper.PLANT
    cand = search.evaluate(plant, paper.POLE_SETS[2], 1e5)
    d = cand.describe()
    assert d.startswith("poles -2, -4, -20, -25, -30 1/s")
    assert read(d, "max k_f k_E {}") == near(fp.force_gain_bound(cand.controller, 1e5).g_max, 6)
    assert read(d, "settling {} s") == near(cand.step.settling_time)
    # bandwidth 5 1/s leaves Go unstable in contact at g = 0 (bound 0); 12.6 and 32 1/s do not
    tmap = search.tradeoff_map(plant, 1e5, bandwidths=[5.0, 12.6, 32.0], spreads=[1.5, 15.0])
    d = tmap.describe()
    assert read(d, "{} pole sets") == 6
    ok = tmap.feasible()
    assert read(d, "\n{} settle") == int(ok.sum()) == 4
    assert read(d, "settling {} to") == near(np.min(tmap.settling_time[ok]))
    assert read(d, "max k_f k_E up to {}") == near(np.max(tmap.g_max[ok]), 6)
    found = search.random_search(plant, 1e5, 8, 1, settling_time=3.0)
    d = found.describe()
    assert read(d, "{} draws") == 8 and read(d, "draws, {} feasible") == int(found.feasible.sum())
    assert d.splitlines()[1] == found.best.describe()
    step = search.verify_step(cand.controller, 1e5, cand.g_max, t_end=5.0)
    d = step.describe()
    # the simulated step settles as the exact step solver says (2 % band), to a sample
    assert read(d, "settling {} s") == pytest.approx(cand.step.settling_time, abs=2e-3)
    assert read(d, "peak |u| {} N") == near(step.peak_force)
    verdict = fp.stability(cand.controller, 1e5, 0.999 * cand.g_max / 1e5)
    assert read(d, "growth rate {} 1/s") == near(verdict.growth_rate, 3)
    assert verdict.growth_rate < 0 and "max k_f k_E stable (growth rate" in d
    best = search.BestDesign(
        candidate=cand, spec={"settling_time": 3.0, "overshoot": 0.0, "u_max": None},
        check=step, evaluations=1,
    )  # fmt: skip
    d = best.describe()
    assert "settling <= 3 s, overshoot <= 0 %" in d
    assert d.splitlines()[1:] == [cand.describe(), step.describe()]


def test_loop_describe():
    obs = fp.design_observer(paper.PLANT, [-50, -60, -70, -80])
    loop = fp.Loop(
        paper.controller(2), k_E=1e4, k_f=0.03, x_E=0.2, x_d=0.202, f_d=1.5, T=0.005, delay=1,
        k_i=0.01, f_res=0.5, sensor="wrist", actuator_lag=0.002, observer=obs,
    )  # fmt: skip
    d = loop.describe()
    assert "poles -2, -4, -20, -25, -30 1/s" in d
    assert read(d, "k_E = {} N/m") == 1e4 and read(d, "k_f = {} m/N") == 0.03
    assert read(d, "(k_f k_E = {})") == near(300.0, 6)
    assert read(d, "x_E = {} m") == 0.2 and read(d, "x_d = {} m") == 0.202
    assert read(d, "f_d = {} N") == 1.5
    assert read(d, "T = {} ms") == 5.0 and "forward integrator, delay 1 sample" in d
    assert read(d, "k_i = {} m/(N s)") == 0.01 and read(d, "f_res = {} N") == 0.5
    assert "wrist sensor" in d and read(d, "actuator lag {} ms") == 2.0
    assert obs.describe() in d
    plain = fp.Loop(paper.controller(1), k_E=1e5).describe()
    assert "continuous-time controller" in plain and "options: none" in plain

"""classify: at rest, periodic, chaotic or diverging, against long runs, the issue's numbers, the
steady state of eqs. (19)-(24) and an independent solve_ivp reference."""

import math

import numpy as np
import pytest

import forcepos
from forcepos.search import best_poles
from forcepos.simulation.classify import KINDS, classify
from forcepos.study import paper
from tests.reference import reference

# Set #2 at Fig. 9's scenario over the uncertain barrier of notebook 08 (seed 8, n = 150):
# runs 11, 119 and 140, "sustained bouncing" by the last second of 10 s; run 60 s they stop
# at 10.3-10.8 s (issue 21).
SET2_SUSTAINED = {
    11: (9068195.038908804, 0.20028996956832926),
    119: (8299230.76316663, 0.19998798699462964),
    140: (9121699.847222717, 0.19907626257690514),
}

# best_poles' design (t_s <= 2.405 s, k_E = 1e5, T = 10 ms) at Fig. 9's scenario, run 54 of the
# same draw: stable in contact, still bouncing at 10 s.
BEST_POLES_CYCLE = (201350.99386915215, 0.20027558904768478)


def _run(controller, t_end=10.0, **changes):
    kw = dict(paper.FIG9)
    kw.update(t_end=t_end, **changes)
    return forcepos.simulate(controller, **kw)


# Its poles (1/s), to the last bit: design_position_controller gives its gains exactly.
BEST_POLES = (
    -189.92430348508262,
    -18.769513268287746,
    -3.9908561616149063,
    -3.434464799214432,
    -2.544457792637787,
)


@pytest.fixture(scope="module")
def design():
    return forcepos.design_position_controller(paper.PLANT, BEST_POLES)


@pytest.mark.slow
def test_best_poles_design_is_the_one_classified(design):
    found = best_poles(paper.PLANT, 1e5, settling_time=2.405, T=paper.T).controller
    assert np.array_equal(found.gains, design.gains)


@pytest.mark.parametrize("label", sorted(SET2_SUSTAINED))
def test_set2_sustained_runs_come_to_rest_in_contact(label):
    k_E, x_E = SET2_SUSTAINED[label]
    c = classify(_run(paper.controller(2), k_E=k_E, x_E=x_E))
    assert c.kind == "at rest in contact"
    assert 10.3 <= c.last_event <= 10.9  # the 10.3-10.8 s
    assert c.margin > 0 and c.decided_at >= c.last_event
    # a 60 s run has the same last event (to HORIZON_TOL: the continuation from the state at
    # 10 s rounds its positions once, and these bounces magnify rounding) and none after it
    long = _run(paper.controller(2), t_end=60.0, k_E=k_E, x_E=x_E)
    assert long.contact_times[-1] == pytest.approx(c.last_event, abs=1e-6)
    assert len(long.contact_times) == c.events
    # the rest point is the steady state of eqs. (19)-(24)
    x_e = c.state[long.state_names.index("x_e")]
    assert k_E * (x_e - x_E) == pytest.approx(long.expected.f_e, rel=1e-9, abs=1e-9)


@pytest.mark.parametrize(
    ("scenario", "pole_set", "k_f"), [("FIG9", 2, 0.02), ("FIG10", 1, 0.002), ("FIG9", 2, 0.002)]
)
def test_stable_scenarios_come_to_rest_in_contact(scenario, pole_set, k_f):
    sc = getattr(paper, scenario)
    run = forcepos.simulate(sc.controller(), **{**dict(sc), "k_f": k_f})
    c = classify(run)
    assert c.kind == "at rest in contact"
    long = forcepos.simulate(sc.controller(), **{**dict(sc), "k_f": k_f, "t_end": 60.0})
    assert long.contact_times[-1] == pytest.approx(c.last_event, abs=1e-9)
    assert np.all(long.x_e[long.t >= c.decided_at] > sc.x_E)  # stays in contact
    # the force at rest: eqs. (19)-(24), f_ss = (x_d - x_E + k_f f_d) / (1/k_E + k_f)
    f_ss = (sc.x_d - sc.x_E + k_f * sc.f_d) / (1 / sc.k_E + k_f)
    x_e = c.state[run.state_names.index("x_e")]
    assert sc.k_E * (x_e - sc.x_E) == pytest.approx(f_ss, rel=1e-9)
    assert long.f_e[-1] == pytest.approx(f_ss, rel=1e-6)


def test_continuous_time_controller_comes_to_rest_in_contact():
    kw = {**dict(paper.FIG9), "T": None}
    c = classify(forcepos.simulate(paper.controller(2), **kw))
    assert c.kind == "at rest in contact"
    long = forcepos.simulate(paper.controller(2), **{**kw, "t_end": 60.0})
    assert long.contact_times[-1] == pytest.approx(c.last_event, abs=1e-9)
    assert np.all(long.x_e[long.t >= c.decided_at] > paper.FIG9.x_E)


def test_a_set_point_short_of_the_barrier_rests_off_it():
    run = _run(paper.controller(2), x_d=0.195)
    c = classify(run)
    assert c.kind == "at rest off the barrier"
    assert c.state[run.state_names.index("x_e")] == pytest.approx(0.195, abs=1e-12)
    assert c.events == 0 and math.isnan(c.last_event)


def test_a_rest_point_on_the_barrier_is_not_proved():
    # x_d = x_E and no force loop: the rest point is on the barrier (p* = 0), no envelope
    # keeps it off; a rest 1 nm short of it is proved
    on = classify(_run(paper.controller(2), x_d=0.2, k_f=0.0), t_limit=30.0)
    assert on.kind == "at rest off the barrier" and not on.exact
    assert "not proved" in on.describe()
    short = classify(_run(paper.controller(2), x_d=0.2 - 1e-9, k_f=0.0), t_limit=30.0)
    assert short.kind == "at rest off the barrier" and short.exact
    assert 0 < short.margin < 1e-9


def test_fig8_unstable_in_contact_bounces_chaotically():
    run = forcepos.simulate(paper.FIG8.controller(), **paper.FIG8)
    assert not run.verdict.stable  # the report: Fig. 8 is unstable in contact
    c = classify(run, t_limit=60.0)
    assert c.kind == "chaotic"
    assert c.horizon < 60.0 and c.exact  # its events depend on rounding (event_horizon)
    assert c.events > 500 and c.last_event > 59.0


def test_a_limit_cycle_on_a_loop_stable_in_contact(design):
    k_E, x_E = BEST_POLES_CYCLE
    run = _run(design, k_E=k_E, x_E=x_E)
    assert run.verdict.stable
    c = classify(run)
    assert c.kind == "periodic" and c.exact
    orbit = c.orbit
    assert orbit.samples == 2 and orbit.period == pytest.approx(0.02, abs=1e-15)
    assert orbit.events == 2 and set(orbit.pattern) == {"make", "break"}
    assert orbit.stable and np.max(np.abs(orbit.multipliers)) == pytest.approx(0.9773, abs=1e-3)
    # a long run: the state at t and t + period agree to 1e-9, and it is the fixed point
    long = _run(design, t_end=60.0, k_E=k_E, x_E=x_E)
    k = len(long.t) - 1 - orbit.samples
    assert np.max(np.abs(long.x[k + orbit.samples] - long.x[k])) < 1e-9
    phase = int(round(orbit.time / paper.T)) % orbit.samples
    k_same = k - ((k - phase) % orbit.samples)
    scale = np.maximum(np.abs(orbit.state), 1e-3)
    assert np.max(np.abs(long.states[k_same] - orbit.state) / scale) < 1e-9
    # the largest multiplier is the rate at which the run closes on the orbit (10 s to 20 s)
    a, b = (int(round(t / paper.T)) for t in (10.0, 20.0))
    a, b = a - (a - phase) % orbit.samples, b - (b - phase) % orbit.samples
    gap = [np.max(np.abs(long.states[i] - orbit.state) / scale) for i in (a, b)]
    rate = (gap[1] / gap[0]) ** (orbit.samples / (b - a))
    assert rate == pytest.approx(np.max(np.abs(orbit.multipliers)), abs=1e-3)
    # the late event spacing is the period's pattern, to 1e-9 s
    late = long.contact_times[-20:]
    assert np.allclose(late[2:] - late[:-2], orbit.period, atol=1e-9, rtol=0)
    # independent reference (solve_ivp with events) over one period from the fixed point
    x0 = orbit.state[:4]
    q0 = orbit.state[long.state_names.index("q")]
    t, x_e, times, kinds = reference(
        design, k_E=k_E, k_f=0.02, x_E=x_E, x_d=paper.FIG9.x_d, f_d=paper.FIG9.f_d,
        T=paper.T, t_end=orbit.period, x0=x0, q0=q0,
    )  # fmt: skip
    assert x_e[-1] == pytest.approx(x0[2], abs=1e-9)
    assert tuple(kinds) == orbit.pattern
    assert len(times) == orbit.events


def test_bouncing_that_grows_is_diverging(design):
    run = _run(design, k_E=5635256.472351425, x_E=0.19920375148405978)
    assert run.verdict.stable
    c = classify(run)
    assert c.kind == "diverging" and not c.exact  # growing, not yet out of the region
    # independent: the 120 s run's actuator force keeps growing
    long = _run(design, t_end=120.0, k_E=5635256.472351425, x_E=0.19920375148405978)
    peaks = [np.max(np.abs(long.u[(long.t >= a) & (long.t < a + 20)])) for a in range(0, 120, 20)]
    assert np.all(np.diff(peaks) > 0) and peaks[-1] > 5 * peaks[0]


def test_a_loop_unstable_at_50_ms_is_diverging():
    run = _run(paper.controller(1), T=0.05)
    assert not run.verdict.stable  # spectral radius 1.10 in contact
    c = classify(run)
    assert c.kind == "diverging"
    assert abs(run.x_e[-1]) > 1e3  # km from the barrier after 10 s: no rest, no cycle


def test_describe_and_kinds():
    c = classify(_run(paper.controller(2)))
    assert c.kind in KINDS
    text = c.describe()
    assert text.startswith("at rest in contact (decided at") and "um into the barrier" in text


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"t_limit": 5.0}, "t_limit must be at least"),
        ({"t_limit": -1.0}, "t_limit"),
        ({"chunk": 0.0}, "chunk"),
        ({"max_period": 0}, "max_period"),
    ],
)
def test_bad_arguments(kwargs, match):
    run = _run(paper.controller(2))
    with pytest.raises(ValueError, match=match):
        classify(run, **kwargs)


def test_refuses_what_is_not_a_run():
    with pytest.raises(ValueError, match="run must be a forcepos.SimulationResult"):
        classify(paper.FIG9)


def test_until_rest_proves_fig8_never_at_rest_at_once():
    # Fig. 8's loop is sampled-unstable in contact (spectral radius 1.004502, README) and its
    # free-motion loop rests at x_d = 0.202 m, 2 mm beyond the barrier: no rest exists, so
    # until="rest" decides at the run's own end without continuing it; the full classification
    # of the same run goes on to 120 s and finds it chaotic (test above)
    run = forcepos.simulate(paper.FIG8.controller(), **paper.FIG8)
    c = forcepos.classify(run, until="rest")
    assert c.kind == "never at rest" and c.exact
    assert c.decided_at == run.t_end and c.events == len(run.contact_times) == 52
    assert "1.004502" in c.reason and "2 mm beyond" in c.reason
    # and the exact run goes on touching the barrier: the last second of 60 s has contacts
    long = forcepos.simulate(paper.FIG8.controller(), **{**paper.FIG8, "t_end": 60.0})
    assert np.any(long.contact_times > 59.0)
    # a loop stable in contact is classified as without until="rest"
    run9 = forcepos.simulate(paper.FIG9.controller(), **paper.FIG9)
    assert forcepos.classify(run9, until="rest").kind == forcepos.classify(run9).kind
    with pytest.raises(ValueError, match="until"):
        forcepos.classify(run, until="forever")

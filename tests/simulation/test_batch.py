"""Tests of forcepos.simulate_batch: every run equals forcepos.simulate with its parameters."""

import numpy as np
import pytest

import forcepos
from forcepos import design_position_controller
from forcepos.shortcuts import max_force_gain, simulate, simulate_batch
from forcepos.study import paper

COMPARED = ("t", "x", "x_e", "f_e", "u", "q", "states")


def assert_same_run(a, b):
    """Two runs equal to 1e-12 m and 1e-12 s (the issue's tolerance), events and all."""
    for name in COMPARED:
        x, y = getattr(a, name), getattr(b, name)
        scale = max(1.0, float(np.max(np.abs(y))))
        np.testing.assert_allclose(x, y, rtol=0, atol=1e-12 * scale, err_msg=name)
    assert len(a.contact_times) == len(b.contact_times)
    np.testing.assert_allclose(a.contact_times, b.contact_times, rtol=0, atol=1e-12)
    assert a.contact_kinds == b.contact_kinds
    assert (a.diverged, a.message) == (b.diverged, b.message)
    ta, xa, _ = a.dense(7)
    tb, xb, _ = b.dense(7)
    np.testing.assert_allclose(ta, tb, rtol=0, atol=1e-12)
    np.testing.assert_allclose(xa, xb, rtol=0, atol=1e-12)


def check_batch(ctl, columns, **common):
    batch = simulate_batch(ctl, **columns, **common)
    common = dict(common)
    N = len(batch)
    assert N == max(np.size(v) for v in columns.values())
    x0 = common.pop("x0", None)
    for i in range(N):
        setting = {
            k: (float(np.atleast_1d(v)[i]) if np.size(v) > 1 else v) for k, v in columns.items()
        }
        if "delay" in setting:
            setting["delay"] = int(setting["delay"])
        start = x0[i] if x0 is not None and np.ndim(x0) == 2 else x0
        single = simulate(ctl, **setting, **common, x0=start)
        run = batch[i]
        assert_same_run(run, single)
        # the batch's own arrays are the run's
        m = len(single.t)
        np.testing.assert_allclose(batch.x_e[i, :m], single.x_e, rtol=0, atol=1e-12)
        np.testing.assert_allclose(batch.f_e[i, :m], single.f_e, rtol=0, atol=1e-9)
        np.testing.assert_allclose(batch.u[i, :m], single.u, rtol=0, atol=1e-9)
        np.testing.assert_array_equal(batch.contact_times[i], single.contact_times)
        assert batch.contact_kinds[i] == single.contact_kinds
        assert batch.diverged[i] == single.diverged
        v, w = batch.verdicts[i], single.verdict
        assert (v.stable, v.message) == (w.stable, w.message)
        np.testing.assert_array_equal(v.poles, w.poles)
    return batch


def random_designs(count, seed):
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < count:
        poles = -np.exp(rng.uniform(np.log(1.0), np.log(40.0), 5))
        try:
            out.append(design_position_controller(paper.PLANT, poles))
        except ValueError:
            continue
    return out, rng


@pytest.mark.parametrize("pole_set", [1, 2])
def test_random_scenarios_equal_single_runs(pole_set):
    # Stable and sampled-unstable force gains (0.3 to 3 times the exact sampled bound), soft to
    # stiff barriers, barrier positions and set points drawn at random, started 2 mm short of
    # the barrier so that every run makes contact.
    ctl = paper.controller(pole_set)
    rng = np.random.default_rng(pole_set)
    N = 8
    k_E = np.exp(rng.uniform(np.log(1e3), np.log(1e7), N))
    g_max = np.array([max_force_gain(ctl, k, T=0.01) for k in k_E])
    k_f = np.linspace(0.3, 3.0, N) * g_max / k_E
    x_E = rng.uniform(0.05, 0.3, N)
    x0 = np.zeros((N, 4))
    x0[:, [0, 2]] = (x_E - 0.002)[:, None]
    batch = check_batch(
        ctl,
        {
            "k_E": k_E,
            "k_f": k_f,
            "x_E": x_E,
            "x_d": x_E + rng.uniform(1e-4, 5e-3, N),
            "f_d": rng.uniform(0, 5, N),
        },
        T=0.01,
        t_end=2.0,
        x0=x0,
    )
    assert batch.stable.any() and not batch.stable.all()  # both kinds are in the batch
    assert np.all(batch.event_count > 0)
    # bouncing within a window, by its definition on each run's events and kinds
    for window in (0.1, 0.5, 1.0, 2.0):
        expected = []
        for i in range(N):
            run = batch[i]
            late = [k for t, k in zip(run.contact_times, run.contact_kinds) if t > 2.0 - window]
            expected.append(("make" in late and "break" in late) or not batch.completed[i])
        assert batch.bouncing_within(window).tolist() == expected
    assert 0 < batch.bouncing_within(0.5).sum() < N
    assert batch.contact_count.tolist() == [batch[i].contact_kinds.count("make") for i in range(N)]


def test_fig9_like_runs_equal_single_runs():
    # The benchmark's scenario (issue 13): k_E log-uniform in [3e4, 3e5] N/m, x_E = 0.2 m
    # +- 1 mm; the loops' maps are computed together (Loop.hybrid_maps), each run's its own.
    rng = np.random.default_rng(13)
    N = 6
    k_E = np.exp(rng.uniform(np.log(3e4), np.log(3e5), N))
    x_E = 0.2 + rng.uniform(-1e-3, 1e-3, N)
    cols = {"k_E": k_E, "k_f": 0.02, "x_E": x_E, "x_d": 0.202, "f_d": 0.0}
    batch = check_batch(paper.controller(2), cols, T=0.01, t_end=5.0)
    assert batch.completed.all() and np.all(batch.contact_count >= 5)


def test_residual_force_and_a_far_barrier_equal_single_runs():
    # f_d below and above f_res (the set point max(f_d, f_res)); a barrier out of reach, whose
    # loop measures positions from x_d; a zero force gain (another wiring of the force loop).
    ctl = paper.controller(2)
    cols = {
        "k_E": [1e5, 2e5, 1e5, 5e4],
        "k_f": [0.02, 0.01, 0.0, 0.02],
        "x_E": [0.2, 0.2, 0.2, 50.0],
        "x_d": [0.202, 0.201, 0.202, 0.1],
        "f_d": [0.0, 30.0, 5.0, 0.0],
    }
    check_batch(ctl, cols, f_res=10.0, k_i=0.005, T=0.01, t_end=2.0)


def test_resting_contacts_and_pure_force_equal_single_runs():
    # At rest on the barrier (x0 given), zero-force resting contact, pulling away, pressing.
    ctl = paper.controller(2)
    check_batch(
        ctl,
        {"k_E": 1e5, "k_f": 0.02, "x_E": 0.0, "x_d": [0.0, -0.001, 0.0], "f_d": [0.0, 0.0, 100.0]},
        T=0.01,
        t_end=2.0,
    )


def test_several_events_per_sample_and_initial_states():
    ctl = paper.controller(2)
    x0 = np.array([[0.05, 0, 0.05, 0], [0.0, 0, 0.0, 0], [0.04, 0.1, 0.04, 0.2]])
    check_batch(
        ctl,
        {"k_E": [1e6, 3e6, 1e7], "k_f": 0.0, "x_E": 0.05, "x_d": 0.06, "f_d": 0.0},
        T=0.1,
        t_end=2.0,
        x0=x0,
    )


def test_continuous_time_controller_and_analog_integrator():
    ctl = paper.controller(1)
    cols = {"k_E": [1e4, 1e5], "k_f": [0.02, 0.002], "x_E": 0.2, "x_d": 0.202, "f_d": 0.0}
    check_batch(ctl, cols, T=None, t_end=1.5)
    check_batch(ctl, cols, integrator="analog", T=0.01, t_end=1.5)


def test_loop_options_as_arrays():
    ctl = paper.controller(2)
    cols = {"k_E": 1e5, "k_f": 0.02, "x_E": 0.2, "x_d": 0.202, "f_d": 0.0}
    check_batch(ctl, {**cols, "actuator_lag": [0.001, 0.005, 0.02]}, T=0.01, t_end=2.0)
    check_batch(ctl, {**cols, "delay": [1, 1], "k_i": [0.005, 0.01]}, T=0.01, t_end=2.0)


def test_diverging_runs_stop_alone():
    # A loop far too fast for a 50 ms controller diverges in free motion; the others complete.
    fast = design_position_controller(paper.PLANT, [-30, -35, -40, -45, -50])
    batch = check_batch(
        fast,
        {"k_E": 1e5, "k_f": 0.02, "x_E": [100.0, 0.2], "x_d": [0.1, 0.2], "f_d": 0.0},
        T=0.05,
        t_end=5.0,
    )
    assert batch.diverged.tolist() == [True, True]
    assert np.all(np.isnan(batch.x_e[0, -3:])) and batch.t_end[0] < 1.0
    assert np.isnan(batch.final_force_error).all()


# ----------------------------------------------------------------------------- summaries
def test_summaries_of_a_settling_and_a_bouncing_run():
    # Fig. 9 (pole set #2, stable as sampled) settles in contact; Fig. 8 (pole set #1 at
    # k_f k_E = 2000, above the sampled bound of 1386) keeps bouncing (SPEC, section 5).
    runs = {}
    for fig in (8, 9):
        sc = paper.SCENARIOS[fig]
        runs[fig] = simulate_batch(
            sc.controller(),
            k_E=sc.k_E,
            k_f=sc.k_f,
            x_E=sc.x_E,
            x_d=sc.x_d,
            f_d=sc.f_d,
            T=sc.T,
            t_end=20.0,
        )
    b8, b9 = runs[8], runs[9]
    assert b9.settled.tolist() == [True] and b9.bouncing.tolist() == [False]
    assert b8.settled.tolist() == [False] and b8.bouncing.tolist() == [True]
    assert b9.stable.tolist() == [True] and b8.stable.tolist() == [False]
    # eq. (24): f_e = k_E delta / (1 + k_E k_f) = 1e5 * 0.002 / 2001 N
    assert b9.expected_force[0] == pytest.approx(200 / 2001, rel=1e-12)
    assert abs(b9.final_force_error[0]) < 1e-6
    run9 = b9[0]
    assert b9.contact_count[0] == run9.contact_kinds.count("make") == 23
    assert b9.last_contact_time[0] == run9.contact_times[-1]
    assert b9.peak_force[0] == np.max(run9.f_e)
    assert b9.event_count[0] == len(run9.contact_times)
    late = run9.contact_times[run9.contact_times > 19.0]
    assert len(late) == 0 and len(b8[0].contact_times[b8[0].contact_times > 19.0]) >= 2
    table = b8.summary()
    assert set(table) >= {"k_E", "settled", "bouncing", "final_force_error", "peak_force"}
    assert all(len(v) == 1 for v in table.values())
    assert np.array_equal(b8.final_state, b8.states[:, -1])


def test_a_batch_equals_its_parts_whatever_the_chunking():
    # A run's numbers do not depend on the batch it is in (tables built per group of runs).
    ctl = paper.controller(2)
    k_E = np.array([3e4, 5e4, 1e5, 2e5, 3e5, 1e5])
    whole = simulate_batch(ctl, k_E=k_E, k_f=0.02, x_E=0.2, x_d=0.202, f_d=0.0, T=0.01, t_end=3.0)
    parts = [
        simulate_batch(
            ctl, k_E=k_E[a:b], k_f=0.02, x_E=0.2, x_d=0.202, f_d=0.0, T=0.01, t_end=3.0, workers=1
        )
        for a, b in ((0, 2), (2, 5), (5, 6))
    ]
    np.testing.assert_array_equal(whole.x_e, np.concatenate([p.x_e for p in parts]))
    for i, t in enumerate(sum((p.contact_times for p in parts), [])):
        np.testing.assert_array_equal(whole.contact_times[i], t)


# ----------------------------------------------------------------------------- bad input
BASE = {"k_E": 1e5, "k_f": 0.02, "x_E": 0.2, "x_d": 0.202, "f_d": 0.0, "T": 0.01, "t_end": 1.0}


@pytest.mark.parametrize(
    "change, match",
    [
        (
            {"k_E": [1e4, 1e5], "x_E": [0.1, 0.2, 0.3]},
            "the parameter arrays must have the same length; k_E has 2, x_E has 3",
        ),
        ({"k_E": []}, "a batch needs at least one run; k_E are empty \\(N = 0\\)"),
        ({"k_E": [1e5, np.nan]}, "k_E\\[1\\] must be a finite real number; got nan"),
        ({"x_d": [0.2, np.inf]}, "x_d\\[1\\] must be a finite real number; got inf"),
        ({"k_f": np.nan}, "k_f must be a finite real number; got nan"),
        (
            {"k_E": [[1e5]]},
            "k_E must be a number or an array of shape \\(N,\\); got shape \\(1, 1\\)",
        ),
        (
            {"k_E": ["1e5"]},
            "k_E must be an array of finite real numbers; got .* \\(holding '1e5'\\)",
        ),
        ({"k_E": [True, False]}, "k_E must be an array of finite real numbers; got .*holding True"),
        ({"k_E": [1e5, True]}, "k_E must be an array of finite real numbers; got .*holding True"),
        ({"delay": [1.5, 1.0]}, "delay\\[0\\] must be a whole number of samples"),
        ({"k_E": [1e5, -1.0]}, "k_E\\[1\\] must be >= 0 N/m; got -1.0"),
        ({"t_end": 0.015}, "t_end must be a whole number of steps of 0.01 s"),
        ({"x0": np.zeros((3, 4)), "k_E": [1e4, 1e5]}, "x0 must have shape \\(2, 4\\)"),
        (
            {"actuator_lag": [0.0, 0.01]},
            "actuator_lag = 0 in run 0 but .* in run 1: every run of a batch must have the same "
            "states; run 0 has .*, run 1 has .*u_a",
        ),
        ({"workers": 0}, "workers must be"),
        ({"gain": 1.0}, "unknown loop option 'gain'"),
    ],
)
def test_bad_input_is_refused(change, match):
    with pytest.raises(ValueError, match=match):
        simulate_batch(paper.FIG9.controller(), **{**BASE, **change})


def test_indexing_and_too_large_batches():
    batch = simulate_batch(paper.FIG9.controller(), **{**BASE, "k_E": [1e4, 1e5]})
    assert len(batch) == 2 and isinstance(batch[-1], forcepos.SimulationResult)
    assert batch[-1].k_E == 1e5 and len(list(batch)) == 2
    with pytest.raises(IndexError, match="run 2 of a batch of 2 runs"):
        batch[2]
    with pytest.raises(TypeError, match="indexed by run number"):
        batch["a"]
    with pytest.raises(ValueError, match="more than 2 GiB; at most .* runs of this length"):
        simulate_batch(
            paper.FIG9.controller(), **{**BASE, "k_E": np.full(5000, 1e5), "t_end": 1000.0}
        )


@pytest.mark.parametrize(
    "how",
    [
        {"T": 0.01},
        {"T": None},
        {"T": 0.01, "integrator": "analog"},
        {"T": 0.01, "delay": 1, "k_i": 0.001},
        {"T": 0.005, "actuator_lag": 0.005},
    ],
    ids=["sampled", "continuous", "analog", "delay+k_i", "lag"],
)
def test_stable_flags_from_the_batched_maps_equal_each_runs_verdict(how):
    # the batch's stable flags come from all runs' contact maps at once (Loop.pole_matrices);
    # each run's own verdict (its Loop's verdict(), built one by one) is the reference
    rng = np.random.default_rng(7)
    n = 40
    k_E = 10 ** rng.uniform(3, 7, n)
    k_f = 10 ** rng.uniform(-4, -1, n)  # across the bounds: stable and unstable runs
    batch = simulate_batch(
        paper.controller(1), k_E=k_E, k_f=k_f, x_E=0.2, x_d=0.202, f_d=0.0, t_end=0.5, **how
    )
    fast = batch.stable
    reference = np.array([loop.verdict().stable for loop in batch.loops])
    assert 5 < reference.sum() < n - 5  # both kinds present
    np.testing.assert_array_equal(fast, reference)
    assert "verdicts" not in batch.__dict__  # no per-run verdict was needed


def test_tables_of_runs_with_different_sub_steps_are_each_runs_own():
    # One call builds the tables of runs whose barriers need different sub-steps (the tables
    # as long as the longest run's): each run's entries are those of the run built alone, to
    # the bit, including the padding past its own sub-steps.
    from forcepos.loop import Loop
    from forcepos.simulation.family import loop_family
    from forcepos.simulation.stepper import build_tables, rounding_tolerance

    ctl = paper.controller(2)
    k_E = np.array([1e4, 3e5, 1e7, 2e6])

    def make(setting):
        return Loop(ctl, **setting, T=0.01, output_step=0.01)

    first = make({"k_E": 1e4, "k_f": 0.02, "x_E": 0.2, "x_d": 0.202, "f_d": 0.0})
    columns = {"k_E": k_E, "k_f": np.full(4, 0.02), "x_E": np.full(4, 0.2)}
    columns |= {"x_d": np.full(4, 0.202), "f_d": np.zeros(4)}
    family = loop_family(first, make, columns)
    d = family.flows.shape[-1]
    hvec = np.zeros((4, d))
    hvec[:, first.hybrid().names.index("x_e")] = 1.0
    h_tol = rounding_tolerance(np.full(4, 0.2))
    i_h = first.hybrid().names.index("x_e")
    period = first.hybrid().period
    together = build_tables(family.flows, family.jumps, period, hvec, i_h, h_tol)
    assert len(set(together.nsub[:, 1].tolist())) == 4  # four different contact sub-steps
    for r in range(4):
        alone = build_tables(
            family.flows[r : r + 1],
            family.jumps[r : r + 1],
            period,
            hvec[r : r + 1],
            i_h,
            h_tol[r : r + 1],
        )
        for name, value in vars(alone).items():
            mine = getattr(together, name)[r]
            short = tuple(slice(0, n) for n in value[0].shape)
            np.testing.assert_array_equal(mine[short], value[0], err_msg=name)
            if name in ("hrow", "floor"):  # past a run's own cells: zeros, as built alone
                padding = mine.copy()
                padding[short] = np.nan
                assert np.all(np.isnan(padding) | (padding == 0.0)), name


def test_a_runs_bouncing_window_is_the_batchs():
    # Set #1 at k_f = 0.002 m/N over a spread of barriers (as notebook 04's Fig. 9 family): 4 of
    # the 12 runs still make and break contact in the last second of 3 s, the others do not.
    ctl = paper.controller(1)
    k_E = np.geomspace(3e4, 3e5, 12)
    batch = simulate_batch(ctl, k_E=k_E, k_f=0.002, x_E=0.2, x_d=0.202, f_d=0.0, T=0.01, t_end=3.0)
    for window in (0.5, 1.0, 2.0):
        want = batch.bouncing_within(window)
        got = np.array([batch[i].bouncing_within(window) for i in range(len(batch))])
        np.testing.assert_array_equal(got, want)
        if window == 1.0:
            assert want.any() and not want.all()  # both outcomes present: the test can fail

"""Tests of forcepos.montecarlo, forcepos.statistics and notebook 08's cases: reproducible Monte Carlo tables, their summaries and intervals."""

import concurrent.futures
import math

import numpy as np
import pandas as pd
import pytest
from scipy import optimize, stats

from forcepos import steady_state
from forcepos.montecarlo import MonteCarloFailure, bouncing_map, monte_carlo
from forcepos.shortcuts import simulate
from forcepos.statistics import quantile_interval, wilson_interval
from forcepos.study import paper

# Fig. 9's design (stable in contact at k_f = 0.02 up to k_f k_E = 17,320 at 100,000 N/m, 10 ms)
# over stiff and soft barriers: some runs stop bouncing within 5 s (the first contact is at 2.87 s), some do not.
CTL = paper.controller(2)
SETTING = dict(n=24, seed=13, k_E=(1e4, 1e7), x_E=(0.199, 0.201), t_end=5.0)


def run(**kwargs):
    return monte_carlo(CTL, paper.FIG9, **{"progress": False, **SETTING, **kwargs})


@pytest.fixture(scope="module")
def serial():
    return run(chunk_size=7)


# ----------------------------------------------------------------------------- reproducibility
def test_the_table_has_one_row_per_run_with_the_drawn_parameters(serial):
    t = serial.table
    assert len(t) == 24 and list(t.index) == list(range(24))
    assert serial.drawn == ("k_E", "x_E")
    assert t["k_E"].between(1e4, 1e7).all() and t["x_E"].between(0.199, 0.201).all()
    assert (t["k_f"] == 0.02).all() and (t["x_d"] == 0.202).all()
    # log-uniform k_E, uniform x_E: the draws are numpy's, one stream per parameter
    streams = np.random.SeedSequence(13).spawn(5)  # k_E, k_f, x_E, x_d, f_d
    u_k = np.random.default_rng(streams[0]).random(24)
    u_x = np.random.default_rng(streams[2]).random(24)
    np.testing.assert_allclose(t["k_E"], 1e4 * 1e3**u_k, rtol=1e-15)
    np.testing.assert_allclose(t["x_E"], 0.199 + 0.002 * u_x, rtol=1e-15)
    assert stats.kstest(np.log10(t["k_E"]), stats.uniform(4, 3).cdf).pvalue > 0.01
    for col in ("settled", "bouncing", "final_force_error", "peak_force", "contact_count"):
        assert col in t.columns
    assert 0 < t["bouncing"].sum() < 24  # both kinds of run: the check below is not vacuous


@pytest.mark.parametrize("chunk_size", [1, 5, 24, 100])
def test_chunk_size_does_not_change_the_table(serial, chunk_size):
    pd.testing.assert_frame_equal(run(chunk_size=chunk_size).table, serial.table)


def test_a_process_pool_gives_the_same_table(serial):
    with concurrent.futures.ProcessPoolExecutor(2) as pool:
        out = run(executor=pool, chunk_size=5)
    pd.testing.assert_frame_equal(out.table, serial.table)


@pytest.mark.slow
def test_a_dask_cluster_gives_the_same_table(serial):
    distributed = pytest.importorskip("distributed")
    with (
        distributed.LocalCluster(
            n_workers=2,
            processes=True,
            threads_per_worker=1,
            host="127.0.0.1",
            dashboard_address=None,
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        out = run(executor=client.get_executor(), chunk_size=6)
    pd.testing.assert_frame_equal(out.table, serial.table)


def test_fewer_runs_are_the_first_rows_of_more(serial):
    pd.testing.assert_frame_equal(run(n=9).table, serial.table.iloc[:9])


def test_another_seed_draws_other_parameters(serial):
    assert not np.array_equal(run(seed=14).table["k_E"], serial.table["k_E"])


# ----------------------------------------------------------------------------- each row
@pytest.mark.parametrize("i", [0, 5, 17])
def test_a_row_is_the_single_run_with_its_parameters(serial, i):
    row = serial.table.loc[i]
    single = simulate(
        CTL,
        k_E=row["k_E"],
        k_f=row["k_f"],
        x_E=row["x_E"],
        x_d=row["x_d"],
        f_d=row["f_d"],
        T=paper.T,
        t_end=5.0,
    )
    # the steady force of eqs. (19)-(24) the error is measured against
    ss = steady_state(x_d=row["x_d"], f_d=row["f_d"], x_E=row["x_E"], k_E=row["k_E"], k_f=0.02)
    np.testing.assert_allclose(row["final_force_error"], single.f_e[-1] - ss.f_e, atol=1e-12)
    np.testing.assert_allclose(row["peak_force"], single.f_e.max(), rtol=1e-12)
    makes = single.contact_kinds.count("make")
    assert row["contact_count"] == makes
    np.testing.assert_allclose(row["last_contact_time"], single.contact_times[-1], atol=1e-12)
    late = [k for t, k in zip(single.contact_times, single.contact_kinds) if t > 4.0]
    assert row["bouncing"] == (("make" in late and "break" in late) or single.diverged)
    assert row["stable"] == single.verdict.stable


def test_the_bouncing_probability_is_the_mean_of_the_rows(serial):
    s = serial.summary
    assert s.n == 24 and s.bouncing == serial.table["bouncing"].sum()
    assert s.p_bouncing == serial.table["bouncing"].mean()
    assert s.p_bouncing_ci == wilson_interval(s.bouncing, 24)
    quiet = serial.table[~serial.table["bouncing"] & serial.table["completed"]]
    assert s.quiet == len(quiet)
    median = s.quantile(0.5)
    assert median.value == np.quantile(quiet["final_force_error"], 0.5)
    assert median.low <= median.value <= median.high


# ----------------------------------------------------------------------------- intervals
def test_wilson_is_the_score_test_inverted():
    # independent: solve |k/n - p| = z sqrt(p (1 - p) / n) for p by root finding
    z = stats.norm.ppf(0.975)
    for k, n in [(0, 10), (3, 10), (10, 10), (37, 200)]:

        def score(p, k=k, n=n):
            return abs(k / n - p) - z * math.sqrt(p * (1 - p) / n)

        p_hat = k / n  # the score is negative at p_hat, positive at 0 (if k > 0) and 1 (k < n)
        lo = 0.0 if k == 0 else optimize.brentq(score, 1e-15, p_hat - 1e-15)
        hi = 1.0 if k == n else optimize.brentq(score, p_hat + 1e-15, 1 - 1e-15)
        np.testing.assert_allclose(wilson_interval(k, n), (lo, hi), atol=1e-10)


def test_the_wilson_interval_covers_the_true_p_about_95_percent_of_the_time():
    # exact coverage, summed over the binomial's outcomes: P(lo(K) <= p <= hi(K)), K ~ B(n, p)
    n = 60
    intervals = [wilson_interval(k, n) for k in range(n + 1)]
    coverage = []
    for p in np.linspace(0.05, 0.95, 19):
        pmf = stats.binom.pmf(np.arange(n + 1), n, p)
        coverage.append(sum(w for w, (lo, hi) in zip(pmf, intervals) if lo <= p <= hi))
    # Wilson's coverage oscillates about the nominal 95 % (Brown, Cai & DasGupta 2001)
    assert 0.94 <= np.mean(coverage) <= 0.96 and min(coverage) > 0.90
    # and a simulated check: 2000 binomial experiments at p = 0.3
    k = np.random.default_rng(0).binomial(n, 0.3, size=2000)
    hits = np.mean([intervals[x][0] <= 0.3 <= intervals[x][1] for x in k])
    assert 0.91 <= hits <= 0.97


def test_the_quantile_interval_is_distribution_free():
    rng = np.random.default_rng(1)
    m, q = 50, 0.05
    lo, hi = quantile_interval(np.arange(m, dtype=float), 0.5)
    # the order statistics' coverage, from the binomial directly
    l_idx, u_idx = int(lo) + 1, int(hi) + 1
    cover = stats.binom.cdf(u_idx - 1, m, 0.5) - stats.binom.cdf(l_idx - 1, m, 0.5)
    assert cover >= 0.95
    # each end as far in as its tail allows: P(B < l) <= 2.5 % < P(B < l + 1), and
    # P(B < u - 1) < 97.5 % <= P(B < u)
    below = stats.binom(m, 0.5).cdf
    assert below(l_idx - 1) <= 0.025 < below(l_idx)
    assert below(u_idx - 2) < 0.975 <= below(u_idx - 1)
    # coverage of the true 5 % quantile of an exponential over many samples of 200
    true = stats.expon.ppf(q)
    hits = []
    for _ in range(1000):
        lo, hi = quantile_interval(rng.exponential(size=200), q)
        hits.append(lo <= true <= hi)
    assert 0.94 <= np.mean(hits) <= 0.985
    # too few samples for the 5 % quantile's lower end
    assert quantile_interval(np.arange(10.0), q)[0] == -math.inf


# ----------------------------------------------------------------------------- maps
def test_the_bouncing_map_is_the_mean_per_cell():
    k_f, k_E = [0.002, 0.02], [1e4, 1e6]
    bmap = bouncing_map(
        CTL,
        paper.FIG9,
        k_f=k_f,
        k_E=k_E,
        n=4,
        seed=2,
        x_E=(0.199, 0.201),
        t_end=5.0,
        progress=False,
    )
    assert bmap.p.shape == (2, 2) and bmap.n == 4
    t = bmap.result.table
    for i, kf in enumerate(k_f):
        for j, kE in enumerate(k_E):
            cell = t[(t["k_f"] == kf) & (t["k_E"] == kE)]
            assert len(cell) == 4
            assert bmap.p[i, j] == cell["bouncing"].mean()
            assert (bmap.low[i, j], bmap.high[i, j]) == wilson_interval(
                int(cell["bouncing"].sum()), 4
            )
    # stable cells agree with the sampled bound of the loop in contact
    for i, kf in enumerate(k_f):
        for j, kE in enumerate(k_E):
            assert bmap.stable[i, j] == (kf * kE < paper.bound(2, kE, paper.T).g_max)


# ----------------------------------------------------------------------------- bad inputs
@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"n": 0}, "n must be an integer >= 1; got 0"),
        ({"n": -3}, "n must be an integer >= 1; got -3"),
        ({"seed": -1}, "seed must be an integer >= 0; got -1"),
        ({"k_E": (1e6, 1e4)}, r"k_E range must have lo <= hi; got \(1000000.0, 10000.0\)"),
        ({"k_E": (0.0, 1e4)}, "k_E range must have positive bounds"),
        ({"k_f": (-0.01, 0.02)}, "k_f range must have positive bounds"),
        ({"x_E": (0.201, 0.199)}, "x_E range must have lo <= hi"),
        ({"k_E": (1e4,)}, r"k_E as a range must be a tuple \(lo, hi\)"),
        ({"k_E": (1e4, float("nan"))}, "k_E bound must be a finite real number"),
        ({"k_f": np.full(5, 0.02)}, "k_f has 5 values, but n = 24"),
        ({"k_f": np.full((24, 2), 0.02)}, r"k_f must be .* an array of shape \(n,\)"),
        ({"chunk_size": 0}, "chunk_size must be an integer >= 1; got 0"),
        ({"executor": "threads"}, "executor must be None, 'processes'"),
    ],
)
def test_bad_inputs_are_refused_by_name(kwargs, message):
    with pytest.raises(ValueError, match=message):
        run(**kwargs)


def test_a_missing_parameter_is_named():
    with pytest.raises(ValueError, match="x_d is needed"):
        monte_carlo(CTL, n=2, seed=0, k_E=1e5, k_f=0.02, x_E=0.2, f_d=0.0, t_end=1.0)


class FailingExecutor(concurrent.futures.ThreadPoolExecutor):
    """A pool whose chunk starting at run ``bad`` always fails (a lost worker)."""

    def __init__(self, bad):
        super().__init__(2)
        self.bad = bad

    def submit(self, fn, *args):
        columns = args[1]
        if np.ndim(columns["k_E"]) and columns["k_E"][0] == self.bad:
            return super().submit(_lost, *args)
        return super().submit(fn, *args)


def _lost(*args):
    raise ConnectionError("worker lost")


def test_a_failing_chunk_is_named_and_the_finished_runs_are_kept(serial):
    bad = serial.table["k_E"][10]
    with FailingExecutor(bad) as pool, pytest.raises(MonteCarloFailure) as info:
        run(executor=pool, chunk_size=5)
    err = info.value
    assert err.runs == {2: (10, 15)}
    assert "chunk 2: runs 10 to 14" in str(err) and "worker lost" in str(err)
    assert "the 19 finished runs are in .partial" in str(err)
    kept = serial.table.drop(index=range(10, 15))
    pd.testing.assert_frame_equal(err.partial.table, kept)


def test_progress_is_a_tqdm_bar_that_progress_false_silences(capsys):
    run(n=4, chunk_size=2, progress=True)
    assert "Monte Carlo runs" in capsys.readouterr().err
    run(n=4, chunk_size=2, progress=False)
    assert capsys.readouterr().err == ""


def test_an_executor_that_refuses_work_is_a_chunk_failure_too(serial):
    pool = concurrent.futures.ThreadPoolExecutor(1)
    pool.shutdown()
    with pytest.raises(MonteCarloFailure, match=r"5 of 5 chunks failed .*RuntimeError") as info:
        run(executor=pool, chunk_size=5)
    assert info.value.runs[4] == (20, 24) and len(info.value.partial) == 0


def test_the_findings_of_notebook_08_are_the_monte_carlo_numbers(monkeypatch):
    from forcepos.study import findings, robustness

    small = robustness.report_cases.__wrapped__(n=12, seed=8, t_end=5.0)
    monkeypatch.setattr(robustness, "report_cases", lambda: small)
    rows = findings.findings("08")
    s = [r.summary for r in small.values()]
    lo, hi = wilson_interval(s[0].bouncing, 12)
    # each run classified: set #1 at 0.02 m/N is proved never at rest, exactly (no ≈)
    assert rows[0].numbers.startswith(
        f"P(sustained bouncing, each run classified) = {s[0].p_bouncing:.3f} [{lo:.3f}, "
        f"{hi:.3f}] (95 % CI, 12 runs); 12 of 12 proved never at rest; bound k_f < 0.01328 "
        "to 0.01395 m/N"
    )
    assert s[0].p_bouncing == 1.0 and s[0].exact and s[0].kinds["never at rest"] == 12
    assert f"{s[1].unstable} loops unstable" in rows[1].numbers
    assert f"({s[1].quiet} of 12 at rest)" in rows[1].numbers
    assert s[0].unstable == 12 and s[1].unstable == 0  # set #1 at 0.02 m/N: above its bound


def test_bouncing_counts_of_runs_that_touch_the_barrier_are_quoted_approximately():
    # A stable loop's bouncing is a chaotic transient: at k_E (1 +- 1e-12) (a test's own
    # perturbation, far below any knowledge of a barrier) the bouncing flags of set #2 at
    # k_f = 0.02 change; runs that never reach the barrier (x_E 1 m away) are exact.
    import forcepos
    from forcepos.study import robustness

    ctl = paper.controller(2)
    res = monte_carlo(
        ctl,
        paper.FIG9,
        n=60,
        seed=8,
        k_E=(1e6, 1e7),
        x_E=(0.199, 0.201),
        t_end=10.0,
        progress=False,
    )
    t = res.table
    flags = []
    for eps in (1e-12, -1e-12):
        b = forcepos.simulate_batch(
            ctl,
            k_E=t["k_E"].to_numpy() * (1 + eps),
            k_f=0.02,
            x_E=t["x_E"].to_numpy(),
            x_d=t["x_d"].to_numpy(),
            f_d=0.0,
            T=0.01,
            t_end=10.0,
        )
        flags.append(b.bouncing)
    assert any(not np.array_equal(f, t["bouncing"].to_numpy()) for f in flags)
    s = res.summary
    assert s.chattering == 60 and s.p_text().startswith("≈")
    assert robustness.comparison_table({"a": res}).rows[0][3].startswith("≈")
    far = monte_carlo(
        ctl, {**paper.FIG9, "x_E": 1.2}, n=5, seed=1, k_E=(1e4, 1e5), t_end=2.0, progress=False
    )
    assert far.summary.exact and far.summary.p_text() == "0.000 [0.000, 0.434]"


@pytest.mark.slow
def test_best_poles_case_judges_notebook_7s_design_over_the_same_barriers():
    # best_poles at set #2's settling time (2.405 s, 10 ms, 100,000 N/m): a bound ten times
    # set #2's 17,320 (notebook 7), run over report_cases' barriers (same seed: same draws)
    from forcepos.study import robustness

    design, case = robustness.best_poles_case(n=6, t_end=2.0)
    ((label, result),) = case.items()
    assert label == "best_poles (k_E = 1e5 N/m), t_s <= 2.405 s, k_f = 0.02"
    assert design.candidate.g_max > 10 * 17_320
    assert design.check.settling_time <= 2.405
    report = robustness.report_cases(n=6, t_end=2.0)["set #2, k_f = 0.02 (Fig. 9)"]
    np.testing.assert_array_equal(result.table["k_E"], report.table["k_E"])
    assert len(result.table) == 6


# ----------------------------------------------------------------------------- classified runs
@pytest.fixture(scope="module")
def classified():
    """Notebook 08's set #2 case at k_f = 0.02 (150 runs of 10 s, seed 8), each run classified."""
    return monte_carlo(
        CTL, paper.FIG9, n=150, seed=8, k_E=(1e4, 1e7), x_E=(0.199, 0.201), t_end=10.0,
        progress=False, classify=True,
    )  # fmt: skip


def test_classified_runs_rest_where_the_window_test_saw_bouncing(classified):
    t = classified.table
    s = classified.summary
    # every run comes to rest in contact, proved; no ≈ anywhere
    assert (t["kind"] == "at rest in contact").all() and t["kind_exact"].all()
    assert s.bouncing == 0 and s.quiet == 150 and s.exact
    assert s.kinds["at rest in contact"] == 150 and "≈" not in classified.describe()
    # the window test (a contact in the last second of 10 s) calls 3 runs bouncing for good
    late = t.index[t["bouncing_last_second"]]
    assert len(late) == 3 and s.rested_late == 3
    for i in late:  # each: its last contact event after 10 s, where a 20 s run has it too
        row = t.loc[i]
        long = simulate(CTL, **{**dict(paper.FIG9), "k_E": row.k_E, "x_E": row.x_E, "t_end": 20.0})
        assert 10.0 < row.last_event < 12.0
        # the classification continues the run from its last sample (a restart, rounded once):
        # late bounces amplify that to 3e-8 s here
        assert long.contact_times[-1] == pytest.approx(row.last_event, abs=1e-6)


def test_the_force_error_at_rest_is_the_rest_point_s(classified):
    # k_i = 0: the rest point is eqs. (19)-(24)'s steady state, so the force error at rest is
    # rounding; a 40 s run of the same barrier ends within 1e-6 N of it (a 10 s snapshot does
    # not: set #2's runs are still settling there)
    t = classified.table
    assert np.all(np.abs(t["rest_force_error"]) < 1e-9)
    for i in (0, 1, 2):
        row = t.loc[i]
        long = simulate(CTL, **{**dict(paper.FIG9), "k_E": row.k_E, "x_E": row.x_E, "t_end": 40.0})
        f_ss = steady_state(x_d=0.202, f_d=0.0, x_E=row.x_E, k_E=row.k_E, k_f=0.02).f_e
        assert long.f_e[-1] - f_ss == pytest.approx(row.rest_force_error, abs=1e-6)


def test_an_unstable_loop_is_proved_never_at_rest():
    # pole set #1 at k_f = 0.02 is sampled-unstable in contact on every barrier of [1e4, 1e7]
    mc = monte_carlo(
        paper.controller(1), paper.FIG8, n=20, seed=8, k_E=(1e4, 1e7), t_end=5.0,
        progress=False, classify=True,
    )  # fmt: skip
    t = mc.table
    assert (t["kind"] == "never at rest").all() and t["kind_exact"].all()
    assert mc.summary.bouncing == 20 and mc.summary.quiet == 0
    assert np.isnan(t["rest_force_error"]).all()
    assert "none of 20 runs" in str(mc.summary_table())
    with pytest.raises(ValueError, match="classify"):
        monte_carlo(CTL, paper.FIG9, n=2, seed=1, progress=False, classify="yes")

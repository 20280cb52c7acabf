"""Tests of forcepos.study.beyond: notebook 06's tables and helpers say what the core computes."""

import numpy as np
import pytest
from reference import spec_A, spec_contact_matrix, spec_continuous_bound
from scipy.optimize import brentq

import forcepos
import forcepos.analysis.impact
from forcepos.simulation.run import simulate_loop
from forcepos.study import beyond, paper


def test_observer_for_builds_the_study_s_observers():
    obs = beyond.observer_for("contact, k_E/2", 40.0, 1e5)
    np.testing.assert_array_equal(obs.poles, -40.0 * np.array(beyond.OBSERVER_SHAPE))
    assert obs.k_E == 5e4 and not obs.switching
    assert beyond.observer_for("switching", 40.0, 1e5).switching
    assert beyond.observer_for("switching", 40.0, 1e5, ratio=2.0).k_E == 2e5
    with pytest.raises(ValueError, match="model must be one of 'switching', 'contact model'"):
        beyond.observer_for("kalman", 40.0, 1e5)
    with pytest.raises(ValueError, match="a must be > 0 1/s"):
        beyond.observer_poles(0.0)


def test_the_forces_of_a_run():
    sc = paper.FIG8
    run = forcepos.simulate(sc.controller(), **sc, sensor="wrist")
    p = paper.PLANT
    f_s = p.k_s * (run.x[:, 0] - run.x[:, 2]) + p.c_s * (run.x[:, 1] - run.x[:, 3])
    np.testing.assert_allclose(beyond.measured_force_at(run), f_s, rtol=1e-12, atol=1e-9)
    np.testing.assert_array_equal(beyond.measured_force_at(run, sensor="tip"), run.f_e)
    t = np.array([0.5, 0.75])  # free motion: the inertia force is the wrist's whole reading
    np.testing.assert_allclose(
        beyond.inertia_force_at(run, t), beyond.measured_force_at(run, t), rtol=1e-6
    )


def test_off_barrier_rests_are_where_the_runs_end():
    cases = {
        "bounce": {"scenario": paper.FIG9, "k_i": 0.1},
        "remedy": {"scenario": paper.FIG9, "k_i": 0.1, "f_res": 1.0},
    }
    table, runs, rests = beyond.off_barrier(cases, t_end=40.0)
    assert len(table.rows) == 2
    assert not rests["bounce"].in_contact and rests["remedy"].in_contact
    for label in cases:
        assert runs[label].x_e[-1] == pytest.approx(rests[label].x_e, abs=1e-12)
    assert table.rows[0][7] == f"off: {rests['bounce'].x_e * 1e3:.6f}"


def test_the_tables_hold_the_core_s_numbers():
    ctl = paper.controller(1)
    rows = beyond.actuator_lag_bounds(taus=(0.0, 5e-3)).rows
    # the continuous bound with a 5 ms lag, from SPEC's contact matrix with the lag's state
    assert rows[1][2] == f"{spec_continuous_bound(ctl, 1e5, actuator_lag=5e-3):.2f}" == "1793.07"
    assert rows[0][2] == "2041.34"  # the report's 2041 (Table 1), no lag
    curves = beyond.actuator_lag_curves([0.0, 5e-3])
    assert curves["set #1, continuous"][0] == 1.0
    assert curves["set #1, 10 ms"][1] == pytest.approx(1263.17 / 1386.12, rel=1e-5)
    cost = beyond.residual_force_cost(f_res_values=(1.0,), k_i_values=(0.1,)).rows[0]
    assert cost[2] == "20" and cost[3] == "100"  # k_f f_res (mm), k_i f_res (mm/s)
    lines = beyond.findings()
    assert len(lines) == 6 and "largest stable k_i = 0.01075" in lines[0]
    assert "-8.9%" in lines[3] and "(+0.29%)" in lines[2]


# ----------------------------------------------------------------------------- exact peaks
def _make_times(run):
    return [t for t, k in zip(run.contact_times, run.contact_kinds) if k == "make"]


def _dense_max(fun, run, t0, t1, per_sample):
    """The largest of ``fun(t)`` on ``per_sample`` points a sample over ``[t0, t1]``: (max, t)."""
    t = np.linspace(t0, t1, int(np.ceil((t1 - t0) / run.T * per_sample)) + 1)
    f = fun(t)
    i = int(np.argmax(f))
    return float(f[i]), float(t[i])


def _refined_max(fun, run, t0, t1):
    """The max of ``fun`` on ``[t0, t1]``: 20 points a sample, then 1000 a sample near it."""
    _, tc = _dense_max(fun, run, t0, t1, 20)
    return _dense_max(fun, run, max(t0, tc - run.T), min(t1, tc + run.T), 1000)


def _inertia_gap(run):
    """``|f_s - f_e|`` (N) at times ``t``, written by hand from the exact state."""
    p = run.loop.plant

    def gap(t):
        x = run.state_at(t)
        f_s = p.k_s * (x[:, 0] - x[:, 2]) + p.c_s * (x[:, 1] - x[:, 3])
        return np.abs(f_s - run.k_E * np.maximum(x[:, 2] - run.x_E, 0.0))

    return gap


@pytest.fixture(scope="module")
def fig8_wrist():
    return beyond.wrist_figures(scenarios=(paper.FIG8,))


def test_wrist_figures_peaks_are_exact_between_samples(fig8_wrist):
    table, runs = fig8_wrist
    assert table.header[3:6] == [
        "first impact (mm/s)",
        "peak f_e, exact, between samples (N)",
        "peak |f_s - f_e|, exact, between samples (N)",
    ]
    expected = {"tip": (7.852, 3.465, 3.958), "wrist": (91.45, 40.33, 39.98)}
    for row in table.rows:
        run = runs[("Fig. 8", row[1])]
        speed = run.state_at([_make_times(run)[0]])[0, 3] * 1e3  # mm/s at the first 'make'
        f_e, _ = _refined_max(run.f_e_at, run, 0.0, run.t_end)
        gap, _ = _refined_max(_inertia_gap(run), run, 0.0, run.t_end)
        assert row[3:6] == [f"{speed:.4g}", f"{f_e:.4g}", f"{gap:.4g}"]
        assert [float(c) for c in row[3:6]] == list(expected[row[1]])
        assert forcepos.analysis.impact.peak_force(run, 0.0, run.t_end)[0] == pytest.approx(
            f_e, rel=1e-6
        )
        assert beyond.peak_inertia_reading(run)[0] == pytest.approx(gap, rel=1e-6)
    # the sampled maxima the table showed before are well below: 35.23 N and 32.19 N
    wrist = runs[("Fig. 8", "wrist")]
    assert wrist.f_e.max() < 0.9 * float(table.rows[1][4])
    assert np.abs(beyond.measured_force_at(wrist) - wrist.f_e).max() < 0.85 * float(
        table.rows[1][5]
    )


def test_peak_inertia_reading_finds_the_peak_between_grid_points(fig8_wrist):
    run = fig8_wrist[1][("Fig. 8", "wrist")]
    gap = _inertia_gap(run)
    peak, when = beyond.peak_inertia_reading(run, points=2)  # a coarse grid, refined
    dense, t_dense = _refined_max(gap, run, 0.0, run.t_end)
    assert peak == pytest.approx(dense, rel=1e-6) and when == pytest.approx(t_dense, abs=2e-5)
    assert peak >= dense  # the refined peak is at least the dense grid's best
    with pytest.raises(ValueError, match="points must be an integer >= 2"):
        beyond.peak_inertia_reading(run, points=1)


def test_the_residual_force_s_impact():
    sc = paper.FIG9
    table = beyond.residual_force_cost(f_res_values=(1.0,), k_i_values=(0.1,))
    assert table.header[-4:] == [
        "first impact (mm/s)",
        "without f_res (mm/s)",
        "its peak f_e, exact (N)",
        "without f_res (N)",
    ]
    cells = []
    for f_res in (1.0, 0.0):
        run = simulate_loop(beyond.scenario_loop(sc, k_i=0.1, f_res=f_res), t_end=sc.t_end)
        make = _make_times(run)[0]
        after = [t for t, k in zip(run.contact_times, run.contact_kinds) if k == "break"]
        end = next(t for t in after if t > make)
        f_e, _ = _refined_max(run.f_e_at, run, make, end)
        cells.append((run.state_at([make])[0, 3] * 1e3, f_e))
    (v, f), (v0, f0) = cells
    row = table.rows[0]
    assert row[-4:] == [f"{v:.4g}", f"{v0:.4g}", f"{f:.4g}", f"{f0:.4g}"]
    assert row[-4:] == ["182.6", "3.993", "81.75", "1.778"]


def test_off_barrier_shows_the_first_impact():
    cases = {
        "bounce": {"scenario": paper.FIG9, "k_i": 0.1},
        "far": {"scenario": paper.FIG9, "x_d": 0.198},
    }
    table, runs, _ = beyond.off_barrier(cases, t_end=3.0)
    run = runs["bounce"]
    make = _make_times(run)[0]
    assert table.rows[0][-2] == f"{run.state_at([make])[0, 3] * 1e3:.4g}" == "3.993"
    assert table.rows[0][-1] == "1.778"
    assert table.rows[1][-2:] == ["-", "-"]  # never touches


# ----------------------------------------------------------------------------- bounds
def _wrist_contact_matrix(ctl, k_E, g):
    """The continuous loop in contact with the force read at the wrist, from SPEC: as
    reference.spec_contact_matrix but ``x_i = -k_f f_s``, ``f_s = k_s (x_r - x_e) + c_s (v_r -
    v_e)`` and ``k_f = g / k_E``."""
    p = ctl.plant
    M = np.zeros((5, 5))
    M[:4, :4] = spec_A(p, k_E)
    k_f = g / k_E
    M[4, :4] = [-k_f * p.k_s, -k_f * p.c_s, k_f * p.k_s - 1.0, k_f * p.c_s]
    k = np.asarray(ctl.gains, dtype=float)
    M[1, :5] += np.concatenate([-k[:4], [k[4]]]) / p.m_r
    return M


def _first_unstable(growth, hi, lo=1e-9, n=400):
    """The first root of ``growth`` (stable below) scanned on ``n`` log-spaced points, refined."""
    x = np.geomspace(lo, hi, n)
    above = np.flatnonzero([growth(v) >= 0.0 for v in x])
    j = int(above[0])
    return brentq(growth, x[j - 1], x[j], xtol=1e-15, rtol=1e-12)


def test_the_wrist_sensor_s_change_depends_on_k_E():
    table = beyond.wrist_bounds(k_E_values=(1e3, 1e5, 1e6))
    assert [r[:2] for r in table.rows[:3]] == [
        ["#1", "1,000"],
        ["#1", "100,000"],
        ["#1", "1,000,000"],
    ]
    changes = {}
    for row in table.rows:
        ctl = paper.controller(int(row[0][1]))
        k_E = float(row[1].replace(",", ""))
        wrist = _first_unstable(
            lambda g, c=ctl, k=k_E: np.max(np.linalg.eigvals(_wrist_contact_matrix(c, k, g)).real),
            hi=1e7,
        )
        tip = spec_continuous_bound(ctl, k_E)
        assert row[2:5] == [f"{tip:.2f}", f"{wrist:.2f}", f"{wrist / tip - 1:+.2%}"]
        changes[(row[0], row[1])] = row[4]
    assert changes[("#1", "1,000")] == "+21.41%" and changes[("#2", "1,000")] == "+62.42%"
    assert changes[("#1", "100,000")] == "+0.29%" and changes[("#2", "100,000")] == "+1.73%"
    assert changes[("#1", "1,000,000")] == "+0.03%"


def _integral_contact_matrix(ctl, k_E, k_f, k_i):
    """The continuous loop in contact with ``H = k_f + k_i/s``, from SPEC: state ``[x_r, v_r,
    x_e, v_e, q, w]``, ``x_i = -k_f k_E x_e + k_i w``, ``dw/dt = -k_E x_e`` (set points and x_E
    at 0)."""
    M = np.zeros((6, 6))
    M[:5, :5] = spec_contact_matrix(ctl, k_E, k_f * k_E)
    M[4, 5] = k_i
    M[5, 2] = -k_E
    return M


def _k_i_max(ctl, k_E, k_f):
    def growth(k_i):
        return np.max(np.linalg.eigvals(_integral_contact_matrix(ctl, k_E, k_f, k_i)).real)

    return _first_unstable(growth, hi=10.0, lo=1e-7, n=60)


def test_integral_bounds_give_the_k_i_stable_on_every_barrier():
    table = beyond.integral_bounds()
    common = [r for r in table.rows if r[1] == "every barrier listed"]
    assert [r[0] for r in common] == ["#1", "#2"]
    for row in common:
        s = int(row[0][1])
        ctl = paper.controller(s)
        # the least over the barriers at the paper's k_f, by hand (continuous)
        for col, k_f in ((8, 0.02), (10, 0.002)):
            least = min(
                _k_i_max(ctl, k_E, k_f) if k_f * k_E < spec_continuous_bound(ctl, k_E) else 0.0
                for k_E in paper.K_E_VALUES
            )
            assert row[col] == f"{least:.4g}"
        regions = [forcepos.integral_region(ctl, k_E) for k_E in paper.K_E_VALUES]
        k_i, k_f = beyond.common_integral_top(regions)
        assert row[2:4] == [f"{k_i:.4g}", f"{k_f:.4g}"]
        # the top of the intersection, by hand: stable on every barrier just below it, and no
        # k_f near it (nor on a coarse scan of the common range) admits more on every barrier
        for k_E in paper.K_E_VALUES:
            assert (
                np.max(
                    np.linalg.eigvals(
                        _integral_contact_matrix(ctl, k_E, k_f, k_i * (1 - 1e-6))
                    ).real
                )
                < 0
            )
        near = np.linspace(k_f * (1 - 1e-4), k_f * (1 + 1e-4), 21)
        best = max(min(_k_i_max(ctl, k_E, x) for k_E in paper.K_E_VALUES) for x in near)
        assert best == pytest.approx(k_i, rel=1e-6) and best <= k_i * (1 + 1e-9)
        end = float(row[4])
        scan = max(
            min(_k_i_max(ctl, k_E, x) for k_E in paper.K_E_VALUES)
            for x in np.linspace(0.0, end, 25)[1:-1]
        )
        assert scan <= k_i * (1 + 1e-9)
    # set #1: the 10,000 and 100,000 N/m edges cross below 100,000's top (0.01075 at 0.01019)
    assert common[0][2:5] == ["0.01075", "0.01014", "0.01681"]
    assert common[0][5:8] == ["0.007271", "0.007013", "0.01328"]
    assert common[1][2:8] == ["0.1884", "0.04457", "0.07968", "0.1567", "0.03912", "0.06828"]

"""Tests of forcepos.study.beyond: notebook 06's tables and helpers say what the core computes."""

import numpy as np
import pytest
from reference import spec_continuous_bound

import forcepos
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

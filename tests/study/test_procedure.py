"""Tests of forcepos.study.procedure: notebook 10's steps against independent computations (the design itself runs under nbval)."""

import math

import numpy as np
import pytest

from forcepos.shortcuts import simulate
from forcepos.study import paper, procedure


def test_the_contact_mode_aliases_inside_the_range():
    # w T = m pi with w = sqrt((k_s + k_E)/m_e): k_m = m_e (m pi / T)^2 - k_s, m = 1..7 in
    # [1e4, 1e7] N/m at 10 ms (the report's k_s = 3000 N/m, m_e = 2 kg)
    text = str(procedure.contact_mode_table())
    for m in range(1, 8):
        k_m = 2.0 * (m * math.pi / 0.01) ** 2 - 3000.0
        assert f"w T = {m} pi" in text and f"{k_m:.6g}" in text
    assert "w T = 8 pi" not in text
    assert "80.62 rad/s" in text and "2236 rad/s" in text


def test_the_largest_approach_speed_is_the_stiffest_barrier_s():
    # an elastic impact peaks at v sqrt(m_e k_E): 20 N on 1e7 N/m with m_e = 2 kg
    assert procedure.largest_approach_speed() == pytest.approx(20.0 / math.sqrt(2.0e7), rel=1e-15)
    assert procedure.largest_approach_speed(40.0) == pytest.approx(2 * 20.0 / math.sqrt(2.0e7))


def test_the_approach_table_is_the_exact_first_impact():
    ctl = paper.controller(1)
    table = procedure.approach_table(ctl, 0.002, k_E_values=(1e5,))
    row = table.rows[0]
    run = simulate(ctl, **{**dict(paper.FIG9), "k_E": 1e5, "k_f": 0.002, "t_end": 10.0}, delay=1)
    t0 = run.contact_times[0]
    v = run.state_at([t0])[0, 3]  # the end effector's speed at the first make, exact
    assert float(row[1]) == pytest.approx(v * 1e3, rel=1e-3)
    assert float(row[2]) == pytest.approx(0.5 * 2.0 * v**2 * 1e3, rel=1e-3)
    # the peak force: the largest f_e on a grid of 2000 points over the first contact
    t1 = run.contact_times[1] if len(run.contact_times) > 1 else t0 + 0.05
    grid = np.linspace(t0, t1, 2000)
    assert float(row[3]) == pytest.approx(run.f_e_at(grid).max(), rel=1e-3)
    assert float(row[4]) == pytest.approx(v * math.sqrt(2.0 * 1e5), rel=1e-3)


def test_chosen_k_f_is_the_margin_bound_rounded_down():
    ctl = paper.controller(1)
    k = procedure.force_gain(ctl).k_f
    chosen = procedure.chosen_k_f(ctl)
    assert chosen <= k < chosen * 1.1 + 1e-15
    assert float(f"{chosen:.2g}") == pytest.approx(chosen, rel=1e-12)

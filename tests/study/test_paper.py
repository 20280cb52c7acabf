"""Tests of forcepos.study.paper: the report's numbers, their printed precision, and the scenarios."""

import dataclasses

import pytest

import forcepos
from forcepos.study import paper
from forcepos.study.paper import Printed


@pytest.mark.parametrize(
    "text, x, how",
    [
        ("16", 16.807, "truncated"),
        ("17", 16.807, "rounded"),
        ("2041", 2041.338, "rounded or truncated"),
        ("27540", 27542.4, "rounded or truncated"),  # trailing zero: four significant figures
        ("-356.1", -356.138, "rounded or truncated"),  # truncation is towards zero
        ("1827.1", 1827.098, "rounded"),
        ("-2.15", -2.14456, "rounded twice"),
        ("-2.15", -2.1412, "neither"),
        ("0.05", 0.04998, "rounded"),
    ],
)
def test_printed_precision(text, x, how):
    assert Printed(text).how(x) == how
    assert Printed(text).matches(x) == (how != "neither")


def test_printed_decimals():
    assert Printed("-0.00313").decimals == 5
    assert Printed("765").decimals == 0
    assert Printed("27540").decimals == -1
    assert Printed("1600").decimals == -2
    assert Printed("-1002.5").rounded(-1002.545) == -1002.5
    assert Printed("16").truncated(16.9) == 16.0


def test_every_printed_number_reproduces():
    rows = paper.compare_all()
    # Gains 10, table poles 2 x (7 + 8 + 8) values... counted: every number SPEC lists.
    assert len(rows) == 61
    assert [r for r in rows if not r.reproduced] == []
    # Truncated, as SPEC says of "max k_f k_E": three of the six need truncation, none rounding.
    maxg = [r for r in rows if "max k_f k_E" in r.quantity]
    assert len(maxg) == 6
    assert {r.how for r in maxg} == {"truncated", "rounded or truncated"}
    assert [r.paper.text for r in rows if r.how == "rounded twice"] == ["-2.15"]


def test_comparison_difference():
    row = paper.compare_tables(1)[-1]  # set #1, k_E = 1e5: max k_f k_E
    assert row.paper.text == "2041"
    assert row.difference == pytest.approx(0.338, abs=1e-3)


def test_scenarios_unpack_into_simulate_keywords():
    assert dict(paper.FIG8) == {
        "k_E": 1e5,
        "k_f": 0.02,
        "x_E": 0.2,
        "x_d": 0.202,
        "f_d": 0.0,
        "T": 0.01,
        "t_end": 5.0,
        "x0": None,
    }
    assert paper.FIG8.g == 2000.0  # "Since k_f k_E = 2000"
    assert paper.FIG13.f_d == 100.0 and paper.FIG13.x_d == paper.FIG13.x_E == 0.0
    assert [s.pole_set for s in paper.SCENARIOS.values()] == [1, 2, 1, 1, 1, 1, 2, 1]
    assert [s.k_E for s in paper.SCENARIOS.values()] == [1e5, 1e5, 1e5, 1e4, 1e3, 1e5, 1e5, 1e5]
    assert [s.k_f for s in paper.SCENARIOS.values()] == [
        0.02,
        0.02,
        0.002,
        0.02,
        0.02,
        0.02,
        0.02,
        0.002,
    ]
    ctl = paper.FIG9.controller()
    assert isinstance(ctl, forcepos.PositionController)
    assert list(ctl.poles) == list(paper.POLE_SETS[2])
    with pytest.raises(KeyError):
        paper.FIG8["pole_set"]


def test_controller_rejects_unknown_set():
    with pytest.raises(ValueError, match="pole_set must be 1 or 2; got 3"):
        paper.controller(3)


def test_which_simulated_figures_fall_outside_the_theory():
    # Fig. 8/13 (set #1, k_f k_E = 2000): inside the tables' 2041 but above the 10 ms sampled bound
    # 1386; Figs. 11/12 (k_f = 0.02 at k_E = 1e4, 1e3): above the tables' own 185 and 16.
    rows = {r.scenario.figure: r for r in paper.scenario_stability()}
    assert [f for f, r in rows.items() if not r.stable_sampled] == [
        "Fig. 8",
        "Fig. 11",
        "Fig. 12",
        "Fig. 13",
    ]
    assert [f for f, r in rows.items() if not r.stable_continuous] == ["Fig. 11", "Fig. 12"]
    r8 = rows["Fig. 8"]
    assert r8.g == 2000 and r8.g_max == pytest.approx(2041.338, abs=1e-3)
    assert r8.g_max_sampled == pytest.approx(1386.121, abs=1e-3)
    assert r8.g_max_sampled < r8.g_max_analog < r8.g_max
    assert "above the bound 1386.12 of the loop sampled at 10 ms" in r8.note
    assert "even in continuous time" in rows["Fig. 12"].note
    assert rows["Fig. 9"].note.endswith("stable.")


def _count_bounds(monkeypatch):
    """The bounds ``paper`` computes from now on, as ``(poles, k_E, T, integrator)``: its
    ``force_gain_bound`` wrapped (the results are the real ones)."""
    calls = []

    def counting(ctl, k_E, *, T=None, integrator="forward"):
        calls.append((tuple(ctl.poles), k_E, T, integrator))
        return forcepos.force_gain_bound(ctl, k_E, T=T, integrator=integrator)

    monkeypatch.setattr(paper, "force_gain_bound", counting)
    return calls


def test_scenario_bounds_are_computed_once_and_shared(monkeypatch):
    # Eight figures, four distinct (pole set, k_E) pairs, three bounds each: each bound is
    # computed at most once, however often the scenarios, the tables or the command line ask
    # (earlier tests may have asked already); what is shared is immutable.
    calls = _count_bounds(monkeypatch)
    first = paper.scenario_stability()
    assert isinstance(first, tuple) and len(first) == 8
    assert len(calls) <= 3 * 4 and len(set(calls)) == len(calls)
    done = len(calls)
    assert paper.scenario_stability() == first and len(calls) == done
    with pytest.raises(dataclasses.FrozenInstanceError):
        first[0].g_max = 0.0
    # a bound nothing asked for before: computed on the first call only, then the same object
    b = paper.bound(1, 54321.0, 0.01, "analog")
    assert calls[done:] == [(tuple(paper.POLE_SETS[1]), 54321.0, 0.01, "analog")]
    assert isinstance(b.intervals, tuple) and b is paper.bound(1, 54321.0, 0.01, "analog")
    assert len(calls) == done + 1
    with pytest.raises(dataclasses.FrozenInstanceError):
        b.g_max = 0.0
    # the controller is designed once per pole set; its arrays are read-only
    ctl = paper.controller(1)
    assert ctl is paper.FIG8.controller() is paper.controller(1)
    with pytest.raises(ValueError, match="read-only"):
        ctl.gains[0] = 0.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        ctl.gains = None
    with pytest.raises(ValueError, match="pole_set must be 1 or 2; got 3"):
        paper.bound(3, 1e5)


def test_stable_sampled_needs_no_analog_scan(monkeypatch):
    calls = _count_bounds(monkeypatch)
    flags = {sc.figure: paper.stable_sampled(sc) for sc in paper.SCENARIOS.values()}
    assert all(T == paper.T and how == "forward" for _, _, T, how in calls), calls
    assert len(calls) <= 4  # the 10 ms bounds of the four (pole set, k_E) pairs, at most
    assert flags == {r.scenario.figure: r.stable_sampled for r in paper.scenario_stability()}
    # Fig. 8 (set #1 at 1e5 N/m, k_f = 0.02) is unstable sampled at 10 ms: 2000 is above the
    # bound 1386.12; Fig. 9 (set #2) is stable
    assert not flags["Fig. 8"] and flags["Fig. 9"]

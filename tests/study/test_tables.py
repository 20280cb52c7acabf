"""Tests of forcepos.study.tables: the study's tables hold the numbers the core computes."""

import numpy as np
import pytest
from reference import spec_contact_matrix

import forcepos
from forcepos.study import paper, tables


def row(table, first):
    return next(r for r in table.rows if r[0] == first)


def test_parameters_and_modes():
    t = tables.parameters()
    assert row(t, "k_s") == ["k_s", "sensor stiffness", "3000", "N/m"]
    m = tables.modes()
    # k_E = 1e5: the contact mode at 226.94 rad/s, damping ratio 0.0055
    fast = [r for r in m.rows if r[0] == "100,000" and r[1] == "oscillatory"][0]
    assert fast[3] == "226.94" and fast[4] == "0.0055"


@pytest.mark.slow
def test_bounds_and_sampled_bounds():
    b = tables.bounds()
    assert b.rows[2][:4] == ["#1", "100,000", "2041.3380", "12.059"]  # tables of section 5
    s = tables.sampled_bounds(0.01)
    assert s.header[3] == "sampled 10 ms"
    assert s.rows[2][:5] == ["#1", "100,000", "2041.34", "1386.12", "-32.1%"]
    assert s.rows[5][:5] == ["#2", "100,000", "27542.41", "17320.40", "-37.1%"]


def test_scenarios_and_runs():
    t = tables.scenarios()
    assert row(t, "Fig. 8") == ["Fig. 8", "2000", "2041.34", "1386.12", "UNSTABLE"]
    assert row(t, "Fig. 9")[-1] == "stable"
    run = forcepos.simulate(paper.FIG12.controller(), **paper.FIG12)
    r = row(tables.runs({"Fig. 12": run}), "Fig. 12")
    assert r[:5] == ["Fig. 12", "#1", "1,000", "0.02", "20"]
    assert r[5] == str(len(run.contact_times)) and r[7] == "unstable"


def test_steady_states_against_eqs_19_to_24():
    t = tables.steady_states([paper.FIG9, paper.FIG8, paper.FIG15], t_end=40.0)
    fig9 = row(t, "Fig. 9")
    assert fig9[1] == fig9[2] == "0.001000"  # eq. (23): 2 mm / 2001
    assert fig9[3] == fig9[4] == "0.099950"  # eq. (24)
    assert row(t, "Fig. 8")[2] == "(bouncing)"
    # peak contact force of the chaotic bouncing over 30-40 s: 1.97 to 2.10 N when the start
    # moves by 1e-15 to 1e-9 m, hence one significant figure
    assert row(t, "Fig. 8")[4] == "(0 to 2)"
    fig15 = row(t, "Fig. 15")
    assert fig15[5] == fig15[6] == "0.497512"  # eq. (21): 100 N / 201
    assert fig15[7] == "0.5"  # printed in the report


def test_controllers_compared():
    sc = paper.FIG10
    results = {"10 ms": forcepos.simulate(sc.controller(), **sc)}
    t = tables.controllers_compared(results)
    assert t.rows[0][5] == results["10 ms"].verdict.message
    assert t.rows[0][5].startswith("stable: spectral radius")
    # Fig. 10 stops bouncing within its 5 s: 27 events, the last break at 1.76 s.
    assert t.rows[0][1:5] == ["5", "27", "1.76", "settled"]


def test_root_loci_use_the_printed_ranges():
    loci = paper.root_loci(1)
    assert [label for label, *_ in loci] == ["Fig. 6a", "Fig. 6b", "Fig. 6c"]
    label, k_E, rl, at = loci[2]
    assert rl.gains[-1] == 2100.0  # "Fig. 6c: k_f k_E = 0-2100"
    # the marked poles at k_f = 0.02: eigenvalues of SPEC's contact loop at k_f k_E = 2000
    ref = np.linalg.eigvals(spec_contact_matrix(paper.controller(1), 1e5, 2000.0))
    np.testing.assert_allclose(np.sort_complex(at), np.sort_complex(ref), rtol=1e-9)


def test_runs_and_steady_states_need_no_analog_scan(monkeypatch):
    # They only say whether the 10 ms loop is stable: the analog-integrator bound (a scan) is
    # not computed for them, only the 10 ms bound of each figure's pole set and k_E (at most:
    # earlier tests may have asked for them already).
    calls = []

    def counting(ctl, k_E, *, T=None, integrator="forward"):
        calls.append((tuple(ctl.poles), k_E, T, integrator))
        return forcepos.force_gain_bound(ctl, k_E, T=T, integrator=integrator)

    monkeypatch.setattr(paper, "force_gain_bound", counting)
    sc = paper.FIG9
    run = forcepos.simulate(sc.controller(), **{**sc, "t_end": 0.1})
    assert row(tables.runs({"Fig. 9": run}), "Fig. 9")[7] == "stable"
    assert row(tables.steady_states([paper.FIG12], t_end=10.0), "Fig. 12")[2] == "(bouncing)"
    assert len(calls) <= 2 and all(T == paper.T and how == "forward" for *_, T, how in calls)


def test_margins_table_holds_the_core_margins():
    t = tables.margins([paper.FIG8, paper.FIG9])
    m8 = forcepos.force_loop_margins(paper.controller(1), 1e5, 0.02)
    s8 = forcepos.force_loop_margins(paper.controller(1), 1e5, 0.02, T=0.01)
    assert row(t, "Fig. 8") == [
        "Fig. 8",
        "2000",
        f"{m8.gain_margin_db:+.2f}",
        f"{m8.phase_margin:+.2f}",
        f"{m8.gain_crossover:.3f}",
        f"{m8.phase_crossover:.3f}",
        f"{s8.gain_margin_db:+.2f}",
        f"{s8.phase_margin:+.2f}",
        f"{s8.gain_crossover:.3f}",
        f"{s8.phase_crossover:.3f}",
    ]
    # 0.2 deg of phase margin in continuous time; the bound's 12.059 and 9.917 rad/s.
    assert row(t, "Fig. 8")[2:4] == ["+0.18", "+0.20"] and row(t, "Fig. 8")[9] == "9.917"
    assert row(t, "Fig. 9")[6].startswith("+")  # set #2 keeps its margins sampled


def test_impact_bouncing_and_claims_tables():
    from forcepos.analysis import impact

    runs = {
        sc.figure: forcepos.simulate(sc.controller(), **{**sc, "t_end": 60.0})
        for sc in (paper.FIG8, paper.FIG9)
    }
    im = impact.first_impact(runs["Fig. 8"])
    r = row(tables.impacts(runs), "Fig. 8")
    assert r[2] == f"{im.velocity * 1e3:.3f}" == "7.852"
    assert r[3:5] == ["14.21", "13.84"] and r[6:8] == ["3.465", "3.511"]
    b = tables.bouncing(runs)
    assert row(b, "Fig. 9")[2:5] == ["45", "3.629", "settled"]
    # Fig. 8's loop is unstable as sampled: the bouncing goes on, its last contact within the
    # last second of 60 s; the exact instant there amplifies rounding (chaotic), so no digits
    # (rounding-dependent: quoted "≈59.x" s and "≈900" events, see the next test)
    assert row(b, "Fig. 8")[4] == "bouncing" and 59.0 < float(row(b, "Fig. 8")[3][1:]) <= 60.0
    assert row(b, "Fig. 8")[2] == tables.count_text(impact.bouncing(runs["Fig. 8"]).events, False)
    assert not tables.reproducible(runs["Fig. 8"]) and tables.reproducible(runs["Fig. 9"])
    c = tables.claims(runs)
    assert row(c, "Fig. 8")[1] == paper.REPORT_SAYS["Fig. 8"]
    assert "still bouncing at 60 s" in row(c, "Fig. 8")[2]
    assert "the bouncing stops at 3.63 s (45 events)" in row(c, "Fig. 9")[2]


def test_contact_losses_table():
    sc = paper.FIG13
    runs = {
        "sampled": forcepos.simulate(sc.controller(), **sc),
        "continuous": forcepos.simulate(sc.controller(), **{**sc, "T": None}),
    }
    t = tables.contact_losses(runs)
    assert row(t, "sampled")[1:3] == ["0.4913", "211.82"]
    assert row(t, "continuous")[1:3] == ["stays on", "197.89"]


def test_findings_hold_the_core_numbers():
    from forcepos.study import findings

    assert list(findings.SECTIONS) == ["01", "02", "03", "04", "05", "06", "07", "08"]
    f3 = {f.finding: f for f in findings.findings("03")}
    assert any("1386.12 at 9.917 rad/s" in f.numbers for f in f3.values())
    assert any(f.numbers == "61 of 61" for f in f3.values())
    t = findings.table("04")
    assert t.title == "Combined position/force control (notebook 4)"
    assert any("v = 7.85 mm/s" in r[1] and "3.47 N" in r[1] for r in t.rows)
    # the continuous-time loop at k_f k_E = 2000 (0.2 deg of phase margin) stops bouncing late;
    # the instant is the library's (it moves with rounding in so slow a decay), 25..40 s
    (cont,) = [r[1] for r in t.rows if "continuous: last break at" in r[1]]
    stops = cont.split("continuous: last break at ")[1].split(" s")[0]
    assert stops.startswith("≈") and 25.0 < float(stops[1:]) < 40.0  # rounded: it is chaotic
    advice = findings.advice()
    assert [r[0] for r in advice.rows] == [str(i) for i in range(1, 8)]
    assert "k_f < 0.01386 m/N" in advice.rows[1][3]
    # set #1 over [1e4, 1e7] N/m at 10 ms (tests/analysis/test_robust.py); best_poles at 1e5
    # N/m at set #2's t_s (2.405 s) unstable at k_f = 0 from 144,861 N/m (notebook 08)
    assert "k_f < 0.01328 m/N" in advice.rows[0][3] and "[144,861, 302,047]" in advice.rows[0][3]
    # Fig. 8 with the wrist sensor: 91.45 mm/s and 40.33 N (notebook 06, exact peaks)
    assert "91.45 mm/s and 40.33 N" in advice.rows[4][3]
    with pytest.raises(
        ValueError, match="key must be one of 01, 02, 03, 04, 05, 06, 07, 08; got '6'"
    ):
        findings.findings("6")


def test_chaotic_runs_are_quoted_rounded_and_only_they():
    # The sampled Fig. 8 over 60 s bounces chaotically: changing k_E by 1e-12 relative (far
    # above the last-bit differences of two CPUs) changes its events after ~5 s, so its count
    # and last contact are quoted rounded. Checked here with runs at k_E (1 +- 1e-12) made by
    # the test itself: their event counts differ from the run's, and every count rounds alike.
    sc = paper.FIG8
    long = {**sc, "t_end": 60.0}
    run = forcepos.simulate(sc.controller(), **long)
    others = [
        forcepos.simulate(sc.controller(), **{**long, "k_E": sc.k_E * (1 + s * 1e-12)})
        for s in (1.0, -1.0)
    ]
    horizon = forcepos.event_horizon(run)
    assert 3.0 < horizon < 10.0  # the report's 5 s are (just) reproducible
    counts = {len(r.contact_times) for r in (run, *others)}
    assert len(counts) > 1 and 800 < min(counts) and max(counts) < 1000
    assert all(tables.count_text(n, False) in ("≈890", "≈900", "≈910", "≈920") for n in counts)
    early = {int((r.contact_times < 5.0).sum()) for r in (run, *others)}
    assert early == {len(forcepos.simulate(sc.controller(), **sc).contact_times)} == {52}
    # a run that settles (Fig. 9) and the periodic bouncing of the analog integrator have none
    assert forcepos.event_horizon(forcepos.simulate(paper.FIG9.controller(), **paper.FIG9)) == (
        float("inf")
    )
    analog = forcepos.simulate(sc.controller(), **long, integrator="analog")
    assert forcepos.event_horizon(analog) == float("inf") and len(analog.contact_times) > 1000
    # formatting
    assert [tables.count_text(n, False) for n in (7, 45, 376, 973, 1206)] == [
        "≈7",
        "≈45",
        "≈380",
        "≈970",
        "≈1200",
    ]
    assert tables.count_text(973, True) == "973"
    assert (
        tables.instant_text(31.62, False) == "≈31.6" and tables.instant_text(3.6, True) == "3.600"
    )
    assert tables.instant_text(float("nan"), True) == "-"
    assert tables.quantity_text(0.618, False) == tables.quantity_text(0.621, False) == "≈0.62"
    with pytest.raises(ValueError, match="rel must lie in"):
        forcepos.event_horizon(run, rel=0.1)
    with pytest.raises(ValueError, match="run must be a forcepos.SimulationResult"):
        forcepos.event_horizon("run")


def test_findings_of_notebook_06():
    from forcepos.shortcuts import integral_region
    from forcepos.study import findings

    t = findings.table("06")
    assert t.title.endswith("(notebook 6)") and len(t.rows) == 3
    # the largest stable k_i of set #1 at 100,000 N/m, continuous and at 10 ms (beyond's region)
    top = [integral_region(paper.controller(1), 1e5, T=T).k_i_top for T in (None, paper.T)]
    assert f"largest stable k_i = {top[0]:.4g} m/(N s)" in t.rows[0][1]
    assert f"{top[1]:.4g} sampled at 10 ms" in t.rows[0][1]
    assert 0.0107 < top[0] < 0.0108 and 0.0072 < top[1] < 0.0073
    assert "(-12.2%)" in t.rows[2][1] and "(+0.29%)" in t.rows[1][1]


def test_every_notebook_of_the_series_has_its_findings_on_the_findings_page():
    import json
    from pathlib import Path

    from forcepos.study import findings

    notebooks = Path(__file__).resolve().parents[2] / "notebooks"
    series = sorted(p.name[:2] for p in notebooks.glob("0[0-8]_*.ipynb"))
    assert series and list(findings.SECTIONS) == series
    page = json.loads((notebooks / "09_findings.ipynb").read_text())
    calls = ["".join(c["source"]).strip() for c in page["cells"] if c["cell_type"] == "code"]
    for key in series:
        assert f'findings.table("{key}")' in calls, key


def test_the_period_limit_of_fig8_has_no_margin():
    from reference import spec_sample_matrix

    from forcepos.study import digital

    # Fig. 8 (set #1, k_f k_E = 2000) is stable as sampled only below 0.4256 ms, and at 0.42 ms
    # barely: the spectral radius of SPEC's sample matrix there, written by hand, gives the
    # growth rate ln(rho)/T that notebook 07's finding prints
    lim = {lim.label: lim for lim, _, _ in digital.limits()}["Fig. 8"]
    T, verdict = digital.just_below(lim, paper.FIG8)
    assert T == 0.00042 and lim.T_max == pytest.approx(0.00042558, rel=1e-5)
    rho = max(abs(np.linalg.eigvals(spec_sample_matrix(paper.controller(1), 1e5, 2000.0, T))))
    rate = np.log(rho) / T
    assert -0.0003 < rate < -0.00025
    assert verdict.stable and verdict.growth_rate == pytest.approx(rate, rel=1e-4)

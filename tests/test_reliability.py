"""Issue 10 (reliability): every bad or extreme input it lists, with the families they come from,
and the validity envelope (forcepos.envelope): refused outside it, right inside it.

Each row holds an input and what must happen: a ValueError whose message names the value (and
says why), or the correct value from an independent computation written here (eigenvalues of the
sample-to-sample matrix written from SPEC's equations, with its exponential in extended
precision from tests/reference.py; exact rational arithmetic for the steady states).

Issue 20 (reliability, second pass) is the table ISSUE_20 below: each input it lists with the
expected error type and message, or a check of the value; and a property test that every design
accepted over the envelope (slow poles included) is stable, by the exact characteristic
polynomial of its gains, with its poles within the design's stated tolerances.

The simulation's own items of issue 10 (bounded memory for stiff contact, the stiff runs
against the references, the far barrier) are tested in tests/simulation/test_simulation.py; the
"(50 steps)" message and ``state_at`` taking strings are rows here.
"""

import concurrent.futures
import dataclasses
import math
import re
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import HealthCheck, event, example, given, settings
from hypothesis import strategies as st
from reference import LD, A_cl, expm_extended
from scipy.optimize import linear_sum_assignment

import forcepos
import forcepos.montecarlo
import forcepos.search
from forcepos import Plant, cli, design_position_controller, envelope
from forcepos.analysis import bounds
from forcepos.analysis.verdict import Verdict
from forcepos.study import paper

SET1 = paper.POLE_SETS[1]
HUGE = 10**400  # an exact integer far outside the float range


@pytest.fixture(scope="module")
def ctl():
    return paper.controller(1)


# ----------------------------------------------------------------------------- oracle
def sample_matrix(ctl, k_E, g, T, extended=False):
    """SPEC's sampled-data loop in permanent contact, state [x_r, v_r, x_e, v_e, q], written
    here: u = k5 q - k x held, x+ = Phi x + Gamma u, q+ = q - T (1 + g) x_e (set points 0).
    ``extended``: the exponential in 80-bit extended precision (then rounded to float)."""
    p = ctl.plant
    Z = np.zeros((5, 5))
    Z[:4, :4], Z[:4, 4] = p.A(k_E), p.B[:, 0]
    if extended:
        E = expm_extended(Z.astype(LD) * LD(T))
    else:
        from scipy.linalg import expm

        E = expm(Z * T)
    Phi, Gam = E[:4, :4], E[:4, 4]
    k = ctl.gains.astype(E.dtype)
    M = np.zeros((5, 5), dtype=E.dtype)
    M[:4, :4] = Phi - np.outer(Gam, k[:4])
    M[:4, 4] = Gam * k[4]
    M[4, 2] = -E.dtype.type(T) * (1 + E.dtype.type(g))
    M[4, 4] = 1
    return np.asarray(M, dtype=float)


def rho(M):
    return float(np.max(np.abs(np.linalg.eigvals(M))))


def assert_bound_is_right(ctl, k_E, T, b):
    """Stable just below the bound, unstable just above: by forcepos's own verdict, and by the
    matrix written here with its exponential in extended precision (to 10 times the bound's
    certified accuracy: that matrix's own eigenvalues carry rounding too)."""
    g, r = b.g_max, b.rtol
    assert 0 < g < math.inf and r <= 1e-3
    loop = forcepos.Loop(ctl, k_E=k_E, T=T)  # stability(ctl, k_E, k_f, T=T) of any k_f
    below = loop.with_gain(g * (1 - r) / k_E).verdict()
    above = loop.with_gain(g * (1 + r) / k_E).verdict()
    assert below.stable and not above.stable, (below.message, above.message)
    lo = rho(sample_matrix(ctl, k_E, g * (1 - 10 * r), T, extended=True))
    hi = rho(sample_matrix(ctl, k_E, g * (1 + 10 * r), T, extended=True))
    assert lo < 1 < hi, (lo, hi)


# ----------------------------------------------------------------------------- the envelope
def test_the_envelope_holds_the_ranges_the_issue_aims_for():
    E = envelope.ENVELOPE
    assert (E["k_E"].lo, E["k_E"].hi) == (0.0, 1e10)
    assert E["k_s"].hi == 1e9 and E["k_s"].zero
    assert (E["m_r"].lo, E["m_r"].hi) == (E["m_e"].lo, E["m_e"].hi) == (1e-3, 1e4)
    assert (E["T"].lo, E["T"].hi) == (1e-5, 1.0)
    rows = envelope.envelope_table()
    assert [r[0] for r in rows] == list(E) and all(r[2] for r in rows)  # each says why


@pytest.mark.parametrize("quantity", list(envelope.ENVELOPE))
def test_each_range_accepts_its_ends_and_refuses_beyond_with_the_reason(quantity):
    r = envelope.ENVELOPE[quantity]
    lo = r.lo if not r.open else math.nextafter(r.lo, math.inf)
    assert envelope.check_envelope(quantity, lo) == lo
    assert envelope.check_envelope(quantity, r.hi) == r.hi
    with pytest.raises(ValueError, match=f"^{quantity} = .* is outside the validity envelope") as e:
        envelope.check_envelope(quantity, r.hi * 1.5 + 1)
    assert r.why in str(e.value) and r.text() in str(e.value)
    assert envelope.in_envelope(quantity, r.hi) and not envelope.in_envelope(quantity, "1")


# ----------------------------------------------------------------------------- refused inputs
# (call, the words the message must hold): outside the envelope, outside float range, extreme
# but finite plants, wrong types. The families: every scalar of Plant, Loop and the analysis
# functions, every array argument.
def _plant(**kw):
    return lambda c: Plant(**kw)


REFUSED = [
    # the sampled bound beyond the envelope's k_E (it said "stable for every k_f" at 1e16)
    (lambda c: forcepos.force_gain_bound(c, 1e16, T=0.01), "k_E = 1e\\+16 N/m is outside"),
    (lambda c: forcepos.force_gain_bound(c, 1e12, T=0.01), "k_E = 1e\\+12 N/m is outside"),
    (lambda c: forcepos.force_gain_bound(c, 1e15, T=0.01), "k_E = 1e\\+15 N/m is outside"),
    (lambda c: forcepos.stability(c, 1e16, 2e14 / 1e16, T=0.01), "k_E = 1e\\+16 N/m is outside"),
    # tiny T (it said "unstable" at 1e-15 for a loop stable in continuous time)
    (lambda c: forcepos.force_gain_bound(c, 1e5, T=1e-15), "T = 1e-15 s is outside"),
    (lambda c: forcepos.stability(c, 1e5, 0.02, T=1e-9), "T = 1e-09 s is outside"),
    (lambda c: forcepos.force_gain_bound(c, 1e5, T=10.0), "T = 10 s is outside"),
    (lambda c: forcepos.sampled_loop_matrix(c, 1e5, 0.02, 1e-7), "T = 1e-07 s is outside"),
    # steady_state at k_E >= 1e16 (it gave 0.0 instead of 0.1 N)
    (
        lambda c: forcepos.steady_state(x_d=0.202, f_d=0.0, x_E=0.2, k_E=1e16, k_f=0.02),
        "k_E = 1e\\+16 N/m is outside",
    ),
    # numbers outside float range, for every scalar (OverflowError deep inside before)
    (_plant(m_r=HUGE), "m_r must be a finite real number; got 1000.* outside the range"),
    (_plant(k_s=HUGE), "k_s must be a finite real number"),
    (lambda c: forcepos.force_gain_bound(c, HUGE), "k_E must be a finite real number"),
    (lambda c: forcepos.force_gain_bound(c, 1e5, T=HUGE), "T must be a finite real number"),
    (lambda c: forcepos.stability(c, 1e5, HUGE), "k_f must be a finite real number"),
    (lambda c: forcepos.Loop(c, k_E=1e5, x_E=HUGE), "x_E must be a finite real number"),
    (lambda c: forcepos.Loop(c, k_E=1e5, k_i=-HUGE), "k_i must be a finite real number"),
    (
        lambda c: forcepos.steady_state(x_d=HUGE, f_d=0.0, x_E=0.2, k_E=1e5, k_f=0.02),
        "x_d must be a finite real number",
    ),
    (lambda c: forcepos.gp_step_response(c, t_end=HUGE), "t_end must be a finite real number"),
    (lambda c: forcepos.gp_step_response(c, n=HUGE), "n must be at most 10,000,000"),
    (
        lambda c: design_position_controller(Plant(), [HUGE, -2, -3, -4, -5]),
        "poles must be an array of 5 real or complex numbers; got .* outside the range",
    ),
    (
        lambda c: forcepos.closed_loop_polynomial(Plant(), [HUGE, 1, 1, 1, 1]),
        "gains must be an array of finite real numbers",
    ),
    (
        lambda c: forcepos.simulate(c, **{**paper.FIG9, "t_end": HUGE}),
        "t_end must be a finite real number",
    ),
    # extreme but finite plants (numpy's LinAlgError before)
    (_plant(k_s=1e-300), "k_s = 1e-300 N/m is outside the validity envelope"),
    (_plant(m_e=1e300), "m_e = 1e\\+300 kg is outside the validity envelope"),
    (_plant(m_r=1e-9), "m_r = 1e-09 kg is outside"),
    (_plant(m_e=1e-9), "m_e = 1e-09 kg is outside"),
    (_plant(k_s=1e12), "k_s = 1e\\+12 N/m is outside"),
    (_plant(c_s=1e300), "c_s = 1e\\+300 N s/m is outside"),
    # the simulation's stiff, slow and far settings the envelope now refuses up front
    (lambda c: forcepos.simulate(c, **{**paper.FIG8, "k_E": 1e12}), "k_E = 1e\\+12 N/m"),
    (lambda c: forcepos.simulate(c, **{**paper.FIG8, "T": 10.0, "t_end": 50.0}), "T = 10 s"),
    (lambda c: forcepos.simulate(c, **{**paper.FIG8, "x_E": 1e12}), "x_E = 1e\\+12 m"),
    (
        lambda c: design_position_controller(Plant(), [-1e6, -2, -3, -4, -5]),
        "poles: \\|-1e\\+06\\| 1/s is outside the validity envelope",
    ),
    # types: bools and strings are not numbers, in scalars or in arrays
    (lambda c: forcepos.force_gain_bound(c, True), "k_E must be a finite real number; got True"),
    (lambda c: forcepos.force_gain_bound(c, np.bool_(1)), "k_E must be a finite real number"),
    (lambda c: forcepos.force_gain_bound(c, "1e5"), "k_E must be a finite real number; got '1e5'"),
    (lambda c: forcepos.stability(c, 1e5, 0.02j), "k_f must be a finite real number; got 0.02j"),
    (lambda c: forcepos.force_gain_bound(c, np.array([1e5])), "k_E must be a finite real number"),
    (
        lambda c: design_position_controller(Plant(), ["-1", -2, -3, -4, -5]),
        "poles must be an array of 5 real or complex numbers; got .* \\(holding '-1'\\)",
    ),
    (
        lambda c: design_position_controller(Plant(), [True, -2, -3, -4, -5]),
        "poles must be an array of 5 real or complex numbers; got .* \\(holding True\\)",
    ),
    (
        lambda c: forcepos.simulate(c, **{**paper.FIG9, "x0": ["0", 0, 0, 0]}),
        "x0 must be an array of finite real numbers; got .* \\(holding '0'\\)",
    ),
    (
        lambda c: forcepos.simulate(c, **{**paper.FIG9, "x0": [True, 0, 0, 0]}),
        "x0 must be an array of finite real numbers",
    ),
    (
        lambda c: forcepos.simulate(c, **{**paper.FIG9, "x0": np.array([0, 0, 1j, 0])}),
        "x0 must be an array of finite real numbers",
    ),
    (
        lambda c: forcepos.closed_loop_polynomial(Plant(), np.array(["1"] * 5)),
        "gains must be an array of finite real numbers",
    ),
    (lambda c: forcepos.gp_step_response(c, n=True), "n must be an integer >= 2; got True"),
]


@pytest.mark.parametrize("call, match", REFUSED)
def test_refused_with_a_message_naming_the_value(ctl, call, match):
    with pytest.raises(ValueError, match=match):
        call(ctl)


def test_a_refusal_outside_the_envelope_says_the_range_and_why(ctl):
    with pytest.raises(ValueError) as e:
        forcepos.force_gain_bound(ctl, 1e16, T=0.01)
    text = str(e.value)
    assert "(k_E: 0 .. 1e+10 N/m)" in text and "lose the digits" in text
    assert "forcepos.envelope" in text


# ----------------------------------------------------------------------------- accepted types
ACCEPTED = [
    # 0-d arrays and numpy scalars are numbers, for every scalar
    (lambda c: Plant(m_r=np.array(20.0), k_s=np.int64(3000)), lambda p: p == Plant()),
    (
        lambda c: forcepos.max_force_gain(c, np.array(1e5), T=np.float32(0.01)),
        lambda g: g == pytest.approx(1386.12, abs=0.01),  # README: 2041 -> 1386 sampled
    ),
    (
        lambda c: forcepos.stability(c, np.int64(100_000), np.array(0.02), T=np.array(0.01)),
        lambda v: v.message == "unstable: spectral radius 1.004502 (growth rate +0.449 1/s)",
    ),
    (
        lambda c: forcepos.steady_state(
            x_d=np.array(0.202), f_d=np.float64(0), x_E=0.2, k_E=np.array(1e5), k_f=0.02
        ),
        lambda s: s.e_y == pytest.approx(0.002 / 2001, rel=1e-12),  # eq. (23)
    ),
    (lambda c: forcepos.gp_step_response(c, n=np.array(11)), lambda r: len(r[0]) == 11),
    (lambda c: forcepos.Loop(c, k_E=1e5, delay=np.int8(0), T=0.01), lambda lp: lp.delay == 0),
    # complex numbers where documented: the poles
    (
        lambda c: design_position_controller(Plant(), [-5, -9, -14, -18 + 1j, -18 - 1j]),
        lambda d: d.poles.dtype.kind == "c",
    ),
    (
        lambda c: design_position_controller(Plant(), np.array(SET1, dtype=np.float32)),
        lambda d: np.allclose(d.gains, [-356.1, 765, 1827.1, -1002.5, 3024], atol=0.1),  # report
    ),
]


@pytest.mark.parametrize("call, check", ACCEPTED)
def test_numpy_scalars_and_zero_d_arrays_are_numbers(ctl, call, check):
    assert check(call(ctl))


# ----------------------------------------------------------------------------- right answers
def test_the_sampled_bound_at_the_stiffest_barrier_agrees_with_the_spectral_radius(ctl):
    # k_E = 1e10 (steel): relative error 2e-6 against the spectral radius before
    b = forcepos.force_gain_bound(ctl, 1e10, T=0.01)
    assert b.rtol == envelope.BOUND_RTOL
    assert_bound_is_right(ctl, 1e10, 0.01, b)
    assert b.g_max == pytest.approx(1.3949052e8, rel=1e-7)


@pytest.mark.parametrize("k_E", [1e3, 1e5, 1e7, 1e9, 1e10])
@pytest.mark.parametrize("T", [1e-5, 1e-3, 0.01, 1.0])
def test_the_sampled_bound_is_right_across_the_envelope(ctl, k_E, T):
    b = forcepos.force_gain_bound(ctl, k_E, T=T)
    if not b.stable_at_zero:  # the loop sampled this slowly is unstable already at k_f = 0
        assert rho(sample_matrix(ctl, k_E, 0.0, T, extended=True)) > 1
        return
    assert_bound_is_right(ctl, k_E, T, b)


def test_the_shortest_period_approaches_the_continuous_bound(ctl):
    # T = 1e-15 said "unstable" for this loop; at the envelope's 1e-5 s the sampled bound is
    # within 0.05 % of the continuous one (2041.34, the report's table) and certified.
    b = forcepos.force_gain_bound(ctl, 1e5, T=1e-5)
    assert b.stable_at_zero and b.g_max == pytest.approx(2041.34, rel=5e-4)
    assert_bound_is_right(ctl, 1e5, 1e-5, b)


def test_a_bound_that_cannot_be_certified_is_refused_not_returned():
    # A slow loop sampled fast: its eigenvalues sit within 1e-12 of the unit circle, below the
    # rounding of the spectral radius (a case a random draw from the envelope found).
    plant = Plant(m_r=5819.149, m_e=128.961, c_r=97.866, c_s=0.0, k_s=0.0011158)
    c = design_position_controller(plant, [-0.011107, -0.17092, -0.0023698, -0.080513, -2.3376])
    with pytest.raises(bounds.BoundPrecisionError, match="cannot be (certified|decided)"):
        forcepos.force_gain_bound(c, 1.986e8, T=1e-3)
    assert issubclass(bounds.BoundPrecisionError, ValueError)
    # At T = 0.3937 s the draw was refused for a spurious candidate crossing of the Tustin
    # polynomial (at k_f k_E = 6.5e4, margin -2.1e-11 on both sides); its crossing polynomial
    # formed in real arithmetic has none, and the bound is right by the extended-precision matrix.
    assert_bound_is_right(c, 1.986e8, 0.3937, forcepos.force_gain_bound(c, 1.986e8, T=0.3937))


@pytest.mark.parametrize("k_E", [1e5, 1e8, 1e10])
def test_steady_state_keeps_its_digits_at_large_k_E(k_E):
    # eqs. (19)-(24) in exact rational arithmetic: f_e = k_E delta / (1 + k_E k_f) (24),
    # e_f = f_d / (1 + k_E k_f) (21). Formed as k_E (y - x_E) the force lost every digit at
    # k_E >= 1e16 (0.0 instead of 0.1 N); at 1e10 it lost six.
    x_E, x_d, k_f = Fraction(0.2), Fraction(0.202), Fraction(0.02)
    s = forcepos.steady_state(x_d=0.202, f_d=0.0, x_E=0.2, k_E=k_E, k_f=0.02)
    g = Fraction(k_E) * k_f
    assert s.f_e == pytest.approx(float(Fraction(k_E) * (x_d - x_E) / (1 + g)), rel=4e-16)
    assert s.e_y == pytest.approx(float((x_d - x_E) / (1 + g)), rel=4e-16)
    p = forcepos.steady_state(x_d=0.0, f_d=100.0, x_E=0.0, k_E=k_E, k_f=0.02)
    assert p.e_f == pytest.approx(float(100 / (1 + g)), rel=4e-16)
    assert p.f_e == pytest.approx(float(Fraction(k_E) * k_f * 100 / (1 + g)), rel=4e-16)


# ----------------------------------------------------------------------------- messages
def test_no_force_loop_is_not_called_unstable_in_contact(ctl):
    # gains of the wrong sign: the position loop is unstable in free motion; at k_E = 0 there
    # is no contact, so the readout must not say "unstable in contact"
    bad = forcepos.PositionController.from_gains(ctl.plant, -ctl.gains)
    assert np.max(np.linalg.eigvals(A_cl(bad, 0.0)).real) > 0  # written-out check: unstable
    for T in (None, 0.01):
        text = forcepos.force_gain_bound(bad, 0.0, T=T).describe()
        assert "in contact" not in text and "unstable in free motion" in text
        assert "k_E = 0 N/m" in text
    good = forcepos.force_gain_bound(ctl, 0.0).describe()
    assert "stable in free motion, whatever k_f" in good


def test_spectral_radius_and_growth_rate_are_readable():
    huge = Verdict(False, 3.4e4, 1.2345678e150, np.zeros(0)).message
    assert huge == "unstable: spectral radius 1.23457e+150 (growth rate +3.4e+04 1/s)"
    near = Verdict(True, -3e-7, 1 - 3e-9, np.zeros(0)).message
    assert near == "stable: spectral radius 1 - 3e-09 (growth rate -3e-07 1/s)"
    flat = Verdict(False, 0.0, 1.0, np.zeros(0)).message
    assert flat == "unstable: spectral radius 1.000000 (growth rate 0 1/s, marginal)"
    assert "+0 1/s" not in Verdict(False, 0.0, None, np.zeros(0)).message


def test_a_large_spectral_radius_is_printed_short(ctl):
    v = forcepos.stability(ctl, 1e5, 1e3, T=1.0)
    # the matrix written here gives the same radius, far outside the circle
    assert v.spectral_radius == pytest.approx(rho(sample_matrix(ctl, 1e5, 1e8, 1.0)), rel=1e-9)
    assert len(v.message) < 70, v.message


def test_a_bound_certified_to_less_says_so(ctl):
    b = forcepos.force_gain_bound(ctl, 1e5, T=0.01)
    assert "certified" not in b.describe()
    coarse = dataclasses.replace(b, rtol=1e-4)
    assert coarse.describe().endswith("; certified to 0.0001 relative)")


# ----------------------------------------------------------------------------- command line
def _main(capsys, *argv):
    try:
        status = cli.main(list(argv))
    except SystemExit as e:  # argparse
        status = e.code
    out = capsys.readouterr()
    return status, out.out, out.err


def test_tables_refuses_a_period_outside_the_envelope(capsys):
    # `tables --T 1e-15` printed 0.00 everywhere with exit status 0
    status, out, err = _main(capsys, "tables", "--T", "1e-15")
    assert status == 2 and out == ""
    assert "argument --T: T = 1e-15 s is outside the validity envelope" in err
    assert "Traceback" not in err


def test_tables_says_unstable_rather_than_zero(capsys, ctl):
    # sampled at 100 ms, pole set #1's loop is unstable already at k_f = 0 (the matrix written
    # here, with an extended-precision exponential, agrees)
    assert rho(sample_matrix(ctl, 1e5, 0.0, 0.1, extended=True)) > 1
    status, out, _ = _main(capsys, "tables", "--set", "1", "--T", "0.1")
    assert status == 0 and "0 (Go unstable)" in out
    assert not re.search(r"\s0\.00(\s|$)", out)  # no bound of 0.00 printed as if a number


def _broken_notebooks(tmp_path):
    nbs = tmp_path / "nbs"
    nbs.mkdir()
    (nbs / "01_truncated.ipynb").write_text('{"cells": [')
    (nbs / "02_not_a_notebook.ipynb").write_text('{"a": 1}')
    return nbs


def test_report_on_broken_notebooks_names_them_and_rewrites_the_index(tmp_path, capsys):
    nbs, out = _broken_notebooks(tmp_path), tmp_path / "out"
    out.mkdir()
    (out / "index.html").write_text("<p>an old index that looks valid</p>")
    status, _, err = _main(capsys, "report", "--notebooks", str(nbs), "--out", str(out), "--no-api")
    index = (out / "index.html").read_text()
    assert status == 1 and "old index" not in index
    assert "01_truncated.ipynb: not run: not JSON, or JSON cut short" in index
    assert "02_not_a_notebook.ipynb: not run: JSON, but not a notebook" in index
    assert "Traceback" not in err


@pytest.mark.parametrize(
    "argv, match",
    [
        (["--out", "FILE"], "argument --out: '.*' is not a directory"),
        (["--out", ""], "argument --out: expected a directory, got ''"),
        (["--out", "/proc/forcepos"], "argument --out: cannot (write into|create)"),
        (["--timeout", "abc"], "argument --timeout: expected a number of seconds, got 'abc'"),
        (["--timeout", "nan"], "argument --timeout: must be a finite number > 0"),
    ],
)
def test_report_refuses_bad_options_before_any_notebook_runs(tmp_path, capsys, argv, match):
    f = tmp_path / "a_file"
    f.write_text("")
    argv = [str(f) if a == "FILE" else a for a in argv]
    nbs = _broken_notebooks(tmp_path)
    status, out, err = _main(capsys, "report", "--notebooks", str(nbs), *argv)
    assert status == 2 and "[1/2]" not in out + err
    assert "Traceback" not in err and re.search(match, err.strip().splitlines()[-1]), err


def test_a_non_integer_timeout_is_accepted():
    # it failed every notebook with a TraitError; running one is tests/report/test_report.py's
    args = cli.build_parser().parse_args(["report", "--timeout", "1.5"])
    assert args.timeout == 1.5


@pytest.mark.parametrize(
    "path, match",
    [
        ("missing.ipynb", "argument NOTEBOOK: no such file"),
        ("02_not_a_notebook.ipynb", "JSON, but not a notebook"),
        ("01_truncated.ipynb", "not JSON, or JSON cut short"),
    ],
)
def test_execute_refuses_a_path_that_is_not_a_notebook(tmp_path, capsys, path, match):
    nbs = _broken_notebooks(tmp_path)
    status, _, err = _main(capsys, "execute", str(nbs / path))
    assert status == 2 and match in err and "Traceback" not in err


# ----------------------------------------------------------------------------- the simulation's


def test_state_at_refuses_strings():
    run = forcepos.simulate(paper.FIG9.controller(), **{**paper.FIG9, "t_end": 0.1})
    with pytest.raises(ValueError, match="t must be"):
        run.state_at(["0.05"])


def test_t_end_message_does_not_round_the_step_count_to_a_whole_number():
    # t_end = 0.5000001 s at T = 10 ms is 50.00001 steps, printed as "(50 steps)"
    with pytest.raises(ValueError) as e:
        forcepos.simulate(paper.FIG9.controller(), **{**paper.FIG9, "t_end": 0.5000001})
    assert "(50 steps)" not in str(e.value)


# ----------------------------------------------------------------------------- property
def log_uniform(lo, hi):
    """Log-uniform floats in [lo, hi] (clipped: exp(log(hi)) may round above hi)."""
    return st.floats(math.log(lo), math.log(hi)).map(lambda x: min(hi, max(lo, math.exp(x))))


envelope_plants = st.builds(
    Plant,
    m_r=log_uniform(1e-3, 1e4),
    m_e=log_uniform(1e-3, 1e4),
    c_r=st.one_of(st.just(0.0), log_uniform(1e-3, 1e6)),
    c_s=st.one_of(st.just(0.0), log_uniform(1e-3, 1e6)),
    k_s=log_uniform(1e-3, 1e9),
)


@st.composite
def period_and_poles(draw):
    """A sampling period from the envelope and five real poles from it that the period can
    control: ``|p| T <= 0.3`` (faster poles make the sampled loop unstable at any k_f, and the
    test would check nothing); over the draws, both still span their whole ranges."""
    T = draw(log_uniform(1e-5, 1.0))
    top = min(1e5, 0.3 / T)
    return T, [-draw(log_uniform(1e-3, top)) for _ in range(5)]


@pytest.mark.slow
@settings(
    max_examples=300,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)
@given(envelope_plants, period_and_poles(), log_uniform(1e-2, 1e10))
# the report's plant and pole set #1 at the envelope's corners in k_E and T, and no barrier
@example(Plant(), (0.01, list(SET1)), 0.0)
@example(Plant(), (1e-5, list(SET1)), 1e10)
@example(Plant(), (1.0, list(SET1)), 1e10)
@example(Plant(), (1e-5, list(SET1)), 1e3)
def test_the_sampled_bound_agrees_with_the_spectral_radius_over_the_envelope(plant, tp, k_E):
    T, poles = tp
    try:
        c = design_position_controller(plant, poles)
    except ValueError as err:  # the design's refusals inside the envelope, with their reasons
        assert re.search(
            "too ill-conditioned to verify|the placement failed|cannot be verified stable", str(err)
        ), str(err)
        event("design refused")
        return
    try:
        b = forcepos.force_gain_bound(c, k_E, T=T)
    except bounds.BoundPrecisionError:  # refused, with its reason: never a silent wrong bound
        event("bound refused as not certifiable")
        return
    v0 = forcepos.Loop(c, k_E=k_E, T=T).verdict()
    assert b.stable_at_zero == v0.stable
    if k_E == 0.0 or not b.stable_at_zero:
        assert b.g_max in (0.0, math.inf) if k_E == 0.0 else b.g_max == 0.0
        event("no barrier" if k_E == 0.0 else "unstable at k_f = 0")
        return
    event(f"bound checked, certified to {b.rtol:g}")
    assert math.isfinite(b.g_max)  # M(g) is affine in g, rank one: never stable for every g
    assert_bound_is_right(c, k_E, T, b)


# ============================================================================= issue 20
# "Reliability, second pass": every input the issue lists, one row each: the call and either
# the error (type and the words its message must hold) or a check of the value against a
# computation written here (the per-run simulation a batch must equal, the continuous step
# response from the matrices of eqs. 10-11, the 0-d rule). The bounds with delay are
# tests/analysis/test_delay.py's.
class Raises:
    """The row's call must raise ``kind`` with a message matching ``match`` (a regex)."""

    def __init__(self, kind, match):
        self.kind, self.match = kind, match

    def __repr__(self):
        return f"Raises({self.kind.__name__}, {self.match!r})"


B20 = dict(k_E=1e5, k_f=0.02, x_E=0.2, x_d=0.202, f_d=0.0, T=0.01)  # Fig. 9's scenario


class _Counting(concurrent.futures.Executor):
    """A thread pool that counts its submissions (monte_carlo must check before the first)."""

    def __init__(self):
        self.submitted = 0
        self._pool = concurrent.futures.ThreadPoolExecutor(1)

    def submit(self, fn, *args, **kwargs):
        self.submitted += 1
        return self._pool.submit(fn, *args, **kwargs)


class _NoFuture(concurrent.futures.Executor):
    def submit(self, fn, *args, **kwargs):
        return None


def _mc(**kw):
    """monte_carlo over Fig. 9 with a counting executor; the error must come before any chunk."""
    from forcepos.montecarlo import monte_carlo

    pool = _Counting()
    try:
        return monte_carlo(
            paper.controller(1), paper.FIG9, seed=1, progress=False, executor=pool, **kw
        )
    finally:
        assert pool.submitted == 0 or "n" not in kw or kw["n"] <= 10, pool.submitted


def _batch_equals_runs(k_Es, **options):
    """simulate_batch with loop options given once for the batch: each run as the same run
    alone (forcepos.simulate with the same options), sample by sample."""

    def check(c):
        batch = forcepos.simulate_batch(c, **{**B20, "k_E": k_Es}, t_end=1.0, **options)
        for i, k_E in enumerate(k_Es):
            alone = forcepos.simulate(c, **{**B20, "k_E": k_E}, t_end=1.0, **options)
            assert np.allclose(batch[i].x_e, alone.x_e, rtol=0, atol=1e-12), i
            assert np.allclose(batch[i].f_e, alone.f_e, rtol=1e-9, atol=1e-9), i
        return True

    return check


def _observer():
    return forcepos.design_observer(Plant(), [-50, -60, -70, -80])


def _not_refused_for_samples_it_rounds_to():
    def check(c):
        with pytest.raises(ValueError) as e:
            forcepos.simulate(c, **B20, t_end=40000.01)
        text = str(e.value)  # 4,000,001 samples: one over the 4,000,000 a run holds, said so
        assert "needs 4e+06 samples; at most 4e+06" not in text
        assert "needs 4,000,001 samples; at most 4,000,000" in text, text
        assert "at most t_end = 40000 s at this step" in text, text
        return True

    return check


def _mc_with_options(**options):
    def check(c):
        res = _mc(n=6, k_E=(5e4, 2e5), **options)
        t = res.table
        batch = forcepos.simulate_batch(
            c, **{**B20, "k_E": t["k_E"].to_numpy()}, t_end=paper.FIG9["t_end"], **options
        ).summary()
        assert np.array_equal(t["bouncing"].to_numpy(), np.asarray(batch["bouncing"]))
        return len(t) == 6

    return check


def _dense_0d(c):
    run = forcepos.simulate(c, **B20, t_end=0.5)
    t0, x0, f0 = run.dense(np.array(20))
    t1, x1, f1 = run.dense(20)
    return len(t0) == 50 * 20 + 1 + len(run.contact_times) and np.array_equal(x0, x1)


LOOP_FUNCTIONS = [
    ("analysis.verdict", "loop_verdict"),
    ("analysis.transfer", "loop_poles"),
    ("analysis.transfer", "go"),
    ("analysis.transfer", "position_poles"),
    ("analysis.equilibria", "contact_equilibrium"),
    ("analysis.equilibria", "free_equilibrium"),
    ("analysis.equilibria", "free_drift"),
    ("analysis.integral", "loop_integral_region"),
    ("analysis.integral", "loop_integral_bound"),
    ("analysis.locus", "loop_root_locus"),
    ("analysis.margins", "loop_margins"),
    ("analysis.margins", "loop_frequency_response"),
    ("analysis.sensor", "loop_free_motion_bound"),
    ("analysis.impact", "critical_pair"),
    ("analysis.response", "step_performance"),
    ("analysis.response", "step_response"),
    ("reduction", "loop_polynomials"),
    ("statespace", "loop_statespace"),
    ("simulation.run", "simulate_loop"),
]


def _loop_function(module, name, bad):
    import importlib

    f = getattr(importlib.import_module(f"forcepos.{module}"), name)
    return (lambda c: f(bad, t_end=1.0)) if name == "simulate_loop" else (lambda c: f(bad))


NOT_A_LOOP = Raises(
    TypeError, r"loop must be a forcepos.Loop \(make one with .*\); got (str|NoneType)"
)

ISSUE_20 = [
    # a design whose requested poles are stable came back unstable: now refused with the reason
    pytest.param(
        lambda c: design_position_controller(Plant(), [-1e-3] * 5),
        Raises(
            ValueError,
            "poles: the placement (is too ill-conditioned to verify|cannot be verified stable)",
        ),
        id="design-five-slow-poles",
    ),
    pytest.param(
        lambda c: design_position_controller(Plant(), [-1e-3, -1e-3, -2e-3, -2e-3, -3e-3]),
        Raises(
            ValueError,
            "poles: the placement (is too ill-conditioned to verify|cannot be verified stable)",
        ),
        id="design-slow-pairs",
    ),
    # the envelope on t_end and x0 in simulate and simulate_batch
    pytest.param(
        lambda c: forcepos.simulate(c, **B20, t_end=2e6),
        Raises(
            ValueError,
            r"t_end = 2e\+06 s is outside the validity envelope \(t_end: > 0 .. 1e\+06 s\)",
        ),
        id="simulate-t_end-2e6",
    ),
    pytest.param(
        lambda c: forcepos.simulate(c, **B20, t_end=3.9e6),
        Raises(ValueError, r"t_end = 3.9e\+06 s is outside the validity envelope"),
        id="simulate-t_end-3.9e6",
    ),
    pytest.param(
        lambda c: forcepos.simulate_batch(c, **{**B20, "k_E": [1e5, 2e5]}, t_end=2e6),
        Raises(ValueError, r"t_end = 2e\+06 s is outside the validity envelope"),
        id="batch-t_end-2e6",
    ),
    pytest.param(
        lambda c: forcepos.simulate_batch(c, **B20, t_end=3.9e6),
        Raises(ValueError, r"t_end = 3.9e\+06 s is outside the validity envelope"),
        id="batch-t_end-3.9e6",
    ),
    pytest.param(
        lambda c: forcepos.simulate(c, **B20, t_end=1.0, x0=[0, 0, 1e12, 0]),
        Raises(ValueError, r"x0\[2\] = 1e\+12 m is outside the validity envelope"),
        id="simulate-x0-far",
    ),
    pytest.param(
        lambda c: forcepos.simulate(c, **B20, t_end=1.0, x0=[0, 1e7, 0, 0]),
        Raises(ValueError, r"x0\[1\] = 1e\+07 m/s is outside the validity envelope"),
        id="simulate-x0-fast",
    ),
    pytest.param(
        lambda c: forcepos.simulate_batch(c, **B20, t_end=1.0, x0=[0, 0, 1e12, 0]),
        Raises(ValueError, r"x0\[2\] = 1e\+12 m is outside the validity envelope"),
        id="batch-x0-far",
    ),
    pytest.param(
        lambda c: forcepos.simulate_batch(
            c, **{**B20, "k_E": [1e5, 2e5]}, t_end=1.0, x0=[[0, 0, 0, 0], [0, 0, 1e12, 0]]
        ),
        Raises(ValueError, r"x0\[1, 2\] = 1e\+12 m is outside the validity envelope"),
        id="batch-x0-per-run-far",
    ),
    pytest.param(
        _not_refused_for_samples_it_rounds_to(), None, id="t_end-40000.01-said-in-whole-samples"
    ),
    # simulate_batch's arrays: bools and strings refused, whole delays, options per batch
    pytest.param(
        lambda c: forcepos.simulate_batch(c, **{**B20, "k_E": [1e5, True]}, t_end=1.0),
        Raises(ValueError, r"k_E must be an array of finite real numbers; got .*holding True"),
        id="batch-k_E-with-a-bool",
    ),
    pytest.param(
        lambda c: forcepos.simulate_batch(c, **{**B20, "k_f": [0.02, "0.01"]}, t_end=1.0),
        Raises(ValueError, r"k_f must be an array of finite real numbers; got .*holding '0.01'"),
        id="batch-k_f-with-a-string",
    ),
    pytest.param(
        lambda c: forcepos.simulate_batch(c, **B20, t_end=1.0, delay=[1.5, 1.0]),
        Raises(
            ValueError,
            r"delay\[0\] must be a whole number of samples \(0 .. 100 samples\); got 1.5",
        ),
        id="batch-delay-fractional",
    ),
    pytest.param(
        lambda c: forcepos.simulate_batch(c, **B20, t_end=1.0, delay=[1.0, True]),
        Raises(ValueError, r"delay must be an array of finite real numbers; got .*holding True"),
        id="batch-delay-with-a-bool",
    ),
    pytest.param(
        lambda c: forcepos.simulate_batch(c, **B20, t_end=1.0, delay=[1, 101]),
        Raises(ValueError, r"delay\[1\] = 101 samples is outside the validity envelope"),
        id="batch-delay-beyond-the-envelope",
    ),
    pytest.param(
        lambda c: forcepos.simulate_batch(c, **B20, t_end=1.0, sensor=["tip", "wrist"]),
        Raises(ValueError, "sensor takes one value for every run of a batch"),
        id="batch-sensor-per-run",
    ),
    pytest.param(_batch_equals_runs([1e5, 2e5], sensor="wrist"), None, id="batch-wrist"),
    pytest.param(_batch_equals_runs([1e5, 2e5], sensor="tip"), None, id="batch-tip"),
    pytest.param(
        lambda c: _batch_equals_runs([1e5, 2e5], observer=_observer())(c), None, id="batch-observer"
    ),
    pytest.param(_mc_with_options(sensor="wrist"), None, id="monte-carlo-wrist"),
    # every loop_* function given "x" or None: a TypeError saying what it takes
    *[
        pytest.param(_loop_function(m, f, bad), NOT_A_LOOP, id=f"{f}({bad!r})")
        for m, f in LOOP_FUNCTIONS
        for bad in ("x", None)
    ],
    *[
        pytest.param(
            _loop_function("analysis.bounds", "loop_gain_bound", bad),
            NOT_A_LOOP,
            id=f"loop_gain_bound({bad!r})",
        )
        for bad in ("x", None)
    ],
    # smaller
    *[
        pytest.param(
            lambda c, p=p: forcepos.integral_region(c, 1e5, points=p),
            Raises(ValueError, f"points must be an integer >= 16; got {p!r}"),
            id=f"integral_region-points-{p!r}",
        )
        for p in (0, -5, 2.5, True)
    ],
    pytest.param(
        lambda c: forcepos.search.best_poles(Plant(), 1e5, settling_time=1.15, starts=0),
        Raises(ValueError, "starts must be an integer >= 1; got 0"),
        id="best_poles-starts-0",
    ),
    pytest.param(
        lambda c: forcepos.search.best_poles(Plant(), 1e5, settling_time=1.15, iterations=-1),
        Raises(ValueError, "iterations must be an integer >= 1; got -1"),
        id="best_poles-iterations--1",
    ),
    pytest.param(
        lambda c: forcepos.search.best_poles(Plant(), 1e5, settling_time=1.15, delay=1),
        Raises(ValueError, "delay = 1 samples applies to a sampled controller only; give T"),
        id="best_poles-delay-without-T",
    ),
    pytest.param(_dense_0d, None, id="dense-0-d-array"),
    # monte_carlo: everything checked before the first chunk is sent
    pytest.param(
        lambda c: _mc(n=100_000, t_end=-1.0),
        Raises(ValueError, "t_end must be > 0 s; got -1.0"),
        id="monte-carlo-t_end",
    ),
    pytest.param(
        lambda c: _mc(n=100_000, t_end=2e6),
        Raises(ValueError, r"t_end = 2e\+06 s is outside the validity envelope"),
        id="monte-carlo-t_end-beyond",
    ),
    pytest.param(
        lambda c: _mc(n=100_000, T=1e-7),
        Raises(ValueError, r"T = 1e-07 s is outside the validity envelope"),
        id="monte-carlo-T",
    ),
    pytest.param(
        lambda c: _mc(n=100_000, x0=[0, 0, 1e12, 0]),
        Raises(ValueError, r"x0\[2\] = 1e\+12 m is outside the validity envelope"),
        id="monte-carlo-x0",
    ),
    pytest.param(
        lambda c: _mc(n=100_000, sensor="elbow"),
        Raises(ValueError, "sensor must be one of 'tip', 'wrist'; got 'elbow'"),
        id="monte-carlo-sensor",
    ),
    pytest.param(
        lambda c: _mc(n=100_000, delay=1.5),
        Raises(ValueError, r"delay must be a whole number of samples"),
        id="monte-carlo-delay",
    ),
    pytest.param(
        lambda c: _mc(n=100_000, elbow=1.0),
        Raises(ValueError, "elbow"),
        id="monte-carlo-unknown-option",
    ),
    pytest.param(
        lambda c: _mc(n=100_000, k_E=(1e5, 1e12)),
        Raises(ValueError, r"k_E range hi = 1e\+12 N/m is outside the validity envelope"),
        id="monte-carlo-k_E-range",
    ),
    pytest.param(
        lambda c: _mc(n=100_000, k_f=np.r_[np.full(99_999, 0.02), -1.0]),
        Raises(ValueError, r"k_f\[99999\] must be >= 0 m/N; got -1.0"),
        id="monte-carlo-k_f-last-run",
    ),
    pytest.param(
        lambda c: _mc(n=10**20),
        Raises(
            ValueError, "n must be an integer from 1 to 10,000,000; got 100,000,000,000,000,000,000"
        ),
        id="monte-carlo-n-1e20",
    ),
    pytest.param(
        lambda c: forcepos.montecarlo.monte_carlo(
            c, paper.FIG9, n=4, seed=0, executor=_NoFuture(), progress=False
        ),
        Raises(
            TypeError,
            "its submit must return a concurrent.futures.Future; _NoFuture.submit returned NoneType",
        ),
        id="monte-carlo-executor-without-futures",
    ),
]


def _long_run_sizes_its_dense_output(c):
    # 450,000 samples at 20 points each would be 9e6 points, over the 512 MiB of dense output:
    # dense() (and first_contact_loss, which calls it) read it at fewer points per sample
    from forcepos.analysis.impact import first_contact_loss

    run = forcepos.simulate(c, **B20, t_end=4500.0)
    n, events = 450_000, len(run.contact_times)
    fit = (512 * 1024**2 // 64 - 1 - events) // n  # DENSE_BUDGET / DENSE_BYTES_PER_POINT
    assert run.dense_points_per_sample() == min(20, fit) < 20
    with pytest.raises(ValueError, match=f"at most {fit} per sample here"):
        run.dense(20)
    t, _, _ = run.dense()
    assert len(t) == n * fit + 1 + events
    first_break = run.contact_times[list(run.contact_kinds).index("break")]
    return bool(first_contact_loss(run).time == first_break)


ISSUE_20 += [  # found by a fresh pass over the public API after the fixes above
    pytest.param(_long_run_sizes_its_dense_output, None, id="dense-sizes-itself-on-a-long-run"),
    pytest.param(
        lambda c: forcepos.Loop(c, **B20).simulate(1.0, initial="x"),
        Raises(
            TypeError,
            r"initial must be None or a mapping \{state name: value\} .*\(q, u\); got str",
        ),
        id="simulate-initial-not-a-mapping",
    ),
    pytest.param(
        lambda c: _mc(n=3, x0=np.zeros((3, 4))),
        Raises(ValueError, r"x0 must have shape \(4,\); got shape \(3, 4\)"),
        id="monte-carlo-x0-one-state-for-every-run",
    ),
    pytest.param(
        lambda c: forcepos.force_loop_frequency_response(c, 1e5, 0.02, omega="abc"),
        Raises(ValueError, "omega must be an array of finite frequencies \\(rad/s\\)"),
        id="frequency-response-omega-string",
    ),
    pytest.param(
        lambda c: forcepos.force_loop_frequency_response(c, 1e5, 0.02, omega=[-1.0, 1.0]),
        Raises(ValueError, "omega must be a 1-D array of frequencies > 0 rad/s; .*holding -1.0"),
        id="frequency-response-omega-negative",
    ),
    pytest.param(
        lambda c: forcepos.force_loop_frequency_response(c, 1e5, 0.02, omega=[np.nan]),
        Raises(ValueError, "omega must contain only finite numbers"),
        id="frequency-response-omega-nan",
    ),
    pytest.param(
        lambda c: forcepos.simulate_batch(c, **B20, t_end=1.0, k_i=[0.0, 0.1]),
        Raises(ValueError, "k_i = 0 in run 0 but 0.1 in run 1: every run of a batch must have"),
        id="batch-k_i-adds-a-state-in-one-run",
    ),
]


@pytest.mark.parametrize("call, expected", ISSUE_20)
def test_issue_20_inputs(ctl, call, expected):
    if isinstance(expected, Raises):
        with pytest.raises(expected.kind, match=expected.match):
            call(ctl)
    else:
        assert call(ctl) is True  # each check returns True once its asserts hold


def _settling_of_the_continuous_step(c):
    """The 2 % settling time (s) of the free-motion step, from A_cl = A_uz - B_z k^T (eqs.
    10-11) written here: x_d enters the integral state's row, the output is x_e."""
    from scipy.signal import StateSpace, step

    A = A_cl(c, 0.0)
    Bv = np.zeros((5, 1))
    Bv[4, 0] = -1.0  # z5 = integral of x_e - x_d (eq. 7): x_d enters with -1
    C = np.array([[0.0, 0.0, 1.0, 0.0, 0.0]])
    t = np.linspace(0.0, 4.0, 400_001)
    _, y = step(StateSpace(A, Bv, C, np.zeros((1, 1))), T=t)
    out = np.flatnonzero(np.abs(y - 1.0) >= 0.02)
    return t[out[-1]]


def test_verify_step_sizes_its_dense_output_from_the_run():
    # best_poles(Plant(), 1e5, settling_time=1.15, T=1e-5) failed inside verify_step: 272,500
    # samples read at 200 points each asked for 5.45e7 points of dense output
    from forcepos.search import verify_step

    c = design_position_controller(Plant(), [-300, -10.0503, -7.48898, -7.45439, -7.3833])
    b = forcepos.force_gain_bound(c, 1e5, T=1e-5)
    check = verify_step(c, 1e5, b.g_max, T=1e-5, t_end=2.725)
    assert check.stable_below_bound
    # at T = 10 us the sampled step is the continuous one to about T
    assert check.settling_time == pytest.approx(_settling_of_the_continuous_step(c), abs=1e-4)


@pytest.mark.parametrize("pole_set", [1, 2])
@pytest.mark.parametrize("delay", [0, 1])
def test_the_step_at_the_shortest_period_is_the_continuous_step(pole_set, delay):
    # At T = 10 us the step needs 2.9e7 grid points at two per sample: it failed with "does
    # not settle within 288 s" (a grid capped at 400,000 points); the grid now steps whole
    # samples, at most 0.2 over the fastest mode apart, and fills in the samples it refines.
    c = paper.controller(pole_set)
    perf = forcepos.step_performance(c, T=1e-5, delay=delay)
    assert perf.settling_time == pytest.approx(_settling_of_the_continuous_step(c), abs=1e-4)


@pytest.mark.slow
def test_best_poles_at_the_shortest_period_completes():
    r = forcepos.search.best_poles(Plant(), 1e5, settling_time=1.15, T=1e-5)
    assert r.check.settling_time <= 1.15 * (1 + 1e-3) and r.check.stable_below_bound
    assert r.check.settling_time == pytest.approx(
        _settling_of_the_continuous_step(r.controller), abs=1e-4
    )


@pytest.mark.parametrize("timeout", ["-1", "-0.5", "inf", "-inf"])
def test_report_timeout_below_zero_is_refused_as_the_help_says(tmp_path, capsys, timeout):
    help_text = cli.build_parser()._subparsers._group_actions[0].choices["report"].format_help()
    assert "0 for none" in " ".join(help_text.split())
    nbs = _broken_notebooks(tmp_path)
    status, out, err = _main(capsys, "report", "--notebooks", str(nbs), f"--timeout={timeout}")
    assert status == 2 and "[1/2]" not in out + err
    assert "must be a finite number > 0 (or 0 for no limit)" in err, err
    assert cli.build_parser().parse_args(["report", "--timeout", "0"]).timeout is None


def test_execute_refuses_a_notebook_it_cannot_write_before_running_any(tmp_path, capsys):
    import json
    import os
    import stat

    nb = tmp_path / "01_ok.ipynb"
    nb.write_text(json.dumps({"cells": [], "metadata": {}, "nbformat": 4, "nbformat_minor": 5}))
    before = nb.read_bytes()
    nb.chmod(stat.S_IRUSR)
    other = tmp_path / "02_ok.ipynb"
    other.write_bytes(before)
    try:
        if os.geteuid() == 0:  # root writes any mode: make the file refuse updates instead
            pytest.importorskip("fcntl")
            from forcepos.report import cli as report_cli

            real_open = open

            def refusing_open(path, mode="r", *a, **k):
                if str(path) == str(nb) and mode != "r":
                    raise PermissionError(13, "Permission denied", str(path))
                return real_open(path, mode, *a, **k)

            report_cli.open = refusing_open
        status, out, err = _main(capsys, "execute", str(other), str(nb))
    finally:
        nb.chmod(stat.S_IRUSR | stat.S_IWUSR)
        from forcepos.report import cli as report_cli

        report_cli.__dict__.pop("open", None)
    assert status == 2 and "Traceback" not in err
    assert f"cannot write '{nb}' (Permission denied)" in err, err
    assert "[1/2]" not in out + err  # nothing ran: the other notebook is not executed either
    assert nb.read_bytes() == before and other.read_bytes() == before


# ----------------------------------------------------------------------------- property: designs
def _hurwitz(coefficients) -> bool:
    """Whether every root of the real polynomial (highest power first, exact Fractions) has a
    negative real part: the Routh array in exact arithmetic (a zero in the first column is
    not strictly stable)."""
    a = [Fraction(x) for x in coefficients]
    if a[0] < 0:
        a = [-x for x in a]
    rows = [a[0::2], a[1::2]]
    n = len(a) - 1
    while len(rows) < n + 1:
        r0, r1 = rows[-2], rows[-1]
        if not r1 or r1[0] == 0:
            return False
        r1 = r1 + [Fraction(0)] * (len(r0) - len(r1))
        nxt = [(r1[0] * r0[j + 1] - r0[0] * r1[j + 1]) / r1[0] for j in range(len(r0) - 1)]
        rows.append(nxt or [Fraction(0)])
    return all(r and r[0] > 0 for r in rows)


def _exact_characteristic_polynomial(M):
    """det(sI - M) of the float matrix M, exactly (Faddeev-LeVerrier in Fractions)."""
    n = len(M)
    A = [[Fraction(float(M[i][j])) for j in range(n)] for i in range(n)]
    c = [Fraction(1)]
    Mk = [[Fraction(0)] * n for _ in range(n)]
    for k in range(1, n + 1):
        Mk = [
            [sum(A[i][m] * Mk[m][j] for m in range(n)) + (c[-1] if i == j else 0) for j in range(n)]
            for i in range(n)
        ]
        AM = [[sum(A[i][m] * Mk[m][j] for m in range(n)) for j in range(n)] for i in range(n)]
        c.append(-sum(AM[i][i] for i in range(n)) / k)
    return c


def _closed_loop_matrix(c):
    """A_uz - B_z k^T (eqs. 10-11), state [x_r, v_r, x_e, v_e, q], from the plant's A(0), B and
    the gains: u = k5 q - k1 x_r - k2 v_r - k3 x_e - k4 v_e, q' = -x_e."""
    p = c.plant
    k = np.asarray(c.gains, dtype=float)
    M = np.zeros((5, 5))
    M[:4, :4] = p.A(0.0) - np.outer(p.B[:, 0], k[:4])
    M[:4, 4] = p.B[:, 0] * k[4]
    M[4, 2] = -1.0
    return M


@st.composite
def envelope_pole_sets(draw):
    """Five poles over the envelope's magnitudes (1e-3 .. 1e5 1/s), slow ones included: real,
    complex pairs, and clusters (a pole repeated, or poles within a few per cent)."""
    kind = draw(st.sampled_from(["spread", "slow", "cluster", "pairs"]))
    if kind == "slow":
        base = draw(log_uniform(1e-3, 1e-1))
        return [-base * draw(log_uniform(1.0, 30.0)) for _ in range(5)]
    if kind == "cluster":
        base = draw(log_uniform(1e-3, 1e4))
        return [-base * (1 + draw(st.floats(0.0, 0.05))) for _ in range(5)]
    if kind == "pairs":
        w, zeta = draw(log_uniform(1e-3, 1e4)), draw(st.floats(0.05, 0.99))
        pair = [complex(-zeta * w, w * math.sqrt(1 - zeta**2))]
        pair.append(pair[0].conjugate())
        return pair + [-draw(log_uniform(1e-3, 1e5)) for _ in range(3)]
    return [-draw(log_uniform(1e-3, 1e5)) for _ in range(5)]


def _groups(poles, rtol=0.1):
    groups = []
    for i, p in enumerate(poles):
        near = [
            g
            for g in groups
            if any(abs(p - poles[j]) <= rtol * max(abs(p), abs(poles[j])) for j in g)
        ]
        groups = [g for g in groups if g not in near] + [[i] + [j for g in near for j in g]]
    return groups


@settings(
    max_examples=500,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
)
@given(envelope_plants, envelope_pole_sets())
@example(Plant(), [-1e-3] * 5)  # the issue's: accepted before, unstable
@example(Plant(), [-1e-3, -1e-3, -2e-3, -2e-3, -3e-3])
@example(Plant(), list(SET1))
def test_every_accepted_design_is_stable_with_its_poles_placed(plant, poles):
    from forcepos.design import MAX_MEMBER_RTOL, MAX_VERIFIABLE_RTOL

    try:
        c = design_position_controller(plant, poles)
    except ValueError as err:  # refused, with its reason
        assert re.search(
            "too ill-conditioned to verify|the placement failed|cannot be verified stable", str(err)
        ), str(err)
        event("refused")
        return
    event("accepted")
    M = _closed_loop_matrix(c)
    # stable: the exact characteristic polynomial of the returned gains (Routh, in Fractions)
    assert _hurwitz(_exact_characteristic_polynomial(M)), (plant, poles, c.gains)
    eig = np.linalg.eigvals(M)
    assert np.all(eig.real < 0)
    requested = np.asarray(poles, dtype=complex)
    rows, cols = linear_sum_assignment(np.abs(requested[:, None] - eig[None, :]))
    requested, eig = requested[rows], eig[cols]
    scale = np.abs(requested)  # relative to each pole
    for g in _groups(list(requested)):
        if len(g) == 1:  # an isolated pole: within the verifiable tolerance, relative
            assert abs(eig[g[0]] - requested[g[0]]) <= MAX_VERIFIABLE_RTOL * scale[g[0]]
        else:  # a cluster: each member within MAX_MEMBER_RTOL, the mean within the tolerance
            assert np.all(np.abs(eig[g] - requested[g]) <= MAX_MEMBER_RTOL * scale[g])
            mean = requested[g].mean()
            assert abs(eig[g].mean() - mean) <= MAX_VERIFIABLE_RTOL * abs(mean)

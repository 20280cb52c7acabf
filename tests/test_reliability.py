"""Issue 10 (reliability): every bad or extreme input it lists, with the families they come from,
and the validity envelope (forcepos.envelope): refused outside it, right inside it.

Each row holds an input and what must happen: a ValueError whose message names the value (and
says why), or the correct value from an independent computation written here (eigenvalues of the
sample-to-sample matrix written from SPEC's equations, with its exponential in extended
precision from tests/reference.py; exact rational arithmetic for the steady states).

The simulation's own items of issue 10 (bounded memory for stiff contact, the stiff runs
against the references, the far barrier) are tested in tests/test_simulation.py; the
"(50 steps)" message and ``state_at`` taking strings are rows here.
"""

import dataclasses
import math
import re
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import HealthCheck, event, example, given, settings
from hypothesis import strategies as st
from reference import LD, A_cl, expm_extended

import forcepos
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
        forcepos.force_gain_bound(c, 1.986e8, T=0.3937)
    assert issubclass(bounds.BoundPrecisionError, ValueError)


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
    # it failed every notebook with a TraitError; running one is tests/test_report.py's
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
        assert re.search("too ill-conditioned to verify|the placement failed", str(err)), str(err)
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

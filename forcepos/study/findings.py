"""The study's findings, by notebook, each with its numbers from the core and where it is shown; and the design advice they give."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from .._table import Table
from ..analysis import bouncing, critical_pair, first_impact, sampling_phase_lag
from ..analysis.impact import first_contact_loss
from ..analysis.verdict import rate_text
from ..controller import PositionController
from ..loop import Loop
from ..montecarlo import estimate_text
from ..shortcuts import (
    force_gain_bound,
    force_loop_margins,
    force_loop_poles,
    robust_gain_bound,
    root_locus,
    simulate,
    stability,
)
from . import beyond, digital, paper, procedure, robustness
from .tables import count_text, instant_text, quantity_text, reproducible

__all__ = ["Finding", "SECTIONS", "findings", "table", "advice", "HORIZON"]

#: Length (s) of the runs the findings judge settling and bouncing on.
HORIZON = 60.0


@dataclass(frozen=True)
class Finding:
    """One finding of the study.

    Attributes
    ----------
    finding : str
        What the study finds, in a sentence.
    numbers : str
        The numbers that back it, as the core computes them.
    where : str
        Where it is shown (notebook and section).
    """

    finding: str
    numbers: str
    where: str


_AS_SCENARIO = object()  # T of the scenario itself


def _long(sc, T=_AS_SCENARIO):
    """``sc`` run for :data:`HORIZON` seconds (``T`` another sampling period, or None)."""
    return _long_run(sc, sc.T if T is _AS_SCENARIO else T)


@functools.lru_cache(maxsize=32)
def _long_run(sc, T):
    return simulate(sc.controller(), **{**sc, "t_end": HORIZON, "T": T})


def _model() -> list[Finding]:
    plant = paper.PLANT
    slow, fast, ringing = plant.modes(1e5)
    z = force_loop_poles(paper.controller(1), 1e5, 0.02, T=paper.T)
    contact = z[np.argmax(np.abs(np.angle(z)))]
    bound = force_gain_bound(paper.controller(1), 1e5, T=paper.T)
    return [
        Finding(
            "In contact the robot on the sensor spring is overdamped: two real modes, no "
            "12 rad/s robot mode",
            f"undamped {plant.natural_frequencies(1e5)[0]:.2f} rad/s; real modes "
            f"{slow.eigenvalue.real:.3g} and {fast.eigenvalue.real:.3g} 1/s at k_E = 100,000 N/m",
            "01 · The modes",
        ),
        Finding(
            "The contact mode is resolved by the 10 ms controller and is not what limits it: "
            "the sampled loop goes unstable through the slow pair",
            f"{ringing.omega_n:.1f} rad/s = {ringing.omega_n * paper.T / math.pi:.0%} of Nyquist; "
            f"its sampled poles |z| = {abs(contact):.3f} at k_f k_E = 2000; the bound crosses at "
            f"{bound.omega:.4g} rad/s",
            "01 · The modes; 03 · the frequency view",
        ),
    ]


def _position_design() -> list[Finding]:
    rows = paper.compare_gains(1) + paper.compare_gains(2)
    printed = [float(g.value) for g in paper.GAINS[1]]  # the printed gains, fed back as they are
    moved = PositionController.from_gains(paper.PLANT, printed).poles
    worst = moved[np.argmax(np.abs(np.sort(moved.real) - np.sort(paper.POLE_SETS[1])))]
    return [
        Finding(
            "The gains of both pole sets reproduce; the printed, rounded gains of set #1 do not "
            "quite place its poles",
            f"{sum(r.reproduced for r in rows)} of {len(rows)} gains; the printed ones move a "
            f"pole to {worst.real:.4g} 1/s",
            "02 · Paper | computed | difference; The placement, verified",
        ),
    ]


def _constrained_motion() -> list[Finding]:
    ctl = paper.controller(1)
    rows = paper.compare_all()
    cont, samp = paper.bound(1, 1e5), paper.bound(1, 1e5, paper.T)
    analog = paper.bound(1, 1e5, paper.T, "analog")
    rl = root_locus(ctl, 1e5, 2100.0)
    start = rl.roots[0, list(rl.critical_branches)].real
    a = rl.asymptotes
    mc = force_loop_margins(ctl, 1e5, 0.02)
    ms = force_loop_margins(ctl, 1e5, 0.02, T=paper.T)
    _, lag = sampling_phase_lag(Loop(ctl, k_E=1e5, k_f=0.02, T=paper.T), [samp.omega])
    drops = [
        paper.bound(s, k, paper.T).g_max / paper.bound(s, k).g_max - 1
        for s in paper.POLE_SETS
        for k in paper.K_E_VALUES
    ]
    return [
        Finding(
            "Every number the report prints reproduces",
            f"{sum(r.reproduced for r in rows)} of {len(rows)}",
            "03 · The tables of section 5",
        ),
        Finding(
            "The bound is set by Go's two slowest poles, which meet on the real axis and bend "
            "to the imaginary axis",
            f"from {start[0]:.4g} and {start[1]:.4g} 1/s, breakaway {rl.breakaway[0]:.4g}, "
            f"crossing +-j{cont.omega:.4g} at k_f k_E = {cont.g_max:.6g} (set #1, 100,000 N/m)",
            "03 · Root loci, Figs. 6 and 7",
        ),
        Finding(
            "Every constant k_f destabilizes eventually: 5 poles and 1 zero leave 4 asymptotes, "
            "two into the right half-plane",
            f"{a.count} asymptotes at {', '.join(f'{x:g}' for x in a.angles)} deg from "
            f"{a.centroid:+.4g} 1/s",
            "03 · Root loci, Figs. 6 and 7",
        ),
        Finding(
            "H = k_f acts as integral force feedback: the command reaches u only through "
            "k5 times the integral of x_i - x_e",
            f"gain k5 k_f = {ctl.gains[4] * 0.02:.2f} N/(N s) at k_f = 0.02 m/N",
            "03 · What the integral action does",
        ),
        Finding(
            "The continuous loop of Figs. 8 and 13 has almost no margin; sampled at 10 ms it "
            "has none",
            f"continuous: PM {mc.phase_margin:.2f} deg, GM {mc.gain_margin_db:+.2f} dB; 10 ms: "
            f"PM {ms.phase_margin:.2f} deg, GM {ms.gain_margin_db:+.2f} dB",
            "03 · the frequency view (Bode, Nyquist, margins table)",
        ),
        Finding(
            "The sampled bounds are lower because Go's phase stays near -180 deg across the "
            "slow pair and the hold and the forward sum add a few degrees of lag there",
            f"{cont.g_max:.6g} at {cont.omega:.4g} rad/s -> {samp.g_max:.6g} at "
            f"{samp.omega:.4g} rad/s, a lag of {-lag[0]:.2f} deg there; every bound "
            f"{-max(drops):.0%} to {-min(drops):.0%} lower; analog integrator {analog.g_max:.6g}",
            "03 · Does the bound hold; the frequency view; the z-plane locus",
        ),
    ]


def _combined() -> list[Finding]:
    runs = {sc.figure: _long(sc) for sc in (paper.FIG8, paper.FIG9, paper.FIG10)}
    im8 = first_impact(runs["Fig. 8"])
    b = {f: bouncing(r) for f, r in runs.items()}
    cont = bouncing(_long(paper.FIG8, T=None))
    soft = {sc.figure: first_impact(_long(sc)) for sc in (paper.FIG11, paper.FIG12)}
    soft_b = {
        sc.figure: paper.bound(sc.pole_set, sc.k_E).g_max for sc in (paper.FIG11, paper.FIG12)
    }
    crit8 = critical_pair(runs["Fig. 8"].loop)
    # the chaotic runs' late events depend on rounding: quoted rounded (forcepos.tables)
    exact = {f: reproducible(r) for f, r in runs.items()}
    cont_exact = reproducible(_long(paper.FIG8, T=None))
    return [
        Finding(
            "Bouncing is the impact, not instability: the end effector hits the barrier and "
            "rebounds elastically within half a period of the contact mode",
            f"v = {im8.velocity * 1e3:.2f} mm/s; first contact {im8.duration * 1e3:.1f} ms against "
            f"{im8.half_period * 1e3:.1f} ms ({im8.samples:.1f} samples); peak {im8.peak_force:.3g} "
            f"N against v sqrt(m_e k_E) = {im8.elastic_force:.3g} N and a steady "
            f"{im8.steady_force:.2g} N",
            "04 · Impact and bouncing",
        ),
        Finding(
            "The stable loops bounce too, and stop",
            f"Fig. 9: {count_text(b['Fig. 9'].events, exact['Fig. 9'])} events, the last break "
            f"at {instant_text(b['Fig. 9'].last_break, exact['Fig. 9'], 2)} s; Fig. 10: "
            f"{count_text(b['Fig. 10'].events, exact['Fig. 10'])}, at "
            f"{instant_text(b['Fig. 10'].last_break, exact['Fig. 10'], 2)} s",
            "04 · Impact and bouncing",
        ),
        Finding(
            "A loop unstable as sampled does not stop bouncing: a cycle of bursts a little "
            "slower than its critical pair",
            f"Fig. 8: {count_text(b['Fig. 8'].events, exact['Fig. 8'])} events in {HORIZON:g} s, "
            f"cycle {quantity_text(b['Fig. 8'].period, exact['Fig. 8'], 2)} s against "
            f"{crit8.period:.2f} s",
            "04 · Impact and bouncing",
        ),
        Finding(
            "Over 60 s the continuous-time controller on Fig. 8 stops bouncing; both sampled "
            "ones do not (the report's 5 s show no difference)",
            f"continuous: last break at {instant_text(cont.last_break, cont_exact, 1)} s; "
            f"forward sum {instant_text(b['Fig. 8'].last_break, exact['Fig. 8'], 1)} s, still "
            "bouncing",
            "04 · What the sampling changes",
        ),
        Finding(
            "A softer barrier softens the impact but, at k_f = 0.02, not the bouncing: its "
            "loops are above even the report's bounds",
            f"peak {soft['Fig. 11'].peak_force:.3g} N at 10,000 N/m (bound "
            f"{soft_b['Fig. 11']:.5g} < 200), {soft['Fig. 12'].peak_force:.3g} N at 1,000 N/m "
            f"(bound {soft_b['Fig. 12']:.4g} < 20); both bounce for {HORIZON:g} s",
            "04 · Impact and bouncing; The report says / the exact run shows",
        ),
    ]


def _pure_force() -> list[Finding]:
    sampled = first_contact_loss(_long(paper.FIG13))
    cont = first_contact_loss(_long(paper.FIG13, T=None))
    r14, r15 = _long(paper.FIG14), _long(paper.FIG15)
    return [
        Finding(
            "Fig. 13 loses contact within the first cycle, after a large overshoot, not by a "
            "growing oscillation; the stable continuous controller barely stays on",
            f"break at {sampled.time:.2f} s after {sampled.peak_force:.0f} N for 100 N; "
            f"continuous: {cont.peak_force:.0f} N, force down to {cont.min_force_after_peak:.2g} N",
            "05 · Fig. 13",
        ),
        Finding(
            "Figs. 14 and 15 settle at eqs. (20)-(21)",
            f"{r14.f_e[-1]:.5g} N and {r15.f_e[-1]:.5g} N at {HORIZON:g} s (errors "
            f"{100 - r14.f_e[-1]:.3f} N and {100 - r15.f_e[-1]:.3f} N)",
            "05 · Steady state against eqs. (20)-(21)",
        ),
    ]


def _robustness() -> list[Finding]:
    cases = robustness.report_cases()
    s = {label: result.summary for label, result in cases.items()}
    label1, label2, label10, label20 = robustness.REPORT_CASES
    k_f_max = [paper.bound(1, k_E, paper.T).k_f_max for k_E in (1e4, 1e7)]

    def p(label):  # with ≈ where a run's kind is not proved
        return s[label].p_text()

    def q(label):
        ok = s[label].exact
        return ", ".join(estimate_text(e.value, ok, "") for e in s[label].force_error) + " N"

    n = s[label1].n
    t_end = cases[label1].settings["t_end"]
    return [
        Finding(
            "Over barriers of 1e4 to 1e7 N/m (log-uniform) and x_E +- 1 mm, pole set #1 at the "
            "report's k_f = 0.02 m/N never comes to rest: its sampled loop is unstable in contact "
            "on every barrier",
            f"P(sustained bouncing, each run classified) = {p(label1)} (95 % CI, {n} runs); "
            f"{s[label1].kinds['never at rest']} of {n} proved never at rest; bound "
            f"k_f < {k_f_max[0]:.4g} to {k_f_max[1]:.4g} m/N at 10 ms",
            "08 · Robustness over an uncertain barrier",
        ),
        Finding(
            "Pole set #2 at the same k_f comes to rest on every barrier drawn; a test over the "
            f"last second of {t_end:g} s would count its latest runs as bouncing for good",
            f"P = {p(label2)} ({s[label2].quiet} of {n} at rest); {s[label2].rested_late} runs have a "
            f"contact in the last second and rest later; {s[label2].unstable} loops unstable",
            "08 · The distributions",
        ),
        Finding(
            "At k_f = 0.002 m/N both pole sets come to rest on every barrier drawn",
            f"set #1: P = {p(label10)}; set #2: P = {p(label20)} ({n} runs each)",
            "08 · Robustness over an uncertain barrier",
        ),
        Finding(
            "Every run at rest rests at the steady force of eqs. (19)-(24): the force error at "
            "the rest point (5/50/95 % quantiles of f_e - f_ss) is rounding",
            f"set #2, 0.02: {q(label2)}; set #1, 0.002: {q(label10)}; set #2, 0.002: "
            f"{q(label20)} (over the runs at rest, {n} each)",
            "08 · Robustness over an uncertain barrier",
        ),
    ]


def _digital() -> list[Finding]:
    lims = {lim.label: lim for lim, _, _ in digital.limits()}
    checks = digital.run_checks()
    d1 = digital.delay_cost(1, 1e5, paper.T, (0, 1))
    d2 = digital.delay_cost(2, 1e5, paper.T, (0, 1))
    des = digital.designs()
    dom = digital.domain_contest()
    contest = digital.contest()

    def period(fig):
        return f"{lims[fig].T_max * 1e3:.4g} ms"

    def margin_below(fig, sc):  # how stable the loop is just below its limit: the margin there
        T_low = math.floor(lims[fig].T_max * 1e5) / 1e5  # the limit rounded down to 0.01 ms
        v = stability(sc.controller(), sc.k_E, sc.k_f, T=T_low)
        return (
            f"at {T_low * 1e3:.3g} ms its growth rate is only {rate_text(v.growth_rate)}: no margin"
        )

    def over(design):  # the robust k_f (m/N) over [1e4, 1e7] N/m at 10 ms
        ctl = getattr(design, "controller", design)
        r = robust_gain_bound(ctl, procedure.BARRIER, T=paper.T)
        return f"{r.k_f:.4g}" if r.stable_at_zero else "0 (Go unstable on part of it)"

    (_, p1c, g1c), (_, p1d, g1d) = des[1, "continuous"], des[1, "discrete"]
    (_, p2c, g2c), (_, p2d, g2d) = des[2, "continuous"], des[2, "discrete"]
    (t1, b1, r1, best1), (t2, b2, r2, best2) = contest[1], contest[2]
    return [
        Finding(
            "Sampling faster makes each figure stable only below a period far from the "
            "report's 10 ms for Figs. 8 and 13; Figs. 11 and 12 are stable at no period",
            f"Figs. 8, 13: T < {period('Fig. 8')} ({margin_below('Fig. 8', paper.FIG8)}); "
            f"Figs. 9, 14: T < {period('Fig. 9')}; "
            f"Figs. 10, 15: T < {period('Fig. 10')}; Figs. 11, 12: none (above the continuous "
            f"bound); {sum(c.agrees for c in checks)} of {len(checks)} 10 s runs at 10 ms agree "
            "with the exact bound",
            "07 · The bound against the sampling period",
        ),
        Finding(
            "One sample of computation delay costs about a sixth of the sampled bound",
            f"k_E = 100,000 N/m, 10 ms: set #1 {d1.g_max[0]:.6g} -> {d1.g_max[1]:.6g} "
            f"(-{100 * d1.loss[1]:.1f} %), set #2 {d2.g_max[0]:.6g} -> {d2.g_max[1]:.6g} "
            f"(-{100 * d2.loss[1]:.1f} %)",
            "07 · The delay's cost",
        ),
        Finding(
            "Designing in discrete time reproduces the designed free motion but loses in "
            "contact: the continuous design run at 10 ms is the better force controller",
            f"free-motion t_s at 10 ms: set #1 {p1d.settling_time:.4g} s discrete, "
            f"{p1c.settling_time:.4g} s continuous design; bound at 100,000 N/m: set #1 "
            f"{g1d[1e5]:.6g} discrete (Go unstable in contact) vs {g1c[1e5]:.6g}, set #2 "
            f"{g2d[1e5]:.6g} vs {g2c[1e5]:.6g} (t_s {p2d.settling_time:.4g} vs "
            f"{p2c.settling_time:.4g} s); with poles optimised for each: "
            f"{digital.sig3(dom[1, 'discrete'].g_max)} discrete vs "
            f"{digital.sig3(dom[1, 'continuous'].g_max)} continuous at set #1's t_s, "
            f"{digital.sig3(dom[2, 'discrete'].g_max)} vs "
            f"{digital.sig3(dom[2, 'continuous'].g_max)} at set #2's",
            "07 · Discrete vs continuous design",
        ),
        Finding(
            "At the paper's own settling times other pole sets allow a force gain ten times "
            "higher at 100,000 N/m, and only there: over [1e4, 1e7] N/m they fall below the "
            "paper's sets; a global search beats random search",
            f"10 ms, 100,000 N/m: t_s <= {t1.settling_time:.4g} s: {digital.sig3(best1.g_max)} vs set "
            f"#1's {b1:.6g} ({best1.g_max / b1:.3g}x; random search of {digital.RANDOM_DRAWS} "
            f"sets {r1.best.g_max:.6g}); t_s <= {t2.settling_time:.4g} s: {digital.sig3(best2.g_max)} vs "
            f"set #2's {b2:.6g} ({best2.g_max / b2:.3g}x; random {r2.best.g_max:.6g}); over "
            f"[1e4, 1e7] N/m: k_f < {over(best1)} vs set #1's {over(paper.controller(1))} m/N, "
            f"{over(best2)} vs set #2's {over(paper.controller(2))} m/N (notebook 08)",
            "07 · best_poles against the paper's sets",
        ),
    ]


#: The findings by notebook: ``key -> (title, function returning the findings)``. A notebook
#: of the series adds its entry here; :func:`table` shows one, the findings page all.
def _beyond() -> list[Finding]:
    lines = beyond.findings()
    integral, (wrist1, lag1, wrist2, lag2) = lines[:2], lines[2:6]
    return [
        Finding(
            "Integral force control (H = k_f + k_i/s) is stable only in a bounded (k_f, k_i) "
            "region, smaller as sampled; at the report's k_f = 0.02 set #1, already unstable as "
            "sampled at 10 ms, admits none",
            "; ".join(integral),
            "06 · Integral force control",
        ),
        Finding(
            "A wrist sensor (the force in the compliant sensor) barely moves the contact bound "
            "but closes the force loop in free motion, which then bounds k_f too",
            f"{wrist1}; {wrist2}",
            "06 · The force measured at the wrist",
        ),
        Finding(
            "A first-order actuator lag of 5 ms costs a tenth of the bound or more",
            f"{lag1}; {lag2}",
            "06 · Actuator dynamics",
        ),
    ]


SECTIONS = {
    "01": ("The plant (notebook 1)", _model),
    "02": ("Position control in free motion (notebook 2)", _position_design),
    "03": ("The force loop in contact (notebook 3)", _constrained_motion),
    "04": ("Combined position/force control (notebook 4)", _combined),
    "05": ("Pure force control (notebook 5)", _pure_force),
    "06": ("Beyond the report: section IV's questions (notebook 6)", _beyond),
    "07": ("The controller as it runs on a computer (notebook 7)", _digital),
    "08": ("Robustness over an uncertain barrier (notebook 8)", _robustness),
}


def findings(key: str) -> list[Finding]:
    """The findings of notebook ``key`` (see :data:`SECTIONS`), computed now.

    Parameters
    ----------
    key : str
        E.g. ``"03"``.
    """
    if key not in SECTIONS:
        raise ValueError(f"key must be one of {', '.join(SECTIONS)}; got {key!r}")
    return SECTIONS[key][1]()


def table(key: str) -> Table:
    """The findings of notebook ``key`` as a table: finding, numbers, where shown.

    Parameters
    ----------
    key : str
        E.g. ``"03"``.
    """
    return Table(
        ["finding", "numbers (computed now)", "shown in"],
        [[f.finding, f.numbers, f.where] for f in findings(key)],
        title=SECTIONS[key][0],
        align=["left", "left", "left"],
    )


def advice() -> Table:
    """The design procedure the findings teach, as numbered steps, each with its target and
    the number behind it (notebook 10 works it through)."""
    ctl1 = paper.controller(1)
    cont, samp = paper.bound(1, 1e5), paper.bound(1, 1e5, paper.T)
    analog = paper.bound(1, 1e5, paper.T, "analog")
    wrist = first_impact(simulate(ctl1, **paper.FIG8, sensor="wrist"))
    rng = procedure.BARRIER
    robust1 = robust_gain_bound(ctl1, rng, T=paper.T)
    single = robustness.designed_for(1e5)  # best_poles at set #2's settling time, at 1e5 N/m
    single_range = robust_gain_bound(single.controller, rng, T=paper.T)
    m1 = force_loop_margins(ctl1, 1e5, 0.002, T=paper.T)
    margin1 = robust_gain_bound(ctl1, rng, T=paper.T, phase_margin=procedure.PHASE_MARGIN)
    im = first_impact(_long(paper.FIG8))
    loss15 = first_contact_loss(_long(paper.FIG15))
    cases = robustness.report_cases()
    label2 = list(robustness.REPORT_CASES)[1]
    s2 = cases[label2].summary
    a, b = single_range.unstable_k_E or (math.nan, math.nan)
    rows = [
        [
            "1",
            "Design for the range of barriers, not one: every bound and search over [lo, hi]",
            "robust_gain_bound and best_poles(plant, (lo, hi)) > 0 on the whole range",
            f"best_poles for 1e5 N/m only (t_s <= 2.405 s, set #2's): Go unstable in contact for k_E in "
            f"[{a:,.0f}, {b:,.0f}] N/m; set #1 over [1e4, 1e7] N/m: k_f < {robust1.k_f:.4g} m/N",
        ],
        [
            "2",
            "Bound the force gain with the sampled loop as it runs (period, delay, integrator), "
            "not the continuous one",
            "k_f below the sampled robust bound",
            f"set #1 at 100,000 N/m, 10 ms: k_f k_E < {samp.g_max:.6g}, i.e. k_f < "
            f"{samp.k_f_max:.4g} m/N (the report's {cont.g_max:.6g} is "
            f"{cont.g_max / samp.g_max - 1:.0%} too high)",
        ],
        [
            "3",
            "Keep phase margin at the slow pair on every barrier: choose k_f for it",
            f"phase margin >= {procedure.PHASE_MARGIN:g} deg on every barrier",
            f"set #1 over [1e4, 1e7] N/m, 10 ms: k_f < {margin1.k_f:.3g} m/N for "
            f"{procedure.PHASE_MARGIN:g} deg against {robust1.k_f:.4g} for stability; at "
            f"k_f = 0.002 and 1e5 N/m its PM is {m1.phase_margin:.1f} deg",
        ],
        [
            "4",
            "Check the loop as the hardware runs it: delay, actuator lag, rounded gains",
            "the chosen k_f inside each robust bound",
            f"set #1, 10 ms: {analog.g_max:.6g} with an analog integrator against "
            f"{samp.g_max:.6g} forward; notebook 10: a 5 ms lag breaks a design made without it",
        ],
        [
            "5",
            "Limit the approach speed: the impact comes whatever the loop, f_peak ~ v "
            "sqrt(m_e k_E), worst on the stiffest barrier",
            f"v <= f_max / sqrt(m_e k_E,max) ({procedure.largest_approach_speed() * 1e3:.3g} mm/s "
            f"for {procedure.F_LIMIT:g} N on 1e7 N/m)",
            f"Fig. 8: {im.velocity * 1e3:.2f} mm/s gives {im.peak_force:.3g} N in "
            f"{im.duration * 1e3:.1f} ms, {im.peak_force / im.steady_force:.0f}x the steady "
            f"force; with the wrist sensor (closed in free motion) {wrist.velocity * 1e3:.2f} mm/s "
            f"and {wrist.peak_force:.4g} N (notebook 06)",
        ],
        [
            "6",
            "Judge bouncing by classifying each run (at rest, limit cycle, chaotic), never by a "
            "time window",
            "P(not at rest) from classified runs, with its interval and n",
            f"set #2 at k_f = 0.02: {s2.quiet} of {s2.n} runs rest, {s2.rested_late} of them after "
            "a contact in the last second of 10 s (a window test counts them as bouncing for good)",
        ],
        [
            "7",
            "In pure force control, a large force overshoot loses the contact: lower k_f or "
            "use the better-damped design",
            "no contact loss in the step",
            f"Fig. 15 (k_f = 0.002) peaks at {loss15.peak_force:.0f} N and stays on",
        ],
    ]
    return Table(
        ["step", "advice", "target", "because (computed now)"],
        rows,
        title="Design procedure: the findings as steps",
        align=["right", "left", "left", "left"],
    )

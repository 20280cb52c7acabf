"""The controller as it runs on a computer: the tables, runs and contests of notebook 07, computed once per process."""

from __future__ import annotations

import functools
import inspect
import math

import numpy as np

from .. import sampling, search
from .._table import Table
from ..shortcuts import force_gain_bound, stability
from . import paper

__all__ = [
    "K_E",
    "sig3",
    "RANDOM_DRAWS",
    "RANDOM_SEED",
    "U_MAX",
    "sweeps",
    "period_limit",
    "period_limits",
    "confirm",
    "delay_cost",
    "limits",
    "just_below",
    "run_checks",
    "period_table",
    "run_table",
    "delay_table",
    "design_table",
    "designs",
    "domain_contest",
    "domain_table",
    "maps",
    "contest",
    "contest_table",
    "front_table",
]

#: The barrier of the trade-off study (N/m), Figs. 8-10's.
K_E = 1e5
#: Draws of the random-search baseline and its seed.
RANDOM_DRAWS = 2000
RANDOM_SEED = 7
#: The actuator-force limit of the trade-off study (N), for the 0.202 m step.
U_MAX = 150.0


def _once(fn):
    """``functools.cache`` keyed by the arguments as bound to ``fn``'s signature, defaults
    applied: ``contest()``, ``contest(0.01)`` and ``contest(T=0.01)`` are one entry (a plain
    cache keys them apart and computes each again)."""
    signature = inspect.signature(fn)
    cached = functools.cache(fn)

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        bound = signature.bind(*args, **kwargs)
        bound.apply_defaults()
        return cached(*bound.args)

    wrapper.cache_clear = cached.cache_clear
    return wrapper


def sig3(x: float) -> str:
    """``x`` to 3 significant digits, written out (``19975.7`` -> ``"20,000"``): for the numbers
    a local search ends on, whose further digits follow the rounding of the machine.

    Parameters
    ----------
    x : float
        The number.
    """
    return f"{float(f'{x:.3g}'):,.0f}" if abs(x) >= 100 else f"{x:.3g}"


@_once
def sweeps(analog_every: int = 6) -> tuple:
    """The bound against ``T`` for both pole sets and k_E = 1e3, 1e4, 1e5 N/m: forward sums on
    :data:`forcepos.sampling.PERIODS`, analog integrators on every ``analog_every``-th period
    (each about 20 ms).

    Parameters
    ----------
    analog_every : int
        The analog integrator's bound on every ``analog_every``-th period only.
    """
    out = [sweep(s, k) for s in (1, 2) for k in paper.K_E_VALUES]
    fewer = sampling.PERIODS[::analog_every]
    out += [sweep(s, k, fewer, "analog") for s in (1, 2) for k in paper.K_E_VALUES]
    return tuple(out)


def sweep(pole_set, k_E, periods=sampling.PERIODS, integrator="forward"):
    controller = paper.controller(pole_set)
    label = f"set #{pole_set}"
    return sampling.bound_against_period(controller, k_E, periods, integrator, label=label)


def period_limit(sc: paper.Scenario, integrator: str = "forward") -> sampling.PeriodLimit:
    """:func:`forcepos.sampling.stabilizing_period` of one figure of section 5, at its own
    ``T``.

    Parameters
    ----------
    sc : Scenario
        A figure of section 5 (:data:`forcepos.study.paper.SCENARIOS`).
    integrator : {"forward", "analog"}
        How the sampled controller runs its integral.
    """
    return sampling.stabilizing_period(
        sc.controller(), sc.k_E, sc.k_f, T=sc.T, integrator=integrator, label=sc.figure
    )


def period_limits(integrator: str = "forward") -> tuple:
    """:func:`period_limit` of each figure of section 5 (Figs. 8-15).

    Parameters
    ----------
    integrator : {"forward", "analog"}
        How the sampled controller runs its integral.
    """
    return tuple(period_limit(sc, integrator) for sc in paper.SCENARIOS.values())


def confirm(sc: paper.Scenario, T: float, t_end: float = 20.0) -> sampling.RunCheck:
    """A ``t_end`` s run of one figure at ``T`` against the bound's verdict.

    Parameters
    ----------
    sc : Scenario
        A figure of section 5 (:data:`forcepos.study.paper.SCENARIOS`).
    T : float
        Sampling period (s).
    t_end : float
        Length of the run (s).
    """
    return sampling.confirm(sc.controller(), sc, T, t_end=t_end, label=sc.figure)


def delay_cost(pole_set: int, k_E: float, T: float = paper.T, delays=(0, 1, 2)):
    """:func:`forcepos.sampling.delay_cost` of one of the report's pole sets.

    Parameters
    ----------
    pole_set : int
        The report's pole set, 1 or 2.
    k_E : float
        Barrier stiffness (N/m).
    T : float
        Sampling period (s), default the report's 10 ms.
    delays : sequence of int
        Samples of delay, starting with 0.
    """
    return sampling.delay_cost(paper.controller(pole_set), k_E, T, delays, label=f"set #{pole_set}")


@_once
def limits() -> tuple:
    """``(PeriodLimit, pole_set, k_E)`` of each figure of section 5 (forward sum)."""
    return tuple((period_limit(sc), sc.pole_set, sc.k_E) for sc in paper.SCENARIOS.values())


def just_below(limit, scenario) -> tuple:
    """``(T, verdict)``: the scenario's loop in contact at the period ``limit.T_max`` rounded down
    to 0.01 ms, and its verdict there (how much margin the limit leaves).

    Parameters
    ----------
    limit : forcepos.sampling.PeriodLimit
        The scenario's period limit (:func:`limits`).
    scenario : forcepos.study.paper.Scenario
        The scenario (its controller, ``k_E``, ``k_f``).
    """
    T = math.floor(limit.T_max * 1e5) / 1e5
    return T, stability(scenario.controller(), scenario.k_E, scenario.k_f, T=T)


@_once
def run_checks(T: float = paper.T, t_end: float = 10.0) -> tuple:
    """A ``t_end`` s run of each figure at ``T`` against the bound's verdict.

    Parameters
    ----------
    T : float
        Sampling period (s), default the report's 10 ms.
    t_end : float
        Length of each run (s).
    """
    return tuple(confirm(sc, T, t_end) for sc in paper.SCENARIOS.values())


def period_table() -> Table:
    """Per figure: ``k_f k_E``, the bounds (continuous, 10 ms forward and analog) and the period
    below which it is stable."""
    rows = []
    for lim, s, k_E in limits():
        rows.append(
            [
                lim.label,
                f"#{s}",
                f"{k_E:,.0f}",
                f"{lim.g:g}",
                f"{lim.g_max_continuous:.6g}",
                f"{paper.bound(s, k_E, paper.T).g_max:.6g}",
                f"{paper.bound(s, k_E, paper.T, 'analog').g_max:.6g}",
                "none" if lim.T_max == 0 else f"{lim.T_max * 1e3:.4g}",
            ]
        )
    return Table(
        ["figure", "set", "k_E (N/m)", "k_f k_E", "bound, continuous", "bound, 10 ms forward",
         "bound, 10 ms analog", "stable for T below (ms)"],
        rows,
        title=f"The period each figure needs (forward sum; bisection to {sampling.PERIOD_RTOL:g} "
        "relative in T)",
    )  # fmt: skip


def run_table() -> Table:
    """The runs that confirm the verdicts at 10 ms."""
    rows = [
        [
            c.label,
            f"{c.T * 1e3:g}",
            "stable" if c.stable else "unstable",
            "settles" if c.settled else "keeps bouncing",
            "yes" if c.agrees else "NO",
        ]
        for c in run_checks()
    ]
    return Table(
        ["figure", "T (ms)", "exact bound says", "10 s run", "agree"],
        rows,
        title="Each verdict against a 10 s simulation (settled: on the barrier, no contact event "
        "in the last second)",
    )


def delay_table(T: float = paper.T) -> Table:
    """The sampled bound with 0, 1 and 2 samples of delay, both pole sets, the three k_E.

    Parameters
    ----------
    T : float
        Sampling period (s), default the report's 10 ms.
    """
    rows = []
    for s in (1, 2):
        for k_E in paper.K_E_VALUES:
            cost = delay_cost(s, k_E, T, (0, 1, 2))
            rows.append(
                [f"#{s}", f"{k_E:,.0f}"]
                + [f"{g:.6g}" if g > 0 else "0 (Go unstable)" for g in cost.g_max]
                + [f"{100 * x:.1f}" for x in cost.loss[1:]]
            )
    return Table(
        ["set", "k_E (N/m)", "no delay", "1 sample", "2 samples", "lost, 1 (%)", "lost, 2 (%)"],
        rows,
        title=f"The delay's cost: sampled bound at T = {T * 1e3:g} ms (forward sum)",
    )


@_once
def designs(T: float = paper.T) -> dict:
    """``(pole_set, domain) -> (controller, StepPerformance, {k_E: g_max})`` at ``T``.

    Parameters
    ----------
    T : float
        Sampling period (s), default the report's 10 ms.
    """
    out = {}
    for s in (1, 2):
        for domain in search.DESIGNS:
            ctl = search.design(paper.PLANT, paper.POLE_SETS[s], domain=domain, T=T)
            perf = search.step_performance(ctl, T=T)
            g = {k: force_gain_bound(ctl, k, T=T).g_max for k in paper.K_E_VALUES}
            out[s, domain] = ctl, perf, g
    return out


def design_table(T: float = paper.T) -> Table:
    """Continuous against discrete design of each pole set, as run at ``T``: free motion, contact.

    Parameters
    ----------
    T : float
        Sampling period (s), default the report's 10 ms.
    """
    rows = []
    for (s, domain), (_, perf, g) in designs(T).items():
        rows.append(
            [f"#{s}", domain, f"{perf.settling_time:.4g}", f"{100 * perf.overshoot:.3g}",
             f"{perf.peak_force:.4g}"]
            + [f"{g[k]:.6g}" if g[k] > 0 else "0 (Go unstable)" for k in paper.K_E_VALUES]
        )  # fmt: skip
    cont = {s: search.step_performance(paper.controller(s)).settling_time for s in (1, 2)}
    return Table(
        ["set", "design", "t_s (s)", "overshoot (%)", "peak |u| (N)"]
        + [f"bound, k_E = {k:,.0f}" for k in paper.K_E_VALUES],
        rows,
        title=f"Continuous vs discrete design, both run at T = {T * 1e3:g} ms (continuous-time "
        f"loop of the same poles: t_s = {cont[1]:.4g} s set #1, {cont[2]:.4g} s set #2)",
    )


@_once
def domain_contest(T: float = paper.T) -> dict:
    """``(pole_set, domain) -> BestDesign``: best_poles designed each way, at each paper set's
    own settling time and overshoot at ``T``.

    Parameters
    ----------
    T : float
        Sampling period (s), default the report's 10 ms.
    """
    out = {}
    for s in (1, 2):
        perf = search.step_performance(paper.controller(s), T=T)
        for domain in search.DESIGNS:
            out[s, domain] = search.best_poles(
                paper.PLANT, K_E, settling_time=perf.settling_time, overshoot=perf.overshoot,
                T=T, domain=domain,
            )  # fmt: skip
    return out


def domain_table(T: float = paper.T) -> Table:
    """The best pole set of each design domain at the paper's settling times (3 digits).

    Parameters
    ----------
    T : float
        Sampling period (s), default the report's 10 ms.
    """
    rows = []
    for (s, domain), best in domain_contest(T).items():
        poles = ", ".join(f"{p.real:.3g}" for p in best.poles)
        rows.append(
            [f"#{s}", f"{best.spec['settling_time']:.4g}", domain, sig3(best.g_max), poles,
             f"{best.candidate.step.peak_force:.3g}"]
        )  # fmt: skip
    lo, hi = search.SEARCH_RANGE
    return Table(
        ["spec: set", "t_s <= (s)", "design", "best bound", "its poles (1/s)", "peak |u| (N)"],
        rows,
        title=f"best_poles designed each way (k_E = {K_E:,.0f} N/m, T = {T * 1e3:g} ms; pole "
        f"magnitudes searched from {lo:g} to {hi:g} 1/s)",
    )


@_once
def maps(T: float = paper.T, delay: int = 0) -> tuple:
    """The real-pole map and a complex-pair map (damping 0.7) at :data:`K_E`, ``T``, delay.

    Parameters
    ----------
    T : float
        Sampling period (s), default the report's 10 ms.
    delay : int
        Samples of delay.
    """
    real = search.tradeoff_map(paper.PLANT, K_E, T=T, delay=delay)
    pair = search.tradeoff_map(
        paper.PLANT, K_E, T=T, delay=delay, damping=0.7, spreads=np.geomspace(1.5, 30.0, 4)
    )
    return real, pair


@_once
def contest(T: float = paper.T) -> dict:
    """Per pole set: its step at ``T``, its bound, random search and best_poles at its spec.

    Parameters
    ----------
    T : float
        Sampling period (s), default the report's 10 ms.
    """
    out = {}
    for s in (1, 2):
        perf = search.step_performance(paper.controller(s), T=T)
        spec = {"settling_time": perf.settling_time, "overshoot": perf.overshoot, "T": T}
        rand = search.random_search(paper.PLANT, K_E, RANDOM_DRAWS, RANDOM_SEED, **spec)
        best = search.best_poles(paper.PLANT, K_E, **spec)
        out[s] = perf, paper.bound(s, K_E, T).g_max, rand, best
    return out


def contest_table(T: float = paper.T) -> Table:
    """best_poles against the paper's set and random search, at each set's own settling time.

    Parameters
    ----------
    T : float
        Sampling period (s), default the report's 10 ms.
    """
    rows = []
    for s, (perf, g, rand, best) in contest(T).items():
        # best_poles ends where a local search stops: 3 digits (the last ones follow rounding)
        poles = ", ".join(f"{p.real:.3g}" for p in best.poles)
        rows.append(
            [f"#{s}", f"{perf.settling_time:.4g}", f"{g:.6g}", f"{rand.best.g_max:.6g}",
             sig3(best.g_max), f"{best.g_max / g:.3g}", poles,
             f"{best.check.settling_time:.3g}"]
        )  # fmt: skip
    return Table(
        ["spec: set", "t_s <= (s)", "paper's bound", f"random search ({RANDOM_DRAWS})",
         "best_poles", "best / paper", "best poles (1/s)", "simulated t_s (s)"],
        rows,
        title=f"The highest bound at the paper's own settling time (k_E = {K_E:,.0f} N/m, "
        f"T = {T * 1e3:g} ms, overshoot as the paper's set)",
    )  # fmt: skip


def front_table(T: float = paper.T) -> Table:
    """The Pareto front of the real map with and without the actuator limit :data:`U_MAX`.

    Parameters
    ----------
    T : float
        Sampling period (s), default the report's 10 ms.
    """
    real, _ = maps(T)
    rows = []
    for label, u_max in (("no limit", None), (f"|u| <= {U_MAX:g} N", U_MAX)):
        front = real.pareto(u_max=u_max)
        fastest = front[0]
        rows.append(
            [label, f"{front.size}", f"{real.settling_time[fastest]:.4g}",
             f"{real.g_max[fastest]:.6g}", f"{real.peak_force[fastest]:.4g}"]
        )  # fmt: skip
    return Table(
        ["actuator", "points on the front", "fastest t_s (s)", "its bound", "its peak |u| (N)"],
        rows,
        title=f"The front of the real map at k_E = {K_E:,.0f} N/m, T = {T * 1e3:g} ms",
    )

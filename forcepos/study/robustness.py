"""Notebook 08's cases: the report's loops and best_poles' design over an uncertain barrier, and the tables that compare them."""

from __future__ import annotations

import functools
from collections.abc import Mapping

import numpy as np

from .._checks import check_real
from .._table import Table
from ..montecarlo import QUANTILES, BouncingMap, chattering, estimate_text, monte_carlo
from ..search import best_poles
from ..statistics import wilson_interval
from . import paper

__all__ = [
    "UNCERTAIN_BARRIER",
    "REPORT_CASES",
    "report_cases",
    "best_poles_case",
    "designed_for",
    "comparison_table",
    "map_table",
    "stiffness_split",
]

#: The uncertain barrier of notebook 08: stiffness (N/m, log-uniform) and location (m, uniform,
#: the report's 0.2 m +- 1 mm).
UNCERTAIN_BARRIER = {"k_E": (1e4, 1e7), "x_E": (0.199, 0.201)}

#: The report's combined scenarios at its two force gains, both pole sets: label -> (pole set,
#: scenario, k_f in m/N).
REPORT_CASES = {
    "set #1, k_f = 0.02 (Fig. 8)": (1, "FIG8", 0.02),
    "set #2, k_f = 0.02 (Fig. 9)": (2, "FIG9", 0.02),
    "set #1, k_f = 0.002 (Fig. 10)": (1, "FIG10", 0.002),
    "set #2, k_f = 0.002": (2, "FIG9", 0.002),
}


@functools.lru_cache(maxsize=8)
def report_cases(n: int = 150, seed: int = 8, t_end: float = 10.0) -> dict:
    """The Monte Carlo of each of :data:`REPORT_CASES` over :data:`UNCERTAIN_BARRIER` (cached).

    Parameters
    ----------
    n : int
        Runs per case.
    seed : int
        The same seed for every case (the same barriers).
    t_end : float
        Length of each run (s). Each run is then classified exactly
        (``monte_carlo(..., classify=True)``: continued up to 120 s until it is proved at rest,
        periodic, chaotic or never at rest), so sustained bouncing is not judged on a window.

    Returns
    -------
    dict of str -> MonteCarloResult
    """
    return {
        label: monte_carlo(
            paper.controller(pole_set),
            getattr(paper, scenario),
            n=n,
            seed=seed,
            k_f=k_f,
            t_end=t_end,
            progress=False,
            classify=True,
            **UNCERTAIN_BARRIER,
        )
        for label, (pole_set, scenario, k_f) in REPORT_CASES.items()
    }


@functools.lru_cache(maxsize=8)
def designed_for(k_E=1e5, settling_time: float = 2.405):
    """:func:`forcepos.search.best_poles` at the report's ``T`` = 10 ms for the barrier ``k_E``
    (N/m) or the range ``(lo, hi)`` (N/m), its free-motion step settling within
    ``settling_time`` (s; default pole set #2's 2.405 s); computed once per process.

    Parameters
    ----------
    k_E : float or tuple of float
        The barrier or the range (N/m).
    settling_time : float
        Largest 2 % settling time (s).

    Returns
    -------
    forcepos.search.BestDesign
    """
    return best_poles(paper.PLANT, k_E, settling_time=settling_time, T=paper.T)


def best_poles_case(
    settling_time: float = 2.405,
    n: int = 150,
    seed: int = 8,
    t_end: float = 10.0,
    k_f: float = 0.02,
    k_E=1e5,
) -> tuple:
    """:func:`forcepos.search.best_poles`' design judged over :data:`UNCERTAIN_BARRIER`.

    The design is the pole set with the highest force-loop bound at the report's ``T`` = 10 ms
    whose free-motion step settles within ``settling_time`` (s; the default is pole set #2's,
    2.405 s): at one barrier ``k_E`` (N/m, default 100,000 N/m, notebook 07's design), or for
    every barrier of a range ``(lo, hi)`` (the robust design). Its Monte Carlo is that of
    :func:`report_cases` (the same barriers for the same ``n`` and ``seed``, each run
    classified) on Fig. 9's scenario at force gain ``k_f`` (m/N).

    Parameters
    ----------
    settling_time : float
        Largest 2 % settling time of the free-motion step (s); default pole set #2's.
    n : int
        Runs of the Monte Carlo.
    seed : int
        Its seed.
    t_end : float
        Length of each run (s).
    k_f : float
        Force-feedback gain (m/N) of Fig. 9's scenario.
    k_E : float or tuple of float
        The barrier (N/m) or the range (N/m) the design is for.

    Returns
    -------
    tuple
        ``(design, {label: MonteCarloResult})``: the :class:`forcepos.search.BestDesign` and
        one case, to add to :func:`report_cases`' for :func:`comparison_table`.
    """
    design = designed_for(k_E, settling_time)
    where = (
        f"k_E {k_E[0]:.0e}-{k_E[1]:.0e} N/m" if np.ndim(k_E) else f"k_E = {k_E:.0e} N/m"
    ).replace("e+0", "e")
    label = f"best_poles ({where}), t_s <= {settling_time:g} s, k_f = {k_f:g}"
    result = monte_carlo(
        design.controller,
        paper.FIG9,
        n=n,
        seed=seed,
        k_f=k_f,
        t_end=t_end,
        progress=False,
        classify=True,
        **UNCERTAIN_BARRIER,
    )
    return design, {label: result}


def comparison_table(results: Mapping, title: str = "") -> Table:
    """Monte Carlo results side by side: bouncing probability and force-error quantiles, with CIs.

    Parameters
    ----------
    results : mapping of str -> MonteCarloResult
        Label -> result.
    title : str

    Returns
    -------
    Table
        One row per result (its runs classified: :func:`report_cases`): runs, runs unstable in
        contact, P(sustained bouncing) with its Wilson 95 % CI, the runs at rest, on a limit
        cycle, chaotic or growing, and provably never at rest, and the force error at rest's
        5, 50 and 95 % quantiles (N; each run's rest point, exact) with the order-statistic
        95 % CIs over the runs at rest.
    """
    rows = []
    for label, result in results.items():
        s = result.summary
        ok = s.exact
        if s.quiet:
            quantiles = [
                f"{estimate_text(e.value, ok, '')} [{estimate_text(e.low, ok, '')}, "
                f"{estimate_text(e.high, ok, '')}]"
                for e in s.force_error
            ]
        else:
            quantiles = [f"none at rest (0 of {s.n})"] * len(s.force_error)
        kinds = s.kinds or {}
        rows.append(
            [
                label,
                s.n,
                s.unstable,
                s.p_text(),
                estimate_text(s.quiet, ok, "d"),
                kinds.get("periodic", 0),
                kinds.get("chaotic", 0) + kinds.get("diverging", 0),
                kinds.get("never at rest", 0),
                *quantiles,
            ]
        )
    header = [
        "case",
        "runs",
        "unstable in contact",
        "P(sustained bouncing) [95 % CI]",
        "at rest",
        "limit cycle",
        "chaotic or growing",
        "never at rest (unstable in contact)",
        *(f"force error at rest {q:.0%} (N) [95 % CI]" for q in QUANTILES),
    ]
    return Table(header, rows, title=title)


def map_table(bmap: BouncingMap, title: str = "") -> Table:
    """A :class:`BouncingMap` as a table: one row per ``k_f``, one column per ``k_E``.

    Each cell is the count of runs with sustained bouncing out of the cell's ``n`` (a
    probability read from a few runs is a count, not a trend: 1 of 6 has the Wilson interval
    [0.03, 0.56]); ``*`` marks a loop unstable in contact.

    Parameters
    ----------
    bmap : BouncingMap
    title : str
    """
    header = [f"k_f (m/N) \\ k_E (N/m); runs bouncing of {bmap.n}", *(f"{k:.3g}" for k in bmap.k_E)]
    t = bmap.result.table
    chatter = np.zeros(bmap.p.shape, dtype=bool)
    np.logical_or.at(
        chatter,
        (t["cell_f"].to_numpy(), t["cell_E"].to_numpy()),
        chattering(t),
    )
    rows = [
        [
            f"{kf:.3g}",
            *(
                estimate_text(round(p * bmap.n), not c, "d") + ("" if ok else "*")
                for p, ok, c in zip(ps, stable, cs)
            ),
        ]
        for kf, ps, stable, cs in zip(bmap.k_f, bmap.p, bmap.stable, chatter)
    ]
    return Table(header, rows, title=title)


def stiffness_split(results: Mapping, k_E: float = 1e6, title: str = "") -> Table:
    """The bouncing probability below and above a barrier stiffness, per result, with CIs.

    Parameters
    ----------
    results : mapping of str -> MonteCarloResult
    k_E : float
        Where to split (N/m).
    title : str
    """
    k_E = check_real("k_E", k_E)
    rows = []
    for label, result in results.items():
        t = result.table
        row = [label]
        for part in (t[t["k_E"] <= k_E], t[t["k_E"] > k_E]):
            k, m = int(part["bouncing"].sum()), len(part)
            if m:
                ok = not chattering(part).any()
                lo, hi = wilson_interval(k, m)
                p, lo, hi = (estimate_text(x, ok, ".3f") for x in (k / m, lo, hi))
                row.append(f"{p} [{lo}, {hi}] ({estimate_text(k, ok, 'd')} of {m})")
            else:
                row.append("no runs")
        rows.append(row)
    header = [
        "case",
        f"P(bouncing), k_E <= {k_E:.3g} N/m [95 % CI]",
        f"P(bouncing), k_E > {k_E:.3g} N/m [95 % CI]",
    ]
    return Table(header, rows, title=title)

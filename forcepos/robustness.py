"""Robustness at scale: Monte Carlo runs of the force loop over uncertain barriers and gains, bouncing probabilities with confidence intervals."""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import stats

from ._checks import check_controller, check_integer, check_real
from ._table import Table
from .parallel import ChunkFailure, chunk_ranges, map_chunks
from .simulation import simulate_batch

__all__ = [
    "monte_carlo",
    "MonteCarloResult",
    "MonteCarloSummary",
    "MonteCarloFailure",
    "QuantileEstimate",
    "bouncing_map",
    "BouncingMap",
    "wilson_interval",
    "format_force",
    "quantile_interval",
    "UNCERTAIN",
    "LOG_UNIFORM",
    "QUANTILES",
    "CONFIDENCE",
    "UNCERTAIN_BARRIER",
    "REPORT_CASES",
    "report_cases",
    "best_poles_case",
    "comparison_table",
    "map_table",
    "stiffness_split",
    "chattering",
    "estimate_text",
]

#: The scenario parameters :func:`monte_carlo` can draw, in the order they are drawn.
UNCERTAIN = ("k_E", "k_f", "x_E", "x_d", "f_d")

#: The parameters drawn log-uniformly (stiffness, gain: positive, spanning decades); the others
#: (positions in m, the force in N) are drawn uniformly.
LOG_UNIFORM = ("k_E", "k_f")

#: The force-error quantiles of :attr:`MonteCarloResult.summary`.
QUANTILES = (0.05, 0.5, 0.95)

#: The confidence level of every interval here.
CONFIDENCE = 0.95

#: Runs per chunk by default: enough to keep the compiled kernel busy, small enough for the
#: progress bar to move and for a failed chunk to cost little.
_DEFAULT_CHUNK = 100

_SCENARIO_KEYS = ("k_E", "k_f", "x_E", "x_d", "f_d")


# ----------------------------------------------------------------------------- intervals
def wilson_interval(successes: int, trials: int, confidence: float = CONFIDENCE) -> tuple:
    """Wilson score interval of a binomial probability.

    The set of ``p`` that the score test does not reject: ``|k/n - p| <= z sqrt(p (1-p) / n)``,
    solved for ``p`` (Wilson 1927). Close to nominal coverage even for ``k = 0`` or ``k = n``.

    Parameters
    ----------
    successes : int
        ``k``, 0 <= k <= n.
    trials : int
        ``n`` >= 1.
    confidence : float
        In (0, 1).

    Returns
    -------
    (float, float)
        Lower and upper bound of ``p``.
    """
    n = check_integer("trials", trials, minimum=1)
    k = check_integer("successes", successes, minimum=0)
    if k > n:
        raise ValueError(f"successes must be <= trials = {n}; got {k}")
    confidence = _check_confidence(confidence)
    z = stats.norm.ppf(0.5 + confidence / 2)
    p = k / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z / denom * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return max(0.0, centre - half), min(1.0, centre + half)


def quantile_interval(values, q: float, confidence: float = CONFIDENCE) -> tuple:
    """A distribution-free confidence interval of the ``q`` quantile from order statistics.

    With ``m`` sorted samples ``X_(1) <= ... <= X_(m)`` and ``B ~ Binomial(m, q)`` (how many
    samples fall below the true quantile), ``[X_(l), X_(u)]`` covers it with probability
    ``P(l <= B < u)`` for any continuous distribution. ``l`` is the largest index with
    ``P(B < l) <= (1 - confidence)/2`` and ``u`` the smallest with ``P(B < u) >=
    (1 + confidence)/2``, so the coverage is at least ``confidence``. Too few samples for an
    end: that end is infinite.

    Parameters
    ----------
    values : array_like, shape (m,)
        Finite samples.
    q : float
        In (0, 1).
    confidence : float
        In (0, 1).

    Returns
    -------
    (float, float)
        ``(X_(l), X_(u))``, ``-inf`` / ``inf`` where ``m`` is too small.
    """
    x = np.sort(np.asarray(values, dtype=float))
    if x.ndim != 1 or not np.all(np.isfinite(x)):
        raise ValueError("values must be a 1-D array of finite numbers")
    q = check_real("q", q)
    if not 0 < q < 1:
        raise ValueError(f"q must be in (0, 1); got {q!r}")
    confidence = _check_confidence(confidence)
    m = len(x)
    if m == 0:
        return -math.inf, math.inf
    alpha = (1 - confidence) / 2
    j = np.arange(m + 2)
    below = stats.binom.cdf(j - 1, m, q)  # P(B < j) = P(B <= j - 1)
    lows = np.flatnonzero(below <= alpha)
    highs = np.flatnonzero(below >= 1 - alpha)
    low, high = int(lows.max()), int(highs.min())
    return (
        float(x[low - 1]) if low >= 1 else -math.inf,
        float(x[high - 1]) if high <= m else math.inf,
    )


def _check_confidence(confidence) -> float:
    confidence = check_real("confidence", confidence)
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must be in (0, 1); got {confidence!r}")
    return confidence


# ----------------------------------------------------------------------------- results
@dataclass(frozen=True)
class QuantileEstimate:
    """A quantile of the final force error with its distribution-free confidence interval.

    Attributes
    ----------
    q : float
        The quantile's level (e.g. 0.05).
    value : float
        The sample quantile (N), ``numpy.quantile``'s linear interpolation; NaN without samples.
    low, high : float
        The order-statistic interval (N) of :func:`quantile_interval`.
    """

    q: float
    value: float
    low: float
    high: float


@dataclass(frozen=True)
class MonteCarloSummary:
    """What a Monte Carlo of the force loop finds, with its uncertainty.

    Attributes
    ----------
    n : int
        Runs.
    bouncing : int
        Runs with sustained bouncing (:attr:`forcepos.BatchResult.bouncing`: a contact made
        and broken again in the last second (``SETTLE_WINDOW``),
        or a run that diverged).
    p_bouncing : float
        ``bouncing / n``.
    p_bouncing_ci : (float, float)
        Its Wilson 95 % interval (:func:`wilson_interval`).
    unstable : int
        Runs whose loop in permanent contact is unstable (the linear verdict).
    settled : int
        Runs that settled (:attr:`forcepos.BatchResult.settled`).
    quiet : int
        Runs without sustained bouncing that completed: the samples of the force-error
        quantiles. A run still bouncing at the end has no steady force error (its last sample
        is a snapshot of an impact cycle), so it is left out of them.
    force_error : tuple of QuantileEstimate
        The quantiles :data:`QUANTILES` of the final force error ``f_e(t_end) - f_ss`` (N)
        over the quiet runs.
    chattering : int
        Runs whose bouncing outcome depends on rounding (:func:`chattering`: every run that
        touched the barrier). With any of them the counts, the probability and the quantiles
        are quoted with ``≈`` (:func:`estimate_text`); their digits are this machine's.
    """

    n: int
    bouncing: int
    p_bouncing: float
    p_bouncing_ci: tuple
    unstable: int
    settled: int
    quiet: int
    force_error: tuple
    chattering: int = 0

    @property
    def exact(self) -> bool:
        """Whether every count is reproducible to the run (no :attr:`chattering` run)."""
        return self.chattering == 0

    def p_text(self) -> str:
        """``"0.020 [0.007, 0.057]"``: the bouncing probability and its Wilson interval, with
        ``≈`` unless :attr:`exact`."""
        p, lo, hi = (
            estimate_text(x, self.exact, ".3f") for x in (self.p_bouncing, *self.p_bouncing_ci)
        )
        return f"{p} [{lo}, {hi}]"

    def quantile(self, q: float) -> QuantileEstimate:
        """The force-error estimate at level ``q`` (one of :data:`QUANTILES`)."""
        for est in self.force_error:
            if est.q == q:
                return est
        raise ValueError(f"q must be one of {[e.q for e in self.force_error]}; got {q!r}")

    def describe(self) -> str:
        """One line: the bouncing probability with its interval (``≈`` unless :attr:`exact`)."""
        lo, hi = (estimate_text(x, self.exact, ".3f") for x in self.p_bouncing_ci)
        return (
            f"P(sustained bouncing) = {estimate_text(self.p_bouncing, self.exact, '.3f')} "
            f"(95 % CI {lo} to {hi}; {estimate_text(self.bouncing, self.exact, 'd')} of "
            f"{self.n} runs)"
        )


def chattering(table: pd.DataFrame) -> np.ndarray:
    """Which runs' bouncing outcome depends on rounding: every run that touched the barrier.

    A stable loop's bouncing is a transient whose end is chaotic (``k_E (1 +- 1e-12)`` moved
    the 3 bouncing runs of set #2 at k_f = 0.02 to 2 and to 5 of 150); an unstable loop's is a
    chaotic cycle whose last flight may outlast the last second (set #1 at k_f = 0.1 m/N: 5
    of 6 runs "bouncing" at 2.5e6 N/m). Whether a run touches the barrier, and its linear
    verdict, do not depend on rounding, so the counts these runs make are quoted with ``≈`` on
    every machine (:func:`estimate_text`).

    Parameters
    ----------
    table : pandas.DataFrame
        :attr:`MonteCarloResult.table` (its ``contact_count`` column).
    """
    return table["contact_count"].to_numpy() > 0


def estimate_text(x, exact: bool, fmt: str) -> str:
    """``x`` formatted with ``fmt``, with ``≈`` in front unless ``exact`` (nbval skips the digits
    after a ``≈``: ``notebooks/nbval_sanitize.cfg``)."""
    text = format(x, fmt) if fmt else format_force(x)
    return text if exact else f"≈{text}"


def _summarise(table: pd.DataFrame) -> MonteCarloSummary:
    n = len(table)
    k = int(table["bouncing"].sum())
    quiet = table["completed"] & ~table["bouncing"]
    errors = table.loc[quiet, "final_force_error"].to_numpy(dtype=float)
    estimates = tuple(
        QuantileEstimate(
            q,
            float(np.quantile(errors, q)) if len(errors) else math.nan,
            *quantile_interval(errors, q),
        )
        for q in QUANTILES
    )
    return MonteCarloSummary(
        n=n,
        bouncing=k,
        p_bouncing=k / n,
        p_bouncing_ci=wilson_interval(k, n),
        unstable=int((~table["stable"]).sum()),
        settled=int(table["settled"].sum()),
        quiet=int(quiet.sum()),
        force_error=estimates,
        chattering=int(chattering(table).sum()),
    )


class MonteCarloResult:
    """The runs of :func:`monte_carlo`, one row each, and their summary.

    Attributes
    ----------
    table : pandas.DataFrame
        One row per run, indexed by run number: the parameters (``k_E`` N/m, ``k_f`` m/N,
        ``x_E``, ``x_d`` m, ``f_d`` N and any loop options), ``completed``, ``diverged``,
        ``stable`` (the loop's linear verdict in permanent contact), ``settled``, ``bouncing``
        (sustained bouncing, see :class:`MonteCarloSummary`), ``final_force_error`` (N),
        ``peak_force`` (N, at the samples), ``contact_count`` and ``last_contact_time`` (s,
        NaN without contact): :meth:`forcepos.BatchResult.summary` of each run.
    drawn : tuple of str
        The parameters drawn at random.
    seed : int
    settings : dict
        ``T``, ``t_end`` and the fixed parameters of every run.
    """

    def __init__(self, table: pd.DataFrame, *, drawn, seed, settings):
        self.table = table
        self.drawn = tuple(drawn)
        self.seed = seed
        self.settings = dict(settings)
        self._summary = None

    @property
    def summary(self) -> MonteCarloSummary:
        """:class:`MonteCarloSummary` of the table (computed once)."""
        if self._summary is None:
            self._summary = _summarise(self.table)
        return self._summary

    def summary_table(self, title: str = "") -> Table:
        """The summary as a :class:`forcepos.Table`: bouncing probability, quantiles, CIs.

        Forces are shown to 1e-6 N and 2 significant digits.

        Parameters
        ----------
        title : str
        """
        s = self.summary
        ok = s.exact
        lo, hi = (estimate_text(x, ok, ".3f") for x in s.p_bouncing_ci)
        rows = [
            ["runs", f"{s.n}", ""],
            ["loop unstable in contact (runs)", f"{s.unstable}", ""],
            ["P(sustained bouncing)", estimate_text(s.p_bouncing, ok, ".3f"), f"{lo} to {hi}"],
            ["runs without sustained bouncing", estimate_text(s.quiet, ok, "d"), ""],
        ]
        for est in s.force_error:
            rows.append(
                [
                    f"final force error, {est.q:.0%} quantile (N)",
                    estimate_text(est.value, ok, ""),
                    f"{estimate_text(est.low, ok, '')} to {estimate_text(est.high, ok, '')}",
                ]
            )
        return Table(["quantity", "estimate", "95 % CI"], rows, title=title)

    def first(self, m: int) -> MonteCarloResult:
        """The first ``m`` runs: the Monte Carlo of the same seed and settings with ``n = m``.

        Parameters
        ----------
        m : int
            1 <= m <= the number of runs.
        """
        m = check_integer("m", m, minimum=1)
        if m > len(self):
            raise ValueError(f"m must be <= {len(self)} (the runs there are); got {m}")
        return MonteCarloResult(
            self.table.iloc[:m].copy(), drawn=self.drawn, seed=self.seed, settings=self.settings
        )

    def __len__(self) -> int:
        return len(self.table)

    def __repr__(self) -> str:
        return f"MonteCarloResult({len(self)} runs, drawn {', '.join(self.drawn) or 'nothing'})"


def format_force(x: float) -> str:
    """A force (N) to 1e-6 N and 2 significant digits: what a table can show on any machine
    (a settled run's error of 1e-14 N is rounding, and shows as 0); ``n/a`` for NaN.

    Parameters
    ----------
    x : float
        Force (N).
    """
    if math.isnan(x):
        return "n/a"
    if math.isinf(x):
        return "-inf" if x < 0 else "inf"
    return f"{round(x, 6) + 0.0:.2g}"


class MonteCarloFailure(ChunkFailure):
    """Chunks of a Monte Carlo failed twice; the finished runs are in :attr:`partial`.

    Attributes
    ----------
    failed, results
        As :class:`forcepos.parallel.ChunkFailure`.
    runs : dict
        ``chunk index -> (first run, last run + 1)`` of each failed chunk.
    partial : MonteCarloResult
        The finished runs (their rows, with their run numbers).
    """

    def __init__(self, failure: ChunkFailure, runs: dict, partial: MonteCarloResult):
        super().__init__(failure.failed, failure.results)
        self.runs = runs
        self.partial = partial
        where = ", ".join(f"chunk {i}: runs {a} to {b - 1}" for i, (a, b) in runs.items())
        self.args = (f"{self.args[0]} ({where}); the {len(partial)} finished runs are in .partial",)


# ----------------------------------------------------------------------------- Monte Carlo
def _run_chunk(ctl, columns: dict, common: dict) -> dict:
    """One chunk of runs (a module-level function: pickled to processes and Dask workers)."""
    batch = simulate_batch(ctl, **columns, **common)
    return {k: np.asarray(v) for k, v in batch.summary().items()}


def _scenario_values(scenario) -> dict:
    if scenario is None:
        return {}
    if not isinstance(scenario, Mapping):
        raise ValueError(
            "scenario must be a forcepos.paper.Scenario, a mapping with keys "
            f"{', '.join(_SCENARIO_KEYS)} (and T, t_end, x0), or None; got "
            f"{type(scenario).__name__}"
        )
    return {k: scenario[k] for k in scenario}


def _is_range(value) -> bool:
    return isinstance(value, tuple)


def _check_range(name: str, value) -> tuple:
    if len(value) != 2:
        raise ValueError(f"{name} as a range must be a tuple (lo, hi); got {value!r}")
    lo, hi = (check_real(f"{name} bound", v) for v in value)
    if lo > hi:
        raise ValueError(f"{name} range must have lo <= hi; got ({lo!r}, {hi!r})")
    if name in LOG_UNIFORM and lo <= 0:
        unit = "N/m" if name == "k_E" else "m/N"
        raise ValueError(
            f"{name} range must have positive bounds ({unit}, drawn log-uniformly); got "
            f"({lo!r}, {hi!r})"
        )
    return lo, hi


def _draw(rng: np.random.Generator, name: str, lo: float, hi: float, n: int) -> np.ndarray:
    """``n`` draws of ``name`` in ``[lo, hi]``: log-uniform for :data:`LOG_UNIFORM`, else uniform."""
    u = rng.random(n)
    if name in LOG_UNIFORM:
        return lo * (hi / lo) ** u  # log-uniform: log x uniform in [log lo, log hi]
    return lo + (hi - lo) * u


def monte_carlo(
    ctl,
    scenario=None,
    *,
    n: int,
    seed: int,
    k_E=None,
    k_f=None,
    x_E=None,
    x_d=None,
    f_d=None,
    T=None,
    t_end=None,
    x0=None,
    executor=None,
    chunk_size: int | None = None,
    progress: bool = True,
    **options,
) -> MonteCarloResult:
    """``n`` exact runs of the combined loop with uncertain parameters, tabulated.

    Each of ``k_E, k_f, x_E, x_d, f_d`` is the scenario's value (``None``), a fixed number, a
    range ``(lo, hi)`` drawn at random, or an array of ``n`` values, one per run. All ``n``
    values of a range are drawn up front, each parameter from its own stream: the i-th child of
    ``numpy.random.SeedSequence(seed).spawn(5)``, i its place in :data:`UNCERTAIN`, through
    ``numpy.random.default_rng``. Stiffness and gain (``k_E``, ``k_f``) are drawn
    log-uniformly (``lo (hi/lo)**u``, i.e. ``log x`` uniform in ``[log lo, log hi]``),
    positions and force uniformly (``lo + (hi - lo) u``), ``u`` the stream's ``random(n)``.
    So the first ``m`` runs of a Monte Carlo are those of the same one with ``n = m``.
    The runs are :func:`forcepos.simulate_batch` in chunks through
    :func:`forcepos.parallel.map_chunks`; a run's numbers do not depend on the chunk it is in,
    so the same seed gives the same table whatever the executor and ``chunk_size``.

    Parameters
    ----------
    ctl : PositionController
    scenario : forcepos.paper.Scenario or mapping, optional
        The nominal ``k_E, k_f, x_E, x_d, f_d`` (and ``T``, ``t_end``, ``x0``), e.g.
        ``paper.FIG8``.
    n : int
        Runs, >= 1.
    seed : int
        Seed of the generator, >= 0.
    k_E, k_f : None, float, (lo, hi) or array_like of shape (n,)
        Barrier stiffness (N/m) and force gain (m/N); a range needs ``0 < lo <= hi``.
    x_E, x_d : None, float, (lo, hi) or array_like of shape (n,)
        Barrier location and desired position (m).
    f_d : None, float, (lo, hi) or array_like of shape (n,)
        Desired force (N).
    T : float, optional
        Sampling period (s); default the scenario's (a scenario-less default: 0.01 s).
    t_end : float, optional
        Duration of each run (s); default the scenario's. Sustained bouncing is judged over
        its last second.
    x0 : array_like, shape (4,), optional
        Initial plant state; default the scenario's.
    executor : None, "processes" or concurrent.futures.Executor
        Where the chunks run (:func:`forcepos.parallel.resolve_executor`): here, a process
        pool, or e.g. a Dask cluster's ``Client(...).get_executor()``. With an executor each
        chunk steps its runs on one thread (the parallelism is the executor's).
    chunk_size : int, optional
        Runs per chunk (default 100).
    progress : bool
        A tqdm progress bar over the runs; ``False`` silences it.
    **options
        Loop options (:data:`forcepos.loop.LOOP_OPTIONS`), fixed or one per run.

    Returns
    -------
    MonteCarloResult

    Raises
    ------
    ValueError
        ``n < 1``, a range with ``lo > hi`` or (``k_E``, ``k_f``) a bound <= 0, an array whose
        length is not ``n``, a missing parameter.
    MonteCarloFailure
        A chunk failed twice (:class:`forcepos.parallel.ChunkFailure`, naming the chunk and its
        runs); the finished runs are in its ``partial``.

    Examples
    --------
    >>> from forcepos import paper
    >>> from forcepos.robustness import monte_carlo
    >>> mc = monte_carlo(paper.controller(2), paper.FIG9, n=20, seed=1, k_E=(1e4, 1e6),
    ...                  t_end=3.0, progress=False)
    >>> mc.table.shape[0], mc.drawn
    (20, ('k_E',))
    """
    check_controller(ctl)
    n = check_integer("n", n, minimum=1)
    seed = check_integer("seed", seed, minimum=0)
    base = _scenario_values(scenario)
    given = {"k_E": k_E, "k_f": k_f, "x_E": x_E, "x_d": x_d, "f_d": f_d}
    # one stream per parameter (SeedSequence spawn): the draws of n runs are the first n of any
    # larger Monte Carlo with the same seed, and drawing one parameter leaves the others' alone
    streams = dict(zip(UNCERTAIN, np.random.SeedSequence(seed).spawn(len(UNCERTAIN))))
    columns, drawn = {}, []
    for name in UNCERTAIN:
        value = given[name] if given[name] is not None else base.get(name)
        if value is None:
            raise ValueError(f"{name} is needed: give it, or a scenario that has it")
        if _is_range(value):
            lo, hi = _check_range(name, value)
            columns[name] = _draw(np.random.default_rng(streams[name]), name, lo, hi, n)
            drawn.append(name)
        elif np.ndim(value) == 0:
            columns[name] = check_real(name, value)
        else:
            columns[name] = _per_run(name, value, n)
    for name, value in options.items():
        if np.ndim(value) > 0:
            options[name] = _per_run(name, value, n)
    T = base.get("T", 0.01) if T is None else T
    t_end = base.get("t_end") if t_end is None else t_end
    if t_end is None:
        raise ValueError("t_end is needed: give it, or a scenario that has it")
    x0 = base.get("x0") if x0 is None else x0
    common = {"T": T, "t_end": t_end, "x0": x0}
    if executor is not None:
        common["workers"] = 1
    chunk_size = (
        _DEFAULT_CHUNK if chunk_size is None else check_integer("chunk_size", chunk_size, minimum=1)
    )
    per_run = {**{k: v for k, v in columns.items() if np.ndim(v)}, **options}
    fixed = {k: v for k, v in columns.items() if not np.ndim(v)}
    ranges = chunk_ranges(n, chunk_size)
    # each chunk: the fixed values and its slice of the per-run ones
    chunks = [
        (ctl, {**fixed, **{k: (v[a:b] if np.ndim(v) else v) for k, v in per_run.items()}}, common)
        for a, b in ranges
    ]
    settings = {"T": T, "t_end": t_end, "x0": x0, **fixed}
    settings.update({k: v for k, v in options.items() if not np.ndim(v)})

    def table_of(results):
        parts = [
            pd.DataFrame(r, index=pd.RangeIndex(a, b, name="run"))
            for r, (a, b) in zip(results, ranges)
            if r is not None
        ]
        if not parts:
            return pd.DataFrame(index=pd.RangeIndex(0, 0, name="run"))
        return pd.concat(parts)

    try:
        results = map_chunks(
            _run_chunk,
            chunks,
            executor=executor,
            progress=progress,
            desc="Monte Carlo runs",
            sizes=[b - a for a, b in ranges],
        )
    except ChunkFailure as failure:
        partial = MonteCarloResult(
            table_of(failure.results), drawn=drawn, seed=seed, settings=settings
        )
        raise MonteCarloFailure(
            failure, {i: ranges[i] for i in failure.failed}, partial
        ) from failure
    return MonteCarloResult(table_of(results), drawn=drawn, seed=seed, settings=settings)


def _per_run(name: str, value, n: int) -> np.ndarray:
    arr = np.asarray(value)
    if arr.ndim != 1:
        raise ValueError(
            f"{name} must be a number, a range (lo, hi) or an array of shape (n,); got shape "
            f"{arr.shape}"
        )
    if len(arr) != n:
        raise ValueError(
            f"{name} has {len(arr)} values, but n = {n}: give one value per run (or a range "
            "(lo, hi) as a tuple)"
        )
    return arr


# ----------------------------------------------------------------------------- maps
@dataclass(frozen=True)
class BouncingMap:
    """The probability of sustained bouncing over a grid of ``(k_f, k_E)``.

    Attributes
    ----------
    k_f : ndarray, shape (F,)
        Force gains (m/N).
    k_E : ndarray, shape (E,)
        Barrier stiffnesses (N/m).
    p, low, high : ndarray, shape (F, E)
        Bouncing probability per cell and its Wilson 95 % interval.
    stable : ndarray of bool, shape (F, E)
        Whether the loop in permanent contact is stable (the linear verdict, the same for
        every run of a cell).
    n : int
        Runs per cell.
    result : MonteCarloResult
        All runs; ``table["cell_f"]``, ``table["cell_E"]`` give each run's cell.
    """

    k_f: np.ndarray
    k_E: np.ndarray
    p: np.ndarray
    low: np.ndarray
    high: np.ndarray
    stable: np.ndarray
    n: int
    result: MonteCarloResult


def bouncing_map(
    ctl,
    scenario=None,
    *,
    k_f,
    k_E,
    n: int,
    seed: int,
    executor=None,
    chunk_size: int | None = None,
    progress: bool = True,
    **uncertain,
) -> BouncingMap:
    """The probability of sustained bouncing on a ``(k_f, k_E)`` grid, ``n`` runs per cell.

    Every cell holds its ``k_f`` and ``k_E`` fixed; the other parameters follow
    :func:`monte_carlo` (e.g. ``x_E=(0.199, 0.201)`` drawn per run). All cells are one Monte
    Carlo of ``F * E * n`` runs (cell after cell, ``k_E`` fastest), so the map is as
    reproducible as :func:`monte_carlo`.

    Parameters
    ----------
    ctl : PositionController
    scenario : forcepos.paper.Scenario or mapping, optional
    k_f : array_like, shape (F,)
        Force gains (m/N), > 0.
    k_E : array_like, shape (E,)
        Barrier stiffnesses (N/m), > 0.
    n : int
        Runs per cell, >= 1.
    seed : int
    executor, chunk_size, progress
        As :func:`monte_carlo`.
    **uncertain
        ``x_E``, ``x_d``, ``f_d``, ``T``, ``t_end``, ``x0`` and loop options, as
        :func:`monte_carlo` takes them.

    Returns
    -------
    BouncingMap
    """
    grid = {}
    for name, values in (("k_f", k_f), ("k_E", k_E)):
        arr = np.atleast_1d(np.asarray(values, dtype=float))
        if arr.ndim != 1 or len(arr) == 0 or not np.all(np.isfinite(arr) & (arr > 0)):
            raise ValueError(f"{name} must be a non-empty 1-D array of numbers > 0; got {values!r}")
        grid[name] = arr
    n = check_integer("n", n, minimum=1)
    F, E = len(grid["k_f"]), len(grid["k_E"])
    cell_f = np.repeat(np.arange(F), E * n)
    cell_E = np.tile(np.repeat(np.arange(E), n), F)
    result = monte_carlo(
        ctl,
        scenario,
        n=F * E * n,
        seed=seed,
        k_f=grid["k_f"][cell_f],
        k_E=grid["k_E"][cell_E],
        executor=executor,
        chunk_size=chunk_size,
        progress=progress,
        **uncertain,
    )
    table = result.table
    table["cell_f"], table["cell_E"] = cell_f, cell_E
    counts = table.groupby(["cell_f", "cell_E"])["bouncing"].sum().to_numpy().reshape(F, E)
    stable = table.groupby(["cell_f", "cell_E"])["stable"].all().to_numpy().reshape(F, E)
    intervals = np.array([wilson_interval(int(k), n) for k in counts.ravel()]).reshape(F, E, 2)
    return BouncingMap(
        k_f=grid["k_f"],
        k_E=grid["k_E"],
        p=counts / n,
        low=intervals[..., 0],
        high=intervals[..., 1],
        stable=stable,
        n=n,
        result=result,
    )


# ----------------------------------------------------------------------------- the study's cases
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
        Length of each run (s); sustained bouncing is judged over its last second.

    Returns
    -------
    dict of str -> MonteCarloResult
    """
    from . import paper

    return {
        label: monte_carlo(
            paper.controller(pole_set),
            getattr(paper, scenario),
            n=n,
            seed=seed,
            k_f=k_f,
            t_end=t_end,
            progress=False,
            **UNCERTAIN_BARRIER,
        )
        for label, (pole_set, scenario, k_f) in REPORT_CASES.items()
    }


def best_poles_case(
    settling_time: float = 2.405,
    n: int = 150,
    seed: int = 8,
    t_end: float = 10.0,
    k_f: float = 0.02,
) -> tuple:
    """:func:`forcepos.tradeoff.best_poles`' design judged over :data:`UNCERTAIN_BARRIER`.

    The design is the pole set with the highest force-loop bound at ``k_E`` = 100,000 N/m and
    the report's ``T`` = 10 ms whose free-motion step settles within ``settling_time`` (s; the
    default is pole set #2's, 2.405 s); its Monte Carlo is that of :func:`report_cases` (the
    same barriers for the same ``n`` and ``seed``) on Fig. 9's scenario at force gain ``k_f``
    (m/N).

    Returns
    -------
    tuple
        ``(design, {label: MonteCarloResult})``: the :class:`forcepos.tradeoff.BestDesign` and
        one case, to add to :func:`report_cases`' for :func:`comparison_table`.
    """
    from . import paper
    from .tradeoff import best_poles

    design = best_poles(paper.PLANT, 1e5, settling_time=settling_time, T=paper.T)
    label = f"best_poles, t_s <= {settling_time:g} s, k_f = {k_f:g}"
    result = monte_carlo(
        design.controller,
        paper.FIG9,
        n=n,
        seed=seed,
        k_f=k_f,
        t_end=t_end,
        progress=False,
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
        One row per result: runs, runs unstable in contact, P(sustained bouncing) with its
        Wilson 95 % CI, the runs that stopped bouncing, and their final force error's 5, 50 and
        95 % quantiles (N) with the order-statistic 95 % CIs.
    """
    rows = []
    for label, result in results.items():
        s = result.summary
        ok = s.exact
        quantiles = [
            f"{estimate_text(e.value, ok, '')} [{estimate_text(e.low, ok, '')}, "
            f"{estimate_text(e.high, ok, '')}]"
            for e in s.force_error
        ]
        rows.append(
            [
                label,
                s.n,
                s.unstable,
                s.p_text(),
                estimate_text(s.quiet, ok, "d"),
                *quantiles,
            ]
        )
    header = [
        "case",
        "runs",
        "unstable in contact",
        "P(sustained bouncing) [95 % CI]",
        "stopped bouncing",
        *(f"force error {q:.0%} (N) [95 % CI]" for q in QUANTILES),
    ]
    return Table(header, rows, title=title)


def map_table(bmap: BouncingMap, title: str = "") -> Table:
    """A :class:`BouncingMap` as a table: one row per ``k_f``, one column per ``k_E``.

    Each cell is the bouncing probability; ``*`` marks a loop unstable in contact.

    Parameters
    ----------
    bmap : BouncingMap
    title : str
    """
    header = ["k_f (m/N) \\ k_E (N/m)", *(f"{k:.3g}" for k in bmap.k_E)]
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
                estimate_text(p, not c, ".2f") + ("" if ok else "*")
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

"""Monte Carlo runs of the force loop over uncertain barriers and gains: bouncing probabilities and force-error quantiles with confidence intervals, bouncing maps."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pandas as pd

from ._checks import check_integer, check_real
from ._table import Table
from .controller import check_controller
from .loop import Loop
from .options import (
    SCENARIO,
    check_loop_options,
    check_period,
    check_plant_state,
    check_setting,
    check_settings,
)
from .parallel import ChunkFailure, chunk_ranges, map_chunks
from .shortcuts import simulate_batch
from .simulation.batch import check_batch, max_batch_runs
from .simulation.classify import KINDS, T_LIMIT, classify
from .statistics import QuantileEstimate, quantile_interval, wilson_interval

__all__ = [
    "monte_carlo",
    "MonteCarloResult",
    "MonteCarloSummary",
    "MonteCarloFailure",
    "bouncing_map",
    "BouncingMap",
    "format_force",
    "chattering",
    "classified_columns",
    "estimate_text",
    "UNCERTAIN",
    "LOG_UNIFORM",
    "QUANTILES",
    "MAX_RUNS",
]

#: The scenario parameters :func:`monte_carlo` can draw, in the order they are drawn.
UNCERTAIN = SCENARIO

#: The parameters drawn log-uniformly (stiffness, gain: positive, spanning decades); the others
#: (positions in m, the force in N) are drawn uniformly.
LOG_UNIFORM = ("k_E", "k_f")

#: The force-error quantiles of :attr:`MonteCarloResult.summary`.
QUANTILES = (0.05, 0.5, 0.95)

#: Runs per chunk by default: enough to keep the compiled kernel busy, small enough for the
#: progress bar to move and for a failed chunk to cost little.
_DEFAULT_CHUNK = 100

#: Most runs one Monte Carlo tabulates: its table holds some twenty numbers per run in memory
#: (about 1.6 GB at this size); more runs are several Monte Carlos (other seeds).
MAX_RUNS = 10_000_000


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
        touched the barrier; with classified runs, those whose kind is not proved). With any of
        them the counts, the probability and the quantiles are quoted with ``≈``
        (:func:`estimate_text`); their digits are this machine's.
    kinds : dict or None
        With classified runs (``monte_carlo(..., classify=True)``): how many runs of each
        :data:`forcepos.simulation.classify.KINDS`; then ``bouncing`` counts the runs not at
        rest, ``quiet`` those at rest, and the force error is each rest point's, exact.
        ``None`` for the window test.
    rested_late : int or None
        With classified runs: the runs at rest that the window test (a contact made and broken
        in the last second) would call sustained bouncing, late transients; ``None`` otherwise.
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
    kinds: dict | None = None
    rested_late: int | None = None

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
        """The force-error estimate at level ``q`` (one of :data:`QUANTILES`).

        Parameters
        ----------
        q : float
            The level, one of :data:`QUANTILES`.
        """
        for est in self.force_error:
            if est.q == q:
                return est
        raise ValueError(f"q must be one of {[e.q for e in self.force_error]}; got {q!r}")

    def describe(self) -> str:
        """One line: the bouncing probability with its interval (``≈`` unless :attr:`exact`),
        and with classified runs the count of each kind."""
        lo, hi = (estimate_text(x, self.exact, ".3f") for x in self.p_bouncing_ci)
        text = (
            f"P(sustained bouncing) = {estimate_text(self.p_bouncing, self.exact, '.3f')} "
            f"(95 % CI {lo} to {hi}; {estimate_text(self.bouncing, self.exact, 'd')} of "
            f"{self.n} runs)"
        )
        if self.kinds is not None:
            text += " [" + ", ".join(f"{k}: {v}" for k, v in self.kinds.items() if v) + "]"
        return text


def chattering(table: pd.DataFrame) -> np.ndarray:
    """Which runs' bouncing outcome depends on rounding: every run that touched the barrier.

    A stable loop's bouncing is a transient whose end is chaotic (``k_E (1 +- 1e-12)`` moved
    the 3 bouncing runs of set #2 at k_f = 0.02 to 2 and to 5 of 150); an unstable loop's is a
    chaotic cycle whose last flight may outlast the last second (set #1 at k_f = 0.1 m/N: 5
    of 6 runs "bouncing" at 2.5e6 N/m). Whether a run touches the barrier, and its linear
    verdict, do not depend on rounding, so the counts these runs make are quoted with ``≈`` on
    every machine (:func:`estimate_text`).

    With classified runs (``monte_carlo(..., classify=True)``) the outcome is the run's kind,
    decided exactly or not: the runs whose kind is not proved (``kind_exact`` false).

    Parameters
    ----------
    table : pandas.DataFrame
        :attr:`MonteCarloResult.table` (its ``contact_count`` column, or ``kind_exact``).
    """
    if "kind_exact" in table:
        return ~table["kind_exact"].to_numpy(dtype=bool)
    return table["contact_count"].to_numpy() > 0


def estimate_text(x, exact: bool, fmt: str) -> str:
    """``x`` formatted with ``fmt``, with ``≈`` in front unless ``exact`` (nbval skips the digits
    after a ``≈``: ``notebooks/nbval_sanitize.cfg``).

    Parameters
    ----------
    x : float or int
        The number.
    exact : bool
        Whether the number is reproducible on any machine (no ``≈``).
    fmt : str
        A format spec (``".3f"``, ``"d"``); ``""``: a force (N) by :func:`format_force`.
    """
    text = format(x, fmt) if fmt else format_force(x)
    return text if exact else f"≈{text}"


def _summarise(table: pd.DataFrame) -> MonteCarloSummary:
    n = len(table)
    k = int(table["bouncing"].sum())
    classified = "kind" in table
    if classified:  # the runs at rest, each with its rest point's force error
        quiet = table["kind"].str.startswith("at rest")
        errors = table.loc[quiet, "rest_force_error"].to_numpy(dtype=float)
        unsure = int(chattering(table).sum())
        kinds = {kind: int((table["kind"] == kind).sum()) for kind in KINDS}
        rested_late = int((quiet & table["bouncing_last_second"]).sum())
    else:
        quiet = table["completed"] & ~table["bouncing"]
        errors = table.loc[quiet, "final_force_error"].to_numpy(dtype=float)
        unsure = int(chattering(table).sum())
        kinds = rested_late = None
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
        chattering=unsure,
        kinds=kinds,
        rested_late=rested_late,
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
        quiet, error = (
            ("runs at rest", "force error at rest")
            if s.kinds is not None
            else ("runs without sustained bouncing", "final force error")
        )
        rows = [
            ["runs", f"{s.n}", ""],
            ["loop unstable in contact (runs)", f"{s.unstable}", ""],
            ["P(sustained bouncing)", estimate_text(s.p_bouncing, ok, ".3f"), f"{lo} to {hi}"],
            [quiet, estimate_text(s.quiet, ok, "d"), ""],
        ]
        for est in s.force_error:
            if not s.quiet:
                rows.append([f"{error}, {est.q:.0%} quantile (N)", f"none of {s.n} runs", ""])
                continue
            rows.append(
                [
                    f"{error}, {est.q:.0%} quantile (N; {s.quiet} runs)",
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

    def describe(self) -> str:
        """Two lines: the runs (what was drawn, the seed, ``T`` in ms, ``t_end`` in s) and the
        loops unstable in contact, then :meth:`MonteCarloSummary.describe` and the median final
        force error (N) with its interval (``≈`` unless the counts are exact)."""
        s = self.summary
        T, t_end = self.settings.get("T"), self.settings.get("t_end")
        how = "in continuous time" if T is None else f"at T = {T * 1e3:.3g} ms"
        drawn = ", ".join(self.drawn) or "nothing"
        head = (
            f"{s.n} runs of {t_end:g} s {how} (drawn: {drawn}; seed {self.seed}): "
            f"{s.unstable} loops unstable in contact, {s.settled} settled"
        )
        quiet, error = (
            ("at rest", "force error at rest")
            if s.kinds is not None
            else ("without sustained bouncing", "final force error")
        )
        if not s.quiet:
            return f"{head}\n{s.describe()}; no run {quiet}"
        median = s.quantile(0.5)
        lo, hi = (estimate_text(x, s.exact, "") for x in (median.low, median.high))
        return (
            f"{head}\n{s.describe()}; median {error} "
            f"{estimate_text(median.value, s.exact, '')} N ({lo} to {hi} N, over {s.quiet} runs "
            f"{quiet})"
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

    Parameters
    ----------
    failure : ChunkFailure
        The failure of :func:`forcepos.parallel.map_chunks`: its ``failed`` and ``results``.
    runs, partial
        As the attributes.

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
def _run_chunk(controller, columns: dict, common: dict, t_limit: float | None = None) -> dict:
    """One chunk of runs (a module-level function: pickled to processes and Dask workers);
    with ``t_limit``, each run classified (:func:`classified_columns`)."""
    batch = simulate_batch(controller, **columns, **common)
    out = {k: np.asarray(v) for k, v in batch.summary().items()}
    if t_limit is not None:
        out.update(classified_columns(batch, t_limit))
    return out


def classified_columns(batch, t_limit: float = T_LIMIT) -> dict:
    """Each run of ``batch`` classified (:func:`forcepos.classify`, ``until="rest"``): the
    columns ``kind``, ``kind_exact``, ``rest_force_error`` (N: the rest point's contact force
    less the expected steady force of eqs. (19)-(24); a rest not yet proved at ``t_limit``,
    the run's last sample; NaN for a run not at rest),
    ``last_event`` (s: the run's last contact event up to its decision, exact; NaN without
    contact), and
    ``bouncing`` (not at rest), which replaces the window test (kept as
    ``bouncing_last_second``).

    Parameters
    ----------
    batch : forcepos.BatchResult
        The runs (:func:`forcepos.simulate_batch`).
    t_limit : float
        Simulated time (s) up to which a run is continued to decide it.
    """
    n = len(batch)
    kind = np.empty(n, dtype=object)
    exact = np.zeros(n, dtype=bool)
    rest_error = np.full(n, math.nan)
    last_event = np.full(n, math.nan)
    expected = np.asarray(batch.expected_force, dtype=float)
    final = np.asarray(batch.final_force_error, dtype=float)
    for i in range(n):
        run = batch[i]
        c = classify(run, t_limit=max(t_limit, run.t_end), until="rest")
        kind[i], exact[i], last_event[i] = c.kind, c.exact, c.last_event
        if c.kind == "at rest in contact" and c.state is not None:
            x_e = c.state[run.state_names.index("x_e")]
            rest_error[i] = run.k_E * max(0.0, x_e - run.x_E) - expected[i]
        elif c.kind == "at rest in contact":  # not proved: the run's last sample, kind_exact off
            rest_error[i] = final[i]
        elif c.kind == "at rest off the barrier":
            rest_error[i] = -expected[i]
    at_rest = np.array([k.startswith("at rest") for k in kind], dtype=bool)
    return {
        "kind": kind.astype(str),
        "kind_exact": exact,
        "rest_force_error": rest_error,
        "last_event": last_event,
        "bouncing_last_second": np.asarray(batch.bouncing),
        "bouncing": ~at_rest,
    }


def _scenario_values(scenario) -> dict:
    if scenario is None:
        return {}
    if not isinstance(scenario, Mapping):
        raise ValueError(
            "scenario must be a forcepos.study.paper.Scenario, a mapping with keys "
            f"{', '.join(SCENARIO)} (and T, t_end, x0), or None; got "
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
    for which, v in (("lo", lo), ("hi", hi)):  # the envelope, as for a value of one run
        check_setting(name, v, label=f"{name} range {which}")
    return lo, hi


def _draw(rng: np.random.Generator, name: str, lo: float, hi: float, n: int) -> np.ndarray:
    """``n`` draws of ``name`` in ``[lo, hi]``: log-uniform for :data:`LOG_UNIFORM`, else uniform."""
    u = rng.random(n)
    if name in LOG_UNIFORM:
        x = lo * (hi / lo) ** u  # log-uniform: log x uniform in [log lo, log hi]
    else:
        x = lo + (hi - lo) * u
    return np.clip(x, lo, hi)  # rounding never takes a draw outside the range


def monte_carlo(
    controller,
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
    progress=True,
    classify: bool = False,
    t_limit: float = T_LIMIT,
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
    controller : PositionController
    scenario : forcepos.study.paper.Scenario or mapping, optional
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
        Sampling period (s); default the scenario's, or ``None`` (the continuous-time
        controller) without one.
    t_end : float, optional
        Duration of each run (s); default the scenario's. Without ``classify``, sustained
        bouncing is judged over its last second (a window test: a late transient and a limit
        cycle look alike).
    x0 : array_like, shape (4,), optional
        Initial plant state; default the scenario's.
    executor : None, "processes" or concurrent.futures.Executor
        Where the chunks run (:func:`forcepos.parallel.resolve_executor`): here, a process
        pool, or e.g. a Dask cluster's ``Client(...).get_executor()``. With an executor each
        chunk steps its runs on one thread (the parallelism is the executor's).
    chunk_size : int, optional
        Runs per chunk (default 100).
    progress : bool or callable
        A tqdm progress bar over the runs; ``False`` silences it; a callable is called as
        ``progress(done, n)`` after each chunk instead (:func:`forcepos.parallel.map_chunks`).
    classify : bool
        Classify each run exactly (:func:`forcepos.classify` with ``until="rest"``, continued
        up to ``t_limit``): ``bouncing`` is then "not at rest" (a limit cycle, chaos, growth, or
        provably never at rest), the force-error quantiles are over the runs at rest, each at
        its rest point (exact, not a snapshot at ``t_end``), and ``≈`` marks only numbers a
        run's unproved kind leaves open (:func:`classified_columns`). Costs about 10 ms a run at
        rest, more for the runs continued.
    t_limit : float
        With ``classify``: the simulated time (s) up to which a run is continued.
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
    >>> from forcepos.study import paper
    >>> from forcepos.montecarlo import monte_carlo
    >>> mc = monte_carlo(paper.controller(2), paper.FIG9, n=20, seed=1, k_E=(1e4, 1e6),
    ...                  t_end=3.0, progress=False)
    >>> mc.table.shape[0], mc.drawn
    (20, ('k_E',))
    """
    check_controller(controller)
    n = check_integer("n", n, minimum=1, maximum=MAX_RUNS)
    seed = check_integer("seed", seed, minimum=0)
    if not isinstance(classify, (bool, np.bool_)):
        raise ValueError(f"classify must be True or False; got {classify!r}")
    t_limit = check_real("t_limit", t_limit)
    if not t_limit > 0:
        raise ValueError(f"t_limit must be > 0 s; got {t_limit!r}")
    check_loop_options(options)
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
            columns[name] = check_setting(name, value)
        else:
            columns[name] = _per_run(name, value, n)
    for name, value in options.items():
        if np.ndim(value) > 0 and not isinstance(value, str):
            options[name] = _per_run(name, value, n)
    T = base.get("T") if T is None else T
    T, _ = check_period(T)
    t_end = base.get("t_end") if t_end is None else t_end
    if t_end is None:
        raise ValueError("t_end is needed: give it, or a scenario that has it")
    x0 = base.get("x0") if x0 is None else x0
    if x0 is not None:  # one initial state for every run
        x0 = check_plant_state("x0", x0)
    # everything the chunks' batches check, checked here for every run before the first chunk
    _, _, _, x0_checked, first, samples = check_batch(
        Loop(controller, k_E=0.0, T=T), t_end=t_end, x0=x0, **columns, **options
    )
    x0 = x0 if x0 is None else x0_checked
    common = {"T": T, "t_end": t_end, "x0": x0}
    if executor is not None:
        common["workers"] = 1
    most = max_batch_runs(samples, len(first.hybrid().names))  # runs one batch holds in memory
    if chunk_size is None:
        chunk_size = min(_DEFAULT_CHUNK, most)
    else:
        chunk_size = check_integer("chunk_size", chunk_size, minimum=1)
        if chunk_size > most:
            raise ValueError(
                f"chunk_size = {chunk_size} runs of {samples} samples do not fit in one batch's "
                f"memory; at most {most} per chunk here"
            )
    per_run = {**{k: v for k, v in columns.items() if np.ndim(v)}, **options}
    fixed = {k: v for k, v in columns.items() if not np.ndim(v)}
    ranges = chunk_ranges(n, chunk_size)
    # each chunk: the fixed values and its slice of the per-run ones
    chunks = [
        (
            controller,
            {**fixed, **{k: (v[a:b] if np.ndim(v) else v) for k, v in per_run.items()}},
            common,
            t_limit if classify else None,
        )
        for a, b in ranges
    ]
    settings = {"T": T, "t_end": t_end, "x0": x0, **fixed}
    if classify:
        settings["t_limit"] = max(t_limit, t_end)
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
    """One value per run, each checked as a run checks it (:func:`forcepos.options.check_settings`)."""
    try:
        shape = np.shape(value)
    except ValueError:  # ragged nested sequences
        shape = "ragged"
    if len(shape) != 1 or shape == "ragged":
        raise ValueError(
            f"{name} must be a number, a range (lo, hi) or an array of shape (n,); got shape "
            f"{shape}"
        )
    arr = np.asarray(check_settings(name, value))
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

    def describe(self) -> str:
        """One line: the grid (m/N, N/m), the runs per cell, the range of the bouncing
        probability and the cells whose loop is unstable in contact."""
        F, E = self.p.shape
        worst = np.unravel_index(int(np.argmax(self.p)), self.p.shape)
        return (
            f"P(sustained bouncing) on {F} x {E} cells (k_f {self.k_f.min():.4g} to "
            f"{self.k_f.max():.4g} m/N, k_E {self.k_E.min():.4g} to {self.k_E.max():.4g} N/m), "
            f"{self.n} runs each: {self.p.min():.3f} to {self.p.max():.3f} (highest at "
            f"k_f = {self.k_f[worst[0]]:.4g} m/N, k_E = {self.k_E[worst[1]]:.4g} N/m); "
            f"{int(np.count_nonzero(~self.stable))} cells unstable in contact"
        )


def bouncing_map(
    controller,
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
    controller : PositionController
    scenario : forcepos.study.paper.Scenario or mapping, optional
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
        controller,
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

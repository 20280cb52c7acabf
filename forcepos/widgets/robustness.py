"""The robustness explorer: Monte Carlo runs over uncertain barriers, the bouncing probability and the force-error histogram live."""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass

import ipywidgets as widgets

from .. import plots
from .._checks import check_integer
from ..montecarlo import MonteCarloResult, estimate_text, monte_carlo
from ..shortcuts import stability
from ..study import paper
from .base import Explorer, State, labelled_log_ticks, progress_bar
from .controls import (
    CONTROL_STYLE,
    K_F_RANGE,
    check_range,
    control_label,
    dropdown,
    linear_slider,
    log_slider,
    loop_text,
)

__all__ = [
    "RobustnessExplorer",
    "K_E_UNCERTAINTY_RANGE",
    "X_E_SPREAD_RANGE",
    "N_RANGE",
    "settled_view",
    "outcomes_exact",
    "bouncing_text",
    "force_mN",
    "interval_mN",
]

#: Range of the sliders bounding the uncertain barrier stiffness ``k_E`` (N/m).
K_E_UNCERTAINTY_RANGE = (1e2, 1e8)
#: Range of the slider of the barrier's uncertainty ``x_E +- spread`` (m; the slider shows mm).
X_E_SPREAD_RANGE = (0.0, 5e-3)
#: Range of the runs slider.
N_RANGE = (10, 1000)
#: Range of the run-length slider (s).
RUN_RANGE = (3.0, 30.0)

_CACHED_SETTINGS = 16
#: The force error's resolution (mN) in the readout and on the histogram's axis: 1e-6 N, as
#: :func:`forcepos.montecarlo.format_force` (a settled run's 1e-14 N is rounding).
FORCE_RESOLUTION_MN = 1e-3


@dataclass(kw_only=True)
class _RobustnessState(State):
    pole_set: int
    k_E_range: tuple
    x_E_spread: float
    n: int
    t_end: float
    swapped: bool = False
    result: MonteCarloResult | None = None


class RobustnessExplorer(Explorer):
    """Monte Carlo runs of the combined loop over an uncertain barrier, its histograms live.

    Each setting runs ``n`` exact simulations of the report's combined scenario (Figs. 8-10:
    ``x_d = 0.202 m``, ``f_d = 0``, 10 ms) with ``k_E`` drawn log-uniformly in
    ``[k_E low, k_E high]`` and ``x_E`` uniformly in ``0.2 m +- spread``
    (:func:`forcepos.montecarlo.monte_carlo`, seed ``seed``). Left: the final force error of
    the runs that stopped bouncing, with its 5/50/95 % quantiles; right: the runs by ``k_E``,
    those still bouncing in the last second in red. The readout gives the probability of
    sustained bouncing with its Wilson 95 % interval, the quantiles with their order-statistic
    intervals, and the bound of the loop in contact at the stiffest barrier.

    Results are cached by setting; the first ``m`` runs of a Monte Carlo are those of ``n =
    m`` (one seeded stream per parameter), so lowering ``n`` is instant. The sliders update on
    release (a setting of 1,000 runs takes seconds).

    Parameters
    ----------
    pole_set : {1, 2}
        The report's pole set of ``Gp(s)``.
    k_f : float
        Force-feedback gain (m/N), in :data:`K_F_RANGE`.
    k_E_range : (float, float)
        Bounds of the barrier stiffness (N/m), in :data:`K_E_UNCERTAINTY_RANGE`.
    x_E_spread : float
        Half-width of the barrier location's uncertainty (m), in :data:`X_E_SPREAD_RANGE`.
    n : int
        Runs, in :data:`N_RANGE`.
    t_end : float
        Length of each run (s), in :data:`RUN_RANGE`.
    seed : int
    figsize : (float, float)
        Inches.

    Notes
    -----
    See :class:`Explorer` for the attributes. ``controls``: ``pole_set``, ``k_f``,
    ``k_E_low``, ``k_E_high``, ``x_E_spread`` (mm), ``n``, ``t_end``. ``state.result`` is the
    :class:`~forcepos.montecarlo.MonteCarloResult` shown. ``artists``: ``"force_error"``
    (:class:`~forcepos.plots.ForceErrorArtists`) and ``"stiffness"``
    (:class:`~forcepos.plots.StiffnessArtists`). Readout spans: ``fp-p-bouncing``,
    ``fp-quantiles``, ``fp-unstable`` besides the common ones.
    """

    _state_type = _RobustnessState

    def __init__(
        self,
        pole_set: int = 1,
        *,
        k_f: float = 0.02,
        k_E_range=(1e4, 1e7),
        x_E_spread: float = 1e-3,
        n: int = 200,
        t_end: float = 10.0,
        seed: int = 8,
        figsize=(9.6, 4.2),
    ):
        super().__init__(paper.PLANT)
        if pole_set not in paper.POLE_SETS or isinstance(pole_set, bool):
            raise ValueError(f"pole_set must be 1 or 2; got {pole_set!r}")
        k_f = check_range("k_f", k_f, *K_F_RANGE, "m/N")
        lo, hi = (check_range("k_E_range", v, *K_E_UNCERTAINTY_RANGE, "N/m") for v in k_E_range)
        x_E_spread = check_range("x_E_spread", x_E_spread, *X_E_SPREAD_RANGE, "m")
        n = check_integer("n", n, minimum=N_RANGE[0])
        if n > N_RANGE[1]:
            raise ValueError(f"n must be an integer in [{N_RANGE[0]}, {N_RANGE[1]}]; got {n}")
        if lo > hi:
            raise ValueError(f"k_E_range must have low <= high (N/m); got ({lo!r}, {hi!r})")
        t_end = check_range("t_end", t_end, *RUN_RANGE, "s")
        self.seed = check_integer("seed", seed)
        self.scenario = paper.FIG8
        self._runs: OrderedDict = OrderedDict()  # setting -> its largest Monte Carlo so far
        self.progress = progress_bar()

        c = self.controls
        c["pole_set"] = dropdown(
            "pole_set", [("set #1", 1), ("set #2", 2)], pole_set, "the report's pole sets of Gp(s)"
        )
        c["k_f"] = log_slider(
            "k_f", k_f, K_F_RANGE, "force-feedback gain k_f (m/N)", anchors=paper.K_F_VALUES
        )
        for key, value in (("k_E_low", lo), ("k_E_high", hi)):
            c[key] = log_slider(
                key,
                value,
                K_E_UNCERTAINTY_RANGE,
                f"{key.replace('_', ' ')}: bound of the barrier stiffness drawn log-uniformly (N/m)",
                anchors=(1e4, 1e7),
                fmt=".3g",
                step=0.1,
            )
        c["x_E_spread"] = linear_slider(
            "x_E_spread",
            round(x_E_spread * 1e3, 9),
            tuple(1e3 * v for v in X_E_SPREAD_RANGE),
            "mm",
            "the barrier lies uniformly within x_E = 0.2 m +- this (mm)",
            step=0.1,
            fmt=".1f",
        )
        c["n"] = widgets.IntSlider(
            value=n, min=N_RANGE[0], max=N_RANGE[1], step=10, tooltip="runs of the Monte Carlo"
        )
        c["t_end"] = linear_slider(
            "t_end", t_end, RUN_RANGE, "s", "length of each run (s)", step=1.0, fmt=".0f"
        )
        c["n"].description = control_label("n")
        c["n"].style = CONTROL_STYLE
        c["n"].layout.width = "320px"
        for control in c.values():
            if hasattr(control, "continuous_update"):
                control.continuous_update = False  # a setting is a batch of runs: on release

        self.figure, axes = plots.new_figure(1, 2, figsize=figsize)
        self.axes = tuple(axes)
        state = self._compute()
        self.artists = {
            "force_error": plots.plot_force_error_histogram(axes[0], state.result),
            "stiffness": plots.plot_bouncing_by_stiffness(axes[1], state.result),
        }
        axes[0].ticklabel_format(axis="x", useOffset=False)
        axes[0].set_title("force error of the runs stable in contact that stopped bouncing",
                          fontsize="medium")  # fmt: skip
        labelled_log_ticks(axes[1], x=(1.0, 3.0))
        for q, line in self.artists["force_error"].quantiles.items():
            line.set_label(f"{q:.0%} quantile")
        self._figure_legend(*self.axes)
        self._verdict = plots.add_verdict(self.figure, "\n")
        self._finish(state)

    # -- settings ------------------------------------------------------------------------------
    def _settings(self, cls=_RobustnessState, poles=None, **extra):
        c = self.controls
        pole_set = int(c["pole_set"].value)
        # k_E low slid above k_E high: the same range, its ends swapped (the readout says so)
        ends = (float(c["k_E_low"].value), float(c["k_E_high"].value))
        k_E_range = tuple(sorted(ends))
        return cls(
            tuple(paper.POLE_SETS[pole_set]) if poles is None else poles,
            k_E_range[1],  # the stiffest barrier: where the bound is tightest
            float(c["k_f"].value),
            paper.T,
            pole_set=pole_set,
            k_E_range=k_E_range,
            x_E_spread=float(c["x_E_spread"].value) * 1e-3,
            n=int(c["n"].value),
            t_end=float(c["t_end"].value),
            swapped=ends[0] > ends[1],
            **extra,
        )

    def _preset_values(self, name, value) -> dict:
        """No presets to load: ``pole_set`` selects the report's design itself."""
        return {}

    def _sync_controls(self):
        """Nothing to keep in step: every control is independent."""

    def _controls_box(self):
        c = self.controls
        return widgets.HBox(
            [
                widgets.VBox([c["pole_set"], c["k_f"], c["n"], c["t_end"]]),
                widgets.VBox([c["k_E_low"], c["k_E_high"], c["x_E_spread"]]),
            ],
            layout={"flex_flow": "row wrap"},
        )

    # -- computing -----------------------------------------------------------------------------
    @staticmethod
    def _run_key(st):
        return (st.pole_set, st.k_f, st.k_E_range, st.x_E_spread, st.t_end)

    def _expect_slow(self, key) -> bool:
        """A Monte Carlo not in the cache (nor a larger one of the same setting) is long."""
        st = self._settings()
        cached = self._runs.get(self._run_key(st))
        return cached is None or len(cached) < st.n

    def _monte_carlo(self, st) -> MonteCarloResult:
        """The runs of a setting; a cached larger ``n`` of the same setting gives its first ``n``."""
        key = self._run_key(st)
        cached = self._runs.get(key)
        if cached is not None and len(cached) >= st.n:
            self._runs.move_to_end(key)
            return cached.first(st.n) if len(cached) > st.n else cached
        spread, x_E = st.x_E_spread, self.scenario.x_E
        result = monte_carlo(
            st.ctl,
            self.scenario,
            n=st.n,
            seed=self.seed,
            k_f=st.k_f,
            k_E=st.k_E_range,
            x_E=(x_E - spread, x_E + spread),
            t_end=st.t_end,
            # up to 4 chunks of at least 100 runs: the explorer's bar moves between them, and a
            # batch stays large enough to run at nearly its one-batch speed
            chunk_size=max(100, -(-st.n // 4)),
            progress=self._progress_callback(f"{st.n} runs") or False,
        )
        self._runs[key] = result
        if len(self._runs) > _CACHED_SETTINGS:
            self._runs.popitem(last=False)
        return result

    def _compute(self, poles=None) -> _RobustnessState:
        st = self._settings(poles=poles)
        st.ctl, st.error = self._design(st.poles)
        if st.error is None:
            st.bound, st.bound_sampled = self._bounds(st.poles, st.ctl, st.k_E, st.T)
            st.verdict = stability(st.ctl, st.k_E, st.k_f, T=st.T)
            st.result = self._monte_carlo(st)
        return st

    def _current_g(self) -> float:
        return self._settings().g

    # -- drawing -------------------------------------------------------------------------------
    def _verdict_subject(self, st) -> str:
        return (
            f"pole set #{st.pole_set} at the range's stiffest barrier: "
            f"{loop_text(st.k_E, st.k_f, st.T)}"
        )

    def _render(self, st: _RobustnessState):
        lo, hi = st.k_E_range
        head = (
            f"set #{st.pole_set}, k_f = {st.k_f:.4g} m/N, k_E {lo:.3g} to {hi:.3g} N/m, "
            f"x_E = 0.2 m ± {st.x_E_spread * 1e3:.2g} mm; {st.n} runs of {st.t_end:g} s"
        )
        if st.error:
            self._show_failure(st.error, head)
            return
        plots.set_stale(self._stale_artists(), False)
        result = st.result
        settled = settled_view(result)
        plots.update_force_error_histogram(self.artists["force_error"], settled)
        ax = self.artists["force_error"].ax
        lo_x, hi_x = ax.get_xlim()
        if hi_x - lo_x < 2 * FORCE_RESOLUTION_MN:  # no axis finer than the readout's 1e-3 mN
            mid = 0.5 * (lo_x + hi_x)
            ax.set_xlim(mid - FORCE_RESOLUTION_MN, mid + FORCE_RESOLUTION_MN)
        plots.update_bouncing_by_stiffness(self.artists["stiffness"], result)
        self._figure_legend(*self.axes)  # the quantile lines listed only where drawn
        s, q = result.summary, settled.summary
        exact = outcomes_exact(result.table)
        unstable_quiet = s.quiet - q.quiet  # runs unstable in contact without late bouncing
        self.artists["force_error"].empty.set_text(
            "no run stable in contact stopped bouncing"
            if s.unstable
            else "every run still bouncing"
        )
        low, high = s.p_bouncing_ci
        bouncing = bouncing_text(s, exact)
        self._say(head, bouncing, ok=True if high < 0.05 else False if low > 0.5 else None)
        if q.quiet:
            quantiles = "; ".join(
                f"{e.q:.0%}: {force_mN(e.value, exact)} ({interval_mN(e, q.quiet, exact)})"
                for e in q.force_error
            )
        else:
            quantiles = "none: no run is stable in contact and stopped bouncing"
        label = f"final force error, {q.quiet} runs stable in contact that stopped bouncing"
        if unstable_quiet:
            label += (
                f" ({unstable_quiet} runs unstable in contact left out: no steady force to "
                "compare with)"
            )
        rows = [*self._bound_rows(st)]
        if st.swapped:
            rows.append(
                (
                    "k_E range",
                    f"k_E low is above k_E high: the runs draw k_E in [{lo:.3g}, {hi:.3g}] N/m",
                    "fp-k-E-range",
                )
            )
        rows += [
            ("bouncing", bouncing, "fp-p-bouncing"),
            (label, quantiles, "fp-quantiles"),
            ("loop unstable in contact", f"{s.unstable} of {s.n} runs", "fp-unstable"),
        ]
        self._readout(st, rows)


def settled_view(result: MonteCarloResult) -> MonteCarloResult:
    """``result`` with the runs whose loop is unstable in contact counted as not completed: the
    sample of its force-error quantiles is then the runs stable in contact that stopped bouncing
    (an unstable loop's last sample is a snapshot of growing oscillation, not a steady error).

    Parameters
    ----------
    result : MonteCarloResult
    """
    t = result.table
    table = t.assign(completed=t["completed"] & t["stable"])
    return MonteCarloResult(table, drawn=result.drawn, seed=result.seed, settings=result.settings)


def outcomes_exact(table) -> bool:
    """Whether every run's bouncing outcome is reproducible to the run: no run that touched the
    barrier and neither diverged (a diverged run bounces whatever the rounding, one without
    contact never does; :func:`forcepos.montecarlo.chattering` for the others).

    Parameters
    ----------
    table : pandas.DataFrame
        :attr:`MonteCarloResult.table`.
    """
    return not bool(((table["contact_count"] > 0) & ~table["diverged"]).any())


def bouncing_text(s, exact: bool) -> str:
    """``"P(sustained bouncing) = 0.020 (95 % CI 0.007 to 0.057; 4 of 200 runs)"``, with ``≈``
    before the numbers only where the outcomes depend on rounding (:func:`outcomes_exact`).

    Parameters
    ----------
    s : MonteCarloSummary
    exact : bool
    """
    p, lo, hi = (estimate_text(x, exact, ".3f") for x in (s.p_bouncing, *s.p_bouncing_ci))
    k = estimate_text(s.bouncing, exact, "d")
    return f"P(sustained bouncing) = {p} (95 % CI {lo} to {hi}; {k} of {s.n} runs)"


def force_mN(x: float, exact: bool) -> str:
    """A force error given in N, shown in mN to 1e-3 mN and 2 significant digits (the
    histogram's unit), ``≈`` in front unless ``exact``.

    Parameters
    ----------
    x : float
        Force (N).
    exact : bool
    """
    text = f"{round(x * 1e3, 3) + 0.0:.2g} mN"  # to FORCE_RESOLUTION_MN
    return text if exact else f"≈{text}"


def interval_mN(est, m: int, exact: bool) -> str:
    """The 95 % interval of a quantile in mN; an end that ``m`` runs are too few to give is
    said in words, not as an infinity.

    Parameters
    ----------
    est : QuantileEstimate
    m : int
        The runs it is estimated from.
    exact : bool
    """
    lo, hi = est.low, est.high
    if math.isinf(lo) and math.isinf(hi):
        return f"{m} runs are too few for a 95 % interval"
    if math.isinf(lo):
        return f"95 % CI: at most {force_mN(hi, exact)}; too few runs for a lower end"
    if math.isinf(hi):
        return f"95 % CI: at least {force_mN(lo, exact)}; too few runs for an upper end"
    return f"95 % CI {force_mN(lo, exact)} to {force_mN(hi, exact)}"

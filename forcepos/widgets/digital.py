"""The digital-controller explorer: the speed/bound trade-off map at k_E, T and delay, the best design for a settling-time spec, its responses and verdicts."""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import ipywidgets as widgets
import numpy as np

from .. import plots, search
from ..controller import ControllerPeriodWarning
from ..plant import Plant
from ..shortcuts import force_gain_bound, simulate, stability
from ..simulation import SETTLE_WINDOW
from ..study import paper
from .base import (
    Explorer,
    Memo,
    State,
    certified_bound,
    labelled_log_ticks,
    progress_bar,
)
from .controls import (
    CONTROL_STYLE,
    check_range,
    control_label,
    dropdown,
    linear_slider,
    log_slider,
    loop_text,
    pole_text,
    run_length,
    sampling_text,
)

__all__ = ["DigitalExplorer", "SETTLING_RANGE", "DAMPING_RANGE", "DELAY_RANGE"]

#: Range of the settling-time spec slider (s).
SETTLING_RANGE = (0.2, 10.0)
#: Range of the complex pair's damping slider (dimensionless).
DAMPING_RANGE = (0.3, 0.95)
#: Range of the delay slider (whole samples).
DELAY_RANGE = (0, 3)
#: The explorer's map: real family on 8 bandwidths x 4 spreads, the complex family on 8 x 2.
MAP_BANDWIDTHS = np.geomspace(1.0, 100.0, 8)
MAP_SPREADS = np.geomspace(1.5, 30.0, 4)
COMPLEX_SPREADS = np.geomspace(1.5, 30.0, 2)
#: The contact run the explorer shows: Fig. 8's approach (x_E = 0.2 m, x_d = 0.202 m) for 3 s
#: (rounded to a whole number of sampling periods, :func:`~forcepos.widgets.run_length`).
RUN = {"x_E": 0.2, "x_d": 0.202, "f_d": 0.0, "t_end": 3.0}


@dataclass
class _DigitalState(State):
    delay: int = 0
    settling_spec: float = 1.5
    domain: str = "continuous"
    damping: float | None = None
    tmap: object = None
    cmap: object = None
    step: object = None
    response: tuple = field(default=None, repr=False)
    run: object = field(default=None, repr=False)
    #: ``(t, f_e)`` of the run from its exact trajectory between samples (drawn)
    trace: tuple = field(default=None, repr=False)


def _exact_trace(run) -> tuple:
    """``(t, f_e)`` of a run at 10 points a sample and every contact instant, from the exact
    trajectory between samples (:meth:`SimulationResult.dense`): the peaks drawn are the run's."""
    t, _, f_e = run.dense(run.dense_points_per_sample(10))
    return t, f_e


def _widen_to(ax, x, y):
    """Widen a log-log axes' limits to hold the finite positive points ``(x, y)``."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    good = np.isfinite(x) & np.isfinite(y) & (x > 0) & (y > 0)
    if good.any():
        (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
        ax.set_xlim(min(x0, x[good].min() / 1.3), max(x1, x[good].max() * 1.3))
        ax.set_ylim(min(y0, y[good].min() / 1.5), max(y1, y[good].max() * 1.5))


class DigitalExplorer(Explorer):
    """The controller as it runs on a computer: trade-off map, best design for a spec, its responses.

    Three panels: the map of 2 % settling time (free-motion step) against the force-loop bound
    ``max k_f k_E`` over the real pole family of :func:`forcepos.search.pole_family` (and,
    with ``complex pair`` ticked, the family whose two slowest poles are a pair of the chosen
    damping) at the current ``k_E``, ``T``, delay and design domain, with its Pareto front and
    the paper's two sets; the free-motion step of the chosen design (the highest bound on the
    map that settles within the spec) against pole set #1; and the contact run of Fig. 8's
    approach at the current ``k_f``. The map is cached per (``k_E``, ``T``, delay, integrator,
    domain) and the complex family also per damping: moving ``k_f`` or the spec reuses it.

    Parameters
    ----------
    k_E : float
        Barrier stiffness (N/m).
    k_f : float
        Force-feedback gain (m/N) of the contact run and verdict.
    T : float or None
        Sampling period (s); ``None`` for the continuous controller.
    delay : int
        Samples of delay (0 to 3).
    settling_time : float
        The spec (s).
    domain : {"continuous", "discrete"}
        How the designs are made (:func:`forcepos.search.design`).
    damping : float or None
        Damping of the complex family (``None``: real poles only).
    plant : Plant
    figsize : (float, float)

    Notes
    -----
    ``controls``: ``k_E``, ``k_f``, ``T``, ``continuous``, ``integrator``, ``delay``,
    ``settling`` (s), ``domain``, ``complex`` (checkbox) and ``damping``. ``state``: the maps
    (``tmap``, ``cmap``), the chosen ``poles``, ``ctl``, ``step`` (its
    :class:`~forcepos.search.StepPerformance`), ``bound``, ``bound_sampled`` (with the delay),
    ``verdict`` (in contact at ``k_f``) and ``run``.
    """

    _state_type = _DigitalState

    def __init__(
        self,
        *,
        k_E: float = 1e5,
        k_f: float = 0.02,
        T: float | None = paper.T,
        delay: int = 0,
        settling_time: float = 1.2,
        domain: str = "continuous",
        damping: float | None = None,
        plant: Plant = paper.PLANT,
        figsize=(9.8, 5.6),
    ):
        super().__init__(plant)
        self._add_gain_controls(k_E, k_f, T)
        c = self.controls
        c["delay"] = widgets.IntSlider(
            value=int(check_range("delay", delay, *DELAY_RANGE, "samples")),
            min=DELAY_RANGE[0],
            max=DELAY_RANGE[1],
            description=control_label("delay"),
            tooltip="whole samples between reading the state and applying the command",
            style=CONTROL_STYLE,
            layout={"width": "320px"},
        )
        c["settling"] = log_slider(
            "settling",
            check_range("settling_time", settling_time, *SETTLING_RANGE, "s"),
            SETTLING_RANGE,
            "settling-time spec (s): 2 % band of the free-motion step",
            anchors=[1.0],
            fmt=".3g",
            step=0.02,
        )
        c["domain"] = dropdown(
            "domain",
            [("continuous design", "continuous"), ("discrete design", "discrete")],
            search.check_domain(domain),
            "pole placement of the continuous loop (eqs. 7-10) or of the sampled loop",
        )
        c["complex"] = widgets.Checkbox(
            value=damping is not None, description="complex pair", indent=False
        )
        c["damping"] = linear_slider(
            "damping",
            0.7 if damping is None else damping,
            DAMPING_RANGE,
            "",
            "damping ratio of the complex pair replacing the two slowest poles",
            step=0.05,
            fmt=".2f",
        )
        c["damping"].description = "damping ζ"
        self._maps = Memo(32)
        self._map_steps: dict = {}  # a map per (T, delay, integrator, domain, damping): its steps
        self._steps = Memo(128)
        self._runs = Memo(64)
        self._traces = Memo(64)  # the drawn contact force of each run, beside it
        self._sampled = Memo(128)
        self._reference = Memo(32)
        self.progress = progress_bar()

        # the map on the left, the step over the contact run on the right: 980 px wide
        ax_map, ax_step, ax_run = self._tall_left_figure(figsize, (1.25, 1.0))
        self.axes = (ax_map, ax_step, ax_run)
        state = self._compute()
        seed = state
        if state.error:
            seed = self._compute(settling=SETTLING_RANGE[1])
        self.artists = {
            "map": plots.plot_tradeoff_map(
                ax_map, seed.tmap, marks=self._marks(seed), spec=seed.settling_spec, colorbar=True
            ),
            "complex": ax_map.scatter(
                [], [], marker="^", s=16, color="tab:purple", label="complex pair"
            ),
            "steps": plots.plot_steps(ax_step, self._responses(seed)),
            "run": ax_run.plot([], [], lw=0.8)[0],
        }
        self.artists["map"].spec.set_label("spec t_s")
        self._step_legend()
        labelled_log_ticks(ax_map, x=(1.0, 2.0, 5.0), y=(1.0, 3.0))
        # every marker in the legend, below the map (outside the data)
        ax_map.legend(fontsize="x-small", loc="upper center", bbox_to_anchor=(0.5, -0.12), ncols=3)
        ax_run.set(xlabel="t (s)", ylabel="f_e (N)", xlim=(0, RUN["t_end"]))
        self._verdict = plots.add_verdict(self.figure, "\n")
        self._finish(state)

    # -- inputs --------------------------------------------------------------------------------
    def _settings(self, cls=State, poles=None, **extra):
        c = self.controls
        T = self.T()
        return cls(
            poles,
            float(c["k_E"].value),
            float(c["k_f"].value),
            T,
            integrator="forward" if T is None else self.integrator(),
            **extra,
        )

    def _current_g(self) -> float:
        return float(self.controls["k_f"].value) * float(self.controls["k_E"].value)

    def _sync_controls(self):
        super()._sync_controls()
        self.controls["delay"].disabled = bool(self.controls["continuous"].value)
        self.controls["damping"].disabled = not self.controls["complex"].value

    def _controls_box(self):
        c = self.controls
        left = [c[n] for n in ("k_E", "k_f", "T", "delay", "settling")]
        right = [c[n] for n in ("continuous", "integrator", "domain", "complex", "damping")]
        return widgets.HBox([widgets.VBox(left), widgets.VBox(right)])

    # -- computing -----------------------------------------------------------------------------
    def _map_keys(self):
        """The cache keys of the maps the controls' setting shows."""
        c = self.controls
        T = self.T()
        integrator = "forward" if T is None else self.integrator()
        delay = 0 if T is None else int(c["delay"].value)
        head = (float(c["k_E"].value), T, delay, integrator, str(c["domain"].value))
        keys = [(*head, None)]
        if c["complex"].value:
            keys.append((*head, float(c["damping"].value)))
        return keys

    def _expect_slow(self, key) -> bool:
        """A map not in the cache is long (the analog integrator's: one bound scan a design)."""
        if self.controls["domain"].value == "discrete" and self.T() is None:
            return False
        return any(k not in self._maps for k in self._map_keys())

    def _map(self, k_E, T, delay, integrator, domain, damping=None):
        """The map (real family, or the complex one at ``damping``), cached."""
        spreads = MAP_SPREADS if damping is None else COMPLEX_SPREADS
        steps = (T, delay, integrator, domain, damping)  # what the step performances depend on

        def compute():
            reuse = self._map_steps.get(steps)
            family = "real" if damping is None else f"complex ζ = {damping:.2f}"
            tmap = search.tradeoff_map(
                self.plant, k_E, bandwidths=MAP_BANDWIDTHS, spreads=spreads, damping=damping,
                T=T, delay=delay, integrator=integrator, domain=domain, reuse=reuse,
                progress=self._progress_callback(f"map, {family}"),
            )  # fmt: skip
            self._map_steps[steps] = tmap
            return tmap

        return self._maps.get((k_E, *steps), compute)

    def _compute(self, poles=None, settling=None) -> _DigitalState:
        c = self.controls
        st = self._settings(self._state_type)
        st.delay = 0 if st.T is None else int(c["delay"].value)
        st.settling_spec = float(c["settling"].value) if settling is None else settling
        st.domain = str(c["domain"].value)
        st.damping = float(c["damping"].value) if c["complex"].value else None
        run_kw = (st.T, st.delay, st.integrator, st.domain)
        if st.domain == "discrete" and st.T is None:
            st.error = "a discrete design needs a sampling period: untick 'continuous'"
            return st
        try:
            st.tmap = self._map(st.k_E, *run_kw)
            if st.damping is not None:
                st.cmap = self._map(st.k_E, *run_kw, st.damping)
        except ValueError as err:
            st.error = str(err)
            return st
        best = [(m, m.best(st.settling_spec)) for m in (st.tmap, st.cmap) if m is not None]
        best = [(m, i) for m, i in best if i is not None]
        if not best:
            st.error = (
                f"no pole set of the map settles within {st.settling_spec:.3g} s with a positive "
                "bound: relax the spec"
            )
            return st
        m, i = max(best, key=lambda mi: mi[0].g_max[mi[1]])
        st.poles = tuple(complex(p) for p in m.poles[i])
        st.ctl = search.design(self.plant, m.poles[i], domain=st.domain, T=st.T)
        st.step = self._steps.get((st.poles, *run_kw), lambda: self._step(st))
        st.bound = self._bound_memo.get(
            (st.poles, st.domain, st.T, st.k_E), lambda: self._continuous_bound(st)
        )
        if st.T is not None:
            st.bound_sampled = self._sampled.get(
                (st.poles, st.k_E, *run_kw),
                lambda: certified_bound(
                    lambda: force_gain_bound(
                        st.ctl, st.k_E, T=st.T, integrator=st.integrator, delay=st.delay
                    ),
                    st.k_E,
                    st.T,
                ),
            )
        extra = {} if st.T is None else {"delay": st.delay}
        st.verdict = stability(st.ctl, st.k_E, st.k_f, T=st.T, integrator=st.integrator, **extra)
        st.response = self._responses(st)
        run_key = (st.poles, st.k_E, st.k_f, *run_kw)
        st.run = self._runs.get(
            run_key,
            lambda: simulate(
                st.ctl,
                k_E=st.k_E,
                k_f=st.k_f,
                T=st.T,
                integrator=st.integrator,
                **extra,
                **{**RUN, "t_end": run_length(RUN["t_end"], st.T)},
            ),  # fmt: skip
        )
        st.trace = self._traces.get(run_key, lambda: _exact_trace(st.run))
        return st

    @staticmethod
    def _continuous_bound(st):
        """The chosen design's bound run as a continuous controller (a discrete design too:
        for the comparison, without the period warning)."""
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ControllerPeriodWarning)
            return certified_bound(lambda: force_gain_bound(st.ctl, st.k_E), st.k_E, None)

    def _step(self, st):
        perf = search.step_performance(st.ctl, T=st.T, delay=st.delay, integrator=st.integrator)
        t, y = search.step_response(st.ctl, T=st.T, delay=st.delay, integrator=st.integrator)
        return perf, t, y

    def _marks(self, st):
        """The paper's sets on the map: their settling time at this T and delay, their bound."""
        marks = []
        for s, marker in ((1, "*"), (2, "P")):
            perf, _, _, g = self._paper_set(s, st)
            marks.append((f"set #{s}", perf.settling_time, g, marker))
        return marks

    def _paper_set(self, s, st):
        def compute():
            ctl = paper.controller(s)
            kw = {"T": st.T, "integrator": st.integrator}
            if st.T is not None:
                kw["delay"] = st.delay
            perf = search.step_performance(ctl, **kw)
            t, y = search.step_response(ctl, **kw)
            bound = certified_bound(lambda: force_gain_bound(ctl, st.k_E, **kw), st.k_E, st.T)
            return perf, t, y, bound.g_max

        return self._reference.get((s, st.k_E, st.T, st.delay, st.integrator), compute)

    def _responses(self, st):
        perf, t, y = st.step
        _, t1, y1, _ = self._paper_set(1, st)
        chosen = f"chosen: t_s = {perf.settling_time:.3g} s, overshoot {100 * perf.overshoot:.2g} %"
        return [(chosen, t, y), ("pole set #1", t1, y1)]

    # -- drawing -------------------------------------------------------------------------------
    def _stale_artists(self):
        a = self.artists
        return [a["map"].points, a["map"].front, *a["steps"], a["run"]]

    def _render(self, st: _DigitalState):
        a = self.artists
        head = (
            f"k_E = {st.k_E:,.0f} N/m, k_f = {st.k_f:.4g} m/N, {sampling_text(st.T)}, delay "
            f"{st.delay}, {st.domain} design, spec t_s <= {st.settling_spec:.3g} s"
        )
        if st.error:
            # no chosen design for this setting: its ring and the complex family go, the rest fades
            a["map"].chosen.set_data([], [])
            a["complex"].set_offsets(np.empty((0, 2)))
            self._show_failure(st.error, head)
            return
        plots.set_stale(self._stale_artists(), False)
        perf = st.step[0]
        g_now = st.bound.g_max if st.bound_sampled is None else st.bound_sampled.g_max
        for mark, (_, ts, g, _) in zip(a["map"].marks, self._marks(st)):
            mark.set_data([ts], [g])
        plots.update_tradeoff_map(
            a["map"], st.tmap, chosen=(perf.settling_time, g_now), spec=st.settling_spec
        )
        if st.cmap is None:
            a["complex"].set_offsets(np.empty((0, 2)))
        else:
            g = np.where(st.cmap.g_max > 0, st.cmap.g_max, np.nan)
            a["complex"].set_offsets(np.column_stack([st.cmap.settling_time, g]))
            _widen_to(a["map"].ax, st.cmap.settling_time, g)
        a["map"].ax.set_title(f"trade-off at k_E = {st.k_E:,.0f} N/m", fontsize="small")
        plots.update_steps(a["steps"], st.response)
        self._step_legend()
        t, f_e = st.trace
        a["run"].set_data(t, f_e)
        ax = a["run"].axes
        top = float(np.max(f_e)) if np.all(np.isfinite(f_e)) else 1.0
        ax.set_ylim(-0.05 * max(top, 1e-3), 1.1 * max(top, 1e-3))
        ax.set_title(f"Fig. 8's approach at k_f = {st.k_f:.4g} m/N", fontsize="small")
        bouncing = st.run.bouncing_within()
        # green only if the loop in contact is stable and the run shown has stopped bouncing
        ok = False if not st.verdict.stable or st.run.diverged else (None if bouncing else True)
        run_text = st.run.message
        if bouncing and not st.run.diverged:
            run_text = (
                f"still bouncing at {st.run.t_end:g} s (contact made and broken in its last "
                f"{SETTLE_WINDOW:g} s; last contact event at {st.run.contact_times[-1]:.4g} s); "
                f"{st.run.message}"
            )
        self._say(f"{head}", f"chosen {self._poles_text(st.poles)}: {st.verdict.message}; "
                  f"run {'still bouncing' if bouncing else 'settled'}", ok=ok)  # fmt: skip
        rows = [
            ("chosen poles (1/s)", self._poles_text(st.poles), "fp-poles"),
            ("free-motion step", perf.describe(), "fp-step"),
            *self._bound_rows(st),
            ("contact run (Fig. 8's approach)", run_text, "fp-run"),
        ]
        if st.bound_sampled is not None and st.delay:
            rows.append(("delay", f"{st.delay} sample(s) in the sampled bound", "fp-delay"))
        self._readout(st, rows)
        if ok is None:  # the verdict's colour: stable in contact, but the run not settled
            self.readout.value = self.readout.value.replace(
                plots.VERDICT_COLORS[True], plots.VERDICT_COLORS[None]
            )

    def _verdict_subject(self, st) -> str:
        delay = f", delay {st.delay} sample(s)" if st.T is not None and st.delay else ""
        return f"chosen design {loop_text(st.k_E, st.k_f, st.T, st.integrator)}{delay}"

    def _step_legend(self):
        """The step panel's legend above its axes, outside the responses."""
        # its legend above the responses (outside them), in place of a title
        ax = self.artists["steps"][0].axes
        ax.set_title("")
        ax.legend(fontsize="x-small", loc="lower left", bbox_to_anchor=(0.0, 1.02), ncols=1,
                  borderaxespad=0.0, title="free-motion step", title_fontsize="x-small")  # fmt: skip

    @staticmethod
    def _poles_text(poles) -> str:
        return ", ".join(pole_text(p) for p in poles if complex(p).imag >= 0)

    def chosen_bound(self) -> float:
        """The bound of the chosen design as it runs (sampled with the delay, else continuous)."""
        st = self.state
        if st.error:
            return math.nan
        return st.bound.g_max if st.bound_sampled is None else st.bound_sampled.g_max

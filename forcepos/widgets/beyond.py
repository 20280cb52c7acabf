"""The explorer beyond the report (section IV): integral force action, residual force, wrist sensor, observer and actuator lag beside the report's controls."""

from __future__ import annotations

from dataclasses import dataclass, field

import ipywidgets as widgets
import numpy as np

from .. import plots
from .._checks import check_choice, check_integer
from ..analysis import BoundPrecisionError
from ..analysis.equilibria import contact_equilibrium, free_equilibrium
from ..analysis.verdict import loop_verdict
from ..loop import Loop
from ..options import SENSORS
from ..plant import Plant
from ..shortcuts import force_gain_bound, free_motion_force_bound, integral_region
from ..simulation import SimulationResult
from ..simulation.run import simulate_loop
from ..study import beyond, paper
from .base import Explorer, Memo, State, certified_bound
from .controls import (
    check_range,
    control_label,
    dropdown,
    linear_slider,
    log_slider,
    run_length,
    sampling_text,
)

__all__ = [
    "BeyondExplorer",
    "beyond_options",
    "K_I_RANGE",
    "F_RES_RANGE",
    "OBSERVER_SPEED_RANGE",
    "OBSERVER_RATIO_RANGE",
    "TAU_RANGE",
    "OBSERVER_CHOICES",
]

#: Range of the integral force gain slider ``k_i`` (m/(N s)); the ``integral`` box turns it off.
K_I_RANGE = (1e-4, 1.0)
#: Range of the residual force slider ``f_res`` (N).
F_RES_RANGE = (0.0, 20.0)
#: Range of the observer speed slider ``obs_a`` (1/s): poles ``-a (1, 1.2, 1.4, 1.6)``.
OBSERVER_SPEED_RANGE = (5.0, 2000.0)
#: Range of the observer model's stiffness slider ``obs_k_E``: the model's ``k_E`` over the
#: barrier's.
OBSERVER_RATIO_RANGE = (0.1, 10.0)
#: Range of the actuator lag slider ``tau`` (s), in steps of 1 ms; 0 is no lag. (A lag much
#: faster than 1 ms is a stiff part the exact simulation resolves in many sub-steps: 0.1 ms
#: costs about 100 times a 5 ms lag, too slow for a slider.)
TAU_RANGE = (0.0, 0.02)
#: The ``observer`` dropdown: none (every state measured) or one of
#: :data:`forcepos.study.beyond.OBSERVER_MODELS`.
OBSERVER_CHOICES = ("none", "switching", "contact model", "free-motion model")


def beyond_options(values, observer=None) -> dict:
    """The loop options (:data:`forcepos.loop.LOOP_OPTIONS`) the explorer's controls mean.

    Parameters
    ----------
    values : mapping
        Control name -> value: ``integral``, ``k_i``, ``f_res``, ``sensor``, ``observer``,
        ``obs_a``, ``obs_k_E``, ``tau`` and ``k_E`` (the browser tests read them from the
        kernel and recompute the readout with these options).
    observer : Observer, optional
        The observer these values mean, if already designed (it is not designed again).

    Returns
    -------
    dict
        ``k_i`` (0 unless ``integral``), ``f_res``, ``sensor``, ``actuator_lag`` and, unless
        ``observer`` is ``"none"``, the ``observer`` (:func:`forcepos.study.beyond.observer_for`).
    """
    options = {
        "k_i": float(values["k_i"]) if values["integral"] else 0.0,
        "f_res": float(values["f_res"]),
        "sensor": values["sensor"],
        "actuator_lag": float(values["tau"]),
    }
    model = values["observer"]
    if model != "none":
        if observer is None:
            ratio = None if model == "free-motion model" else float(values["obs_k_E"])
            observer = beyond.observer_for(
                model, float(values["obs_a"]), float(values["k_E"]), ratio=ratio
            )
        options["observer"] = observer
    return options


@dataclass(kw_only=True)
class _BeyondState(State):
    values: dict = field(default_factory=dict, repr=False)
    options: dict = field(default_factory=dict, repr=False)
    f_d: float = 0.0
    delta: float = 0.0
    region: object = None
    region_sampled: object = None
    k_i_bound: object = None
    region_error: str | None = None
    free_bound: object = None
    run: SimulationResult | None = None
    dense: tuple | None = field(default=None, repr=False)
    measured: np.ndarray | None = field(default=None, repr=False)
    rest: object = None
    rest_note: str = ""


class BeyondExplorer(Explorer):
    """The report's loop with what section IV leaves open: ``H = k_f + k_i/s``, ``f_res``, the wrist sensor, an observer, an actuator lag.

    Three panels: the exact ``(k_f, k_i)`` stability region of the loop in contact (of the
    controller shown: continuous, or sampled at ``T``; notebook 06 draws both; with the report's
    operating points and the current setting), and
    a run from the scenario's start (``x_e`` with the barrier and the predicted rest; the tip
    force and the force the loop measures, with the set point ``max(f_d, f_res)``). The readout
    has the bounds and verdict of the loop with every option, the largest stable ``k_i`` at
    this ``k_f``, the predicted rest state against the run's end, and with the wrist sensor
    its free-motion bound in ``k_f``.

    Parameters
    ----------
    scenario : forcepos.study.paper.Scenario
        Start, barrier location, pole set, ``k_E``, ``k_f``, ``T``, ``f_d``, ``x_d`` and
        duration (default Fig. 14: pole set #2, pure force control from rest on the barrier).
    k_i : float
        Integral force gain (m/(N s)), in :data:`K_I_RANGE`.
    integral : bool
        Whether ``H`` has the integral (``k_i`` is used).
    f_res : float
        Residual force (N), in :data:`F_RES_RANGE`.
    sensor : {"tip", "wrist"}
    observer : one of :data:`OBSERVER_CHOICES`
    observer_speed : float
        ``a`` (1/s) of the observer poles ``-a (1, 1.2, 1.4, 1.6)``.
    observer_ratio : float
        The observer model's ``k_E`` over the barrier's (1: matched).
    actuator_lag : float
        ``tau`` (s), in :data:`TAU_RANGE`.
    t_end : float, optional
        Duration (s); default the scenario's.
    plant : Plant
    max_points : int
        Most points of the dense output drawn.
    figsize : (float, float)
        Inches.

    Notes
    -----
    See :class:`Explorer` for the attributes. ``controls``: ``pole_set``, ``p1`` .. ``p5``,
    ``k_E``, ``k_f``, ``T``, ``continuous``, ``f_d``, ``delta``, ``integral``, ``k_i``,
    ``f_res``, ``sensor``, ``observer``, ``obs_a``, ``obs_k_E``, ``tau``. :func:`beyond_options`
    turns their values into the loop's options.
    """

    _state_type = _BeyondState

    def __init__(
        self,
        scenario: paper.Scenario = paper.FIG14,
        *,
        k_i: float = 0.05,
        integral: bool = True,
        f_res: float = 0.0,
        sensor: str = "tip",
        observer: str = "switching",
        observer_speed: float = 50.0,
        observer_ratio: float = 1.0,
        actuator_lag: float = 0.0,
        t_end: float | None = None,
        plant: Plant = paper.PLANT,
        max_points: int = 2000,
        figsize=(9.6, 5.2),
    ):
        super().__init__(plant)
        if not isinstance(scenario, paper.Scenario):
            raise ValueError(f"scenario must be a forcepos.study.paper.Scenario; got {scenario!r}")
        self.base = scenario
        self.duration = (
            scenario.t_end if t_end is None else check_range("t_end", t_end, 0.1, 60.0, "s")
        )
        self.max_points = check_integer("max_points", max_points, minimum=100)
        sc = scenario
        self._add_pole_controls(sc.pole_set)
        self._add_gain_controls(sc.k_E, sc.k_f, sc.T)
        c = self.controls
        self._add_set_point_controls(sc.f_d, sc.x_d - sc.x_E)
        c["integral"] = widgets.Checkbox(
            value=bool(integral),
            description=control_label("integral"),
            tooltip="integral force action H = k_f + k_i/s (section IV)",
            indent=False,
        )
        c["k_i"] = log_slider(
            "k_i",
            check_range("k_i", k_i, *K_I_RANGE, "m/(N s)"),
            K_I_RANGE,
            "integral force gain k_i (m/(N s))",
            anchors=[0.05, 0.1],  # the start and the Fig. 9 study (a grid through both)
        )
        c["f_res"] = linear_slider(
            "f_res",
            f_res,
            F_RES_RANGE,
            "N",
            "residual force f_res (N): the force set point is max(f_d, f_res)",
            step=0.1,
            fmt=".3g",
        )
        c["sensor"] = dropdown(
            "sensor",
            [(s, s) for s in SENSORS],
            check_choice("sensor", sensor, SENSORS),
            "what the force loop measures: the tip's f_e or the wrist's f_s = f_e + m_e x_e''",
        )
        c["observer"] = dropdown(
            "observer",
            [(o, o) for o in OBSERVER_CHOICES],
            check_choice("observer", observer, OBSERVER_CHOICES),
            "state estimation from x_r and the sensor deflection (none: every state measured)",
        )
        c["obs_a"] = log_slider(
            "obs_a",
            check_range("observer_speed", observer_speed, *OBSERVER_SPEED_RANGE, "1/s"),
            OBSERVER_SPEED_RANGE,
            "observer speed a (1/s): poles -a (1, 1.2, 1.4, 1.6)",
            anchors=[50.0, 100.0],
            fmt=".4g",
        )
        c["obs_k_E"] = log_slider(
            "obs_k_E",
            check_range("observer_ratio", observer_ratio, *OBSERVER_RATIO_RANGE, ""),
            OBSERVER_RATIO_RANGE,
            "the observer model's k_E over the barrier's (1: matched)",
            anchors=[0.5, 1.0, 2.0],
            fmt=".3g",
        )
        c["tau"] = linear_slider(
            "tau",
            actuator_lag,
            TAU_RANGE,
            "s",
            "actuator lag tau (s) between the commanded and the applied force",
            step=1e-3,
            fmt=".3f",
        )
        self._regions = Memo(32)
        self._k_i_bounds = Memo(64)
        self._observers = Memo(32)
        self._option_bounds = Memo(64)
        self._runs = Memo(16)

        ax_region, ax_x, ax_f = self._tall_left_figure(figsize, (1.0, 1.3))
        ax_f.sharex(ax_x)
        self.axes = (ax_region, ax_x, ax_f)
        state, seed = self._first_states()
        self.artists = {
            "region": plots.plot_integral_region(
                ax_region,
                self._region_labels(seed),
                current=(seed.k_f, seed.options.get("k_i", 0.0)),
                points=[(k, 0.0) for k in paper.K_F_VALUES],
            ),
            "run": plots.plot_run_and_rest(
                (ax_x, ax_f),
                seed.run,
                rest=None if seed.rest is None else seed.rest.x_e,
                f_set=max(seed.f_d, seed.options.get("f_res", 0.0)),
                measured=seed.measured,
                dense=seed.dense,
            ),
        }
        self._figure_legend(*self.axes)
        self._verdict = plots.add_verdict(self.figure, "\n")
        self._finish(state)

    # -- controls ----------------------------------------------------------------------------
    def _controls_box(self):
        c = self.controls
        box = super()._controls_box()
        names = ("integral", "k_i", "f_res", "sensor", "observer", "obs_a", "obs_k_E", "tau")
        return widgets.HBox([*box.children, widgets.VBox([c[n] for n in names])], layout=box.layout)

    def _sync_controls(self):
        super()._sync_controls()
        c = self.controls
        c["k_i"].disabled = not c["integral"].value
        off = c["observer"].value == "none"
        c["obs_a"].disabled = off
        c["obs_k_E"].disabled = off or c["observer"].value == "free-motion model"

    def values(self) -> dict:
        """Every control's value by name (what :func:`beyond_options` reads)."""
        return {name: w.value for name, w in self.controls.items()}

    # -- computing ---------------------------------------------------------------------------
    def _options(self, values):
        """``(options, key)``: the loop options and a hashable key of them (observer cached)."""
        names = ("integral", "k_i", "f_res", "sensor", "observer", "obs_a", "obs_k_E", "tau", "k_E")
        key = [values[n] for n in names]
        if not values["integral"]:  # what a setting does not use does not enter its key
            key[1] = None
        if values["observer"] == "none":
            key[5] = key[6] = None
        elif values["observer"] == "free-motion model":
            key[6] = None
        key = tuple(key)
        observer = None
        if values["observer"] != "none":
            observer = self._observers.get(
                key[4:7] + key[8:], lambda: beyond_options(values)["observer"]
            )
        return beyond_options(values, observer), key

    @staticmethod
    def _structure(options) -> dict:
        """The options that shape the loop's bounds and region (not ``k_i``, ``f_res``)."""
        return {k: v for k, v in options.items() if k not in ("k_i", "f_res")}

    def _bounds(self, poles, controller, k_E, T, integrator="forward"):
        """The continuous and sampled bounds of ``k_f k_E`` of the loop with the options."""
        options, key = self._options({**self.values(), "k_E": k_E})
        structure = self._structure(options)
        skey = (poles, k_E, key[3:])
        k_i = options["k_i"]

        def at(Ts):
            how = {} if Ts is None else {"integrator": integrator}
            return certified_bound(
                lambda: force_gain_bound(controller, k_E, T=Ts, k_i=k_i, **how, **structure),
                k_E,
                Ts,
            )

        bound = self._option_bounds.get((*skey, k_i, None), lambda: at(None))
        sampled = None
        if T is not None:
            sampled = self._option_bounds.get((*skey, k_i, T, integrator), lambda: at(T))
        return bound, sampled

    def _compute(self, poles=None) -> _BeyondState:
        values = self.values()
        try:
            options, key = self._options(values)
        except ValueError as err:  # an observer that cannot be placed
            st = self._settings(self._state_type, poles, values=values, f_d=float(values["f_d"]))
            st.error = f"no observer: {err}"
            return st
        st = self._base_state(
            poles,
            with_verdict=False,
            values=values,
            options=options,
            f_d=float(values["f_d"]),
            delta=float(values["delta"]) * 1e-3,  # the slider shows mm
        )
        if st.error:
            return st
        ctl, k_E, k_f, T = st.ctl, st.k_E, st.k_f, st.T
        structure = self._structure(options)
        skey = (st.poles, k_E, key[3:])
        base = self.base
        loop = Loop(
            ctl,
            k_E=k_E,
            k_f=k_f,
            x_E=base.x_E,
            x_d=base.x_E + st.delta,
            f_d=st.f_d,
            T=T,
            **options,
        )
        st.verdict = loop_verdict(loop)

        # the region of the loop shown: continuous, or sampled at T (notebook 06 draws both)
        def region_of():
            try:
                return integral_region(ctl, k_E, T=T, points=64, **structure)
            except BoundPrecisionError as err:  # shown as such, the rest of the setting stands
                return err

        region = self._regions.get((*skey, T), region_of)
        if isinstance(region, BoundPrecisionError):
            st.region_error = (
                "not certified at this setting: near one of its edges the loop's eigenvalues "
                "move by less than their rounding error"
            )
        elif T is None:
            st.region = region
        else:
            st.region_sampled = region
        if st.region_error is None:
            st.k_i_bound = self._k_i_bounds.get((*skey, T, k_f), lambda: region.bound_at(k_f))
        if options["sensor"] == "wrist":
            st.free_bound = self._k_i_bounds.get(
                (*skey, T, "free"),
                lambda: free_motion_force_bound(ctl, T=T, k_i=options["k_i"], **structure),
            )
        t_end = run_length(self.duration, T)
        run_key = (st.poles, k_f, T, st.f_d, st.delta, key, base.x_E, base.x0, t_end)

        def run():
            r = simulate_loop(loop, t_end=t_end, x0=base.x0)
            n = len(r.t) - 1
            dense = r.dense(max(1, min(20, self.max_points // n)))
            measured = beyond.measured_force_at(r, sensor=options["sensor"])
            return r, dense, measured

        st.run, st.dense, st.measured = self._runs.get(run_key, run)
        st.rest, st.rest_note = _rest(loop, st.run, st.verdict)
        return st

    # -- display -----------------------------------------------------------------------------
    @staticmethod
    def _bound_rows(st):
        """The bounds in words; with ``k_i > 0`` the stable interval of ``k_f k_E`` at this ``k_i``
        need not start at 0 (the integral needs enough ``k_f``): it is given whole."""
        rows = []
        at = f"at k_E = {st.k_E:,.0f} N/m"
        for label, b, css in (
            (f"bound {at}, continuous", st.bound, "fp-bound"),
            (
                f"bound {at}, T = {st.T * 1e3:.4g} ms" if st.T else "",
                st.bound_sampled,
                "fp-bound-sampled",
            ),
        ):
            if b is None:
                continue
            text = b.describe()
            if st.options["k_i"] > 0 and not b.stable_at_zero:
                where = "continuous" if b.T is None else f"sampled, T = {b.T * 1e3:.3g} ms"
                spans = ", ".join(f"{lo:.4g} < k_f k_E < {hi:.4g}" for lo, hi in b.intervals)
                text = (
                    f"max k_f k_E = 0 ({where}): at k_i = {st.options['k_i']:.4g} m/(N s) the "
                    f"loop is unstable at k_f = 0; stable for {spans or 'no k_f'}"
                )
            rows.append((label, text, css))
        return rows

    def _region_labels(self, st):
        return {"continuous": st.region, "sampled": st.region_sampled}

    def _render(self, st: _BeyondState):
        a = self.artists
        v = st.values
        obs = v["observer"]
        obs_text = "observer none" if obs == "none" else f"observer {obs}, a = {v['obs_a']:.4g} 1/s"
        if obs in ("switching", "contact model"):
            obs_text += f", model k_E x{v['obs_k_E']:.3g}"
        k_i_text = f"k_i = {v['k_i']:.4g}" if v["integral"] else "k_i off"
        head = (
            f"k_E = {st.k_E:,.0f}, k_f = {st.k_f:.4g}, {k_i_text}, f_res = {v['f_res']:.3g} N, "
            f"tau = {v['tau'] * 1e3:.3g} ms, {v['sensor']}, {obs_text}; {sampling_text(st.T)}"
        )
        if st.error:
            self._show_failure(st.error, head)
            return
        plots.set_stale(self._stale_artists(), False)
        k_i = st.options["k_i"]
        plots.update_integral_region(a["region"], self._region_labels(st), current=(st.k_f, k_i))
        a["region"].ax.set_title(f"(k_f, k_i) region in contact, k_E = {st.k_E:,.0f} N/m")
        f_set = max(st.f_d, st.options["f_res"])
        plots.update_run_and_rest(
            a["run"],
            st.run,
            rest=None if st.rest is None else st.rest.x_e,
            f_set=f_set,
            measured=st.measured,
            dense=st.dense,
        )
        self._figure_legend(*self.axes)  # no entry for a region or line without points
        ok = st.verdict.stable and not st.run.diverged
        self._say(head, f"in permanent contact: {st.verdict.message}; run: {st.run.message}", ok)
        rows = [
            *self._bound_rows(st),
            (
                "largest stable k_i at this k_f",
                st.region_error if st.k_i_bound is None else st.k_i_bound.describe(),
                "fp-k-i-max",
            ),
        ]
        if st.region_error is not None:
            rows.append(("(k_f, k_i) region", st.region_error, "fp-region"))
        if st.region is not None:
            rows.append(("(k_f, k_i) region", st.region.describe(), "fp-region"))
        if st.region_sampled is not None:
            rows.append(
                ("(k_f, k_i) region, sampled", st.region_sampled.describe(), "fp-region-sampled")
            )
        if st.free_bound is not None:
            rows.append(("wrist sensor off the barrier", st.free_bound.describe(), "fp-free-bound"))
        if "observer" in st.options:
            rows.append(("observer", st.options["observer"].describe(), "fp-observer"))
        rows += [("run", st.run.message, "fp-run"), ("predicted rest", st.rest_note, "fp-rest")]
        self._readout(st, rows)


def _rest(loop: Loop, run: SimulationResult, verdict):
    """The rest state the run's end points to, and a line comparing them.

    None for a run that diverged or ends in contact with a loop unstable in contact: it has
    no rest to tend to (the line says what is unstable and how fast).
    """
    if run.diverged:
        return None, f"none: the run diverged ({run.message})"
    names = run.state_names
    w = float(run.states[-1, names.index("w")]) if "w" in names else 0.0
    off = run.x_e[-1] < loop.x_E
    if not off and not verdict.stable:
        return None, f"none: the loop in contact is {verdict.message}"
    try:
        rest = free_equilibrium(loop, w=w) if off else contact_equilibrium(loop)
    except ValueError as err:
        return None, f"none: {err}"
    where = "off the barrier" if not rest.in_contact else "on the barrier"
    if not rest.consistent:
        where += " (not a rest state of the unilateral contact)"
    return rest, (
        f"x_e = {rest.x_e * 1e3:.6g} mm {where}, f_m = {rest.f_m:.4g} N; "
        f"run at {run.t_end:g} s: x_e = {run.x_e[-1] * 1e3:.6g} mm, f_e = {run.f_e[-1]:.4g} N"
    )

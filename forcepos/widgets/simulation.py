"""The simulation explorer: time responses of the combined loop with unilateral contact (Figs. 8-15)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .. import plots
from .._checks import check_integer
from ..plant import Plant
from ..shortcuts import simulate
from ..simulation import SimulationResult
from ..study import paper
from .base import Explorer, Memo, State
from .controls import T_END_RANGE, dropdown, linear_slider, run_length, sampling_text

__all__ = ["SimulationExplorer"]


@dataclass(kw_only=True)
class _SimState(State):
    f_d: float
    delta: float
    run: SimulationResult | None = None
    dense: tuple | None = field(default=None, repr=False)


def _mm(x: float) -> float:
    """``x`` (m) in millimetres, rounded to 1e-9 mm (the slider's grid is 0.01 mm; without the
    rounding 0.202 - 0.2 m would show as 2.0000000000000018 mm)."""
    return round(x * 1e3, 9)


def _scenario_of(scenario) -> paper.Scenario:
    if isinstance(scenario, paper.Scenario):
        return scenario
    if isinstance(scenario, (int, np.integer)) and not isinstance(scenario, bool):
        if int(scenario) in paper.SCENARIOS:
            return paper.SCENARIOS[int(scenario)]
    raise ValueError(
        "scenario must be a forcepos.study.paper.Scenario or a figure number in "
        f"{sorted(paper.SCENARIOS)}; got {scenario!r}"
    )


class SimulationExplorer(Explorer):
    """Time responses of the combined position/force loop with unilateral contact (Figs. 8-15).

    ``u`` (held between samples), ``x_e`` (mm), ``x_e - x_E`` near the barrier (µm: the bounces
    and the penetration) and ``f_e`` from the exact simulation, between samples included, with
    the barrier and the steady state of eqs. (19)-(24); the verdict of the loop in permanent
    contact and the bounds are in the readout and the figure. ``x_d = x_E + delta``; ``x_E``
    and the start state come from the scenario, the run's length from the ``t_end`` slider
    (rounded to a whole number of sampling periods; a 60 s run takes about 0.1 s).

    Parameters
    ----------
    scenario : forcepos.study.paper.Scenario or int
        E.g. ``paper.FIG8`` or ``8``; the ``scenario`` control loads the others.
    plant : Plant
    max_points : int
        Most points of the dense output drawn (between 1 and 20 per sample).
    figsize : (float, float)
        Inches.

    Notes
    -----
    See :class:`Explorer` for the attributes. ``controls``: ``scenario`` (a figure number or
    ``"custom"``; choosing one loads its settings), ``pole_set``, ``p1`` .. ``p5``, ``k_E``,
    ``k_f``, ``T``, ``continuous``, ``integrator``, ``f_d`` (N), ``delta`` (shown in mm) and
    ``t_end`` (s). ``state`` holds ``ctl``, ``run`` (the :class:`~forcepos.SimulationResult`),
    ``dense``, ``bound``, ``bound_sampled`` and ``verdict`` (of the loop in permanent contact).
    ``artists`` are the time response's, ``near_barrier`` the µm panel's.
    """

    _state_type = _SimState

    def __init__(
        self,
        scenario=paper.FIG8,
        *,
        plant: Plant = paper.PLANT,
        max_points: int = 5000,
        figsize=(9.6, 8.4),
    ):
        super().__init__(plant)
        sc = _scenario_of(scenario)
        self.max_points = check_integer("max_points", max_points, minimum=100)
        self.base = sc
        key = next((k for k, v in paper.SCENARIOS.items() if v == sc), "custom")
        self.controls["scenario"] = dropdown(
            "scenario",
            [(v.figure, k) for k, v in paper.SCENARIOS.items()] + [("custom", "custom")],
            key,
            "load the settings of a section-5 figure",
        )
        self._add_pole_controls(sc.pole_set)
        self._add_gain_controls(sc.k_E, sc.k_f, sc.T)
        self._add_set_point_controls(sc.f_d, sc.x_d - sc.x_E)
        self.controls["t_end"] = linear_slider(
            "t_end",
            sc.t_end,
            T_END_RANGE,
            "s",
            "length of the run (s); settling and bouncing need long runs (60 s)",
            step=0.5,
            fmt=".1f",
        )
        self._runs = Memo(16)

        self.figure, axes = plots.new_figure(
            4, 1, figsize=figsize, sharex=True, gridspec_kw={"height_ratios": [1.0, 1.0, 1.2, 1.0]}
        )
        self.axes = tuple(axes)
        state, seed = self._first_states()
        ax_u, ax_x, ax_gap, ax_f = self.axes
        self.artists = plots.plot_time_response((ax_u, ax_x, ax_f), seed.run, dense=seed.dense)
        self.near_barrier = plots.plot_near_barrier(  # its lines are styled as in the x_e legend
            ax_gap, seed.run, dense=seed.dense, xlabel=False, legend=False
        )
        self._verdict = plots.add_verdict(self.figure, "\n")
        self._finish(state)

    def _stale_artists(self):
        return [self.artists, self.near_barrier]

    def _control_changed(self, name, value):
        if name == "scenario" and value != "custom":
            self.base = paper.SCENARIOS[value]  # x_E, the start state and the duration
        super()._control_changed(name, value)

    def _preset_values(self, name, value) -> dict:
        if name != "scenario" or value == "custom":
            return super()._preset_values(name, value)
        sc = paper.SCENARIOS[value]
        values = super()._preset_values("pole_set", sc.pole_set)
        values.update(
            pole_set=sc.pole_set,
            k_E=sc.k_E,
            k_f=sc.k_f,
            continuous=sc.T is None,
            f_d=sc.f_d,
            delta=_mm(sc.x_d - sc.x_E),
            t_end=sc.t_end,
        )
        if sc.T is not None:
            values["T"] = sc.T
        return values

    def _sync_presets(self):
        super()._sync_presets()
        c = self.controls
        key = "custom"
        for k, sc in paper.SCENARIOS.items():
            same = (
                c["pole_set"].value == sc.pole_set
                and math.isclose(c["k_E"].value, sc.k_E, rel_tol=1e-9)
                and math.isclose(c["k_f"].value, sc.k_f, rel_tol=1e-9)
                and self.T() == sc.T
                and math.isclose(c["f_d"].value, sc.f_d, rel_tol=1e-9, abs_tol=1e-12)
                and math.isclose(self.delta(), sc.x_d - sc.x_E, rel_tol=1e-9, abs_tol=1e-12)
                and sc.x_E == self.base.x_E
                and sc.x0 == self.base.x0
                and math.isclose(c["t_end"].value, sc.t_end, rel_tol=1e-12)
            )
            if same:
                key = k
                break
        self._set_values({"scenario": key})

    def t_end(self) -> float:
        """Duration of the runs (s): the ``t_end`` slider's, rounded to a whole number of periods."""
        return run_length(float(self.controls["t_end"].value), self.T())

    def _compute(self, poles=None) -> _SimState:
        c = self.controls
        st = self._base_state(
            poles, with_verdict=False, f_d=float(c["f_d"].value), delta=self.delta()
        )
        if st.error:
            return st
        poles, k_E, k_f, T, f_d, delta = st.poles, st.k_E, st.k_f, st.T, st.f_d, st.delta
        integrator = st.integrator
        base = self.base
        t_end = self.t_end()
        key = (poles, k_E, k_f, T, integrator, f_d, delta, base.x_E, base.x0, t_end)

        def run():
            r = simulate(
                st.ctl,
                k_E=k_E,
                k_f=k_f,
                x_E=base.x_E,
                x_d=base.x_E + delta,
                f_d=f_d,
                T=T,
                integrator=integrator,
                t_end=t_end,
                x0=base.x0,
            )
            n = len(r.t) - 1
            # The run's verdict is stability() of its loop in permanent contact: kept with it.
            return r, r.dense(max(1, min(20, self.max_points // n))), r.verdict

        st.run, st.dense, st.verdict = self._runs.get(key, run)
        return st

    def _render(self, st: _SimState):
        a = self.artists
        c = self.controls
        label = next((lab for lab, v in c["scenario"].options if v == c["scenario"].value), "")
        head = (
            f"{label}: k_E = {st.k_E:,.0f} N/m, k_f = {st.k_f:.4g} m/N, f_d = {st.f_d:g} N, "
            f"delta = {st.delta * 1e3:.4g} mm, {sampling_text(st.T)}"
            + ("" if st.integrator == "forward" else f", {st.integrator} integral")
            + f"; run of {st.run.t_end if st.run is not None else self.t_end():g} s"
        )
        if st.error:
            self._show_failure(st.error, head)
            return
        plots.set_stale(self._stale_artists(), False)
        plots.update_time_response(a, st.run, dense=st.dense)
        reached = not st.run.diverged and (st.verdict.stable or not st.run.expected.in_contact)
        for line in (a.x_ss, a.f_ss):  # no steady-state line for a rest the loop never reaches
            line.set_visible(reached)
        plots.update_near_barrier(self.near_barrier, st.run, dense=st.dense)
        ok = st.verdict.stable and not st.run.diverged
        self._say(head, f"in permanent contact: {st.verdict.message}; run: {st.run.message}", ok=ok)
        self._readout(
            st,
            [
                ("run", st.run.message, "fp-run"),
                ("steady state, eqs. (19)-(24)", self._steady_text(st), "fp-steady-state"),
                *self._bound_rows(st),
            ],
        )

    @staticmethod
    def _steady_text(st: _SimState) -> str:
        """The steady state of eqs. (19)-(24), or why there is none: a run that diverged, or a
        steady state in contact of a loop unstable in contact (it is never reached)."""
        ss = st.run.expected
        if st.run.diverged:
            return f"none: the run diverged ({st.run.message})"
        if ss.in_contact and not st.verdict.stable:
            return f"none: the loop in contact is {st.verdict.message}"
        where = "on the barrier" if ss.in_contact else "off the barrier"
        return (
            f"x_e = {ss.y * 1e3:.6g} mm ({where}), f_e = {ss.f_e:.6g} N, "
            f"e_y = {ss.e_y * 1e3:.4g} mm, e_f = {ss.e_f:.4g} N"
        )

"""The position-design explorer: pole placement (eqs. 7-10), the step of Gp(s), Go's poles and the plant's modes."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from matplotlib.ticker import LogLocator

from .. import plots
from ..plant import Plant
from ..shortcuts import gp_step_response, open_loop_poles
from ..study import paper
from .base import Explorer, Memo, State
from .controls import K_E_RANGE, pole_text, sampling_text

__all__ = ["PositionDesignExplorer"]

_GAIN_UNITS = ("N/m", "N s/m", "N/m", "N s/m", "N/(m s)")


@dataclass
class _DesignState(State):
    step: tuple | None = None
    go_poles: np.ndarray | None = None
    modes: np.ndarray | None = None


class PositionDesignExplorer(Explorer):
    """Position controller by pole placement (eqs. 7-10): gains, the step of ``Gp(s)`` and what the design means in contact.

    Three panels: the exact unit-step response of ``Gp(s)`` (eq. 10), the designed poles of
    ``Gp`` beside the poles of ``Go(s)`` in contact with a barrier ``k_E`` (eq. 14), and the
    plant's three modes against ``k_E`` (:meth:`forcepos.Plant.mode_magnitudes`). The readout
    gives the gains ``k1 .. k5`` and, for ``k_E``, ``k_f`` and ``T``, a preview of the force
    loop of notebook 3 (its bounds and verdict, in black: this explorer designs the position
    loop, whose placement it verifies).

    Parameters
    ----------
    pole_set : 1, 2 or sequence of 5 floats
        The report's pole set or five negative real poles (1/s).
    k_E : float
        Barrier stiffness (N/m), in :data:`K_E_RANGE`.
    k_f : float
        Force-feedback gain (m/N), in :data:`K_F_RANGE`.
    T : float or None
        Sampling period (s) or ``None`` (continuous controller).
    plant : Plant
    figsize : (float, float)
        Inches.

    Notes
    -----
    See :class:`Explorer` for the attributes. ``controls``: ``pole_set``, ``p1`` .. ``p5``,
    ``k_E``, ``k_f``, ``T``, ``continuous``, ``integrator``. ``state`` holds ``ctl``, ``step`` (``t``, ``y``),
    ``go_poles``, ``bound``, ``bound_sampled``, ``verdict`` and ``modes``.
    """

    _state_type = _DesignState

    def __init__(
        self,
        pole_set=1,
        *,
        k_E: float = 1e5,
        k_f: float = 0.02,
        T: float | None = paper.T,
        plant: Plant = paper.PLANT,
        figsize=(9.6, 4.0),
    ):
        super().__init__(plant)
        self._add_pole_controls(pole_set)
        self._add_gain_controls(k_E, k_f, T)
        self._steps = Memo(64)
        self._go = Memo(128)
        self._modes = Memo(128)
        mode_k_E = np.geomspace(*K_E_RANGE, 120)

        self.figure, axes = plots.new_figure(1, 3, figsize=figsize)
        self.axes = tuple(axes)
        state, seed = self._first_states()
        ax_step, ax_poles, ax_modes = self.axes
        self.artists = {
            "step": plots.plot_step_response(
                ax_step, *seed.step, title="step of Gp(s), eq. (10); final value 1", legend=False
            ),
            "poles": plots.plot_pole_map(
                ax_poles,
                {"Gp: designed poles": seed.ctl.poles, "Go: poles in contact": seed.go_poles},
                plane="s",
                title="poles of Gp and Go(s), eq. (14)",
                legend=False,
            ),
            "modes": plots.plot_mode_frequencies(
                ax_modes,
                mode_k_E,
                plant.mode_magnitudes(mode_k_E),
                current=(seed.k_E, seed.modes),
                title="plant modes, |eigenvalue|",
                legend=False,
            ),
        }
        plots.figure_legend(self.figure, ax_poles, ax_modes, ncols=3, fontsize="x-small")
        # What the step and the pole map show: the step depends on the poles only.
        self._shown_step, self._shown_map = seed.poles, (seed.poles, seed.k_E)
        # Minor ticks at 2 and 5 only: a log axis's 32 minor ticks cost 10 ms of every draw.
        ax_modes.xaxis.set_minor_locator(LogLocator(base=10.0, subs=(2.0, 5.0)))
        self._verdict = plots.add_verdict(self.figure, "\n")
        self._finish(state)

    def _stale_artists(self):
        return [self.artists["step"], self.artists["poles"]]  # the plant's modes stay current

    def _compute(self, poles=None) -> _DesignState:
        st = self._base_state(poles)
        st.modes = self._modes.get(st.k_E, lambda: self.plant.mode_magnitudes(st.k_E))
        if st.error:
            return st
        st.step = self._steps.get(st.poles, lambda: gp_step_response(st.ctl))
        st.go_poles = self._go.get((st.poles, st.k_E), lambda: open_loop_poles(st.ctl, st.k_E))
        return st

    def _render(self, st: _DesignState):
        a = self.artists
        plots.update_mode_marker(a["modes"], st.k_E, st.modes)
        head = f"poles {', '.join(f'{p:.4g}' for p in st.poles)} 1/s"
        if st.error:
            self._show_failure(st.error, head)
            return
        plots.set_stale(self._stale_artists(), False)
        # k_f and T move neither the step nor the poles; k_E moves Go's poles, not the step.
        if self._shown_step != st.poles:
            plots.update_step_response(a["step"], *st.step)
            self._shown_step = st.poles
        if self._shown_map != (st.poles, st.k_E):
            plots.update_pole_map(
                a["poles"],
                {"Gp: designed poles": st.ctl.poles, "Go: poles in contact": st.go_poles},
            )
            self._shown_map = (st.poles, st.k_E)
        gains = ", ".join(
            f"k{i + 1} = {k:.6g} {u}" for i, (k, u) in enumerate(zip(st.ctl.gains, _GAIN_UNITS))
        )
        in_contact = (
            f"preview of the force loop (notebook 3), k_E = {st.k_E:,.0f} N/m, "
            f"k_f = {st.k_f:.4g} m/N, {sampling_text(st.T)}: {st.verdict.message}"
        )
        self._say(f"{head}: {gains}", in_contact, ok=None)
        go = ", ".join(pole_text(p) for p in st.go_poles if p.imag >= 0)
        self._readout(
            st,
            [
                ("gains", gains, "fp-gains"),
                ("placement error (relative)", f"{st.ctl.placement_error:.2g}", "fp-placement"),
                (f"poles of Go at k_E = {st.k_E:,.0f} N/m (1/s)", go, "fp-go-poles"),
                *self._bound_rows(st),
            ],
            colour=False,
        )

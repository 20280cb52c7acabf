"""The force-loop explorer: root locus in k_f k_E (Figs. 6, 7), the sampled loop's z-plane poles, bounds and verdict."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .. import paper, plots
from .._checks import check_positive
from ..analysis import force_loop_poles, root_locus
from ..model import Plant
from .base import Explorer, Memo, State
from .controls import pole_text, sampling_text

__all__ = ["ForceLoopExplorer"]


@dataclass
class _ForceLoopState(State):
    rl: object = None
    poles_s: np.ndarray | None = field(default=None, repr=False)


class ForceLoopExplorer(Explorer):
    """Root locus of the force loop in ``k_f k_E`` (Figs. 6, 7) with the bounds and a live verdict.

    Three panels: the whole locus, the same locus near the origin (where the slow branches cross
    the imaginary axis and set "max k_f k_E"), and the z-plane poles of the sampled loop with
    the unit circle. The red squares are the closed-loop poles at the current ``k_f k_E``. The
    locus is recomputed only when the design or ``k_E`` changes (or ``k_f k_E`` leaves its
    range); moving ``k_f`` only moves the markers.

    Parameters
    ----------
    pole_set : 1, 2 or sequence of 5 floats
        The report's pole set of ``Gp(s)`` or five negative real poles (1/s).
    k_E : float
        Barrier stiffness (N/m), in :data:`K_E_RANGE`.
    k_f : float
        Force-feedback gain (m/N), in :data:`K_F_RANGE`.
    T : float or None
        Sampling period (s), in :data:`T_RANGE`; ``None`` for the continuous controller.
    plant : Plant
    rel_step : float
        Smoothness of the locus (see :func:`forcepos.root_locus`).
    figsize : (float, float)
        Inches.

    Notes
    -----
    See :class:`Explorer` for the attributes. ``controls``: ``pole_set``, ``p1`` .. ``p5``,
    ``k_E``, ``k_f``, ``T``, ``continuous``. ``state`` holds ``ctl``, ``rl`` (the locus shown),
    ``bound`` (continuous, the tables' "max k_f k_E"), ``bound_sampled``, ``verdict`` and
    ``poles_s`` (the continuous-loop poles at the current ``k_f k_E``).
    """

    _state_type = _ForceLoopState

    def __init__(
        self,
        pole_set=1,
        *,
        k_E: float = 1e5,
        k_f: float = 0.02,
        T: float | None = paper.T,
        plant: Plant = paper.PLANT,
        rel_step: float = 0.03,
        figsize=(9.6, 4.6),
    ):
        super().__init__(plant)
        self._add_pole_controls(pole_set)
        self._add_gain_controls(k_E, k_f, T)
        self.rel_step = check_positive("rel_step", rel_step)
        self._loci = Memo(32)

        self.figure, axes = plots.new_figure(
            1, 3, figsize=figsize, gridspec_kw={"width_ratios": [1.5, 1.0, 1.0]}
        )
        self.axes = tuple(axes)
        state, seed = self._first_states()
        ax_rl, ax_zoom, ax_z = self.axes
        self.artists = {
            "locus": plots.plot_root_locus(ax_rl, seed.rl, current=seed.poles_s),
            "zoom": plots.plot_root_locus_zoom(ax_zoom, seed.rl, current=seed.poles_s),
            "z": plots.plot_pole_map(
                ax_z,
                {"sampled loop": None, "e^(sT) of the continuous-loop poles": None},
                plane="z",
            ),
        }
        self._verdict = plots.add_verdict(self.figure, "\n")
        self._shown_rl = seed.rl
        self._finish(state)

    def _locus(self, poles, ctl, k_E, g, bound):
        """The locus for display: up to ``root_locus``'s default end, or far enough to cover ``g``.

        The default end is :func:`forcepos.root_locus`'s (1.05 times the bound, or 1e4 when the
        bound is 0 or infinite); a ``g`` beyond it widens the range in octaves, so that a drag
        reuses the wider locus. One ``root_locus`` per range, given the bound already computed.
        """
        hi = 1.05 * bound.g_max if 0 < bound.g_max < math.inf else 1e4
        if g > hi:
            hi = 2.0 ** math.ceil(math.log2(1.1 * g))
        return self._loci.get(
            (poles, k_E, hi),
            lambda: root_locus(ctl, k_E, g_max=hi, bound=bound, rel_step=self.rel_step),
        )

    def _compute(self, poles=None) -> _ForceLoopState:
        st = self._base_state(poles)
        if st.error:
            return st
        st.rl = self._locus(st.poles, st.ctl, st.k_E, st.g, st.bound)
        if st.T is None:
            st.poles_s = st.verdict.poles
        else:
            st.poles_s = force_loop_poles(st.ctl, st.k_E, st.k_f)
        return st

    def _render(self, st: _ForceLoopState):
        a = self.artists
        head = (
            f"k_E = {st.k_E:,.0f} N/m, k_f = {st.k_f:.4g} m/N, k_f k_E = {st.g:.6g}; "
            f"{sampling_text(st.T)}"
        )
        if st.error:
            self._show_failure(st.error, head)
            return
        plots.set_stale(self._stale_artists(), False)
        if st.rl is not self._shown_rl:
            plots.update_root_locus(a["locus"], st.rl, current=st.poles_s)
            plots.update_root_locus(a["zoom"], st.rl, current=st.poles_s)
            self._shown_rl = st.rl
        else:
            plots.update_root_locus_marker(a["locus"], st.poles_s)
            plots.update_root_locus_marker(a["zoom"], st.poles_s)
        a["locus"].ax.set_title(f"root locus in k_f k_E, k_E = {st.k_E:,.0f} N/m")
        if st.T is None:
            plots.update_pole_map(a["z"], dict.fromkeys(a["z"].sets))
            a["z"].ax.set_title("continuous: no sampling")
        else:
            zs = st.verdict.poles
            plots.update_pole_map(
                a["z"],
                {
                    "sampled loop": zs,
                    "e^(sT) of the continuous-loop poles": np.exp(st.poles_s * st.T),
                },
            )
            a["z"].ax.set_title(f"sampled loop, T = {st.T * 1e3:.4g} ms")
        bounds = st.bound.describe()
        if st.bound_sampled is not None:
            bounds += " | " + st.bound_sampled.describe()
        self._say(f"{head}: {st.verdict.message}", bounds, ok=st.verdict.stable)
        poles_text = ", ".join(pole_text(p) for p in st.poles_s if p.imag >= 0)
        self._readout(
            st, [*self._bound_rows(st), ("continuous-loop poles (1/s)", poles_text, "fp-poles")]
        )

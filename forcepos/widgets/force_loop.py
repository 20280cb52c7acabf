"""The force-loop explorer: root loci in k_f k_E, s-plane (Figs. 6, 7) and z-plane of the sampled loop, bounds and verdict."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .. import plots
from .._checks import check_positive
from ..analysis import ForceGainBound
from ..plant import Plant
from ..shortcuts import force_loop_poles, root_locus
from ..study import paper
from .base import Explorer, Memo, State
from .controls import pole_text, sampling_text

__all__ = ["ForceLoopExplorer"]

#: The largest relative step of the z-plane locus (see :attr:`ForceLoopExplorer.z_rel_step`).
_Z_REL_STEP = 0.05

#: Where the whole unit circle sits in the panel near z = 1 (axes fraction: x, y, width,
#: height): upper left, inside the unit circle, where the slow branches do not go.
_INSET = (0.02, 0.6, 0.36, 0.38)


@dataclass
class _ForceLoopState(State):
    rl: object = None
    rl_z: object = None
    poles_s: np.ndarray | None = field(default=None, repr=False)


class ForceLoopExplorer(Explorer):
    """Root loci of the force loop in ``k_f k_E``, continuous (Figs. 6, 7) and sampled, with the bounds and a live verdict.

    Three panels: the s-plane locus whole and near the origin (where the slow branches cross the
    imaginary axis and set "max k_f k_E"), and the sampled loop's z-plane locus (the eigenvalues
    of the sample-to-sample matrix against ``k_f k_E``) near ``z = 1``, where the same slow
    branches leave the unit circle earlier, with the whole unit circle inset. The critical branches are traced in red; the
    red squares are the closed-loop poles at the current ``k_f k_E``. The loci are recomputed
    only when the design, ``k_E`` or ``T`` changes (or ``k_f k_E`` leaves their range); moving
    ``k_f`` only moves the markers. With the analog integrator the z-plane shows the poles
    only: ``k_f k_E`` then enters the matrix exponential and the locus would take a scan.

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
    integrator : {"forward", "analog"}
        How the sampled controller integrates (eq. 9).
    plant : Plant
    rel_step : float
        Smoothness of the s-plane locus (see :func:`forcepos.root_locus`); the z-plane locus
        uses ``max(rel_step, 0.05)``.
    figsize : (float, float)
        Inches.

    Notes
    -----
    See :class:`Explorer` for the attributes. ``controls``: ``pole_set``, ``p1`` .. ``p5``,
    ``k_E``, ``k_f``, ``T``, ``continuous``, ``integrator``. ``state`` holds ``ctl``, ``rl``
    (the s-plane locus shown), ``rl_z`` (the z-plane locus, ``None`` when there is none),
    ``bound`` (continuous, the tables' "max k_f k_E"), ``bound_sampled``, ``verdict`` and
    ``poles_s`` (the continuous-loop poles at the current ``k_f k_E``). ``artists``:
    ``"locus"``, ``"zoom"``, ``"z_zoom"`` (the z-plane near ``z = 1``) and ``"z"`` (the whole
    z-plane, on the inset axes ``z_inset``).
    """

    _state_type = _ForceLoopState

    def __init__(
        self,
        pole_set=1,
        *,
        k_E: float = 1e5,
        k_f: float = 0.02,
        T: float | None = paper.T,
        integrator: str = "forward",
        plant: Plant = paper.PLANT,
        rel_step: float = 0.03,
        figsize=(9.6, 4.9),
    ):
        super().__init__(plant)
        self._add_pole_controls(pole_set)
        self._add_gain_controls(k_E, k_f, T, integrator)
        self.rel_step = check_positive("rel_step", rel_step)
        #: The z-plane locus's step: coarser (it is drawn near z = 1 and small), half the cost.
        self.z_rel_step = max(self.rel_step, _Z_REL_STEP)
        self._loci = Memo(32)

        self.figure, axes = plots.new_figure(
            1, 3, figsize=figsize, gridspec_kw={"width_ratios": [1.25, 1.0, 1.1]}
        )
        self.axes = tuple(axes)
        state, seed = self._first_states()
        ax_rl, ax_zoom, ax_z_zoom = self.axes
        # The whole unit circle, inset where the view near z = 1 has no data (inside the circle).
        ax_z = self.z_inset = ax_z_zoom.inset_axes(_INSET)
        rl_z = seed.rl_z if seed.rl_z is not None else self._z_locus(seed, paper.T, "forward")
        z_now = seed.verdict.poles if seed.T is not None else None
        self.artists = {
            "locus": plots.plot_root_locus(ax_rl, seed.rl, current=seed.poles_s, legend=False),
            "zoom": plots.plot_root_locus_zoom(ax_zoom, seed.rl, current=seed.poles_s),
            "z": plots.plot_root_locus(ax_z, rl_z, current=z_now, legend=False),
            "z_zoom": plots.plot_root_locus_zoom(ax_z_zoom, rl_z, current=z_now),
        }
        ax_z.set(xlabel="", ylabel="", xticks=[], yticks=[])
        self._hide_inset_note()
        plots.figure_legend(self.figure, ax_rl, ax_z, ncols=5, fontsize="x-small")
        self._verdict = plots.add_verdict(self.figure, "\n")
        self._shown_rl = seed.rl
        self._shown_rl_z = rl_z
        self._finish(state)

    def _locus(self, poles, controller, k_E, g, bound):
        """The locus for display: up to ``root_locus``'s default end, or far enough to cover ``g``.

        The default end is :func:`forcepos.root_locus`'s (1.05 times the bound, or 1e4 when the
        bound is 0 or infinite); a ``g`` beyond it widens the range in octaves, so that a drag
        reuses the wider locus. One ``root_locus`` per range, given the bound already computed.
        """
        hi = 1.05 * bound.g_max if 0 < bound.g_max < math.inf else 1e4
        if not isinstance(bound, ForceGainBound):  # an uncertified bound: the locus finds its own
            bound = None
        if g > hi:
            hi = 2.0 ** math.ceil(math.log2(1.1 * g))
        return self._loci.get(
            (poles, k_E, hi),
            lambda: root_locus(controller, k_E, g_max=hi, bound=bound, rel_step=self.rel_step),
        )

    def _z_locus(self, st, T, integrator):
        """The sampled loop's z-plane locus over the s-plane locus's range (forward sum only)."""
        if integrator != "forward":
            return None
        hi = float(st.rl.gains[-1])
        bound = st.bound_sampled if st.T == T and st.integrator == integrator else None
        if not isinstance(bound, ForceGainBound):  # an uncertified bound: the locus finds its own
            bound = None
        return self._loci.get(
            (st.poles, st.k_E, hi, T),
            lambda: root_locus(
                st.ctl, st.k_E, g_max=hi, T=T, bound=bound, rel_step=self.z_rel_step
            ),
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
            st.rl_z = self._z_locus(st, st.T, st.integrator)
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
        a["locus"].ax.set_title(f"s-plane locus in k_f k_E, k_E = {st.k_E:,.0f} N/m")
        self._render_z(st)
        bounds = st.bound.describe()
        if st.bound_sampled is not None:
            bounds += " | " + st.bound_sampled.describe()
        self._say(f"{head}: {st.verdict.message}", bounds, ok=st.verdict.stable)
        poles_text = ", ".join(pole_text(p) for p in st.poles_s if p.imag >= 0)
        self._readout(
            st, [*self._bound_rows(st), ("continuous-loop poles (1/s)", poles_text, "fp-poles")]
        )

    def _render_z(self, st: _ForceLoopState):
        """The z-plane panels: the sampled locus and poles, or why there are none."""
        a = self.artists
        z_now = None if st.T is None else st.verdict.poles
        for key in ("z", "z_zoom"):
            art = a[key]
            if st.rl_z is not None and st.rl_z is not self._shown_rl_z:
                plots.update_root_locus(art, st.rl_z, current=z_now)
            else:
                plots.update_root_locus_marker(art, z_now)
            for line in (*art.branches, art.critical, art.crossing, art.poles, art.zeros):
                line.set_visible(st.rl_z is not None)
        if st.rl_z is not None:
            self._shown_rl_z = st.rl_z
        self._hide_inset_note()
        title = a["z_zoom"].ax.set_title
        if st.T is None:
            title("continuous controller: no sampling")
        elif st.rl_z is None:
            title(f"z-plane, T = {st.T * 1e3:.4g} ms, analog integral: poles only")
        else:
            title(f"z-plane near z = 1, T = {st.T * 1e3:.4g} ms")

    def _hide_inset_note(self):
        """The inset names no zeros (the panel does, and the inset has no room)."""
        self.artists["z"].zero_note.set_visible(False)

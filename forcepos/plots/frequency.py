"""Drawing of the force loop's frequency response: Bode with the margins marked, Nyquist near -1, the phase the sampling costs."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from matplotlib.axes import Axes
from matplotlib.lines import Line2D

from ..analysis.margins import FrequencyResponse
from .figure import figure_legend, legend_outside

__all__ = [
    "BodeArtists",
    "plot_bode",
    "NyquistArtists",
    "plot_nyquist",
    "PhaseLagArtists",
    "plot_phase_lag",
]

_OMEGA = "omega (rad/s)"


def _phase_branch(fr: FrequencyResponse, omega: float) -> float:
    """The odd multiple of -180 deg the unwrapped phase crosses at ``omega`` (the -180 line)."""
    phase = float(np.interp(omega, fr.omega, fr.phase_deg))
    return 180.0 * (2 * round((phase / 180.0 - 1) / 2) + 1)


@dataclass(eq=False)
class BodeArtists:
    """Artists of :func:`plot_bode`, per label of the responses.

    Attributes
    ----------
    axes : tuple of Axes
        ``(ax_magnitude, ax_phase)``.
    magnitude, phase : dict of str -> Line2D
        ``(omega, 20 log10 |L|)`` (rad/s, dB) and ``(omega, unwrapped phase)`` (rad/s, deg).
    gain_crossover : dict of str -> Line2D
        ``(omega_gc, 0 dB)`` on the magnitude and the phase there on the phase plot (two points
        per line: magnitude axis first).
    phase_margin : dict of str -> Line2D
        The vertical segment from the -180 deg line to the phase at the gain crossover.
    phase_crossover : dict of str -> Line2D
        ``(omega_pc, -180 deg)`` on the phase plot: where the loop would go unstable, at the
        crossing frequency of the bound.
    gain_margin : dict of str -> Line2D
        The vertical segment from the magnitude at the phase crossover to 0 dB.
    bound_frequency : dict of str -> tuple of Line2D
        Vertical lines at the bound's crossing frequency on both axes.
    """

    axes: tuple
    magnitude: dict
    phase: dict
    gain_crossover: dict
    phase_margin: dict
    phase_crossover: dict
    gain_margin: dict
    bound_frequency: dict


def plot_bode(
    axes, responses: Mapping, *, title: str | None = None, legend: bool = True
) -> BodeArtists:
    """Bode plot of the force loop's open loop ``L = k_f k_E G`` with the margins marked.

    Per response (one colour each): magnitude and phase; the gain crossover (``|L| = 0 dB``)
    with the phase margin as a vertical segment to -180 deg; the phase crossover (``-180`` deg,
    the crossing frequency of the exact bound) with the gain margin as a vertical segment to
    0 dB; the bound's crossing frequency as a dotted vertical line on both axes.

    Parameters
    ----------
    axes : sequence of 2 Axes
        Magnitude (dB) above phase (degrees), e.g. ``new_figure(2, 1, sharex=True)``.
    responses : mapping of str -> FrequencyResponse
        Legend label -> :func:`forcepos.analysis.margins.loop_frequency_response`.
    title : str, optional
    legend : bool
        One legend below the figure's axes (outside the data).

    Returns
    -------
    BodeArtists
    """
    ax_m, ax_p = axes
    art = BodeArtists(tuple(axes), {}, {}, {}, {}, {}, {}, {})
    ax_m.axhline(0.0, color="0.55", lw=0.8)
    for i, (label, fr) in enumerate(responses.items()):
        color = f"C{i}"
        m = fr.margins
        (art.magnitude[label],) = ax_m.semilogx(
            fr.omega, fr.magnitude_db, color=color, lw=1.3, label=label
        )
        (art.phase[label],) = ax_p.semilogx(fr.omega, fr.phase_deg, color=color, lw=1.3)
        branch = _phase_branch(fr, m.phase_crossover if math.isfinite(m.phase_crossover) else 1.0)
        if math.isfinite(m.gain_crossover):
            ph = float(np.interp(m.gain_crossover, fr.omega, fr.phase_deg))
            ref = _phase_branch(fr, m.gain_crossover)
            (art.gain_crossover[label],) = ax_p.plot(
                [m.gain_crossover], [ph], "o", color=color, ms=5, label="_nolegend_"
            )
            ax_m.plot([m.gain_crossover], [0.0], "o", color=color, ms=5)
            (art.phase_margin[label],) = ax_p.plot(
                [m.gain_crossover, m.gain_crossover],
                [ref, ph],
                color=color,
                lw=2.5,
                solid_capstyle="butt",
                label=f"{label}: phase margin {m.phase_margin:.3g} deg at {m.gain_crossover:.4g} rad/s",
            )
        if math.isfinite(m.phase_crossover):
            mag = float(np.interp(m.phase_crossover, fr.omega, fr.magnitude_db))
            (art.phase_crossover[label],) = ax_p.plot(
                [m.phase_crossover], [branch], "D", mfc="none", mec=color, ms=7, mew=1.4
            )
            (art.gain_margin[label],) = ax_m.plot(
                [m.phase_crossover, m.phase_crossover],
                [mag, 0.0],
                color=color,
                lw=2.5,
                solid_capstyle="butt",
                label=f"{label}: gain margin {m.gain_margin_db:+.2f} dB at "
                f"{m.phase_crossover:.4g} rad/s (the bound)",
            )
            art.bound_frequency[label] = (
                ax_m.axvline(m.phase_crossover, color=color, lw=0.8, ls=":"),
                ax_p.axvline(m.phase_crossover, color=color, lw=0.8, ls=":"),
            )
    branches = {
        _phase_branch(fr, fr.margins.phase_crossover)
        for fr in responses.values()
        if math.isfinite(fr.margins.phase_crossover)
    } or {-180.0}
    for b in branches:
        ax_p.axhline(b, color="0.55", lw=0.8)
    ax_m.set_ylabel("|L| (dB)")
    ax_p.set_ylabel("phase of L (deg)")
    ax_p.set_xlabel(_OMEGA)
    if title:
        ax_m.set_title(title)
    omega = np.concatenate([fr.omega for fr in responses.values()])
    mags = np.concatenate([fr.magnitude_db for fr in responses.values()])
    ax_p.set_xlim(float(np.min(omega)), float(np.max(omega)))
    ax_m.set_ylim(max(float(np.min(mags)), -80.0) - 5.0, float(np.max(mags)) + 5.0)
    lowest = min(branches)
    phases = np.concatenate([fr.phase_deg for fr in responses.values()])
    ax_p.set_ylim(max(float(np.min(phases)), lowest - 135.0) - 5.0, 20.0)
    if legend:
        figure_legend(ax_m.figure, ax_m, ax_p, ncols=2)
    return art


@dataclass(eq=False)
class NyquistArtists:
    """Artists of :func:`plot_nyquist`.

    Attributes
    ----------
    ax : Axes
    curves : dict of str -> Line2D
        ``(Re L, Im L)`` for positive frequencies.
    phase_crossover : dict of str -> Line2D
        ``L`` at the phase crossover, on the negative real axis at ``-1/gain_margin``.
    gain_crossover : dict of str -> Line2D
        ``L`` at the gain crossover, on the unit circle.
    critical : Line2D
        The point -1.
    """

    ax: Axes
    curves: dict
    phase_crossover: dict
    gain_crossover: dict
    critical: Line2D


def plot_nyquist(
    ax: Axes,
    responses: Mapping,
    *,
    radius: float = 1.0,
    title: str | None = None,
    legend: bool = True,
) -> NyquistArtists:
    """Nyquist plot of the open loops near the critical point -1, with the unit circle.

    The force loop's ``L`` starts at ``k_f k_E`` (2000 for Fig. 8) and passes close to -1 only
    near the crossovers: the view is the square of half-width ``radius`` around -1. A loop that
    is stable at ``g = 0`` is stable in contact if its curve passes -1 on the right (the
    phase crossover between -1 and 0, i.e. a gain margin above 1).

    Parameters
    ----------
    ax : Axes
    responses : mapping of str -> FrequencyResponse
    radius : float
        Half-width of the view around -1.
    title : str, optional
    legend : bool
        A legend to the right of the axes.
    """
    unit = np.exp(1j * np.linspace(0.0, 2.0 * np.pi, 361))
    ax.plot(unit.real, unit.imag, color="0.75", lw=0.8)
    ax.axhline(0.0, color="0.85", lw=0.6)
    ax.axvline(0.0, color="0.85", lw=0.6)
    (critical,) = ax.plot([-1.0], [0.0], "+", color="k", ms=12, mew=1.8, label="-1")
    art = NyquistArtists(ax, {}, {}, {}, critical)
    for i, (label, fr) in enumerate(responses.items()):
        color = f"C{i}"
        L = fr.response
        (art.curves[label],) = ax.plot(L.real, L.imag, color=color, lw=1.3, label=label)
        m = fr.margins
        if math.isfinite(m.phase_crossover) and m.gain_margin > 0:
            (art.phase_crossover[label],) = ax.plot(
                [-1.0 / m.gain_margin], [0.0], "D", mfc="none", mec=color, ms=7, mew=1.4
            )
        if math.isfinite(m.gain_crossover):
            Lc = complex(np.interp(m.gain_crossover, fr.omega, L.real)) + 1j * float(
                np.interp(m.gain_crossover, fr.omega, L.imag)
            )
            (art.gain_crossover[label],) = ax.plot([Lc.real], [Lc.imag], "o", color=color, ms=5)
    ax.set_xlim(-1.0 - radius, -1.0 + radius)
    ax.set_ylim(-radius, radius)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("Re L")
    ax.set_ylabel("Im L")
    if title:
        ax.set_title(title)
    if legend:
        legend_outside(ax)
    return art


@dataclass(eq=False)
class PhaseLagArtists:
    """Artists of :func:`plot_phase_lag`: the exact lag, the hold's ``omega T / 2`` and the
    bounds' crossing frequencies.

    Attributes
    ----------
    ax : Axes
        The axes drawn on.
    lag : Line2D
        The exact lag (degrees).
    hold : Line2D
        The zero-order hold's ``-omega T / 2`` (degrees).
    bounds : dict of str -> Line2D
        Per label, the vertical line at a crossing frequency (rad/s).
    """

    ax: Axes
    lag: Line2D
    hold: Line2D
    bounds: dict


def plot_phase_lag(
    ax: Axes,
    omega,
    lag,
    T: float,
    *,
    bounds: Mapping | None = None,
    title: str | None = None,
    legend: bool = True,
) -> PhaseLagArtists:
    """The phase the sampling costs the force loop, against the zero-order hold's ``omega T/2``.

    Parameters
    ----------
    ax : Axes
    omega, lag : array_like
        From :func:`forcepos.analysis.margins.sampling_phase_lag` (rad/s, degrees).
    T : float
        The sampling period (s).
    bounds : mapping of str -> float, optional
        Label -> a crossing frequency (rad/s) to mark, e.g. both bounds'.
    title : str, optional
    legend : bool
    """
    omega = np.asarray(omega, dtype=float)
    (line,) = ax.semilogx(omega, lag, color="C0", lw=1.4, label="exact: angle(L_sampled / L)")
    (hold,) = ax.semilogx(
        omega,
        -np.degrees(omega * T / 2.0),
        color="0.4",
        lw=1.0,
        ls="--",
        label="zero-order hold alone, -omega T/2",
    )
    marks = {}
    styles = (":", "-.", "--")
    for i, (label, w) in enumerate((bounds or {}).items()):
        ls = styles[i % len(styles)]
        marks[label] = ax.axvline(w, color="0.3", lw=0.9, ls=ls, label=label)
    ax.set_xlabel(_OMEGA)
    ax.set_ylabel("phase lag of sampling (deg)")
    if title:
        ax.set_title(title)
    if legend:
        legend_outside(ax)
    return PhaseLagArtists(ax, line, hold, marks)

"""Drawing for the position design: the step response of Gp(s) and the plant's modes against k_E."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from matplotlib.axes import Axes
from matplotlib.lines import Line2D

from .figure import legend_outside

__all__ = [
    "StepArtists",
    "plot_step_response",
    "update_step_response",
    "ModeArtists",
    "plot_mode_frequencies",
    "update_mode_marker",
    "MODE_LABELS",
]

#: The plant's modes as :meth:`forcepos.Plant.mode_magnitudes` orders them.
MODE_LABELS = ("slow real mode, |s|", "fast real mode, |s|", "oscillatory mode, omega_n")


@dataclass(eq=False)
class StepArtists:
    """Artists of a step response: the response and its final value (both Line2D).

    Attributes
    ----------
    ax : Axes
        The axes drawn on.
    line : Line2D
        The response.
    final : Line2D
        Its final value.
    """

    ax: Axes
    line: Line2D
    final: Line2D


def plot_step_response(
    ax: Axes,
    t,
    y,
    *,
    final: float = 1.0,
    label: str = "Gp(s), eq. (10)",
    ylabel: str = "x_e per unit step of x_i (m/m)",
    title: str | None = None,
    legend: bool = True,
    color: str | None = None,
) -> StepArtists:
    """Draw a precomputed step response, e.g. of ``Gp(s)`` (eq. 10), with its final value.

    Several responses on one axes get one colour each (``C0``, ``C1``, ... in the order drawn,
    unless ``color`` is given) and share one final-value line when their final values agree.

    Parameters
    ----------
    ax : Axes
    t : array_like
        Times (s).
    y : array_like
        Response (``ylabel``'s unit), same length as ``t``.
    final : float
        Final value drawn as a dashed line (``Gp(0) = 1``).
    label, ylabel, title : str
    legend : bool
        A legend to the right of the axes, outside the data.
    color : str, optional
        The response's colour; default the next of ``C0, C1, ...`` on these axes.
    """
    drawn = [ln for ln in ax.lines if ln.get_gid() == "step response"]
    (line,) = ax.plot(
        t, y, color=color or f"C{len(drawn)}", lw=1.5, label=label, gid="step response"
    )
    gid = f"final value {final!r}"
    fin = next((ln for ln in ax.lines if ln.get_gid() == gid), None)
    if fin is None:
        fin = ax.axhline(
            final, color="0.4", lw=0.9, ls="--", label=f"final value {final:g}", gid=gid
        )
    ax.set_xlabel("t (s)")
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    if legend:
        legend_outside(ax)
    return StepArtists(ax, line, fin)


def update_step_response(art: StepArtists, t, y, final: float | None = None) -> StepArtists:
    """New data for a step-response plot; rescales the axes.

    Parameters
    ----------
    art : StepArtists
    t, y : array_like
        Times (s) and response.
    final : float, optional
        New final value; ``None`` keeps it.
    """
    art.line.set_data(t, y)
    if final is not None:
        art.final.set_ydata([final, final])
    art.ax.relim()
    art.ax.autoscale_view()
    t = np.asarray(t)
    if t.size:
        art.ax.set_xlim(float(t[0]), float(t[-1]))
    return art


# ----------------------------------------------------------------------------- plant modes
@dataclass(eq=False)
class ModeArtists:
    """Artists of the plant's mode frequencies against ``k_E``.

    ``lines[i]`` holds ``(k_E, omega[i])``; ``current`` is the vertical line at the current
    ``k_E`` and ``points`` the frequencies there.

    Attributes
    ----------
    ax : Axes
        The axes drawn on.
    lines : tuple of Line2D
        ``lines[i]``: ``(k_E, omega[i])`` (N/m, 1/s).
    current : Line2D
        The vertical line at the current ``k_E``.
    points : Line2D
        The frequencies there.
    """

    ax: Axes
    lines: tuple
    current: Line2D
    points: Line2D


def plot_mode_frequencies(
    ax: Axes,
    k_E,
    omega,
    *,
    current=None,
    title: str | None = None,
    labels=MODE_LABELS,
    ylabel: str = "|eigenvalue| (1/s)",
    legend: bool = True,
) -> ModeArtists:
    """Draw the plant's modes against the barrier stiffness, e.g. :meth:`forcepos.Plant.mode_magnitudes`.

    Parameters
    ----------
    ax : Axes
    k_E : array_like, shape (n,)
        Barrier stiffnesses (N/m), > 0 (log axis).
    omega : array_like, shape (m, n)
        Each mode's size at each ``k_E`` (1/s): ``|s|`` of a real mode, ``omega_n`` of an
        oscillatory one.
    current : (float, array_like of shape (m,)), optional
        A ``k_E`` (N/m) and the modes there (1/s), marked.
    title : str, optional
    labels : sequence of str
        One per row of ``omega`` (default :data:`MODE_LABELS`, the order of
        ``Plant.mode_magnitudes``).
    ylabel : str
    legend : bool
        A legend to the right of the axes, outside the data.
    """
    omega = np.atleast_2d(np.asarray(omega, dtype=float))
    lines = []
    for i, row in enumerate(omega):
        label = labels[i] if i < len(labels) else f"mode {i + 1}"
        (line,) = ax.plot(k_E, row, color=f"C{i}", lw=1.5, label=label)
        lines.append(line)
    vline = ax.axvline(float(np.ravel(k_E)[0]), color="C3", lw=1.0, ls=":", label="_nolegend_")
    vline.set_visible(False)
    (points,) = ax.plot([], [], "o", color="C3", ms=5)
    ax.set_xscale("log")
    ax.set_xlabel("k_E (N/m)")
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    if legend:
        legend_outside(ax)
    art = ModeArtists(ax, tuple(lines), vline, points)
    if current is not None:
        update_mode_marker(art, *current)
    return art


def update_mode_marker(art: ModeArtists, k_E: float, omega=None) -> ModeArtists:
    """Move the current-``k_E`` marker and, if given, the mode frequencies there.

    Parameters
    ----------
    art : ModeArtists
    k_E : float
        Barrier stiffness (N/m).
    omega : array_like, optional
        Natural frequencies at ``k_E`` (rad/s); ``None`` hides the points.
    """
    art.current.set_xdata([k_E, k_E])
    art.current.set_visible(True)
    if omega is None:
        art.points.set_data(np.empty(0), np.empty(0))
    else:
        omega = np.ravel(np.asarray(omega, dtype=float))
        art.points.set_data(np.full(len(omega), k_E), omega)
    return art

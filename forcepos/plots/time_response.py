"""Drawing of simulation runs (Figs. 8-15): time responses, the motion near the barrier, runs compared."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from matplotlib.axes import Axes
from matplotlib.lines import Line2D

from .._checks import check_choice
from ..simulation import SimulationResult
from .figure import legend_outside, new_figure

__all__ = [
    "TimeResponseArtists",
    "plot_time_response",
    "update_time_response",
    "NearBarrierArtists",
    "plot_near_barrier",
    "update_near_barrier",
    "ComparedArtists",
    "plot_compared_responses",
    "plot_run",
    "steady_state_labels",
    "FLIGHT_CLIP",
]


@dataclass(eq=False)
class TimeResponseArtists:
    """Artists of the time responses of a run (Figs. 8-15); update with :func:`update_time_response`.

    Attributes
    ----------
    axes : tuple of Axes
        ``(ax_u, ax_x, ax_f)``.
    u : Line2D
        ``(run.t, run.u)`` (s, N), drawn as a held signal (``steps-post``) for a sampled run.
    x_e : Line2D
        ``(t, x_e * x_scale)`` from ``run.dense()`` (s, mm or m): the motion between samples.
    x_E : Line2D
        The barrier location (horizontal line).
    x_ss : Line2D
        The steady state ``y`` of eq. (19) (horizontal line); labels from
        :func:`steady_state_labels`.
    f_e : Line2D
        ``(t, f_e)`` from ``run.dense()`` (s, N).
    f_samples : Line2D
        ``(run.t, run.f_e)`` where ``run.f_e > 0``: the contact force the sampled controller
        measures (at the other samples it measures 0).
    f_ss : Line2D
        The steady-state force, eq. (20) (pure force) or (24) (position error) (horizontal line).
    makes, breaks : Line2D
        Contact instants ``x_e = x_E`` (into and out of contact), on the barrier line.
    x_scale : float
        1e3 for millimetres, 1 for metres.
    samples : bool
        Whether ``f_samples`` is shown for a sampled run (the ``samples`` argument of
        :func:`plot_time_response`); it is hidden for a continuous one (``run.T is None``).
    """

    axes: tuple
    u: Line2D
    x_e: Line2D
    x_E: Line2D
    x_ss: Line2D
    f_e: Line2D
    f_samples: Line2D
    f_ss: Line2D
    makes: Line2D
    breaks: Line2D
    x_scale: float
    samples: bool = True


_X_UNITS = {"mm": 1e3, "m": 1.0}


def steady_state_labels(run: SimulationResult) -> tuple:
    """Which equations give the steady state a run is compared with: ``(y, f_e, e_y)`` labels.

    The position always follows eq. (19). Pure force control (``x_d = x_E``, ``f_d`` given):
    the force from eq. (20), ``e_y`` from eq. (19). The report's position-error case (``f_d =
    0``, ``x_d = x_E + delta``): the force from eq. (24), ``e_y`` from eq. (23). Otherwise both
    from eq. (19).

    Parameters
    ----------
    run : SimulationResult
    """
    if run.f_d == 0.0:
        return "steady state, eq. (19)", "steady state, eq. (24)", "steady state, eq. (23)"
    if run.x_d == run.x_E:
        return "steady state, eq. (19)", "steady state, eq. (20)", "steady state, eq. (19)"
    return ("steady state, eq. (19)",) * 3


def _relabel(line: Line2D, label: str):
    """Give ``line`` a new label, in its axes' legend too."""
    if line.get_label() == label:
        return
    ax = line.axes
    handles = ax.get_legend_handles_labels()[0]  # the legend's entries, in its order
    line.set_label(label)
    legend = ax.get_legend()
    if legend is not None and line in handles:
        legend.get_texts()[handles.index(line)].set_text(label)


def _contacts(run: SimulationResult):
    kinds = np.asarray(run.contact_kinds, dtype=object)
    t = np.asarray(run.contact_times, dtype=float)
    return t[kinds == "make"], t[kinds == "break"]


def plot_time_response(
    axes,
    run: SimulationResult,
    *,
    dense=None,
    x_unit: str = "mm",
    contacts: bool = True,
    samples: bool = True,
    title: str | None = None,
) -> TimeResponseArtists:
    """Draw ``u``, ``x_e`` and ``f_e`` of a simulation against time, with the steady state of eqs. (19)-(24).

    ``u`` (N) is drawn as the held signal the sampled controller outputs (``steps-post``; a plain
    line for the continuous controller). ``x_e`` and ``f_e`` come from the exact dense output
    between samples, so bouncing inside a 10 ms sample shows; the barrier ``x_E`` and the steady
    state ``run.expected`` (eq. 19 for ``y``, eqs. 20/24 for ``f_e``) are reference lines.

    Parameters
    ----------
    axes : sequence of 3 Axes
        For ``u``, ``x_e`` and ``f_e``, top to bottom (e.g. ``new_figure(3, 1, sharex=True)``).
    run : SimulationResult
    dense : (t, x_e, f_e), optional
        Precomputed ``run.dense(...)``; default ``run.dense()``.
    x_unit : {"mm", "m"}
        Unit of the position axis.
    contacts : bool
        Mark the make/break instants on the barrier line.
    samples : bool
        Mark the force the controller samples (``run.f_e`` at ``run.t``, where it is > 0).
    title : str, optional

    Returns
    -------
    TimeResponseArtists
    """
    check_choice("x_unit", x_unit, tuple(_X_UNITS))
    ax_u, ax_x, ax_f = axes
    scale = _X_UNITS[x_unit]
    (u,) = ax_u.plot([], [], color="C0", lw=1.0, label="u (held)")
    (x_e,) = ax_x.plot([], [], color="C0", lw=1.0, label="x_e (between samples)")
    x_E = ax_x.axhline(0.0, color="0.4", lw=0.9, ls="-", label="barrier x_E")
    y_label, f_label, _ = steady_state_labels(run)
    x_ss = ax_x.axhline(0.0, color="C2", lw=1.0, ls="--", label=y_label)
    (makes,) = ax_x.plot([], [], "^", color="#b00020", ms=4, label="contact made")
    (breaks,) = ax_x.plot([], [], "v", color="C1", ms=4, label="contact broken")
    (f_e,) = ax_f.plot([], [], color="C0", lw=1.0, label="f_e (between samples)")
    (f_samples,) = ax_f.plot([], [], ".", color="C3", ms=2.5, label="f_e at the samples (> 0)")
    f_ss = ax_f.axhline(0.0, color="C2", lw=1.0, ls="--", label=f_label)
    makes.set_visible(contacts)
    breaks.set_visible(contacts)
    f_samples.set_visible(samples)  # before the legend, which copies the visibility
    ax_u.set_ylabel("u (N)")
    ax_x.set_ylabel(f"x_e ({x_unit})")
    ax_f.set_ylabel("f_e (N)")
    ax_f.set_xlabel("t (s)")
    for ax in axes:
        legend_outside(ax, fontsize="x-small")
    if title:
        ax_u.set_title(title)
    art = TimeResponseArtists(
        tuple(axes), u, x_e, x_E, x_ss, f_e, f_samples, f_ss, makes, breaks, scale, samples
    )
    update_time_response(art, run, dense=dense)
    return art


def update_time_response(
    art: TimeResponseArtists, run: SimulationResult, *, dense=None
) -> TimeResponseArtists:
    """Put a new run into existing artists (``set_data``/``set_ydata``) and rescale the axes.

    Parameters
    ----------
    art : TimeResponseArtists
    run : SimulationResult
    dense : (t, x_e, f_e), optional
        Precomputed ``run.dense(...)``; default ``run.dense()``.
    """
    t, x_e, f_e = run.dense() if dense is None else dense
    ss = run.expected
    s = art.x_scale
    art.u.set_data(run.t, run.u)
    art.u.set_drawstyle("steps-post" if run.T is not None else "default")
    art.x_e.set_data(t, x_e * s)
    art.x_E.set_ydata([run.x_E * s, run.x_E * s])
    art.x_ss.set_ydata([ss.y * s, ss.y * s])
    art.f_e.set_data(t, f_e)
    touching = run.f_e > 0.0  # the samples at zero force would hide the time axis
    art.f_samples.set_data(run.t[touching], run.f_e[touching])
    art.f_samples.set_visible(art.samples and run.T is not None)
    art.f_ss.set_ydata([ss.f_e, ss.f_e])
    y_label, f_label, _ = steady_state_labels(run)
    _relabel(art.x_ss, y_label)
    _relabel(art.f_ss, f_label)
    makes, breaks = _contacts(run)
    art.makes.set_data(makes, np.full(len(makes), run.x_E * s))
    art.breaks.set_data(breaks, np.full(len(breaks), run.x_E * s))
    for ax in art.axes:
        ax.relim()
        ax.autoscale_view()
        ax.set_xlim(0.0, run.t_end)
    return art


@dataclass(eq=False)
class NearBarrierArtists:
    """Artists of :func:`plot_near_barrier`.

    Attributes
    ----------
    ax : Axes
    gap : Line2D
        ``(t, (x_e - x_E) * 1e6)`` from ``run.dense()`` (s, µm): penetration above 0, flight below.
    e_y : Line2D
        The steady-state position error ``(y - x_E) * 1e6`` (µm), eq. (23) or (19)
        (:func:`steady_state_labels`).
    makes, breaks : Line2D
        Contact instants on the zero line.
    """

    ax: Axes
    gap: Line2D
    e_y: Line2D
    makes: Line2D
    breaks: Line2D


#: How many times the first contact's penetration a flight may reach before the near-barrier
#: view clips it (the full view above shows it whole).
FLIGHT_CLIP = 20.0


def _gap(run: SimulationResult, t, x_e):
    """``x_e - x_E`` (µm) on the dense grid, and the half-height of a view near the barrier.

    The view holds the first contact (from the first make, or from the start when the run
    starts on the barrier, to the next break) and the flights after it, up to
    :data:`FLIGHT_CLIP` times that contact's penetration: the approach from far away and a
    flight far off the barrier (Fig. 13's 35 cm) do not squeeze the motion at the barrier out
    of the view. A run that never touches is shown whole.
    """
    gap = (x_e - run.x_E) * 1e6
    makes, breaks = _contacts(run)
    if gap[0] >= 0.0:
        start = 0.0
    elif len(makes):
        start = float(makes[0])
    else:
        return gap, float(np.max(np.abs(gap)))
    later = breaks[breaks > start]
    end = float(later[0]) if len(later) else float(t[-1])
    first = gap[(t >= start) & (t <= end)]
    penetration = float(np.max(first, initial=0.0))
    flight = float(-np.min(gap[t >= start], initial=0.0))
    return gap, max(penetration, min(flight, FLIGHT_CLIP * penetration))


def _gap_half_height(*reaches: float) -> float:
    """Half-height (µm) of a gap view holding every reach: 1.1 times the largest, at least 1e-3."""
    return 1.1 * max(1e-3, *reaches)


def plot_near_barrier(
    ax: Axes, run: SimulationResult, *, dense=None, xlabel: bool = True, legend: bool = True
) -> NearBarrierArtists:
    """Draw ``x_e - x_E`` in micrometres: the bounces and the penetration the full view hides.

    The view holds the first contact and the bounces after it (see :data:`FLIGHT_CLIP`: a
    flight far off the barrier is clipped, the ``x_e`` plot shows it whole), so that neither
    the approach nor a long flight squeezes the motion at the barrier.

    Parameters
    ----------
    ax : Axes
    run : SimulationResult
    dense : (t, x_e, f_e), optional
        Precomputed ``run.dense(...)``; default ``run.dense()``.
    xlabel : bool
        Label the time axis (not when another plot below shares it).
    legend : bool
        A legend to the right of the axes (not when the ``x_e`` plot beside it has one).
    """
    (gap,) = ax.plot([], [], color="C0", lw=1.0, label="x_e - x_E (between samples)")
    ax.axhline(0.0, color="0.4", lw=0.9, label="barrier")
    e_y = ax.axhline(0.0, color="C2", lw=1.0, ls="--", label=steady_state_labels(run)[2])
    (makes,) = ax.plot([], [], "^", color="#b00020", ms=4, label="contact made")
    (breaks,) = ax.plot([], [], "v", color="C1", ms=4, label="contact broken")
    ax.set_ylabel("x_e - x_E (µm)")
    if xlabel:
        ax.set_xlabel("t (s)")
    if legend:
        legend_outside(ax, fontsize="x-small")
    art = NearBarrierArtists(ax, gap, e_y, makes, breaks)
    update_near_barrier(art, run, dense=dense)
    return art


def update_near_barrier(art: NearBarrierArtists, run: SimulationResult, *, dense=None):
    """Put a new run into the artists of :func:`plot_near_barrier` and rescale.

    Parameters
    ----------
    art : NearBarrierArtists
    run : SimulationResult
    dense : (t, x_e, f_e), optional
        Precomputed ``run.dense(...)``; default ``run.dense()``.
    """
    t, x_e, _ = run.dense() if dense is None else dense
    gap, reach = _gap(run, t, x_e)
    art.gap.set_data(t, gap)
    e_y = run.expected.e_y * 1e6
    art.e_y.set_ydata([e_y, e_y])
    _relabel(art.e_y, steady_state_labels(run)[2])
    makes, breaks = _contacts(run)
    art.makes.set_data(makes, np.zeros(len(makes)))
    art.breaks.set_data(breaks, np.zeros(len(breaks)))
    window = _gap_half_height(reach, abs(e_y))
    art.ax.set_ylim(-window, window)
    art.ax.set_xlim(0.0, run.t_end)
    return art


def plot_run(run: SimulationResult, *, title: str | None = None, figsize=(8.5, 9.0)):
    """The figure of one simulation (Figs. 8-15): ``u``, ``x_e``, ``x_e - x_E`` and ``f_e``.

    Four axes sharing the time axis, top to bottom: :func:`plot_time_response`'s ``u`` and
    ``x_e``, then :func:`plot_near_barrier`'s gap in micrometres, then the time response's
    ``f_e``. Both plots draw the same ``run.dense()``, computed once. The figure is a static one
    (:func:`new_figure` with ``interactive=False``).

    Parameters
    ----------
    run : SimulationResult
    title : str, optional
        Above the top axes.
    figsize : (float, float)
        Width and height (inches).

    Returns
    -------
    fig : Figure
    response : TimeResponseArtists
    near_barrier : NearBarrierArtists
    """
    fig, axes = new_figure(4, 1, sharex=True, figsize=figsize, interactive=False)
    dense = run.dense()
    response = plot_time_response(axes[[0, 1, 3]], run, dense=dense, title=title)
    return fig, response, plot_near_barrier(axes[2], run, dense=dense, xlabel=False)


@dataclass(eq=False)
class ComparedArtists:
    """Artists of :func:`plot_compared_responses`: per label, the force and the gap lines.

    Attributes
    ----------
    axes : tuple of Axes
        The force axes and the gap axes.
    f_e : dict of str -> Line2D
        Per label, the contact force (N).
    gap : dict of str -> Line2D
        Per label, ``x_e - x_E`` (µm).
    """

    axes: tuple
    f_e: dict
    gap: dict


def plot_compared_responses(
    axes,
    runs: Mapping,
    *,
    dense: Mapping | None = None,
    title: str | None = None,
    xlabel: bool = True,
) -> ComparedArtists:
    """Contact force and ``x_e - x_E`` of several runs on shared axes, one colour per run.

    The gap axis holds every run's motion from its first contact on, as in
    :func:`plot_near_barrier`.

    Parameters
    ----------
    axes : sequence of 2 Axes
        For ``f_e`` (N) and ``x_e - x_E`` (µm).
    runs : mapping of str -> SimulationResult
        Legend label -> run.
    dense : mapping of str -> (t, x_e, f_e), optional
        Precomputed ``run.dense(...)`` per label; a label it does not name gets ``run.dense()``.
    title : str, optional
    xlabel : bool
        Label the time axis (not when another plot below shares it).
    """
    ax_f, ax_g = axes
    dense = {} if dense is None else dense
    f_lines, g_lines = {}, {}
    reaches = []
    for i, (label, run) in enumerate(runs.items()):
        t, x_e, f_e = dense[label] if label in dense else run.dense()
        (f_lines[label],) = ax_f.plot(t, f_e, color=f"C{i}", lw=0.9, label=label)
        gap, reach = _gap(run, t, x_e)
        (g_lines[label],) = ax_g.plot(t, gap, color=f"C{i}", lw=0.9, label=label)
        reaches.append(reach)
    ax_g.axhline(0.0, color="0.4", lw=0.9)
    lim = _gap_half_height(*reaches)
    ax_g.set_ylim(-lim, lim)
    ax_f.set_ylabel("f_e (N)")
    ax_g.set_ylabel("x_e - x_E (µm)")
    if xlabel:
        ax_g.set_xlabel("t (s)")
    legend_outside(ax_f, fontsize="x-small")
    for ax in axes:
        ax.set_xlim(0.0, max(r.t_end for r in runs.values()))
    if title:
        ax_f.set_title(title)
    return ComparedArtists(tuple(axes), f_lines, g_lines)

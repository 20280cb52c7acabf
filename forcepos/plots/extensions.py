"""Drawing for the report's open questions (section IV): the (k_f, k_i) stability region, a run against its predicted rest state, the wrist's forces, bounds against a parameter."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from matplotlib.axes import Axes
from matplotlib.colors import to_rgba
from matplotlib.lines import Line2D
from matplotlib.patches import Polygon

from ..simulation import SimulationResult
from .figure import new_figure, rescale_y

__all__ = [
    "RegionArtists",
    "plot_integral_region",
    "plot_region_grid",
    "update_integral_region",
    "region_limits",
    "RestArtists",
    "plot_run_and_rest",
    "update_run_and_rest",
    "plot_wrist_forces",
    "plot_bound_sweep",
]

_EDGE_STYLES = ("--", "-", ":", "-.")


@dataclass(eq=False)
class RegionArtists:
    """Artists of :func:`plot_integral_region`; update with :func:`update_integral_region`.

    Attributes
    ----------
    ax : Axes
    edges : dict of str -> Line2D
        Each region's boundary (closed along ``k_i = 0``), by label.
    fills : dict of str -> Polygon
        Each region, lightly filled.
    current : Line2D
        The current ``(k_f, k_i)``.
    points : Line2D
        The report's operating points ``(k_f, 0)``.
    """

    ax: Axes
    edges: dict
    fills: dict
    current: Line2D
    points: Line2D


def region_limits(regions: Mapping, current=None, points=()):
    """``(k_f_max, k_i_max)`` of a view holding every region, the current point and the points.

    Parameters
    ----------
    regions : mapping of str -> IntegralRegion or None
    current : (float, float), optional
        ``(k_f, k_i)`` (m/N, m/(N s)).
    points : sequence of (float, float)
    """
    kf = [r.k_f_end for r in regions.values() if r is not None and len(r.k_f)]
    ki = [r.k_i_top for r in regions.values() if r is not None and len(r.k_f)]
    for p in [*([current] if current is not None else []), *points]:
        kf.append(p[0])
        ki.append(p[1])
    k_f_max = max([v for v in kf if np.isfinite(v)] or [1.0])
    k_i_max = max([v for v in ki if np.isfinite(v)] or [1.0])
    return 1.15 * (k_f_max or 1.0), 1.15 * (k_i_max or 1.0)


def plot_integral_region(
    ax: Axes,
    regions: Mapping,
    *,
    current=None,
    points=(),
    title: str | None = None,
) -> RegionArtists:
    """The stability regions of ``H = k_f + k_i/s`` in the ``(k_f, k_i)`` plane, one style per label.

    Each region (:class:`forcepos.IntegralRegion`) is drawn by its exact edge, closed along
    ``k_i = 0`` where the integral's own pole sits at the origin.

    Parameters
    ----------
    ax : Axes
    regions : mapping of str -> IntegralRegion or None
        Label -> region (e.g. ``"continuous"``, ``"sampled, T = 10 ms"``); ``None`` draws nothing.
    current : (float, float), optional
        The current ``(k_f, k_i)`` (m/N, m/(N s)), a red square.
    points : sequence of (float, float)
        The report's operating points (``k_i = 0``), black circles.
    title : str, optional
    """
    edges, fills = {}, {}
    for i, label in enumerate(regions):
        color = f"C{i}"
        (edges[label],) = ax.plot([], [], _EDGE_STYLES[i % 4], color=color, lw=1.3, label=label)
        # the fill's transparency in its colour, so that fading (set_stale) restores it
        fills[label] = Polygon(np.zeros((1, 2)), closed=True, facecolor=to_rgba(color, 0.12), lw=0)
        ax.add_patch(fills[label])
    (pts,) = ax.plot([], [], "o", color="k", ms=4, label="the report's k_f (k_i = 0)")
    (cur,) = ax.plot([], [], "s", color="#b00020", ms=6, label="current")
    ax.set_xlabel("k_f (m/N)")
    ax.set_ylabel("k_i (m/(N s))")
    ax.legend(loc="upper right", fontsize="x-small")
    if title:
        ax.set_title(title)
    art = RegionArtists(ax, edges, fills, cur, pts)
    pts.set_data([p[0] for p in points], [p[1] for p in points])
    update_integral_region(art, regions, current=current)
    return art


def update_integral_region(art: RegionArtists, regions: Mapping, *, current=None) -> RegionArtists:
    """Put new regions (same labels) and the current point into existing artists; rescale.

    Parameters
    ----------
    art : RegionArtists
        From :func:`plot_integral_region`.
    regions : mapping of str -> IntegralRegion or None
        The labels :func:`plot_integral_region` was given.
    current : (float, float), optional
        The current ``(k_f, k_i)`` (m/N, m/(N s)); ``None`` hides the marker.
    """
    for label, region in regions.items():
        line, fill = art.edges[label], art.fills[label]
        if region is None or not len(region.k_f):
            line.set_data([], [])
            fill.set_xy(np.zeros((1, 2)))
            continue
        x, y = region.outline()
        line.set_data(x, y)
        fill.set_xy(np.c_[x, y])
    if current is None:
        art.current.set_data([], [])
    else:
        art.current.set_data([current[0]], [current[1]])
    points = list(zip(*art.points.get_data()))
    k_f_max, k_i_max = region_limits(regions, current, points)
    art.ax.set_xlim(0.0, k_f_max)
    art.ax.set_ylim(-0.03 * k_i_max, k_i_max)  # the operating points on k_i = 0 stay visible
    return art


def plot_region_grid(regions: Mapping, *, points=(), ncols: int = 3, figsize=(13.0, 7.5)):
    """A static figure of several regions' panels (:func:`plot_integral_region`), one per title.

    Parameters
    ----------
    regions : mapping of str -> mapping of str -> IntegralRegion
        Panel title -> the regions it shows (as :func:`plot_integral_region` takes them).
    points : sequence of (float, float)
        Drawn in every panel (the report's operating points).
    ncols : int
    figsize : (float, float)

    Returns
    -------
    fig : Figure
    artists : dict of str -> RegionArtists
    """
    n = len(regions)
    nrows = -(-n // ncols)
    fig, axes = new_figure(nrows, ncols, figsize=figsize, interactive=False)
    axes = np.asarray(axes).reshape(nrows, ncols)
    artists = {}
    for ax, (title, panel) in zip(axes.ravel(), regions.items()):
        artists[title] = plot_integral_region(ax, panel, points=points, title=title)
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    return fig, artists


@dataclass(eq=False)
class RestArtists:
    """Artists of :func:`plot_run_and_rest`; update with :func:`update_run_and_rest`.

    Attributes
    ----------
    axes : tuple of Axes
        ``(ax_x, ax_f)``.
    x_e, x_E, x_rest : Line2D
        The end effector between samples, the barrier, the predicted rest position (mm).
    f_e, f_m, f_set : Line2D
        The contact force between samples, the force the loop measures at the samples, the set
        point ``max(f_d, f_res)`` (N).
    """

    axes: tuple
    x_e: Line2D
    x_E: Line2D
    x_rest: Line2D
    f_e: Line2D
    f_m: Line2D
    f_set: Line2D


def plot_run_and_rest(axes, run: SimulationResult, *, rest, f_set, measured=None, dense=None):
    """``x_e`` and the forces of a run, with the rest state it is predicted to reach.

    Parameters
    ----------
    axes : sequence of 2 Axes
        For ``x_e`` (mm) and the forces (N).
    run : SimulationResult
    rest : float or None
        The predicted rest position (m), e.g. from :func:`forcepos.contact_equilibrium` or
        :func:`forcepos.free_equilibrium`; ``None`` hides the line.
    f_set : float
        The force set point (N).
    measured : ndarray, optional
        The force the loop reads at the samples (N), e.g. the wrist's; default ``run.f_e``.
    dense : (t, x_e, f_e), optional
        Precomputed ``run.dense(...)``.
    """
    ax_x, ax_f = axes
    (x_e,) = ax_x.plot([], [], color="C0", lw=1.0, label="x_e (between samples)")
    x_E = ax_x.axhline(0.0, color="0.4", lw=0.9, label="barrier x_E")
    x_rest = ax_x.axhline(0.0, color="C2", lw=1.0, ls="--", label="predicted rest")
    (f_e,) = ax_f.plot([], [], color="C0", lw=1.0, label="f_e at the tip")
    (f_m,) = ax_f.plot([], [], ".", color="C3", ms=2.5, label="measured, at the samples")
    f_line = ax_f.axhline(0.0, color="C2", lw=1.0, ls="--", label="set point max(f_d, f_res)")
    ax_x.set_ylabel("x_e (mm)")
    ax_f.set_ylabel("force (N)")
    ax_f.set_xlabel("t (s)")
    for ax in axes:
        ax.legend(loc="lower right", fontsize="x-small")
    art = RestArtists(tuple(axes), x_e, x_E, x_rest, f_e, f_m, f_line)
    return update_run_and_rest(art, run, rest=rest, f_set=f_set, measured=measured, dense=dense)


def update_run_and_rest(
    art: RestArtists, run: SimulationResult, *, rest, f_set, measured=None, dense=None
) -> RestArtists:
    """Put a new run and its predicted rest into existing artists; rescale.

    Parameters
    ----------
    art : RestArtists
        From :func:`plot_run_and_rest`.
    run : SimulationResult
    rest : float or None
        The predicted rest position (m); ``None`` hides the line.
    f_set : float
        The force set point (N).
    measured : ndarray, optional
        The force the loop reads at the samples (N); default ``run.f_e``.
    dense : (t, x_e, f_e), optional
        Precomputed ``run.dense(...)``.
    """
    t, x_e, f_e = run.dense() if dense is None else dense
    art.x_e.set_data(t, x_e * 1e3)
    art.x_E.set_ydata([run.x_E * 1e3] * 2)
    art.x_rest.set_visible(rest is not None)
    if rest is not None:
        art.x_rest.set_ydata([rest * 1e3] * 2)
    art.f_e.set_data(t, f_e)
    art.f_m.set_data(run.t, run.f_e if measured is None else measured)
    art.f_set.set_ydata([f_set] * 2)
    for ax in art.axes:
        rescale_y(ax, x_end=run.t_end)
    return art


def plot_wrist_forces(ax: Axes, t, f_e, f_s, inertia, *, title: str | None = None) -> dict:
    """The wrist's reading against the tip's: ``f_s - f_e`` and ``m_e d^2x_e/dt^2`` (N) along a run.

    Parameters
    ----------
    ax : Axes
    t : ndarray
        Times (s).
    f_e, f_s, inertia : ndarray
        The tip's contact force, the wrist's reading and the end effector's inertia force at
        ``t`` (N).
    title : str, optional

    Returns
    -------
    dict of str -> Line2D
        ``"difference"``, ``"inertia"``, ``"f_e"``.
    """
    lines = {}
    (lines["f_e"],) = ax.plot(t, f_e, color="0.6", lw=0.8, label="f_e (tip)")
    (lines["difference"],) = ax.plot(
        t, f_s - f_e, color="C0", lw=1.0, label="f_s - f_e (wrist - tip)"
    )
    (lines["inertia"],) = ax.plot(t, inertia, ".", color="C3", ms=2.0, label="m_e d²x_e/dt²")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("force (N)")
    ax.legend(loc="upper right", fontsize="x-small")
    if title:
        ax.set_title(title)
    return lines


def plot_bound_sweep(ax: Axes, x, series: Mapping, *, xlabel: str, ylabel: str = "max k_f k_E"):
    """Bounds against a parameter (e.g. the actuator lag), one line per label; returns the lines.

    Parameters
    ----------
    ax : Axes
    x : array_like
        The parameter's values.
    series : mapping of str -> array_like
        Label -> the bound at each ``x``.
    xlabel, ylabel : str
    """
    lines = {}
    for i, (label, y) in enumerate(series.items()):
        (lines[label],) = ax.plot(x, y, "o-", color=f"C{i}", ms=3, lw=1.0, label=label)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.legend(fontsize="x-small")
    return lines

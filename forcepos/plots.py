"""Drawing for the study: root loci, pole maps and time responses, each returning its artists for live updates."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.text import Text

from .analysis import RootLocus
from .simulation import SimulationResult

__all__ = [
    "new_figure",
    "RootLocusArtists",
    "plot_root_locus",
    "plot_root_locus_zoom",
    "plot_root_locus_grid",
    "update_root_locus",
    "update_root_locus_marker",
    "root_locus_limits",
    "root_locus_zoom_extent",
    "TimeResponseArtists",
    "plot_time_response",
    "update_time_response",
    "NearBarrierArtists",
    "plot_near_barrier",
    "update_near_barrier",
    "ComparedArtists",
    "plot_compared_responses",
    "plot_run",
    "StepArtists",
    "plot_step_response",
    "update_step_response",
    "ModeArtists",
    "plot_mode_frequencies",
    "update_mode_marker",
    "PoleMapArtists",
    "plot_pole_map",
    "update_pole_map",
    "add_verdict",
    "update_verdict",
    "set_stale",
    "VERDICT_COLORS",
    "STALE_ALPHA",
]

#: Text colours of a verdict: stable / unstable or failed / neutral.
VERDICT_COLORS = {True: "#1a7f37", False: "#b00020", None: "black"}

#: Opacity of artists that show the last valid result while the current setting has none.
STALE_ALPHA = 0.25

_S_LABELS = ("Re s (1/s)", "Im s (1/s)")
_Z_LABELS = ("Re z (-)", "Im z (-)")
_EMPTY = np.empty(0)
_BRANCH_COLORS = ("C0", "C1", "C2", "C4", "C5")  # C3 (red) is kept for the current poles
_UNIT_CIRCLE = np.exp(1j * np.linspace(0.0, 2.0 * np.pi, 361))
_MODE_LABELS = ("slow (robot) mode", "fast (end-effector) mode")


def new_figure(nrows: int = 1, ncols: int = 1, *, figsize=(8.0, 4.5), interactive=None, **kwargs):
    """A figure and its axes for the explorers and notebooks, with constrained layout.

    Under the ipympl backend (``%matplotlib widget``, ``matplotlib.use("widget")`` or
    ``"module://ipympl.backend_nbagg"``) the figure comes from pyplot inside
    ``plt.ioff()``, so that its canvas is a widget that is not also shown on its own. Under any
    other backend it is a plain :class:`~matplotlib.figure.Figure` on an Agg canvas, registered
    nowhere (nothing to close, nothing leaks). No global state is changed.

    Parameters
    ----------
    nrows, ncols : int
        Grid of axes, as for ``Figure.subplots``.
    figsize : (float, float)
        Width and height (inches).
    interactive : bool, optional
        Force (``True``) or avoid (``False``) the pyplot/ipympl route; default: whether the
        current backend is ipympl.
    **kwargs
        Passed to ``Figure.subplots`` (e.g. ``sharex=True``, ``gridspec_kw``).

    Returns
    -------
    fig : Figure
    axes : Axes or ndarray of Axes
    """
    import matplotlib

    if interactive is None:
        backend = matplotlib.get_backend().lower()  # "widget" after %matplotlib widget
        interactive = backend in ("widget", "ipympl") or "ipympl" in backend
    if interactive:
        import matplotlib.pyplot as plt

        with plt.ioff():
            fig = plt.figure(figsize=figsize, layout="constrained")
        if hasattr(fig.canvas, "header_visible"):
            fig.canvas.header_visible = False
    else:
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        fig = Figure(figsize=figsize, layout="constrained")
        FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=True, **kwargs)
    return fig, axes


def _xy(points):
    """Real and imaginary parts of complex points (an empty pair for ``None``)."""
    if points is None:
        return _EMPTY, _EMPTY
    z = np.asarray(points, dtype=complex).ravel()
    return z.real, z.imag


# ----------------------------------------------------------------------------- root locus
@dataclass(eq=False)
class RootLocusArtists:
    """Artists of a root-locus plot (Figs. 6, 7); update with :func:`update_root_locus`.

    Attributes
    ----------
    ax : Axes
    branches : tuple of Line2D
        Branch ``j`` holds ``(rl.roots[:, j].real, rl.roots[:, j].imag)`` (1/s).
    poles : Line2D
        Open-loop poles (``g = 0``, the poles of ``Go``), drawn as ``x``.
    zeros : Line2D
        The finite zero of ``Go``, drawn as ``o``.
    crossing : Line2D
        Where the locus crosses the imaginary axis at the stability bound, ``(0, +-omega)``.
    current : Line2D
        The closed-loop poles at the current ``k_f k_E`` (see :func:`update_root_locus_marker`).
    zero_note : Text
        Names the zero when it lies outside the view (e.g. ``-600 1/s`` beside a ``-65`` locus).
    view : {"full", "zoom"}
        The whole locus, or the view near the origin of :func:`root_locus_zoom_extent`.
    """

    ax: Axes
    branches: tuple
    poles: Line2D
    zeros: Line2D
    crossing: Line2D
    current: Line2D
    zero_note: Text
    view: str = "full"


def _s_plane_limits(pts, x_margin: float, y_factor: float):
    """Limits holding finite s-plane points and the imaginary axis, with the given padding.

    ``x`` spans the points' real parts and 0, widened by ``x_margin`` times that span on each
    side; ``y`` is ``+-y_factor`` times the largest imaginary part (half the span when every
    point is real).
    """
    x0, x1 = min(float(np.min(pts.real)), 0.0), max(float(np.max(pts.real)), 0.0)
    ymax = float(np.max(np.abs(pts.imag)))
    span = max(x1 - x0, 1e-9)
    if ymax <= 0.0:
        ymax = 0.5 * span
    return (x0 - x_margin * span, x1 + x_margin * span), (-y_factor * ymax, y_factor * ymax)


def root_locus_limits(rl: RootLocus, current=None):
    """Default view of a root locus: every branch point and pole, the imaginary axis included.

    The zero of ``Go`` (``-k_s/c_s``, far to the left) is not included;
    :class:`RootLocusArtists.zero_note` names it when it is off the view.

    Parameters
    ----------
    rl : RootLocus
    current : array_like of complex, optional
        Poles to keep in view as well (1/s).

    Returns
    -------
    ((x0, x1), (y0, y1))
        Axis limits (1/s).
    """
    pts = np.concatenate([np.ravel(rl.roots), np.ravel(rl.poles)])
    if current is not None:
        pts = np.concatenate([pts, np.ravel(current)])
    return _s_plane_limits(pts[np.isfinite(pts)], 0.06, 1.08)


def root_locus_zoom_extent(rl: RootLocus, fraction: float = 0.2) -> float:
    """Half-width (1/s) of a view near the origin that shows the slow branches whole.

    The slow branches are those starting at a pole no larger than ``fraction`` times the largest
    one (at least the one from the smallest pole); the extent is 1.15 times the largest magnitude
    they reach over the locus.

    Parameters
    ----------
    rl : RootLocus
    fraction : float
        Largest start magnitude of a slow branch, relative to the largest pole of ``Go``.
    """
    start = np.abs(rl.roots[0])
    slow = start <= fraction * float(np.max(start))
    if not np.any(slow):
        slow = start == np.min(start)
    reach = float(np.max(np.abs(rl.roots[:, slow])))
    return 1.15 * max(reach, 1e-9)


def _zoom_limits(rl: RootLocus, extent: float):
    """``[-extent, x1] x [-extent, extent]``, ``x1`` reaching right-half-plane roots in the view."""
    pts = np.ravel(rl.roots)
    inside = pts[np.abs(pts) <= extent]
    right = float(np.max(inside.real, initial=0.0))
    return (-extent, max(0.35 * extent, 1.1 * right)), (-extent, extent)


def _apply_view(art: RootLocusArtists, rl: RootLocus, current=None):
    if art.view == "zoom":
        xlim, ylim = _zoom_limits(rl, root_locus_zoom_extent(rl))
    else:
        xlim, ylim = root_locus_limits(rl, current)
    art.ax.set_xlim(*xlim)
    art.ax.set_ylim(*ylim)
    # Name the zero when it is out of view.
    off = [z.real for z in np.ravel(rl.zeros) if not xlim[0] <= z.real <= xlim[1]]
    art.zero_note.set_visible(bool(off))
    if off:
        art.zero_note.set_text(
            "zero of Go at " + ", ".join(f"{x:.4g}" for x in off) + " 1/s (off view)"
        )


def _crossing_points(rl: RootLocus):
    b = rl.bound
    if not (0.0 < b.g_max < math.inf) or not math.isfinite(b.omega):
        return _EMPTY, _EMPTY
    if b.omega == 0.0:
        return np.zeros(1), np.zeros(1)
    return np.zeros(2), np.array([b.omega, -b.omega])


def plot_root_locus(
    ax: Axes,
    rl: RootLocus,
    *,
    current=None,
    view: str = "full",
    legend: bool = True,
    title: str | None = None,
) -> RootLocusArtists:
    """Draw the root locus of the force loop in ``g = k_f k_E`` (Figs. 6, 7).

    Branches of ``P(s) + g N(s) = 0`` for ``0 <= g <= rl.gains[-1]``, the open-loop poles of
    ``Go(s)`` (eq. 14) as ``x``, its zero ``-k_s/c_s`` as ``o``, and the crossing of the imaginary
    axis at the stability bound ``g_max`` (the tables' "max k_f k_E") at ``s = +-j omega``.

    Parameters
    ----------
    ax : Axes
    rl : RootLocus
        From :func:`forcepos.root_locus`.
    current : array_like of complex, optional
        Closed-loop poles at the current ``k_f k_E`` (1/s), marked as red squares.
    view : {"full", "zoom"}
        ``"full"``: the whole locus (:func:`root_locus_limits`); ``"zoom"``: near the origin
        (:func:`root_locus_zoom_extent`).
    legend : bool
    title : str, optional

    Returns
    -------
    RootLocusArtists
    """
    if view not in ("full", "zoom"):
        raise ValueError(f"view must be one of 'full', 'zoom'; got {view!r}")
    ax.axvline(0.0, color="0.55", lw=0.8, zorder=1)
    ax.axhline(0.0, color="0.85", lw=0.6, zorder=0)
    branches = []
    for j in range(rl.roots.shape[1]):
        (line,) = ax.plot(
            rl.roots[:, j].real,
            rl.roots[:, j].imag,
            "-",
            lw=1.3,
            color=_BRANCH_COLORS[j % len(_BRANCH_COLORS)],
            label="_nolegend_",
            zorder=2,
        )
        branches.append(line)
    (poles,) = ax.plot(*_xy(rl.poles), "x", color="k", ms=8, mew=1.6, label="poles of Go (g = 0)")
    (zeros,) = ax.plot(*_xy(rl.zeros), "o", mfc="none", mec="k", ms=8, label="zero of Go")
    (crossing,) = ax.plot(
        *_crossing_points(rl),
        "D",
        mfc="none",
        mec="#b00020",
        ms=8,
        mew=1.5,
        label="stability bound",
    )
    (cur,) = ax.plot(
        *_xy(current), "s", color="C3", ms=6, label="closed loop at current g", zorder=4
    )
    note = ax.text(0.01, 0.02, "", transform=ax.transAxes, fontsize="small", color="0.3")
    ax.set_xlabel(_S_LABELS[0])
    ax.set_ylabel(_S_LABELS[1])
    if title:
        ax.set_title(title)
    if legend:
        ax.legend(loc="upper left", fontsize="small")
    art = RootLocusArtists(ax, tuple(branches), poles, zeros, crossing, cur, note, view)
    _apply_view(art, rl, current)
    return art


def plot_root_locus_zoom(
    ax: Axes,
    rl: RootLocus,
    *,
    current=None,
    legend: bool = False,
    title: str | None = "near the origin",
) -> RootLocusArtists:
    """The same root locus zoomed on the origin, where the slow branches of Figs. 6/7 live.

    With poles from -0.003 1/s to +-j226 1/s the full view squeezes the slow branches (those
    that cross the imaginary axis and set the bound) into a few pixels; this view spans
    ``[-extent, 0.35 extent] x [-extent, extent]`` (1/s), further right if right-half-plane
    roots need it, see :func:`root_locus_zoom_extent`.
    Parameters and return value as for :func:`plot_root_locus`.
    """
    return plot_root_locus(ax, rl, current=current, view="zoom", legend=legend, title=title)


def plot_root_locus_grid(loci, *, figsize=(13.0, 8.0)):
    """Root loci side by side, each over its zoom on the origin (Figs. 6, 7 with their details).

    Column ``j`` shows locus ``j`` whole (:func:`plot_root_locus`, the legend in the first
    column only) above the same locus near the origin (:func:`plot_root_locus_zoom`). Each
    column is titled ``"<heading>, k_E = <k_E> N/m"`` over the range ``k_f k_E = 0 - <g>``
    it covers. The figure is a static one (:func:`new_figure` with ``interactive=False``).

    Parameters
    ----------
    loci : sequence of (str, RootLocus, array_like of complex or None)
        Per column: a heading, the locus, and the closed-loop poles to mark (1/s) or ``None``.
    figsize : (float, float)
        Width and height (inches).

    Returns
    -------
    fig : Figure
    artists : list of (RootLocusArtists, RootLocusArtists)
        The full and the zoomed view of each column.
    """
    fig, axes = new_figure(2, len(loci), figsize=figsize, interactive=False)
    axes = np.asarray(axes).reshape(2, len(loci))
    artists = []
    for j, (heading, rl, current) in enumerate(loci):
        title = f"{heading}, k_E = {rl.k_E:,.0f} N/m\nk_f k_E = 0 - {rl.gains[-1]:,.0f}"
        full = plot_root_locus(axes[0, j], rl, current=current, legend=j == 0, title=title)
        artists.append((full, plot_root_locus_zoom(axes[1, j], rl, current=current)))
    return fig, artists


def update_root_locus(art: RootLocusArtists, rl: RootLocus, current=None) -> RootLocusArtists:
    """Put a new root locus into existing artists (``set_data``) and reapply the view.

    The number of branches is the order of the force loop (5 here) and does not change.

    Parameters
    ----------
    art : RootLocusArtists
        From :func:`plot_root_locus` or :func:`plot_root_locus_zoom`.
    rl : RootLocus
    current : array_like of complex, optional
        New closed-loop poles at the current ``k_f k_E`` (1/s); ``None`` keeps the markers.
    """
    for j, line in enumerate(art.branches):
        line.set_data(rl.roots[:, j].real, rl.roots[:, j].imag)
    art.poles.set_data(*_xy(rl.poles))
    art.zeros.set_data(*_xy(rl.zeros))
    art.crossing.set_data(*_crossing_points(rl))
    if current is not None:
        art.current.set_data(*_xy(current))
    _apply_view(art, rl, current)
    return art


def update_root_locus_marker(art: RootLocusArtists, poles) -> RootLocusArtists:
    """Move the current closed-loop poles; the view is not changed.

    Parameters
    ----------
    art : RootLocusArtists
    poles : array_like of complex or None
        Closed-loop poles (1/s); ``None`` hides the markers.
    """
    art.current.set_data(*_xy(poles))
    return art


# ----------------------------------------------------------------------------- time responses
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
        The steady state ``y`` of eq. (19) (horizontal line).
    f_e : Line2D
        ``(t, f_e)`` from ``run.dense()`` (s, N).
    f_samples : Line2D
        ``(run.t, run.f_e)`` where ``run.f_e > 0``: the contact force the sampled controller
        measures (at the other samples it measures 0).
    f_ss : Line2D
        The steady-state force of eqs. (20)/(24) (horizontal line).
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
    if x_unit not in _X_UNITS:
        raise ValueError(f"x_unit must be one of 'mm', 'm'; got {x_unit!r}")
    ax_u, ax_x, ax_f = axes
    scale = _X_UNITS[x_unit]
    (u,) = ax_u.plot([], [], color="C0", lw=1.0, label="u (held)")
    (x_e,) = ax_x.plot([], [], color="C0", lw=1.0, label="x_e (between samples)")
    x_E = ax_x.axhline(0.0, color="0.4", lw=0.9, ls="-", label="barrier x_E")
    x_ss = ax_x.axhline(0.0, color="C2", lw=1.0, ls="--", label="steady state, eq. (19)")
    (makes,) = ax_x.plot([], [], "^", color="#b00020", ms=4, label="contact made")
    (breaks,) = ax_x.plot([], [], "v", color="C1", ms=4, label="contact broken")
    (f_e,) = ax_f.plot([], [], color="C0", lw=1.0, label="f_e (between samples)")
    (f_samples,) = ax_f.plot([], [], ".", color="C3", ms=2.5, label="f_e at the samples (> 0)")
    f_ss = ax_f.axhline(0.0, color="C2", lw=1.0, ls="--", label="steady state, eqs. (20)/(24)")
    makes.set_visible(contacts)
    breaks.set_visible(contacts)
    f_samples.set_visible(samples)  # before the legend, which copies the visibility
    ax_u.set_ylabel("u (N)")
    ax_x.set_ylabel(f"x_e ({x_unit})")
    ax_f.set_ylabel("f_e (N)")
    ax_f.set_xlabel("t (s)")
    for ax in axes:
        ax.legend(loc="upper right", fontsize="x-small")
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
        The steady-state position error of eq. (23), ``(y - x_E) * 1e6`` (µm).
    makes, breaks : Line2D
        Contact instants on the zero line.
    """

    ax: Axes
    gap: Line2D
    e_y: Line2D
    makes: Line2D
    breaks: Line2D


def _gap(run: SimulationResult, t, x_e):
    """``x_e - x_E`` (µm) on the dense grid, and its largest magnitude from the first contact on.

    The largest magnitude is taken over the whole run when it never touches, so that the
    approach from far away does not squeeze the bounces out of the view.
    """
    gap = (x_e - run.x_E) * 1e6
    makes, _ = _contacts(run)
    after = gap[t >= makes[0]] if len(makes) else gap
    return gap, float(np.max(np.abs(after)))


def _gap_half_height(*reaches: float) -> float:
    """Half-height (µm) of a gap view holding every reach: 1.1 times the largest, at least 1e-3."""
    return 1.1 * max(1e-3, *reaches)


def plot_near_barrier(ax: Axes, run: SimulationResult, *, dense=None) -> NearBarrierArtists:
    """Draw ``x_e - x_E`` in micrometres: the bounces and the penetration the full view hides.

    The view's half-height is the range of the motion after the first contact (or over the
    whole run when there is none), so that the approach does not squeeze it.

    Parameters
    ----------
    ax : Axes
    run : SimulationResult
    dense : (t, x_e, f_e), optional
        Precomputed ``run.dense(...)``; default ``run.dense()``.
    """
    (gap,) = ax.plot([], [], color="C0", lw=1.0, label="x_e - x_E (between samples)")
    ax.axhline(0.0, color="0.4", lw=0.9, label="barrier")
    e_y = ax.axhline(0.0, color="C2", lw=1.0, ls="--", label="steady state, eq. (23)")
    (makes,) = ax.plot([], [], "^", color="#b00020", ms=4, label="contact made")
    (breaks,) = ax.plot([], [], "v", color="C1", ms=4, label="contact broken")
    ax.set_ylabel("x_e - x_E (µm)")
    ax.set_xlabel("t (s)")
    ax.legend(loc="upper right", fontsize="x-small")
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
    return fig, response, plot_near_barrier(axes[2], run, dense=dense)


@dataclass(eq=False)
class ComparedArtists:
    """Artists of :func:`plot_compared_responses`: per label, the force and the gap lines."""

    axes: tuple
    f_e: dict
    gap: dict


def plot_compared_responses(
    axes, runs: Mapping, *, dense: Mapping | None = None, title: str | None = None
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
    ax_g.set_xlabel("t (s)")
    ax_f.legend(loc="upper right", fontsize="x-small")
    for ax in axes:
        ax.set_xlim(0.0, max(r.t_end for r in runs.values()))
    if title:
        ax_f.set_title(title)
    return ComparedArtists(tuple(axes), f_lines, g_lines)


# ----------------------------------------------------------------------------- step response
@dataclass(eq=False)
class StepArtists:
    """Artists of a step response: the response and its final value (both Line2D)."""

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
) -> StepArtists:
    """Draw a precomputed step response, e.g. of ``Gp(s)`` (eq. 10), with its final value.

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
    """
    (line,) = ax.plot(t, y, color="C0", lw=1.5, label=label)
    fin = ax.axhline(final, color="0.4", lw=0.9, ls="--", label=f"final value {final:g}")
    ax.set_xlabel("t (s)")
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    if legend:
        ax.legend(loc="lower right", fontsize="small")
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
) -> ModeArtists:
    """Draw the natural frequencies of the plant's two modes against the barrier stiffness.

    Parameters
    ----------
    ax : Axes
    k_E : array_like, shape (n,)
        Barrier stiffnesses (N/m), > 0 (log axis).
    omega : array_like, shape (m, n)
        Natural frequency of each mode at each ``k_E`` (rad/s).
    current : (float, array_like of shape (m,)), optional
        A ``k_E`` (N/m) and the mode frequencies there (rad/s), marked.
    title : str, optional
    """
    omega = np.atleast_2d(np.asarray(omega, dtype=float))
    lines = []
    for i, row in enumerate(omega):
        label = _MODE_LABELS[i] if i < len(_MODE_LABELS) else f"mode {i + 1}"
        (line,) = ax.plot(k_E, row, color=f"C{i}", lw=1.5, label=label)
        lines.append(line)
    vline = ax.axvline(float(np.ravel(k_E)[0]), color="C3", lw=1.0, ls=":", label="_nolegend_")
    vline.set_visible(False)
    (points,) = ax.plot([], [], "o", color="C3", ms=5)
    ax.set_xscale("log")
    ax.set_xlabel("k_E (N/m)")
    ax.set_ylabel("natural frequency (rad/s)")
    if title:
        ax.set_title(title)
    ax.legend(loc="upper left", fontsize="small")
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
        art.points.set_data(_EMPTY, _EMPTY)
    else:
        omega = np.ravel(np.asarray(omega, dtype=float))
        art.points.set_data(np.full(len(omega), k_E), omega)
    return art


# ----------------------------------------------------------------------------- pole maps
@dataclass(eq=False)
class PoleMapArtists:
    """Artists of an s- or z-plane pole map.

    Attributes
    ----------
    ax : Axes
    sets : dict of str -> Line2D
        One marker line per named set of poles, holding their real and imaginary parts.
    boundary : Line2D
        The stability boundary: the unit circle (z-plane) or the imaginary axis (s-plane).
    plane : str
        ``"s"`` or ``"z"``.
    """

    ax: Axes
    sets: dict
    boundary: Line2D
    plane: str


_MAP_STYLES = (
    {"marker": "x", "color": "k", "ms": 8, "mew": 1.6},
    {"marker": "s", "color": "C3", "ms": 6},
    {"marker": "o", "mfc": "none", "mec": "C0", "ms": 8},
    {"marker": "+", "color": "C2", "ms": 9, "mew": 1.6},
)


def plot_pole_map(
    ax: Axes,
    poles: Mapping,
    *,
    plane: str = "s",
    title: str | None = None,
    legend: bool = True,
) -> PoleMapArtists:
    """Draw named sets of poles in the s-plane (1/s) or the z-plane (dimensionless) with the stability boundary.

    For the sampled force loop pass its z-plane poles (``forcepos.force_loop_poles(..., T=T)``,
    the eigenvalues of the sample-to-sample matrix): it is stable when all lie inside the unit
    circle.

    Parameters
    ----------
    ax : Axes
    poles : mapping of str -> array_like of complex
        Legend label -> poles; each set gets its own marker. ``None`` draws an empty set.
    plane : {"s", "z"}
    title : str, optional
    legend : bool

    Returns
    -------
    PoleMapArtists
    """
    if plane not in ("s", "z"):
        raise ValueError(f"plane must be one of 's', 'z'; got {plane!r}")
    if plane == "z":
        (boundary,) = ax.plot(
            _UNIT_CIRCLE.real, _UNIT_CIRCLE.imag, color="0.55", lw=0.9, label="_nolegend_"
        )
        ax.axhline(0.0, color="0.85", lw=0.6, zorder=0)
        ax.axvline(0.0, color="0.85", lw=0.6, zorder=0)
        ax.set_aspect("equal", adjustable="box")
        labels = _Z_LABELS
    else:
        boundary = ax.axvline(0.0, color="0.55", lw=0.9)
        ax.axhline(0.0, color="0.85", lw=0.6, zorder=0)
        labels = _S_LABELS
    sets = {}
    for i, (name, pts) in enumerate(poles.items()):
        (line,) = ax.plot(*_xy(pts), ls="none", label=name, **_MAP_STYLES[i % len(_MAP_STYLES)])
        sets[name] = line
    ax.set_xlabel(labels[0])
    ax.set_ylabel(labels[1])
    if title:
        ax.set_title(title)
    if legend:
        ax.legend(loc="upper left", fontsize="small")
    art = PoleMapArtists(ax, sets, boundary, plane)
    _pole_map_view(art)
    return art


def _pole_map_view(art: PoleMapArtists):
    pts = [
        np.asarray(line.get_xdata()) + 1j * np.asarray(line.get_ydata())
        for line in art.sets.values()
        if line.get_visible()
    ]
    pts = np.concatenate(pts) if pts else np.empty(0, complex)
    pts = pts[np.isfinite(pts)]
    if art.plane == "z":
        r = max(1.12, 1.05 * float(np.max(np.abs(pts)))) if pts.size else 1.12
        art.ax.set_xlim(-r, r)
        art.ax.set_ylim(-r, r)
        return
    if not pts.size:
        pts = np.array([-1.0, 1j, -1j])
    xlim, ylim = _s_plane_limits(pts, 0.08, 1.12)
    art.ax.set_xlim(*xlim)
    art.ax.set_ylim(*ylim)


def update_pole_map(art: PoleMapArtists, poles: Mapping) -> PoleMapArtists:
    """New poles for some or all named sets; the view follows them.

    Parameters
    ----------
    art : PoleMapArtists
    poles : mapping of str -> array_like of complex or None
        Set name -> poles (1/s or dimensionless); ``None`` empties a set; sets not named keep
        their poles.
    """
    for name, pts in poles.items():
        art.sets[name].set_data(*_xy(pts))
    _pole_map_view(art)
    return art


# ----------------------------------------------------------------------------- verdicts
def add_verdict(target, text: str = "", *, ok: bool | None = None) -> Text:
    """A text artist for a verdict or a bound, to be changed with :func:`update_verdict`.

    Parameters
    ----------
    target : Axes or Figure
        On an Axes: top left inside it, on a white box. On a Figure: as its ``suptitle``
        (left-aligned), for which constrained layout makes room.
    text : str
    ok : bool or None
        Colour: stable (green), unstable or failed (red), neutral (black).

    Returns
    -------
    Text
    """
    color = VERDICT_COLORS[ok]
    if isinstance(target, Figure):
        return target.suptitle(text, x=0.01, ha="left", fontsize="small", color=color)
    return target.text(
        0.02,
        0.98,
        text,
        transform=target.transAxes,
        va="top",
        ha="left",
        fontsize="small",
        color=color,
        wrap=True,
        zorder=10,
        bbox={"boxstyle": "round", "facecolor": "white", "alpha": 0.85, "edgecolor": "0.8"},
    )


def update_verdict(artist: Text, text: str, *, ok: bool | None = None) -> Text:
    """Set the verdict text and its colour.

    Parameters
    ----------
    artist : Text
        From :func:`add_verdict`.
    text : str
    ok : bool or None
        Stable (green), unstable or failed (red), neutral (black): :data:`VERDICT_COLORS`.
    """
    artist.set_text(text)
    artist.set_color(VERDICT_COLORS[ok])
    return artist


def _artists(obj):
    """Every matplotlib artist held by an artists dataclass (or a sequence/mapping of them)."""
    if isinstance(obj, Artist):
        yield obj
    elif dataclasses.is_dataclass(obj):
        for f in dataclasses.fields(obj):
            value = getattr(obj, f.name)
            if not isinstance(value, Axes):
                yield from _artists(value)
    elif isinstance(obj, Mapping):
        for value in obj.values():
            yield from _artists(value)
    elif isinstance(obj, (list, tuple)):
        for value in obj:
            yield from _artists(value)


def set_stale(artists, stale: bool = True):
    """Fade (``stale=True``) or restore the artists of a plot, e.g. while a setting has no valid design.

    The last valid result stays visible at :data:`STALE_ALPHA` opacity next to the verdict that
    explains why it is not current.

    Parameters
    ----------
    artists : artists dataclass, or a sequence or mapping of them, or an Artist
    stale : bool
    """
    for a in _artists(artists):
        a.set_alpha(STALE_ALPHA if stale else None)
    return artists

"""Drawing in the complex plane: root loci of the force loop (Figs. 6, 7; s- and z-plane) and s- or z-plane pole maps."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from matplotlib.axes import Axes
from matplotlib.lines import Line2D
from matplotlib.text import Text

from .._checks import check_choice
from ..analysis import RootLocus
from .figure import figure_legend, legend_outside, new_figure

__all__ = [
    "RootLocusArtists",
    "plot_root_locus",
    "plot_root_locus_zoom",
    "plot_root_locus_grid",
    "update_root_locus",
    "update_root_locus_marker",
    "root_locus_limits",
    "root_locus_zoom_extent",
    "PoleMapArtists",
    "plot_pole_map",
    "update_pole_map",
]

_S_LABELS = ("Re s (1/s)", "Im s (1/s)")
_Z_LABELS = ("Re z (-)", "Im z (-)")
_EMPTY = np.empty(0)
_BRANCH_COLORS = ("C0", "C1", "C2", "C4", "C5")  # C3 (red) is kept for the current poles
_UNIT_CIRCLE = np.exp(1j * np.linspace(0.0, 2.0 * np.pi, 361))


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
        Open-loop poles (``g = 0``: the poles of ``Go``, or the eigenvalues of ``M(0)`` in the
        z-plane), drawn as ``x``.
    zeros : Line2D
        The finite zero of ``Go`` (the zeros of ``L(z)`` in the z-plane), drawn as ``o``.
    crossing : Line2D
        Where the locus crosses the imaginary axis at the stability bound, ``(0, +-omega)``.
    current : Line2D
        The closed-loop poles at the current ``k_f k_E`` (see :func:`update_root_locus_marker`).
    zero_note : Text
        Names the zero when it lies outside the view (e.g. ``-600 1/s`` beside a ``-65`` locus).
    view : {"full", "zoom"}
        The whole locus, or the view near the origin (s-plane) or near ``z = 1`` (z-plane) of
        :func:`root_locus_zoom_extent`.
    critical : Line2D or None
        The branches that cross the stability boundary at the bound
        (``rl.critical_branches``), traced over them (NaN-separated).
    boundary : Line2D or None
        The stability boundary: the imaginary axis or the unit circle.
    plane : {"s", "z"}
    """

    ax: Axes
    branches: tuple
    poles: Line2D
    zeros: Line2D
    crossing: Line2D
    current: Line2D
    zero_note: Text
    view: str = "full"
    critical: Line2D | None = None
    boundary: Line2D | None = None
    plane: str = "s"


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


def _z_plane_limits(pts, margin: float = 0.08):
    """A square view holding the unit circle and the finite points (clipped to ``|z| <= 3``)."""
    pts = pts[np.abs(pts) <= 3.0]
    r = max(
        1.0,
        float(np.max(np.abs(pts.real), initial=0.0)),
        float(np.max(np.abs(pts.imag), initial=0.0)),
    )
    r *= 1.0 + margin
    return (-r, r), (-r, r)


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
    pts = pts[np.isfinite(pts)]
    if rl.plane == "z":
        return _z_plane_limits(pts)
    return _s_plane_limits(pts, 0.06, 1.08)


def root_locus_zoom_extent(rl: RootLocus, fraction: float = 0.2) -> float:
    """Half-width of a view near the origin (s-plane, 1/s) or near ``z = 1`` (z-plane) that shows the slow branches whole.

    The slow branches are those starting at a pole no larger than ``fraction`` times the largest
    one (at least the one from the smallest pole); the extent is 1.15 times the largest magnitude
    they reach over the locus. In the z-plane sizes are distances from ``z = 1`` (``z - 1 ~ sT``
    for the slow poles).

    Parameters
    ----------
    rl : RootLocus
    fraction : float
        Largest start magnitude of a slow branch, relative to the largest pole of ``Go``.
    """
    centre = 0.0 if rl.plane == "s" else 1.0
    start = np.abs(rl.roots[0] - centre)
    slow = start <= fraction * float(np.max(start))
    if not np.any(slow):
        slow = start == np.min(start)
    reach = float(np.max(np.abs(rl.roots[:, slow] - centre)))
    return 1.15 * max(reach, 1e-9)


def _zoom_limits(rl: RootLocus, extent: float):
    """``[-extent, x1] x [-extent, extent]`` around the origin (``z = 1`` in the z-plane), ``x1``
    reaching the roots in the view beyond the stability boundary."""
    centre = 0.0 if rl.plane == "s" else 1.0
    pts = np.ravel(rl.roots) - centre
    inside = pts[np.abs(pts) <= extent]
    right = float(np.max(inside.real, initial=0.0))
    x1 = max(0.35 * extent, 1.1 * right)
    return (centre - extent, centre + x1), (-extent, extent)


def _apply_view(art: RootLocusArtists, rl: RootLocus, current=None):
    if art.view == "zoom":
        xlim, ylim = _zoom_limits(rl, root_locus_zoom_extent(rl))
    else:
        xlim, ylim = root_locus_limits(rl, current)
    art.ax.set_xlim(*xlim)
    art.ax.set_ylim(*ylim)
    # Name the zero when it is out of view.
    off = [
        z
        for z in np.ravel(rl.zeros)
        if not (xlim[0] <= z.real <= xlim[1] and ylim[0] <= z.imag <= ylim[1])
    ]
    art.zero_note.set_visible(bool(off))
    if off:
        if rl.plane == "s":
            text = "zero of Go at " + ", ".join(f"{z.real:.4g}" for z in off) + " 1/s (off view)"
        else:
            text = "zeros off view: " + ", ".join(_complex_text(z) for z in off)
        art.zero_note.set_text(text)


def _complex_text(z) -> str:
    z = complex(z)
    return f"{z.real:.3g}" if z.imag == 0 else f"{z.real:.3g}{z.imag:+.3g}j"


def _crossing_points(rl: RootLocus):
    return _xy(rl.crossing_points())


def _critical_xy(rl: RootLocus):
    """The critical branches as one NaN-separated line."""
    parts = []
    for j in rl.critical_branches:
        parts += [rl.roots[:, j], np.array([np.nan])]
    if not parts:
        return _EMPTY, _EMPTY
    z = np.concatenate(parts)
    return z.real, z.imag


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
    check_choice("view", view, ("full", "zoom"))
    if rl.plane == "z":
        (boundary,) = ax.plot(
            _UNIT_CIRCLE.real, _UNIT_CIRCLE.imag, color="0.55", lw=0.8, zorder=1, label="_nolegend_"
        )
        ax.axvline(0.0, color="0.85", lw=0.6, zorder=0)
        if view == "full":
            ax.set_aspect("equal", adjustable="box")
    else:
        boundary = ax.axvline(0.0, color="0.55", lw=0.8, zorder=1)
    ax.axhline(0.0, color="0.85", lw=0.6, zorder=0)
    (critical,) = ax.plot(
        *_critical_xy(rl),
        "-",
        lw=5.0,
        color="#f2b8c0",  # light red, opaque: set_stale's alpha must not darken it
        solid_capstyle="round",
        label="critical branch (crosses at the bound)",
        zorder=1.5,
    )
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
    # The same labels in both planes (one legend serves an s- and a z-plane locus): the poles
    # are Go's (s) or M(0)'s eigenvalues (z), the zeros Go's or L(z)'s.
    (poles,) = ax.plot(
        *_xy(rl.poles), "x", color="k", ms=8, mew=1.6, label="open-loop poles (g = 0)"
    )
    (zeros,) = ax.plot(*_xy(rl.zeros), "o", mfc="none", mec="k", ms=8, label="open-loop zeros")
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
    labels = _S_LABELS if rl.plane == "s" else _Z_LABELS
    ax.set_xlabel(labels[0])
    ax.set_ylabel(labels[1])
    if title:
        ax.set_title(title)
    if legend:
        legend_outside(ax)
    art = RootLocusArtists(
        ax, tuple(branches), poles, zeros, crossing, cur, note, view, critical, boundary, rl.plane
    )
    _apply_view(art, rl, current)
    return art


def plot_root_locus_zoom(
    ax: Axes,
    rl: RootLocus,
    *,
    current=None,
    legend: bool = False,
    title: str | None = None,
) -> RootLocusArtists:
    """The same root locus zoomed on the origin (s-plane) or on ``z = 1`` (z-plane), where the slow branches of Figs. 6/7 live.

    With poles from -0.003 1/s to +-j226 1/s the full view squeezes the slow branches (those
    that cross the imaginary axis and set the bound) into a few pixels; this view spans
    ``[-extent, 0.35 extent] x [-extent, extent]`` (1/s; around ``z = 1`` in the z-plane),
    further right if roots beyond the stability boundary need it, see
    :func:`root_locus_zoom_extent`. ``title`` defaults to ``"near the origin"`` or
    ``"near z = 1"``. Parameters and return value as for :func:`plot_root_locus`.

    Parameters
    ----------
    ax : Axes
        The axes to draw on.
    rl : RootLocus
        From :func:`forcepos.root_locus` (s-plane or z-plane).
    current : array_like of complex, optional
        Closed-loop poles at the current ``k_f k_E`` (1/s, or z-plane), marked as red squares.
    legend : bool
        Draw a legend.
    title : str, optional
        The axes' title; default ``"near the origin"`` or ``"near z = 1"``.
    """
    if title is None:
        title = "near the origin" if rl.plane == "s" else "near z = 1"
    return plot_root_locus(ax, rl, current=current, view="zoom", legend=legend, title=title)


def plot_root_locus_grid(loci, *, figsize=(13.0, 8.0)):
    """Root loci side by side, each over its zoom on the origin (Figs. 6, 7 with their details).

    Column ``j`` shows locus ``j`` whole (:func:`plot_root_locus`) above the same locus near
    the origin (:func:`plot_root_locus_zoom`); one legend below the grid, outside the data.
    Each column is titled ``"<heading>, k_E = <k_E> N/m"`` over the range ``k_f k_E = 0 - <g>``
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
        full = plot_root_locus(axes[0, j], rl, current=current, legend=False, title=title)
        artists.append((full, plot_root_locus_zoom(axes[1, j], rl, current=current)))
    figure_legend(fig, axes[0, 0])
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
    if art.critical is not None:
        art.critical.set_data(*_critical_xy(rl))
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
        A legend to the right of the axes, outside the data.

    Returns
    -------
    PoleMapArtists
    """
    check_choice("plane", plane, ("s", "z"))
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
        legend_outside(ax)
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

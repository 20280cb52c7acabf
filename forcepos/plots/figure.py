"""Figures for the explorers and notebooks: creating them, their verdict text and fading stale artists."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.text import Text

__all__ = [
    "new_figure",
    "legend_outside",
    "figure_legend",
    "add_verdict",
    "update_verdict",
    "set_stale",
    "rescale_y",
    "VERDICT_COLORS",
    "STALE_ALPHA",
]

#: Text colours of a verdict: stable / unstable or failed / neutral.
VERDICT_COLORS = {True: "#1a7f37", False: "#b00020", None: "black"}

#: Opacity of artists that show the last valid result while the current setting has none.
STALE_ALPHA = 0.25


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


def legend_outside(ax: Axes, *, fontsize="small", **kwargs):
    """A legend to the right of ``ax``, outside the data (constrained layout makes room for it).

    Parameters
    ----------
    ax : Axes
    fontsize : str or float
    **kwargs
        Passed to ``Axes.legend`` (e.g. ``handles``).
    """
    return ax.legend(
        loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, fontsize=fontsize, **kwargs
    )


def figure_legend(fig: Figure, *axes: Axes, ncols: int | None = None, fontsize="small"):
    """One legend below the figure's axes (outside the data) for the labelled artists of ``axes``.

    Labels starting with ``_`` are left out, and a label is listed once. Constrained layout
    makes room for it (``loc="outside lower center"``).

    Parameters
    ----------
    fig : Figure
    *axes : Axes
        Where the labelled artists are, in order.
    ncols : int, optional
        Columns of the legend; default up to 4.
    fontsize : str or float
    """
    handles, labels = [], []
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if not lab.startswith("_") and lab not in labels:
                handles.append(h)
                labels.append(lab)
    return fig.legend(
        handles,
        labels,
        loc="outside lower center",
        ncols=ncols or min(4, max(1, len(labels))),
        fontsize=fontsize,
    )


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


def rescale_y(ax: Axes, *, x_end: float | None = None) -> Axes:
    """Fit the y-limits to the visible lines' data, as ``relim()`` + ``autoscale_view()`` would
    (the axis locator's ``nonsingular`` and the axes' margin), from the data arrays directly: an
    explorer's update pays 0.1 ms instead of relim's 0.7 ms per axes for a 2,000-point line.
    Hidden lines do not count.

    Parameters
    ----------
    ax : Axes
        Linear axes whose lines' data set the y-limits.
    x_end : float, optional
        Also set the x-limits to ``(0, x_end)`` (s).

    Returns
    -------
    Axes
    """
    lo, hi = np.inf, -np.inf
    for line in ax.get_lines():
        if not line.get_visible():
            continue
        y = np.asarray(line.get_ydata(), dtype=float)
        y = y[np.isfinite(y)]
        if y.size:
            lo, hi = min(lo, float(y.min())), max(hi, float(y.max()))
    if lo <= hi:
        lo, hi = ax.yaxis.get_major_locator().nonsingular(lo, hi)
        margin = (hi - lo) * ax.margins()[1]
        ax.set_ylim(lo - margin, hi + margin)
    if x_end is not None:
        ax.set_xlim(0.0, x_end)
    return ax

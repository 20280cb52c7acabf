"""Drawing for the digital controller: the bound against the sampling period with the figures' runs, the speed/bound trade-off map, step responses."""

from __future__ import annotations

from dataclasses import dataclass

import matplotlib
import numpy as np
from matplotlib.axes import Axes
from matplotlib.ticker import NullFormatter

from .figure import new_figure

__all__ = [
    "plot_bound_against_period",
    "plot_scenario_runs",
    "sampling_figure",
    "MapArtists",
    "plot_tradeoff_map",
    "update_tradeoff_map",
    "plot_steps",
    "update_steps",
]

_K_E_STYLE = {1e3: "tab:green", 1e4: "tab:orange", 1e5: "tab:blue"}
_LINE_STYLES = ("-", "--", "-.", ":")
_SET_MARKER = {1: "o", 2: "s"}
# The points at the report's T drawn side by side: set #2 to the right, softer barriers to the left.
_SET_SHIFT = {1: 1.0, 2: 1.15}
_K_E_SHIFT = {1e3: 0.8, 1e4: 0.8, 1e5: 1.0}


def plot_bound_against_period(ax: Axes, sweeps, *, limits=(), report_T=None) -> dict:
    """``max k_f k_E`` against ``T`` (log-log): one line per sweep, the continuous bound dotted.

    Parameters
    ----------
    ax : Axes
    sweeps : sequence of forcepos.sampling.PeriodSweep
        Forward sums drawn solid (the first design's label) or dashed (the second's), analog
        integrators thin with dots; colour by ``k_E``.
    limits : sequence of (PeriodLimit, pole_set, k_E)
        Each figure's operating point at the report's ``T`` (filled: stable, open: unstable),
        and its ``T_max`` as a tick on its ``k_f k_E`` level.
    report_T : float, optional
        The report's period (s), drawn as a vertical line.

    Returns
    -------
    dict of artists
    """
    art = {"lines": [], "points": []}
    labels = list(dict.fromkeys(sw.label for sw in sweeps))  # one line style per design
    for sw in sweeps:
        colour = _K_E_STYLE.get(sw.k_E, "black")
        analog = sw.integrator != "forward"
        (line,) = ax.loglog(
            sw.periods * 1e3,
            sw.g_max,
            _LINE_STYLES[labels.index(sw.label) % len(_LINE_STYLES)],
            color=colour,
            lw=0.9 if analog else 1.6,
            marker="." if analog else None,
            label=f"{sw.label}, k_E = {sw.k_E:,.0f} N/m" + (", analog" if analog else ""),
        )
        ax.axhline(sw.g_max_continuous, color=colour, lw=0.6, ls=":")
        art["lines"].append(line)
    groups: dict = {}  # figures at the same point (Figs. 8 and 13, ...) share a marker
    for lim, pole_set, k_E in limits:
        groups.setdefault((pole_set, k_E, lim.g), []).append(lim)
    for (pole_set, k_E, g), lims in groups.items():
        lim = lims[0]
        colour = _K_E_STYLE.get(k_E, "black")
        face = colour if lim.stable_at_nominal else "white"
        x = lim.T_nominal * 1e3 * _SET_SHIFT[pole_set] * _K_E_SHIFT.get(k_E, 1.0)
        (pt,) = ax.plot(
            x, g, _SET_MARKER[pole_set], mfc=face, mec=colour, mew=1.5, ms=8, zorder=5, ls="none"
        )
        names = ", ".join(m.label.replace("Fig. ", "") for m in lims)
        ax.annotate(
            f"Fig. {names}", (x, g), fontsize="x-small", textcoords="offset points",
            xytext=(-6, -10) if x < lim.T_nominal * 1e3 else (6, 4 if pole_set == 2 else -10),
            ha="right" if x < lim.T_nominal * 1e3 else "left",
        )  # fmt: skip
        if lim.T_max > 0:
            ax.plot(lim.T_max * 1e3, g, "|", color=colour, ms=12, mew=2)
        art["points"].append(pt)
    if report_T is not None:
        ax.axvline(report_T * 1e3, color="grey", lw=0.8)
    ax.set(
        xlabel="sampling period T (ms)",
        ylabel="max k_f k_E (dimensionless)",
        title="Force-loop bound against T (dotted: continuous; o set #1, s set #2: Figs. 8-15 at "
        "10 ms, filled = stable; |: the T below which each is stable)",
    )
    ax.title.set_fontsize("small")
    ax.legend(fontsize="x-small", ncols=2, loc="lower left")
    return art


def plot_scenario_runs(axes, checks) -> list:
    """Contact force of each figure's short run at one period, titled with both verdicts.

    The force is drawn from the exact trajectory between samples (:meth:`SimulationResult.dense`:
    20 points a sample and every contact instant), so its peaks are the run's, not the samples'.

    Parameters
    ----------
    axes : sequence of Axes
        One per check.
    checks : sequence of forcepos.sampling.RunCheck
    """
    lines = []
    for ax, c in zip(axes, checks):
        run = c.run
        t, _, f_e = run.dense()
        (line,) = ax.plot(t, f_e, lw=0.7, color="tab:blue" if c.settled else "tab:red")
        bound = "stable" if c.stable else "unstable"
        run_says = "settles" if c.settled else "keeps bouncing"
        ax.set_title(f"{c.label}, T = {c.T * 1e3:g} ms: {bound}, {run_says}", fontsize="x-small")
        ax.set_xlabel("t (s)", fontsize="x-small")
        ax.set_ylabel("f_e (N)", fontsize="x-small")
        ax.tick_params(labelsize="x-small")
        lines.append(line)
    return lines


def sampling_figure(sweeps, limits, checks, *, report_T=None, figsize=(13.0, 9.0)):
    """The sampling-period figure: the bounds against ``T`` on top, the figures' runs below.

    Parameters
    ----------
    sweeps, limits
        See :func:`plot_bound_against_period`.
    checks : sequence of RunCheck
        Up to eight runs (:func:`plot_scenario_runs`).
    report_T : float, optional
        The report's period (s).
    figsize : (float, float)
        Width and height (inches).

    Returns
    -------
    fig : Figure
    art : dict
    """
    fig, _ = new_figure(1, 1, figsize=figsize, interactive=False)
    fig.clf()
    gs = fig.add_gridspec(3, 4, height_ratios=[2.2, 1.0, 1.0])
    ax = fig.add_subplot(gs[0, :])
    art = plot_bound_against_period(ax, sweeps, limits=limits, report_T=report_T)
    run_axes = [fig.add_subplot(gs[1 + i // 4, i % 4]) for i in range(len(checks))]
    art["runs"] = plot_scenario_runs(run_axes, checks)
    return fig, art


@dataclass
class MapArtists:
    """The artists of :func:`plot_tradeoff_map`.

    Attributes
    ----------
    ax : Axes
        The axes drawn on.
    points : PathCollection
        The pole sets, coloured by bandwidth.
    front : Line2D
        The Pareto front.
    chosen : Line2D
        The red ring of the current design.
    marks : list of Line2D
        The named designs.
    spec : Line2D
        The settling-time spec's vertical line (s).
    """

    ax: Axes
    points: object
    front: object
    chosen: object
    marks: list
    spec: object


def _map_xy(tmap):
    return tmap.settling_time, tmap.g_max


def plot_tradeoff_map(
    ax: Axes,
    tmap,
    *,
    marks=(),
    chosen=None,
    overshoot=None,
    u_max=None,
    spec=None,
    extra=(),
    colorbar=False,
) -> MapArtists:
    """Settling time against the force-loop bound of each pole set, the Pareto front drawn.

    Parameters
    ----------
    ax : Axes
    tmap : forcepos.search.TradeoffMap
        Points coloured by bandwidth; sets outside the ``overshoot`` / ``u_max`` limits grey.
    marks : sequence of (label, settling_time, g_max, marker)
        Named designs (the paper's sets, best_poles, random search), in s and dimensionless.
    chosen : (settling_time, g_max), optional
        The current design (explorer), a red ring.
    overshoot, u_max : float, optional
        Limits of the Pareto front (dimensionless, N).
    spec : float, optional
        Settling-time spec (s), a vertical line.
    extra : sequence of TradeoffMap
        More families (a complex pair), drawn with triangles.
    colorbar : bool
        Add a colour bar of the bandwidth.
    """
    x, y = _map_xy(tmap)
    ok = tmap.feasible(overshoot, u_max)
    colours = np.where(ok, np.log10(tmap.bandwidth), np.nan)
    cmap = matplotlib.colormaps["viridis"].with_extremes(bad="lightgrey")
    pts = ax.scatter(
        x, np.where(y > 0, y, np.nan), c=colours, s=14, cmap=cmap, zorder=2, plotnonfinite=True
    )
    if colorbar:
        ax.figure.colorbar(pts, ax=ax, label="log10 bandwidth (1/s); grey: outside the limits")
    for other in extra:
        ox, oy = _map_xy(other)
        ax.scatter(ox, np.where(oy > 0, oy, np.nan), marker="^", s=14, color="tab:purple",
                   alpha=0.7, label=f"complex pair, zeta = {other.damping:g}")  # fmt: skip
    front_idx = tmap.pareto(overshoot, u_max)
    (front,) = ax.plot(x[front_idx], y[front_idx], "-", color="black", lw=1.2, label="Pareto front")
    art_marks = []
    for label, ts, g, marker in marks:
        (m,) = ax.plot(ts, g, marker, ms=10, mec="black", label=label, zorder=4, ls="none")
        art_marks.append(m)
    (ch,) = ax.plot([], [], "o", ms=13, mfc="none", mec="red", mew=2, label="chosen", zorder=5)
    if chosen is not None:
        ch.set_data([chosen[0]], [chosen[1]])
    spec_line = ax.axvline(spec if spec is not None else np.nan, color="red", lw=0.8, ls="--")
    ax.set(
        xscale="log",
        yscale="log",
        xlabel="2 % settling time of the free-motion step (s)",
        ylabel="max k_f k_E (dimensionless)",
    )
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.legend(fontsize="x-small", loc="lower right")
    return MapArtists(ax, pts, front, ch, art_marks, spec_line)


def update_tradeoff_map(
    art: MapArtists, tmap, *, chosen=None, spec=None, overshoot=None, u_max=None
):
    """Move the map's points, front, chosen ring and spec line to a new map (same grid size).

    Parameters
    ----------
    art : MapArtists
        From :func:`plot_tradeoff_map`.
    tmap : forcepos.search.TradeoffMap
    chosen : (float, float), optional
        Settling time (s) and bound of the current design.
    spec : float, optional
        Settling-time spec (s).
    overshoot, u_max : float, optional
        Limits of the front (dimensionless, N).
    """
    x, y = _map_xy(tmap)
    ok = tmap.feasible(overshoot, u_max)
    xy = np.column_stack([x, np.where(y > 0, y, np.nan)])
    art.points.set_offsets(xy)
    art.points.set_array(np.where(ok, np.log10(tmap.bandwidth), np.nan))
    idx = tmap.pareto(overshoot, u_max)
    art.front.set_data(x[idx], y[idx])
    art.chosen.set_data(
        [] if chosen is None else [chosen[0]], [] if chosen is None else [chosen[1]]
    )
    art.spec.set_xdata([np.nan if spec is None else spec] * 2)
    marks = [np.column_stack([m.get_xdata(), m.get_ydata()]) for m in (*art.marks, art.chosen)]
    xy = np.vstack([xy, *[m.astype(float) for m in marks if len(m)]])
    good = np.isfinite(xy).all(axis=1) & (xy[:, 1] > 0)
    if good.any():
        lo, hi = xy[good].min(axis=0), xy[good].max(axis=0)
        art.ax.set_xlim(lo[0] / 1.3, hi[0] * 1.3)
        art.ax.set_ylim(lo[1] / 1.5, hi[1] * 1.5)
    return art


def plot_steps(ax: Axes, responses, *, title=None, band=0.02) -> list:
    """Free-motion unit steps ``x_e / x_d`` with the 2 % band.

    Parameters
    ----------
    ax : Axes
    responses : sequence of (label, t, x_e)
        Times (s) and ``x_e`` per unit of ``x_d`` (m/m).
    title : str, optional
    band : float
        Half-width of the settling band (dimensionless).
    """
    lines = [ax.plot(t, y, lw=1.2, label=label)[0] for label, t, y in responses]
    ax.axhspan(1 - band, 1 + band, color="grey", alpha=0.2, lw=0)
    ax.set(xlabel="t (s)", ylabel="x_e / x_d (m/m)", title=title or "free-motion step")
    ax.legend(fontsize="x-small", loc="lower right")
    return lines


def update_steps(lines, responses):
    """Give the lines of :func:`plot_steps` new data and labels (same number of responses).

    Parameters
    ----------
    lines : list of Line2D
        From :func:`plot_steps`.
    responses : sequence of (label, t, x_e)
        As for :func:`plot_steps`.
    """
    for line, (label, t, y) in zip(lines, responses):
        line.set_data(t, y)
        line.set_label(label)
    ax = lines[0].axes
    t_end = max(float(t[-1]) for _, t, _ in responses)
    ax.set_xlim(0, t_end)
    finite = np.concatenate([y[np.isfinite(y)] for _, _, y in responses] + [np.array([0.0, 1.0])])
    ax.set_ylim(min(-0.05, finite.min() - 0.05), max(1.1, finite.max() + 0.05))
    ax.legend(fontsize="x-small", loc="lower right")
    return lines

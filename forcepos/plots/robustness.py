"""Drawing of the results over uncertain barriers: Monte Carlo histograms, maps of the bouncing probability over (k_f, k_E), the force-gain bound over a range of k_E."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from matplotlib.axes import Axes

__all__ = [
    "ForceErrorArtists",
    "plot_force_error_histogram",
    "update_force_error_histogram",
    "StiffnessArtists",
    "plot_bouncing_by_stiffness",
    "update_bouncing_by_stiffness",
    "BouncingMapArtists",
    "plot_bouncing_map",
    "plot_rest_times",
    "plot_bounds_over_k_E",
]

_MN = 1e3  # N -> mN, the unit the force-error axis shows
_QUANTILE_STYLES = {0.05: ":", 0.5: "--", 0.95: ":"}


def _quiet_errors(result) -> np.ndarray:
    """Final force errors (N) of the runs without sustained bouncing (the summary's sample)."""
    t = result.table
    return t.loc[t["completed"] & ~t["bouncing"], "final_force_error"].to_numpy(dtype=float)


def _edges(values: np.ndarray, bins: int) -> np.ndarray:
    lo, hi = (float(values.min()), float(values.max())) if len(values) else (-1.0, 1.0)
    if hi - lo < 1e-12:
        lo, hi = lo - 1e-6, hi + 1e-6
    return np.linspace(lo, hi, bins + 1)


@dataclass(eq=False)
class ForceErrorArtists:
    """Artists of :func:`plot_force_error_histogram`.

    Attributes
    ----------
    ax : Axes
    bars : StepPatch
        Runs per bin of the final force error (mN).
    quantiles : dict of float -> Line2D
        Vertical lines at the quantiles of the summary (:data:`forcepos.montecarlo.QUANTILES`).
    empty : Text
        "every run still bouncing", shown when no run stopped bouncing.
    bins : int
    """

    ax: Axes
    bars: object
    quantiles: dict
    empty: object
    bins: int


def plot_force_error_histogram(
    ax: Axes, result, *, bins: int = 30, title: str | None = None
) -> ForceErrorArtists:
    """Histogram of the final force error ``f_e(t_end) - f_ss`` (mN) of the runs that stopped bouncing.

    The dashed and dotted lines are the 50 % and 5 / 95 % quantiles of the summary.

    Parameters
    ----------
    ax : Axes
    result : forcepos.montecarlo.MonteCarloResult
    bins : int
        Bins over the range of the errors.
    title : str, optional
    """
    bars = ax.stairs(np.zeros(bins), np.linspace(-1, 1, bins + 1), fill=True, color="C0")
    lines = {
        est.q: ax.axvline(
            0.0, color="black", lw=1.0, ls=_QUANTILE_STYLES.get(est.q, "-"), label=f"{est.q:.0%}"
        )
        for est in result.summary.force_error
    }
    ax.set(
        xlabel="final force error f_e(t_end) - f_ss (mN)",
        ylabel="runs",
        title=title or "force error of the runs that stopped bouncing",
    )
    ax.legend(title="quantiles", fontsize="x-small", title_fontsize="x-small", loc="upper right")
    empty = ax.text(
        0.5, 0.5, "every run still bouncing", transform=ax.transAxes, ha="center", va="center"
    )
    art = ForceErrorArtists(ax, bars, lines, empty, bins)
    update_force_error_histogram(art, result)
    return art


def update_force_error_histogram(art: ForceErrorArtists, result):
    """Show ``result`` on the artists of :func:`plot_force_error_histogram` (no new artists).

    Parameters
    ----------
    art : ForceErrorArtists
    result : forcepos.montecarlo.MonteCarloResult
    """
    errors = _quiet_errors(result) * _MN
    edges = _edges(errors, art.bins)
    counts, _ = np.histogram(errors, edges)
    art.bars.set_data(counts, edges)
    art.empty.set_visible(len(errors) == 0)
    for est in result.summary.force_error:
        line = art.quantiles[est.q]
        line.set_xdata([est.value * _MN] * 2)
        line.set_visible(bool(np.isfinite(est.value)))
    pad = 0.05 * (edges[-1] - edges[0])
    art.ax.set_xlim(edges[0] - pad, edges[-1] + pad)
    art.ax.set_ylim(0, max(1, counts.max()) * 1.1)


@dataclass(eq=False)
class StiffnessArtists:
    """Artists of :func:`plot_bouncing_by_stiffness`.

    Attributes
    ----------
    ax : Axes
    runs : StepPatch
        Runs per (logarithmic) bin of ``k_E``.
    bouncing : StepPatch
        Those of them with sustained bouncing.
    bins : int
    """

    ax: Axes
    runs: object
    bouncing: object
    bins: int


def plot_rest_times(ax: Axes, result, *, bins: int = 30, title: str | None = None):
    """Histogram of when the bouncing ends (s): the last contact event of each run classified at
    rest in contact (``monte_carlo(..., classify=True)``), with the runs' length ``t_end`` as a
    dashed line: the runs right of it were still bouncing in its last second, and rest later.

    Parameters
    ----------
    ax : Axes
    result : forcepos.montecarlo.MonteCarloResult
        Classified runs (the table's ``kind`` and ``last_event`` columns).
    bins : int
    title : str, optional
    """
    t = result.table
    if "kind" not in t:
        raise ValueError("result must hold classified runs: monte_carlo(..., classify=True)")
    at_rest = t["kind"].str.startswith("at rest")
    ends = t.loc[at_rest, "last_event"].to_numpy(dtype=float)
    ends = ends[np.isfinite(ends)]
    t_end = float(result.settings["t_end"])
    top = max(t_end * 1.2, float(ends.max()) * 1.05 if len(ends) else 0.0)
    late = result.summary.rested_late
    ax.hist(
        ends,
        bins=np.linspace(0.0, top, bins + 1),
        color="C0",
        label=f"{len(ends)} of {len(t)} runs at rest ({late} with a contact\nin the last second "
        f"of {t_end:g} s)",
    )
    ax.axvline(t_end, color="black", ls="--", lw=1.0, label=f"t_end = {t_end:g} s")
    ax.set(
        xlabel="last contact event (s)",
        ylabel="runs",
        title=title or "when the bouncing ends",
    )
    if not len(ends):
        ax.text(0.5, 0.4, "no run at rest", transform=ax.transAxes, ha="center")
    ax.legend(fontsize="x-small", loc="upper right")
    return ax


def plot_bouncing_by_stiffness(
    ax: Axes, result, *, bins: int = 15, title: str | None = None
) -> StiffnessArtists:
    """Histogram of the barrier stiffness ``k_E`` (N/m, log bins): all runs, and those still bouncing.

    Parameters
    ----------
    ax : Axes
    result : forcepos.montecarlo.MonteCarloResult
    bins : int
    title : str, optional
    """
    edges = np.geomspace(1.0, 10.0, bins + 1)
    runs = ax.stairs(np.zeros(bins), edges, color="0.35", lw=1.2, label="runs")
    bouncing = ax.stairs(
        np.zeros(bins), edges, fill=True, color="C3", alpha=0.7, label="sustained bouncing"
    )
    ax.set_xscale("log")
    ax.set(xlabel="barrier stiffness k_E (N/m)", ylabel="runs", title=title or "runs by k_E")
    ax.legend(fontsize="x-small", loc="upper left")
    art = StiffnessArtists(ax, runs, bouncing, bins)
    update_bouncing_by_stiffness(art, result)
    return art


def update_bouncing_by_stiffness(art: StiffnessArtists, result):
    """Show ``result`` on the artists of :func:`plot_bouncing_by_stiffness` (no new artists).

    Parameters
    ----------
    art : StiffnessArtists
    result : forcepos.montecarlo.MonteCarloResult
    """
    t = result.table
    k_E = t["k_E"].to_numpy(dtype=float)
    lo, hi = float(k_E.min()), float(k_E.max())
    if hi <= lo * (1 + 1e-9):
        lo, hi = lo / 1.5, hi * 1.5
    edges = np.geomspace(lo, hi, art.bins + 1)
    total, _ = np.histogram(k_E, edges)
    bouncing, _ = np.histogram(k_E[t["bouncing"].to_numpy(dtype=bool)], edges)
    art.runs.set_data(total, edges)
    art.bouncing.set_data(bouncing, edges)
    art.ax.set_xlim(edges[0], edges[-1])
    art.ax.set_ylim(0, max(1, total.max()) * 1.15)


@dataclass(eq=False)
class BouncingMapArtists:
    """Artists of :func:`plot_bouncing_map`.

    Attributes
    ----------
    ax : Axes
    mesh : QuadMesh
        The probability per cell.
    colorbar : Colorbar
    unstable : Line2D
        Markers on the cells whose loop is unstable in permanent contact.
    marks : Line2D or None
        The points given as ``marks`` (e.g. the report's settings).
    """

    ax: Axes
    mesh: object
    colorbar: object
    unstable: object
    marks: object


def _log_edges(centres: np.ndarray) -> np.ndarray:
    """Cell edges on a log axis around ``centres`` (geometric midpoints, half a step outside)."""
    logs = np.log10(centres)
    step = np.diff(logs) if len(logs) > 1 else np.array([1.0])
    inner = logs[:-1] + step / 2
    return 10 ** np.concatenate([[logs[0] - step[0] / 2], inner, [logs[-1] + step[-1] / 2]])


def plot_bouncing_map(
    ax: Axes,
    bmap,
    *,
    marks: Sequence | None = None,
    title: str | None = None,
) -> BouncingMapArtists:
    """The probability of sustained bouncing over ``(k_E, k_f)``: a colour per cell, unstable cells marked.

    Parameters
    ----------
    ax : Axes
    bmap : forcepos.montecarlo.BouncingMap
    marks : sequence of (k_E, k_f), optional
        Points to mark (N/m, m/N), e.g. the report's scenarios.
    title : str, optional
    """
    mesh = ax.pcolormesh(
        _log_edges(bmap.k_E),
        _log_edges(bmap.k_f),
        bmap.p,
        cmap="Reds",
        vmin=0.0,
        vmax=1.0,
        edgecolors="0.85",
        linewidth=0.3,
    )
    colorbar = ax.figure.colorbar(mesh, ax=ax, label="P(sustained bouncing)")
    i, j = np.nonzero(~bmap.stable)
    (unstable,) = ax.plot(
        bmap.k_E[j],
        bmap.k_f[i],
        ls="none",
        marker="x",
        color="black",
        ms=5,
        label="unstable in contact",
    )
    art_marks = None
    if marks:
        k_E, k_f = np.asarray(marks, dtype=float).T
        (art_marks,) = ax.plot(
            k_E, k_f, ls="none", marker="o", mfc="none", mec="C0", mew=1.5, ms=8, label="report"
        )
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set(
        xlabel="barrier stiffness k_E (N/m)",
        ylabel="force gain k_f (m/N)",
        title=title or f"P(sustained bouncing), {bmap.n} runs per cell",
    )
    ax.legend(fontsize="x-small", loc="lower left")
    return BouncingMapArtists(ax, mesh, colorbar, unstable, art_marks)


def plot_bounds_over_k_E(ax: Axes, regions: dict, *, robust: dict | None = None, aliases=()):
    """The single bound ``k_f_max`` (m/N) against the barrier stiffness, one curve per design.

    Parameters
    ----------
    ax : Axes
    regions : dict of str -> StableRegion
        Label -> :func:`forcepos.stable_region` of a design (exact at its points).
    robust : dict of str -> RobustBound, optional
        Label -> :func:`forcepos.robust_gain_bound` over the range: drawn as a dashed line at
        its ``k_f``, with its worst barrier marked, in the curve's colour.
    aliases : sequence of float
        Barrier stiffnesses (N/m) to mark with a dotted vertical line (e.g. where the contact
        mode reaches ``pi/T``).
    """
    robust = robust or {}
    for i, (label, region) in enumerate(regions.items()):
        colour = f"C{i}"
        k = np.asarray(region.k_f_max, dtype=float)
        shown = np.where(k > 0, k, np.nan)
        ax.loglog(region.k_E, shown, color=colour, lw=1.4, label=label)
        r = robust.get(label)
        if r is not None and r.k_f > 0:
            ax.axhline(r.k_f, color=colour, ls="--", lw=1.0)
            ax.plot([r.k_E_worst], [r.k_f], "o", color=colour, ms=5)
    for k in aliases:
        ax.axvline(k, color="0.5", ls=":", lw=1.0)
    ax.plot([], [], "k--", lw=1.0, label="robust k_f over the range (worst barrier: dot)")
    if aliases:
        ax.plot([], [], ":", color="0.5", label="contact mode at pi/T")
    ax.set(xlabel="barrier stiffness k_E (N/m)", ylabel="largest stable k_f (m/N)")
    ax.grid(True, which="major", alpha=0.3)
    ax.legend(fontsize="x-small", loc="best")
    return ax

"""Drawing of impacts and bouncing: the first contact's force pulse against the elastic estimate, contact events per second over a long run."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from matplotlib.axes import Axes

from .figure import legend_outside

__all__ = ["ImpactArtists", "plot_impacts", "ContactRateArtists", "plot_contact_rate"]


@dataclass(eq=False)
class ImpactArtists:
    """Artists of :func:`plot_impacts`, per label.

    Attributes
    ----------
    ax : Axes
    pulse : dict of str -> Line2D
        ``(t - impact.time) * 1e3, f_e`` (ms, N) over the first contact, from the exact state.
    elastic : dict of str -> Line2D
        The elastic estimate ``v sqrt(m_e k_E)`` (N), a horizontal segment over the contact.
    half_period : dict of str -> Line2D
        The contact mode's half period (ms), a vertical segment up to the elastic estimate.
    samples : dict of str -> Line2D
        ``f_e`` at the controller's samples during the contact (what the controller sees).
    """

    ax: Axes
    pulse: dict
    elastic: dict
    half_period: dict
    samples: dict


def plot_impacts(
    ax: Axes,
    runs: Mapping,
    impacts: Mapping,
    *,
    points: int = 400,
    title: str | None = None,
    legend: bool = True,
) -> ImpactArtists:
    """The force pulse of each run's first contact, against its elastic estimate and the contact mode's half period.

    Parameters
    ----------
    ax : Axes
    runs : mapping of str -> SimulationResult
        Label -> run.
    impacts : mapping of str -> Impact
        The same labels -> :func:`forcepos.analysis.impact.first_impact` of the run.
    points : int
        Points of each pulse (evaluated on the run's exact dense output).
    title : str, optional
    legend : bool
        A legend to the right of the axes, outside the data.
    """
    art = ImpactArtists(ax, {}, {}, {}, {})
    for i, (label, run) in enumerate(runs.items()):
        im = impacts[label]
        color = f"C{i}"
        end = im.time + (im.duration if math.isfinite(im.duration) else 2.0 * im.half_period)
        t = np.linspace(im.time, end, points)
        (art.pulse[label],) = ax.plot(
            (t - im.time) * 1e3, run.f_e_at(t), color=color, lw=1.4, label=label
        )
        (art.elastic[label],) = ax.plot(
            [0.0, (end - im.time) * 1e3],
            [im.elastic_force] * 2,
            color=color,
            lw=1.0,
            ls="--",
            label=f"{label}: v sqrt(m_e k_E) = {im.elastic_force:.3g} N",
        )
        (art.half_period[label],) = ax.plot(
            [im.half_period * 1e3] * 2,
            [0.0, im.elastic_force],
            color=color,
            lw=1.0,
            ls=":",
            label=f"{label}: half period of the contact mode, {im.half_period * 1e3:.3g} ms",
        )
        on = (run.t >= im.time) & (run.t <= end)
        (art.samples[label],) = ax.plot(
            (run.t[on] - im.time) * 1e3, run.f_e[on], "o", color=color, ms=4, label="_nolegend_"
        )
    ax.set_xlabel("time since the impact (ms)")
    ax.set_ylabel("f_e (N)")
    if title:
        ax.set_title(title)
    if legend:
        legend_outside(ax, fontsize="x-small")
    return art


@dataclass(eq=False)
class ContactRateArtists:
    """Artists of :func:`plot_contact_rate`: per label, the events per second as a step line.

    Attributes
    ----------
    ax : Axes
        The axes drawn on.
    rate : dict of str -> Line2D
        Per label, the events per second (step line).
    """

    ax: Axes
    rate: dict


def plot_contact_rate(
    ax: Axes,
    rates: Mapping,
    *,
    title: str | None = None,
    legend: bool = True,
) -> ContactRateArtists:
    """Contact events per second over long runs, one step line per run.

    Parameters
    ----------
    ax : Axes
    rates : mapping of str -> (edges, rate)
        Label -> :func:`forcepos.analysis.impact.contact_rate` of a run (s, 1/s).
    title : str, optional
        Say the horizon in it.
    legend : bool
        A legend to the right of the axes, outside the data.
    """
    art = ContactRateArtists(ax, {})
    end = 0.0
    for i, (label, (edges, rate)) in enumerate(rates.items()):
        edges, rate = np.asarray(edges, float), np.asarray(rate, float)
        (art.rate[label],) = ax.step(
            edges, np.append(rate, rate[-1:]), where="post", color=f"C{i}", lw=1.2, label=label
        )
        end = max(end, float(edges[-1]))
    ax.set_xlim(0.0, end)
    ax.set_ylim(bottom=0.0)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("contact events per second")
    if title:
        ax.set_title(title)
    if legend:
        legend_outside(ax, fontsize="x-small")
    return art

"""The study's tables, computed from the core, as the notebooks and the command line show them."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping

from .._table import Table
from ..analysis import impact, steady_state
from ..plant import Plant
from ..shortcuts import force_loop_margins, simulate
from ..simulation import SimulationResult, event_horizon
from . import paper
from .paper import Scenario

__all__ = [
    "parameters",
    "modes",
    "bounds",
    "sampled_bounds",
    "scenarios",
    "runs",
    "steady_states",
    "controllers_compared",
    "margins",
    "impacts",
    "bouncing",
    "contact_losses",
    "claims",
    "reproducible",
    "count_text",
    "instant_text",
    "quantity_text",
    "small_text",
]


def small_text(x: float, floor: float, fmt: str = ".2g") -> str:
    """``x`` formatted with ``fmt``, or ``"< floor"`` if ``|x| < floor``.

    For residues that are rounding (a placement error of 2e-12, the poles of a matched observer
    off the separated ones by 8e-10 1/s): their digits differ between two CPUs, the bound
    does not.

    Parameters
    ----------
    x : float
        The number.
    floor : float
        Below it (in absolute value) the number is rounding.
    fmt : str
        Its format above the floor.
    """
    return f"< {floor:.0e}" if abs(x) < floor else format(x, fmt)


def reproducible(run: SimulationResult) -> bool:
    """Whether a run's contact events are reproducible to their last digits: it has no
    :func:`~forcepos.simulation.run.event_horizon` (``k_E (1 ± 1e-12)`` gives the same events).

    The late events of a chaotic run (the sampled Fig. 8 over 60 s) depend on the last bit of
    rounding, so they differ between two CPUs' arithmetic: the tables quote them with ``≈``
    and fewer digits (and nbval, comparing saved notebooks on another machine, skips the
    digits after a ``≈``: ``notebooks/nbval_sanitize.cfg``).

    Parameters
    ----------
    run : SimulationResult
        A simulated run.
    """
    return not math.isfinite(event_horizon(run))


def count_text(n: int, exact: bool) -> str:
    """An event count: all digits, or ``"≈900"`` (two significant figures) if not ``exact``.

    Parameters
    ----------
    n : int
        The count.
    exact : bool
        Whether the number is reproducible on any machine (else quoted with ``≈``).
    """
    if exact or n < 100:
        return str(n) if exact else f"≈{n}"
    unit = 10 ** (math.floor(math.log10(n)) - 1)
    return f"≈{math.floor(n / unit + 0.5) * unit}"


def instant_text(t: float, exact: bool, digits: int = 3) -> str:
    """An instant (s): ``digits`` decimals, or one decimal with ``≈`` (``"≈31.6"``) if not
    ``exact``; ``"-"`` for none (``nan``).

    Parameters
    ----------
    t : float
        The instant (s), ``nan`` for none.
    exact : bool
        Whether the number is reproducible on any machine (else quoted with ``≈``).
    digits : int
        Decimals when exact.
    """
    if not math.isfinite(t):
        return "-"
    return f"{t:.{digits}f}" if exact else f"≈{t:.1f}"


def quantity_text(x: float, exact: bool, digits: int = 3) -> str:
    """A rate or a period: ``digits`` decimals, or two significant figures with ``≈``
    (``"≈16"``, ``"≈0.62"``) if not ``exact``; ``"-"`` for none (``nan``).

    Parameters
    ----------
    x : float
        The rate (1/s) or period (s), ``nan`` for none.
    exact : bool
        Whether the number is reproducible on any machine (else quoted with ``≈``).
    digits : int
        Decimals when exact.
    """
    if not math.isfinite(x):
        return "-"
    return f"{x:.{digits}f}" if exact else f"≈{x:.2g}"


def parameters(plant: Plant = paper.PLANT) -> Table:
    """The plant's parameters with their meaning and SI units (section 5).

    Parameters
    ----------
    plant : Plant
        The plant; default the report's.
    """
    rows = [
        ["m_r", "robot + actuator inertia", plant.m_r, "kg"],
        ["c_r", "robot + actuator damping", plant.c_r, "N s/m"],
        ["m_e", "end effector + sensor mass", plant.m_e, "kg"],
        ["c_s", "sensor damping", plant.c_s, "N s/m"],
        ["k_s", "sensor stiffness", plant.k_s, "N/m"],
    ]
    return Table(
        ["symbol", "meaning", "value", "unit"],
        [[a, b, f"{v:g}", u] for a, b, v, u in rows],
    )


def modes(
    plant: Plant = paper.PLANT, k_E_values: Iterable[float] = (0.0, *paper.K_E_VALUES)
) -> Table:
    """The plant's modes (eigenvalues of ``A(k_E)``, eq. 1) for each barrier stiffness.

    Parameters
    ----------
    plant : Plant
        The plant; default the report's.
    k_E_values : iterable of float
        Barrier stiffnesses (N/m).
    """
    return Table(
        ["k_E (N/m)", "mode", "eigenvalue (1/s)", "omega_n (rad/s)", "zeta"],
        [
            [
                f"{k_E:,.0f}",
                m.kind,
                f"{m.eigenvalue.real:.3f}{m.eigenvalue.imag:+.3f}j",
                f"{m.omega_n:.2f}",
                f"{m.zeta:.4f}",
            ]
            for k_E in k_E_values
            for m in plant.modes(k_E)
        ],
    )


def bounds() -> Table:
    """The tables' "max k_f k_E" for both pole sets, exactly, with the crossing frequency."""
    return Table(
        ["pole set", "k_E (N/m)", "max k_f k_E", "crossing (rad/s)", "method"],
        [
            [f"#{s}", f"{k_E:,.0f}", f"{b.g_max:.4f}", f"{b.omega:.3f}", b.method]
            for s in paper.POLE_SETS
            for k_E in paper.K_E_VALUES
            for b in [paper.bound(s, k_E)]
        ],
    )


def sampled_bounds(T: float = paper.T) -> Table:
    """The bounds of the continuous-time loop against the loop sampled at ``T`` (s).

    Both integrals of the sampled controller: SPEC's forward-rectangle sum (exact bound) and an
    analog integrator inside the sampled loop (guarded steps and Newton's method).

    Parameters
    ----------
    T : float
        Sampling period (s).
    """
    rows = []
    for s in paper.POLE_SETS:
        for k_E in paper.K_E_VALUES:
            g = paper.bound(s, k_E).g_max
            gs = paper.bound(s, k_E, T).g_max
            ga = paper.bound(s, k_E, T, "analog").g_max
            rows.append(
                [f"#{s}", f"{k_E:,.0f}", f"{g:.2f}", f"{gs:.2f}", f"{gs / g - 1:+.1%}", f"{ga:.2f}"]
            )
    ms = f"{T * 1e3:g} ms"
    return Table(
        [
            "pole set",
            "k_E (N/m)",
            "continuous",
            f"sampled {ms}",
            "change",
            f"{ms}, analog integral",
        ],
        rows,
    )


def scenarios() -> Table:
    """For Figs. 8-15: ``k_f k_E`` against the continuous and the 10 ms sampled bounds."""
    return Table(
        ["figure", "k_f k_E", "continuous bound", "10 ms bound", "as simulated"],
        [
            [
                r.scenario.figure,
                f"{r.g:g}",
                f"{r.g_max:.2f}",
                f"{r.g_max_sampled:.2f}",
                "stable" if r.stable_sampled else "UNSTABLE",
            ]
            for r in paper.scenario_stability()
        ],
    )


def runs(results: Mapping[str, SimulationResult]) -> Table:
    """Runs of section-5 figures: set-up, contact events and whether the sampled loop is stable.

    Counts, instants and periods of a run whose late events depend on rounding (not
    :func:`reproducible`) are quoted rounded, with ``≈``.

    Parameters
    ----------
    results : mapping of figure (e.g. ``"Fig. 8"``) -> SimulationResult
    """
    by_figure = {sc.figure: sc for sc in paper.SCENARIOS.values()}
    rows = []
    for figure, run in results.items():
        sc = by_figure[figure]
        exact = reproducible(run)
        last = run.contact_times[-1] if len(run.contact_times) else math.nan
        rows.append(
            [
                figure,
                f"#{sc.pole_set}",
                f"{run.k_E:,.0f}",
                f"{run.k_f:g}",
                f"{run.k_f * run.k_E:g}",
                count_text(len(run.contact_times), exact),
                instant_text(last, exact, 4),
                "stable" if paper.stable_sampled(sc) else "unstable",
            ]
        )
    return Table(
        [
            "figure",
            "pole set",
            "k_E (N/m)",
            "k_f (m/N)",
            "k_f k_E",
            "contact events",
            "last contact (s)",
            "as sampled",
        ],
        rows,
    )


def steady_states(figures: Iterable[Scenario], t_end: float = 40.0) -> Table:
    """Eqs. (19)-(24) against runs continued to ``t_end`` (s), and the report's printed errors.

    Combined position/force figures (``f_d = 0``): ``e_y`` (eq. 23) and ``f_e`` (eq. 24); pure
    force figures: ``e_y`` (eq. 19), ``f_e`` (eq. 20) and ``e_f`` (eq. 21) beside what the report
    prints. A loop that is unstable as
    sampled does not settle: the range of its contact force over the last 10 s is shown instead,
    to one significant figure (Fig. 8's bouncing is chaotic: its peak force moves by a few per
    cent when the start moves by 1e-15 m, so further digits would report rounding).

    Parameters
    ----------
    figures : iterable of Scenario
        Figures of section 5.
    t_end : float
        Length of each run (s).
    """
    printed = {
        paper.FIG14.figure: paper.TEXT[
            "pure force, k_f = 0.02: steady-state force error (N), f_d/(1 + k_f k_E)"
        ],
        paper.FIG15.figure: paper.TEXT[
            "pure force, k_f = 0.002: steady-state force error (N), f_d/(1 + k_f k_E)"
        ],
    }
    figures = list(figures)
    pure = [bool(sc.f_d) for sc in figures]
    e_y_eq = "(19)" if all(pure) else "(23)" if not any(pure) else "(19)/(23)"
    f_e_eq = "eq. (20)" if all(pure) else "eq. (24)" if not any(pure) else "eqs. (20)/(24)"
    rows = []
    for sc in figures:
        ss = steady_state(x_d=sc.x_d, f_d=sc.f_d, x_E=sc.x_E, k_E=sc.k_E, k_f=sc.k_f)
        run = simulate(sc.controller(), **{**sc, "t_end": t_end})
        late = run.f_e[run.t > t_end - 10.0]
        settled = paper.stable_sampled(sc)
        p = printed.get(sc.figure)
        rows.append(
            [
                sc.figure,
                f"{ss.e_y * 1e3:.6f}",
                f"{(run.x_e[-1] - sc.x_E) * 1e3:.6f}" if settled else "(bouncing)",
                f"{ss.f_e:.6f}",
                f"{run.f_e[-1]:.6f}" if settled else f"(0 to {late.max():.1g})",
                f"{ss.e_f:.6f}" if sc.f_d else "-",
                f"{sc.f_d - run.f_e[-1]:.6f}" if sc.f_d and settled else "-",
                p.text if p else "-",
            ]
        )
    return Table(
        [
            "figure",
            f"e_y eq. {e_y_eq} (mm)",
            f"e_y at {t_end:g} s (mm)",
            f"f_e {f_e_eq} (N)",
            f"f_e at {t_end:g} s (N)",
            "e_f eq. (21) (N)",
            f"e_f at {t_end:g} s (N)",
            "e_f paper (N)",
        ],
        rows,
    )


def controllers_compared(results: Mapping[str, SimulationResult]) -> Table:
    """Runs of one set-up by different controllers: contact events, the last break of contact,
    whether the run ends settled on the barrier (:func:`forcepos.analysis.impact.bouncing`), and
    the linear verdict of the loop in permanent contact.

    Counts, instants and periods of a run whose late events depend on rounding (not
    :func:`reproducible`) are quoted rounded, with ``≈``.

    Parameters
    ----------
    results : mapping of str -> SimulationResult
        Controller label -> its run of the set-up.
    """
    rows = []
    for name, run in results.items():
        b = impact.bouncing(run)
        exact = reproducible(run)
        rows.append(
            [
                name,
                f"{run.t_end:g}",
                count_text(b.events, exact),
                instant_text(b.last_break, exact, 2),
                "settled" if b.settled else "bouncing",
                run.verdict.message,
            ]
        )
    return Table(
        [
            "controller",
            "horizon (s)",
            "contact events",
            "last break (s)",
            "at the end",
            "verdict in permanent contact",
        ],
        rows,
    )


def _db(m) -> str:
    return f"{m.gain_margin_db:+.2f}"


def margins(figures: Iterable[Scenario] | None = None, T: float = paper.T) -> Table:
    """Gain and phase margins of each figure's force loop in contact, continuous and sampled at ``T``.

    The gain margin is exact (the bound over the figure's ``k_f k_E``, at the bound's crossing
    frequency); the phase margin is at the gain crossover (``|L| = 1``), also exact
    (:func:`forcepos.force_loop_margins`). The sampled loop is SPEC's forward-rectangle
    controller.

    Parameters
    ----------
    figures : iterable of Scenario, optional
        Figures of section 5; default all of them.
    T : float
        Sampling period (s) of the sampled loop.
    """
    figures = list(paper.SCENARIOS.values()) if figures is None else list(figures)
    rows = []
    for sc in figures:
        ctl = sc.controller()
        mc = force_loop_margins(ctl, sc.k_E, sc.k_f)
        ms = force_loop_margins(ctl, sc.k_E, sc.k_f, T=T)
        rows.append(
            [
                sc.figure,
                f"{sc.g:g}",
                _db(mc),
                f"{mc.phase_margin:+.2f}",
                f"{mc.gain_crossover:.3f}",
                f"{mc.phase_crossover:.3f}",
                _db(ms),
                f"{ms.phase_margin:+.2f}",
                f"{ms.gain_crossover:.3f}",
                f"{ms.phase_crossover:.3f}",
            ]
        )
    ms = f"{T * 1e3:g} ms"
    return Table(
        [
            "figure",
            "k_f k_E",
            "GM cont. (dB)",
            "PM cont. (deg)",
            "w_gc cont. (rad/s)",
            "w_pc cont. (rad/s)",
            f"GM {ms} (dB)",
            f"PM {ms} (deg)",
            f"w_gc {ms} (rad/s)",
            f"w_pc {ms} (rad/s)",
        ],
        rows,
    )


def impacts(results: Mapping[str, SimulationResult]) -> Table:
    """The first impact of each run: velocity, contact duration, peak force against the elastic estimate.

    Parameters
    ----------
    results : mapping of label -> SimulationResult
        Runs that reach the barrier from free space (see
        :func:`forcepos.analysis.impact.first_impact`).
    """
    rows = []
    for label, run in results.items():
        im = impact.first_impact(run)
        if im is None:
            rows.append([label, *["-"] * 9])
            continue
        rows.append(
            [
                label,
                f"{im.time:.4f}",
                f"{im.velocity * 1e3:.3f}",
                f"{im.duration * 1e3:.2f}",
                f"{im.half_period * 1e3:.2f}",
                f"{im.samples:.2f}" if math.isfinite(im.samples) else "-",
                f"{im.peak_force:.3f}",
                f"{im.elastic_force:.3f}",
                f"{im.steady_force:.4g}",
                f"{im.restitution:.3f}",
            ]
        )
    return Table(
        [
            "run",
            "impact (s)",
            "v at impact (mm/s)",
            "first contact (ms)",
            "half period, contact mode (ms)",
            "samples in contact",
            "peak f_e (N)",
            "v sqrt(m_e k_E) (N)",
            "steady f_e (N)",
            "restitution",
        ],
        rows,
    )


def bouncing(results: Mapping[str, SimulationResult], window: float = 20.0) -> Table:
    """Whether each run settles or keeps bouncing, its bounce period against the critical pair.

    Counts, instants and periods of a run whose late events depend on rounding (not
    :func:`reproducible`) are quoted rounded, with ``≈``.

    Parameters
    ----------
    results : mapping of label -> SimulationResult
    window : float
        The last part of each run (s) the rate and the period are measured over.
    """
    rows = []
    for label, run in results.items():
        b = impact.bouncing(run, window=window)
        c = b.critical
        exact = reproducible(run)
        rows.append(
            [
                label,
                f"{b.horizon:g}",
                count_text(b.events, exact),
                instant_text(b.last_break, exact),
                "settled" if b.settled else "bouncing",
                quantity_text(b.rate, exact, 2),
                quantity_text(b.period, exact),
                f"{c.period:.3f}",
                f"{c.growth_rate:+.3f}",
            ]
        )
    return Table(
        [
            "run",
            "horizon (s)",
            "contact events",
            "last break (s)",
            "at the end",
            f"events/s, last {window:g} s",
            "bounce period (s)",
            "critical pair period (s)",
            "its growth rate (1/s)",
        ],
        rows,
    )


def contact_losses(results: Mapping[str, SimulationResult]) -> Table:
    """Runs that start on the barrier: when contact is first lost and how far the force overshoots.

    Parameters
    ----------
    results : mapping of label -> SimulationResult
    """
    rows = []
    for label, run in results.items():
        loss = impact.first_contact_loss(run)
        rows.append(
            [
                label,
                f"{loss.time:.4f}" if math.isfinite(loss.time) else "stays on",
                f"{loss.peak_force:.2f}",
                f"{loss.peak_time:.4f}",
                f"{loss.overshoot:+.1%}",
                f"{loss.min_force_after_peak:.2f}",
            ]
        )
    return Table(
        [
            "run",
            "first break (s)",
            "peak f_e before (N)",
            "at (s)",
            "overshoot of f_d",
            "least f_e after the peak (N)",
        ],
        rows,
    )


def _run_shows(run) -> str:
    """What a long exact run shows, in one sentence from its numbers."""
    b = impact.bouncing(run)
    im = impact.first_impact(run)
    end = f"at {b.horizon:g} s"
    exact = reproducible(run)
    events = count_text(b.events, exact)
    if run.x_e[0] >= run.x_E:  # starts on the barrier (pure force)
        loss = impact.first_contact_loss(run)
        if not math.isfinite(loss.time):
            return (
                f"stays on the barrier: f_e peaks at {loss.peak_force:.4g} N and is "
                f"{run.f_e[-1]:.5g} N {end}"
            )
        return (
            f"leaves the barrier at {loss.time:.2f} s after f_e overshoots to "
            f"{loss.peak_force:.0f} N; still bouncing {end} ({events} events)"
        )
    first = (
        f"impact at {im.velocity * 1e3:.2f} mm/s, peak {im.peak_force:.3g} N "
        f"({im.peak_force / im.steady_force:.0f}x the steady {im.steady_force:.3g} N)"
    )
    if b.settled:
        stops = instant_text(b.last_break, exact, 2)
        return f"{first}; the bouncing stops at {stops} s ({events} events)"
    return (
        f"{first}; still bouncing {end}: {events} events, a cycle of {b.period:.2f} s "
        f"(critical pair {b.critical.period:.2f} s, growing at {b.critical.growth_rate:+.2f} 1/s)"
    )


def claims(results: Mapping[str, SimulationResult]) -> Table:
    """Per figure: what the report says it shows (:data:`forcepos.paper.REPORT_SAYS`) and what the exact run shows.

    Parameters
    ----------
    results : mapping of figure (e.g. ``"Fig. 8"``) -> SimulationResult
        Long runs (60 s, say): whether the bouncing stops needs them.
    """
    return Table(
        ["figure", "the report says", "the exact run shows"],
        [[f, paper.REPORT_SAYS[f], _run_shows(run)] for f, run in results.items()],
        align=["left", "left", "left"],
    )

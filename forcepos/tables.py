"""The study's tables, computed from the core, as the notebooks and the command line show them."""

from __future__ import annotations

from collections.abc import Iterable, Mapping

from . import paper
from ._table import Table
from .analysis import steady_state
from .model import Plant
from .paper import Scenario
from .simulation import SimulationResult, simulate

__all__ = [
    "parameters",
    "modes",
    "bounds",
    "sampled_bounds",
    "scenarios",
    "runs",
    "steady_states",
    "controllers_compared",
]


def parameters(plant: Plant = paper.PLANT) -> Table:
    """The plant's parameters with their meaning and SI units (section 5)."""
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
    """The plant's modes (eigenvalues of ``A(k_E)``, eq. 1) for each barrier stiffness."""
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
    analog integrator inside the sampled loop (scan and Brent's method).
    """
    rows = []
    for s in paper.POLE_SETS:
        for k_E in paper.K_E_VALUES:
            g = paper.bound(s, k_E).g_max
            gs = paper.bound(s, k_E, T).g_max
            ga = paper.bound(s, k_E, T, "continuous").g_max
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

    Parameters
    ----------
    results : mapping of figure (e.g. ``"Fig. 8"``) -> SimulationResult
    """
    by_figure = {sc.figure: sc for sc in paper.SCENARIOS.values()}
    rows = []
    for figure, run in results.items():
        sc = by_figure[figure]
        rows.append(
            [
                figure,
                f"#{sc.pole_set}",
                f"{run.k_E:,.0f}",
                f"{run.k_f:g}",
                f"{run.k_f * run.k_E:g}",
                str(len(run.contact_times)),
                f"{run.contact_times[-1]:.4f}" if len(run.contact_times) else "-",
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
    force figures: ``e_f`` (eq. 21) beside what the report prints. A loop that is unstable as
    sampled does not settle: the range of its contact force over the last 10 s is shown instead,
    to one significant figure (Fig. 8's bouncing is chaotic: its peak force moves by a few per
    cent when the start moves by 1e-15 m, so further digits would report rounding).
    """
    printed = {
        paper.FIG14.figure: paper.TEXT[
            "pure force, k_f = 0.02: steady-state force error (N), f_d/(1 + k_f k_E)"
        ],
        paper.FIG15.figure: paper.TEXT[
            "pure force, k_f = 0.002: steady-state force error (N), f_d/(1 + k_f k_E)"
        ],
    }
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
            "e_y eq. (23) (mm)",
            f"e_y at {t_end:g} s (mm)",
            "f_e eqs. (20)/(24) (N)",
            f"f_e at {t_end:g} s (N)",
            "e_f eq. (21) (N)",
            f"e_f at {t_end:g} s (N)",
            "e_f paper (N)",
        ],
        rows,
    )


def controllers_compared(results: Mapping[str, SimulationResult]) -> Table:
    """Runs of one set-up by different controllers: contact events and the linear verdict."""
    return Table(
        ["controller", "contact events", "verdict in permanent contact"],
        [[name, str(len(run.contact_times)), run.verdict.message] for name, run in results.items()],
    )

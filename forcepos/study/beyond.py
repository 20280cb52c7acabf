"""The report's open questions (section IV) answered: integral force control, the residual force, the wrist sensor, state estimation and actuator dynamics, as the tables and runs of notebook 06."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping

import numpy as np
from scipy.optimize import minimize_scalar

from .._checks import check_integer, check_positive
from .._table import Table
from ..analysis.equilibria import contact_equilibrium, free_drift, free_equilibrium
from ..analysis.impact import first_impact, peak_force
from ..analysis.transfer import loop_poles
from ..analysis.verdict import loop_verdict
from ..loop import Loop
from ..observer import design_observer
from ..options import SCENARIO
from ..parts import plant_part
from ..shortcuts import (
    force_gain_bound,
    free_motion_force_bound,
    integral_gain_bound,
    integral_region,
    simulate,
)
from ..simulation import SimulationResult
from ..simulation.run import simulate_loop
from . import paper
from .tables import small_text

__all__ = [
    "OBSERVER_SHAPE",
    "observer_poles",
    "OBSERVER_MODELS",
    "observer_for",
    "scenario_loop",
    "measured_force_at",
    "inertia_force_at",
    "peak_inertia_reading",
    "PEAK_XATOL",
    "integral_bounds",
    "common_integral_top",
    "regions",
    "findings",
    "integral_force_error",
    "off_barrier",
    "residual_force_cost",
    "wrist_bounds",
    "wrist_free_motion",
    "wrist_poles",
    "wrist_figures",
    "observer_bounds",
    "observer_mismatch",
    "actuator_lag_bounds",
    "actuator_lag_curves",
    "ACTUATOR_LAGS",
]

#: The observer poles of the study and the explorer: ``-a (1, 1.2, 1.4, 1.6)`` for one speed
#: ``a`` (1/s), distinct real poles (two measurements allow a pole twice at most).
OBSERVER_SHAPE = (1.0, 1.2, 1.4, 1.6)

#: The observer's models the study compares: a fixed model of the barrier (``k_E`` scaled by a
#: factor: 1 is the barrier's own, 0 the free-motion model) or one that switches with the
#: measured contact (``"switching"``, matched stiffness).
OBSERVER_MODELS = {
    "switching": ("switching", 1.0),
    "contact model": ("fixed", 1.0),
    "contact, k_E/2": ("fixed", 0.5),
    "contact, 2 k_E": ("fixed", 2.0),
    "free-motion model": ("fixed", 0.0),
}

#: Actuator lags (s) of the study.
ACTUATOR_LAGS = (0.0, 1e-3, 2e-3, 5e-3, 1e-2, 2e-2)

#: Time tolerance (s) to which :func:`peak_inertia_reading` refines each peak (``xatol`` of
#: :func:`scipy.optimize.minimize_scalar`, bounded).
PEAK_XATOL = 1e-12


def observer_poles(a: float) -> np.ndarray:
    """The study's observer poles for speed ``a`` (1/s): ``-a (1, 1.2, 1.4, 1.6)``.

    Parameters
    ----------
    a : float
        The observer's speed (1/s), > 0.
    """
    a = check_positive("a", a, "1/s")
    return -a * np.array(OBSERVER_SHAPE)


def observer_for(model: str, a: float, k_E: float, *, ratio: float | None = None, plant=None):
    """The observer of one of :data:`OBSERVER_MODELS` with poles :func:`observer_poles` ``(a)``.

    ``ratio`` overrides the model's stiffness factor (the model's ``k_E`` is ``ratio k_E``).

    Parameters
    ----------
    model : str
        One of :data:`OBSERVER_MODELS`: the observer's model (switching, or fixed at a multiple of
        ``k_E``).
    a : float
        The observer's speed (1/s): poles :func:`observer_poles` ``(a)``.
    k_E : float
        Barrier stiffness (N/m).
    ratio : float, optional
        The model's stiffness factor instead of the model's own (the model's ``k_E`` is ``ratio
        k_E``).
    plant : Plant, optional
        The plant; default the report's (:data:`forcepos.study.paper.PLANT`).
    """
    if model not in OBSERVER_MODELS:
        allowed = ", ".join(repr(m) for m in OBSERVER_MODELS)
        raise ValueError(f"model must be one of {allowed}; got {model!r}")
    kind, factor = OBSERVER_MODELS[model]
    factor = factor if ratio is None else ratio
    return design_observer(
        plant or paper.PLANT, observer_poles(a), k_E=factor * k_E, switching=kind == "switching"
    )


def scenario_loop(sc: paper.Scenario, **options) -> Loop:
    """The loop of a section-5 scenario (its controller and set points) with further options.

    Parameters
    ----------
    sc : Scenario
        A section-5 scenario (:mod:`forcepos.study.paper`).
    **options
        Loop options (:data:`forcepos.options.LOOP_OPTIONS`) and other :class:`forcepos.Loop`
        fields.
    """
    setting = {k: sc[k] for k in (*SCENARIO, "T")}
    return Loop(sc.controller(), **{**setting, **options})


# ----------------------------------------------------------------------------- forces of a run
def measured_force_at(run: SimulationResult, t=None, *, sensor: str = "wrist") -> np.ndarray:
    """The force a sensor reads along a run (N), at the samples or at times ``t`` (s).

    ``"wrist"``: the sensor's ``f_s = k_s (x_r - x_e) + c_s (v_r - v_e)``; ``"tip"``: ``f_e``.
    From the plant part's output rows (:func:`forcepos.parts.plant_part`) on the run's exact
    state.

    Parameters
    ----------
    run : SimulationResult
        A simulated run.
    t : array_like, optional
        Times (s) within the run; default its samples.
    sensor : {"wrist", "tip"}
        Which sensor reads the force.
    """
    if sensor == "tip":
        return run.f_e if t is None else run.f_e_at(t)
    x = run.x if t is None else run.state_at(t)
    return _wrist_reading(run)(x)


def _wrist_reading(run: SimulationResult):
    """``f_s`` (N) of plant states ``x`` (rows ``[x_r, v_r, x_e, v_e]``), as a function."""
    part = plant_part(run.loop.plant, run.k_E, contact=False, x_E=run.x_E)
    row = part.C[part.outputs.index("f_s")]  # on positions relative to the barrier
    offsets = part.offsets
    return lambda x: (x - offsets) @ row


def inertia_force_at(run: SimulationResult, t, *, h: float = 1e-6) -> np.ndarray:
    """``m_e d^2x_e/dt^2`` (N) at times ``t`` (s), by central differences of the exact ``v_e``.

    The dense output is the exact piecewise solution, so the difference is accurate to
    ``O(h^2)`` away from contact events and sample instants (where the acceleration's
    derivative jumps); ``h`` (s) is the step.

    Parameters
    ----------
    run : SimulationResult
        A simulated run.
    t : array_like
        Times (s) within the run, at least ``h`` from its ends.
    h : float
        Central-difference step (s).
    """
    t = np.asarray(t, dtype=float)
    v_plus = run.state_at(np.minimum(t + h, run.t_end))[:, 3]
    v_minus = run.state_at(np.maximum(t - h, 0.0))[:, 3]
    return run.loop.plant.m_e * (v_plus - v_minus) / (2.0 * h)


def peak_inertia_reading(run: SimulationResult, *, points: int = 40) -> tuple[float, float]:
    """The largest ``|f_s - f_e|`` (N) of a run and when it occurs (s), exact between samples.

    ``f_s - f_e = m_e d^2x_e/dt^2``: what the wrist sensor reads beyond the contact force.
    Bracketed on a grid of ``points`` per sample (per output step for a continuous
    controller) over the whole run, on the exact state (:meth:`SimulationResult.state_at`);
    each local maximum of the grid is refined by :func:`scipy.optimize.minimize_scalar`
    (bounded, on the bracket of its two neighbours, ``xatol`` = :data:`PEAK_XATOL` = 1e-12 s)
    on the exact reading, and the largest is returned.

    Parameters
    ----------
    run : SimulationResult
        A simulated run.
    points : int
        Grid points per sample (per output step with ``T=None``) on which the peaks are
        bracketed, >= 2.

    Returns
    -------
    peak : float
        ``max |f_s - f_e|`` (N).
    time : float
        When it occurs (s).
    """
    points = check_integer("points", points, minimum=2)
    f_s = _wrist_reading(run)

    def gap(t):
        x = run.state_at(t)
        return np.abs(f_s(x) - run.k_E * np.maximum(x[:, 2] - run.x_E, 0.0))

    step = (run.T or run.loop.output_step) / points
    t = np.linspace(0.0, run.t_end, max(3, int(math.ceil(run.t_end / step)) + 1))
    d = gap(t)
    j = int(np.argmax(d))
    best_f, best_t = float(d[j]), float(t[j])
    inner = np.r_[-np.inf, d, -np.inf]  # the ends bracket on one side
    peaks = np.flatnonzero((d >= inner[:-2]) & (d > inner[2:]) & (d > 0.0))
    for i in peaks:
        lo, hi = t[max(i - 1, 0)], t[min(i + 1, len(t) - 1)]
        res = minimize_scalar(
            lambda s: -float(gap([s])[0]),
            bounds=(lo, hi),
            method="bounded",
            options={"xatol": PEAK_XATOL},
        )
        if -res.fun > best_f:
            best_f, best_t = -float(res.fun), float(res.x)
    return best_f, best_t


# ----------------------------------------------------------------------------- integral action
def integral_bounds(T: float = paper.T, k_E_values: Iterable[float] = paper.K_E_VALUES) -> Table:
    """The largest stable ``k_i`` per pole set and barrier: the top of the (k_f, k_i) region and at the paper's ``k_f``.

    Continuous and sampled at ``T`` (s), exact (:func:`forcepos.integral_region` and its
    bound at each ``k_f``, :meth:`IntegralRegion.bound_at`, as
    :func:`forcepos.integral_gain_bound`). After each pole set's barriers a row "every
    barrier listed" gives what is stable on all of them at once: the largest ``k_i`` stable at
    one ``k_f`` on every barrier (the top of the regions' intersection,
    :func:`common_integral_top`), that ``k_f``, the common ``k_f`` range (the least
    ``k_f_end``) and, at each of the paper's ``k_f``, the least of the barriers' bounds.

    Parameters
    ----------
    T : float
        Sampling period (s) of the sampled loops beside the continuous ones.
    k_E_values : iterable of float
        Barrier stiffnesses (N/m); default the report's :data:`forcepos.study.paper.K_E_VALUES`.
    """
    k_E_values = tuple(k_E_values)
    rows = []
    for s in paper.POLE_SETS:
        ctl = paper.controller(s)
        regs = {Ts: [integral_region(ctl, k_E, T=Ts) for k_E in k_E_values] for Ts in (None, T)}
        at = {
            (k_f, Ts): [r.bound_at(k_f).k_i_max for r in regs[Ts]]
            for k_f in paper.K_F_VALUES
            for Ts in (None, T)
        }
        for n, k_E in enumerate(k_E_values):
            cells = [f"#{s}", f"{k_E:,.0f}"]
            for Ts in (None, T):
                r = regs[Ts][n]
                cells += [f"{r.k_i_top:.4g}", f"{r.k_f_top:.4g}", f"{r.k_f_end:.4g}"]
            for k_f in paper.K_F_VALUES:
                for Ts in (None, T):
                    cells.append(f"{at[(k_f, Ts)][n]:.4g}")
            rows.append(cells)
        cells = [f"#{s}", "every barrier listed"]
        for Ts in (None, T):
            k_i, k_f = common_integral_top(regs[Ts])
            cells += [f"{k_i:.4g}", f"{k_f:.4g}", f"{min(r.k_f_end for r in regs[Ts]):.4g}"]
        for k_f in paper.K_F_VALUES:
            for Ts in (None, T):
                cells.append(f"{min(at[(k_f, Ts)]):.4g}")
        rows.append(cells)
    ms = f"{T * 1e3:g} ms"
    head = ["pole set", "k_E (N/m)"]
    for where in ("continuous", ms):
        head += [f"largest k_i ({where})", "at k_f", "k_f range"]
    for k_f in paper.K_F_VALUES:
        head += [f"max k_i at k_f = {k_f:g}", f"({ms})"]
    return Table(head, rows, title="k_i in m/(N s), k_f in m/N; k_f range: 0 <= k_f < value")


def common_integral_top(regions: Iterable, *, points: int = 60) -> tuple[float, float]:
    """The largest ``k_i`` (m/(N s)) stable at one ``k_f`` on every region's barrier, and that ``k_f`` (m/N).

    The top of the regions' intersection, ``max over k_f of min over regions of
    k_i_max(k_f)``, with ``k_f`` in the common range ``[0, min k_f_end)``. When the lowest
    region's top lies inside every other region it is the answer, exactly; otherwise the
    least bound (:meth:`IntegralRegion.bound_at`, exact at each ``k_f``) is bracketed on
    ``points`` values of ``k_f`` (and each region's top) and its largest refined by
    :func:`scipy.optimize.minimize_scalar` (bounded, ``xatol`` 1e-12 of the range).

    Parameters
    ----------
    regions : iterable of IntegralRegion
        The regions (:func:`forcepos.integral_region`), one per barrier, none empty.
    points : int
        Grid points in ``k_f`` on which the top is bracketed, >= 3.
    """
    regions = list(regions)
    points = check_integer("points", points, minimum=3)
    if not regions or any(not len(r.k_f) for r in regions):
        raise ValueError("regions must be one or more non-empty IntegralRegions")
    low = min(regions, key=lambda r: r.k_i_top)
    if all(r is low or r.bound_at(low.k_f_top).k_i_max >= low.k_i_top for r in regions):
        return float(low.k_i_top), float(low.k_f_top)
    end = min(r.k_f_end for r in regions)

    def least(k_f):
        return min(r.bound_at(k_f).k_i_max for r in regions)

    grid = np.union1d(
        np.linspace(0.0, end, points, endpoint=False),
        [r.k_f_top for r in regions if r.k_f_top < end],
    )
    k_i = np.array([least(k_f) for k_f in grid])
    i = int(np.argmax(k_i))
    lo, hi = grid[max(i - 1, 0)], grid[i + 1] if i + 1 < len(grid) else end
    res = minimize_scalar(
        lambda k_f: -least(k_f), bounds=(lo, hi), method="bounded", options={"xatol": 1e-12 * end}
    )
    if -res.fun > k_i[i]:
        return -float(res.fun), float(res.x)
    return float(k_i[i]), float(grid[i])


def integral_force_error(cases: Mapping | None = None, t_end: float = 40.0) -> Table:
    """The force error at ``t_end`` (s) with and without integral action, against eq. (21).

    Parameters
    ----------
    cases : mapping of Scenario -> float
        The integral gain ``k_i`` (m/(N s)) to add to each scenario; default Fig. 14 with 0.05
        and Fig. 15 with 0.001 (inside their sampled regions, where the slowest poles decay
        fastest: -2.1 and -0.53 1/s, settled by 40 s).
    t_end : float
        Duration (s).
    """
    cases = {paper.FIG14: 0.05, paper.FIG15: 0.001} if cases is None else cases
    rows = []
    for sc, k_i in cases.items():
        ctl = sc.controller()
        with_ki = simulate(ctl, **{**sc, "t_end": t_end}, k_i=k_i)
        plain = simulate(ctl, **{**sc, "t_end": t_end})
        rows.append(
            [
                sc.figure,
                f"{k_i:g}",
                "stable" if loop_verdict(scenario_loop(sc, k_i=k_i)).stable else "unstable",
                f"{sc.f_d / (1 + sc.g):.6f}",
                f"{sc.f_d - plain.f_e[-1]:.6f}",
                small_text(sc.f_d - with_ki.f_e[-1], 1e-9, ".1e"),  # zero to rounding
            ]
        )
    return Table(
        [
            "figure",
            "k_i (m/(N s))",
            "sampled loop",
            "e_f eq. (21) (N)",
            f"e_f at {t_end:g} s, k_i = 0 (N)",
            f"e_f at {t_end:g} s with k_i (N)",
        ],
        rows,
    )


def regions(T: float = paper.T, k_E_values: Iterable[float] = paper.K_E_VALUES) -> dict:
    """The (k_f, k_i) regions of both pole sets: ``{title: {"continuous": r, "T = .. ms": r}}``.

    Parameters
    ----------
    T : float
        Sampling period (s) of the sampled loops beside the continuous ones.
    k_E_values : iterable of float
        Barrier stiffnesses (N/m); default the report's :data:`forcepos.study.paper.K_E_VALUES`.
    """
    out = {}
    for s in paper.POLE_SETS:
        ctl = paper.controller(s)
        for k_E in k_E_values:
            out[f"pole set #{s}, k_E = {k_E:,.0f} N/m"] = {
                "continuous": integral_region(ctl, k_E),
                f"sampled, T = {T * 1e3:g} ms": integral_region(ctl, k_E, T=T),
            }
    return out


def off_barrier(cases: Mapping[str, dict], t_end: float = 20.0) -> tuple[Table, dict, dict]:
    """Runs of the undesired equilibrium and its remedy: where each ends against the closed form.

    Parameters
    ----------
    cases : mapping of label -> dict
        Each ``{"scenario": Scenario, **loop options}`` (e.g. ``k_i``, ``f_res``, ``x_d``).
    t_end : float
        Duration (s).

    Returns
    -------
    table : Table
        Per case: contact events, the last, ``w`` at the end, the closed-form rest position
        (off the barrier ``x_d + k_f f_set + k_i w``; in contact ``x_E + f_set/k_E`` with
        ``k_i > 0``, else eq. 19), the run's ``x_e`` and ``f_e`` at ``t_end``, and its first
        impact (:func:`forcepos.analysis.impact.first_impact`): the approach speed at the
        first contact and the first contact's peak force, exact between samples ("-": no
        contact).
    runs : dict of label -> SimulationResult
    rests : dict of label -> Equilibrium
        The closed-form rest state of each run.
    """
    rows, runs, rests = [], {}, {}
    for label, spec in cases.items():
        spec = dict(spec)
        sc = spec.pop("scenario")
        loop = scenario_loop(sc, **spec)
        run = simulate_loop(loop, t_end=t_end)
        runs[label] = run
        names = run.state_names
        w = float(run.states[-1, names.index("w")]) if "w" in names else 0.0
        off = run.x_e[-1] < loop.x_E
        rest = free_equilibrium(loop, w=w) if off else contact_equilibrium(loop)
        rests[label] = rest
        rows.append(
            [
                label,
                f"{loop.k_i:g}",
                f"{loop.f_res:g}",
                f"{(loop.x_d - loop.x_E) * 1e3:+g}",
                str(len(run.contact_times)),
                f"{run.contact_times[-1]:.3f}" if len(run.contact_times) else "-",
                f"{w:.6g}",
                ("off: " if off else "on: ") + f"{rest.x_e * 1e3:.6f}",
                f"{run.x_e[-1] * 1e3:.6f}",
                f"{run.f_e[-1]:.6g}",
                *_impact_cells(run),
            ]
        )
    table = Table(
        [
            "case",
            "k_i (m/(N s))",
            "f_res (N)",
            "x_d - x_E (mm)",
            "contact events",
            "last contact (s)",
            "w at end (N s)",
            "rest x_e, closed form (mm)",
            f"x_e at {t_end:g} s (mm)",
            f"f_e at {t_end:g} s (N)",
            "first impact (mm/s)",
            "its peak f_e, exact (N)",
        ],
        rows,
    )
    return table, runs, rests


def _impact_cells(run: SimulationResult) -> list[str]:
    """The first impact's approach speed (mm/s) and peak force (N, exact), or dashes."""
    im = first_impact(run)
    if im is None:
        return ["-", "-"]
    return [f"{im.velocity * 1e3:.4g}", f"{im.peak_force:.4g}"]


def residual_force_cost(
    sc: paper.Scenario = paper.FIG9,
    f_res_values: Iterable[float] = (0.5, 1.0, 2.0),
    k_i_values: Iterable[float] = (0.0, 0.1),
) -> Table:
    """What the residual force costs in free space: the positioning error before contact, and the impact.

    In free space the force set point ``f_res`` moves the command by ``k_f f_res`` and, with
    integral action, ramps it at ``k_i f_res``; the end effector follows with a lag
    (:func:`forcepos.free_drift`). Beside it, the run's error ``x_e - x_e(f_res = 0)`` just
    before its first contact (``x_d = x_E + delta`` from rest at the origin, as in Fig. 9), and
    its first impact with and without ``f_res`` (:func:`forcepos.analysis.impact.first_impact`):
    the approach speed at the first contact (mm/s, the exact state there) and the first
    contact's peak force (N, exact between samples).

    Parameters
    ----------
    sc : Scenario
        The scenario whose loop and run are measured; default Fig. 9.
    f_res_values : iterable of float
        Residual forces (N).
    k_i_values : iterable of float
        Integral force gains (m/(N s)); 0 is the report's ``H = k_f``.
    """
    rows = []
    base = {}
    for k_i in k_i_values:
        base[k_i] = simulate_loop(scenario_loop(sc, k_i=k_i), t_end=sc.t_end)

    def impact(run):
        im = first_impact(run)
        return im.velocity * 1e3, im.peak_force

    for k_i in k_i_values:
        for f_res in f_res_values:
            loop = scenario_loop(sc, k_i=k_i, f_res=f_res)
            drift = free_drift(loop)
            run = simulate_loop(loop, t_end=sc.t_end)
            ref = base[k_i]
            first = min(run.contact_times[0], ref.contact_times[0])
            k = int(np.searchsorted(run.t, first)) - 1
            rows.append(
                [
                    f"{k_i:g}",
                    f"{f_res:g}",
                    f"{sc.k_f * f_res * 1e3:.4g}",
                    f"{drift.rate * 1e3:.4g}",
                    f"{drift.lag * 1e3:.4g}",
                    f"{run.contact_times[0]:.3f}",
                    f"{ref.contact_times[0]:.3f}",
                    f"{(run.x_e[k] - ref.x_e[k]) * 1e3:.4g}",
                    *(f"{v:.4g}" for pair in zip(impact(run), impact(ref)) for v in pair),
                ]
            )
    return Table(
        [
            "k_i (m/(N s))",
            "f_res (N)",
            "offset k_f f_res (mm)",
            "drift k_i f_res (mm/s)",
            "lag (mm)",
            "first contact (s)",
            "without f_res (s)",
            "x_e error before contact (mm)",
            "first impact (mm/s)",
            "without f_res (mm/s)",
            "its peak f_e, exact (N)",
            "without f_res (N)",
        ],
        rows,
    )


# ----------------------------------------------------------------------------- the wrist sensor
def wrist_bounds(T: float = paper.T, k_E_values: Iterable[float] = paper.K_E_VALUES) -> Table:
    """The bounds of ``k_f k_E`` with the force measured at the tip and at the wrist, per barrier.

    Exact (:func:`forcepos.force_gain_bound`); "change" is wrist / tip - 1, which depends
    strongly on ``k_E``.

    Parameters
    ----------
    T : float
        Sampling period (s) of the sampled loops beside the continuous ones.
    k_E_values : iterable of float
        Barrier stiffnesses (N/m), > 0; default the report's
        :data:`forcepos.study.paper.K_E_VALUES`.
    """
    rows = []
    for s in paper.POLE_SETS:
        ctl = paper.controller(s)
        for k_E in k_E_values:
            cells = [f"#{s}", f"{k_E:,.0f}"]
            for Ts in (None, T):
                tip = force_gain_bound(ctl, k_E, T=Ts).g_max
                wrist = force_gain_bound(ctl, k_E, T=Ts, sensor="wrist").g_max
                cells += [f"{tip:.2f}", f"{wrist:.2f}", f"{wrist / tip - 1:+.2%}"]
            rows.append(cells)
    ms = f"{T * 1e3:g} ms"
    return Table(
        [
            "pole set",
            "k_E (N/m)",
            "tip",
            "wrist",
            "change",
            f"tip, {ms}",
            f"wrist, {ms}",
            "change",
        ],
        rows,
        title="max k_f k_E, exact; change: wrist / tip - 1",
    )


def _pole_list(poles) -> str:
    return ", ".join(
        f"{p.real:.4g}" + (f" ± j{p.imag:.4g}" if p.imag else "") for p in poles if p.imag >= 0
    )


def wrist_poles(k_E: float = 1e5, k_f: float = 0.02, T: float = paper.T) -> Table:
    """The loop's poles in contact at ``k_f`` with the force measured at the tip and at the wrist.

    Parameters
    ----------
    k_E : float
        Barrier stiffness (N/m).
    k_f : float
        Force-feedback gain (m/N).
    T : float
        Sampling period (s) of the sampled loops beside the continuous ones.
    """
    rows = []
    for s in paper.POLE_SETS:
        ctl = paper.controller(s)
        tip = loop_poles(Loop(ctl, k_E=k_E, k_f=k_f))
        wrist = loop_poles(Loop(ctl, k_E=k_E, k_f=k_f, sensor="wrist"))
        moved = max(float(np.min(np.abs(tip - p))) for p in wrist)
        radius = [
            float(np.max(np.abs(loop_poles(Loop(ctl, k_E=k_E, k_f=k_f, T=T, sensor=sensor)))))
            for sensor in ("tip", "wrist")
        ]
        rows.append(
            [
                f"#{s}",
                _pole_list(tip),
                _pole_list(wrist),
                f"{moved:.3g}",
                f"{radius[0]:.6f} / {radius[1]:.6f}",
            ]
        )
    return Table(
        [
            "pole set",
            "tip (1/s)",
            "wrist (1/s)",
            "moved (1/s)",
            f"spectral radius, {T * 1e3:g} ms (tip / wrist)",
        ],
        rows,
        title=f"in contact, k_E = {k_E:,.0f} N/m, k_f = {k_f:g} m/N",
    )


def wrist_free_motion(T: float = paper.T, k_f: float = 0.02) -> Table:
    """The wrist sensor's force loop in free motion: its bound in ``k_f`` and the poles at ``k_f``.

    Parameters
    ----------
    T : float
        Sampling period (s) of the sampled loops beside the continuous ones.
    k_f : float
        Force-feedback gain (m/N) at which the free-motion poles are given.
    """
    rows = []
    for s in paper.POLE_SETS:
        ctl = paper.controller(s)
        free = Loop(ctl, k_E=0.0, k_f=k_f, sensor="wrist")
        poles = _pole_list(loop_poles(free))
        rows.append(
            [
                f"#{s}",
                f"{free_motion_force_bound(ctl).k_f_max:.4g}",
                f"{free_motion_force_bound(ctl, T=T).k_f_max:.4g}",
                ", ".join(f"{p:g}" for p in ctl.poles),
                poles,
            ]
        )
    return Table(
        [
            "pole set",
            "max k_f, free motion (m/N)",
            f"{T * 1e3:g} ms",
            "designed poles (1/s)",
            f"free-motion poles at k_f = {k_f:g} (1/s)",
        ],
        rows,
    )


def wrist_figures(
    scenarios: Iterable[paper.Scenario] = (paper.FIG8, paper.FIG13),
) -> tuple[Table, dict]:
    """Figs. 8 and 13 with the force measured at the tip (the report's) and at the wrist.

    Returns the table and the runs by ``(figure, sensor)``. The table: contact events, the
    first impact's approach speed (mm/s, :func:`forcepos.analysis.impact.first_impact`), the
    peak contact force (N) over the whole run (:func:`forcepos.analysis.impact.peak_force`:
    bracketed on 40 points a sample, refined by Brent's method on the exact state), the peak
    inertia force in the wrist reading ``max |f_s - f_e|`` (N) over the whole run
    (:func:`peak_inertia_reading`: bracketed on 40 points a sample, each bracket refined by
    bounded :func:`scipy.optimize.minimize_scalar` with ``xatol`` = 1e-12 s on the exact
    reading), both exact between samples, ``x_e`` at the end (mm) and the verdict in permanent
    contact.

    Parameters
    ----------
    scenarios : iterable of Scenario
        The scenarios to run with both sensors; default Figs. 8 and 13.
    """
    rows, runs = [], {}
    for sc in scenarios:
        for sensor in ("tip", "wrist"):
            run = simulate(sc.controller(), **sc, sensor=sensor)
            runs[(sc.figure, sensor)] = run
            im = first_impact(run)
            rows.append(
                [
                    sc.figure,
                    sensor,
                    str(len(run.contact_times)),
                    "-" if im is None else f"{im.velocity * 1e3:.4g}",
                    f"{peak_force(run, 0.0, run.t_end)[0]:.4g}",
                    f"{peak_inertia_reading(run)[0]:.4g}",
                    f"{run.x_e[-1] * 1e3:.4f}",
                    run.verdict.message,
                ]
            )
    table = Table(
        [
            "figure",
            "sensor",
            "contact events",
            "first impact (mm/s)",
            "peak f_e, exact, between samples (N)",
            "peak |f_s - f_e|, exact, between samples (N)",
            f"x_e at {sc.t_end:g} s (mm)",
            "in permanent contact, as sampled",
        ],
        rows,
    )
    return table, runs


# ----------------------------------------------------------------------------- observers
def observer_bounds(
    pole_set: int = 1,
    speeds: Iterable[float] = (20.0, 50.0, 100.0, 200.0, 500.0),
    k_E: float = 1e5,
    T: float = paper.T,
) -> Table:
    """How observer poles and the observer's model move the bounds, and free motion's verdict.

    For each observer speed ``a`` (poles :func:`observer_poles`) and model of
    :data:`OBSERVER_MODELS`: the continuous and sampled bounds of ``k_f k_E`` in contact and
    whether the loop is stable in free motion (continuous / sampled).

    Parameters
    ----------
    pole_set : int
        The report's pole set, 1 or 2.
    speeds : iterable of float
        Observer speeds ``a`` (1/s).
    k_E : float
        Barrier stiffness (N/m).
    T : float
        Sampling period (s) of the sampled loops beside the continuous ones.
    """
    ctl = paper.controller(pole_set)
    rows = [
        [
            "none (every state measured)",
            "-",
            f"{force_gain_bound(ctl, k_E).g_max:.1f}",
            f"{force_gain_bound(ctl, k_E, T=T).g_max:.1f}",
            "stable / stable",
        ]
    ]
    for a in speeds:
        for model in OBSERVER_MODELS:
            obs = observer_for(model, a, k_E)
            free = [
                loop_verdict(Loop(ctl, k_E=k_E, observer=obs, T=Ts).free_motion()).stable
                for Ts in (None, T)
            ]
            rows.append(
                [
                    model,
                    f"{a:g}",
                    f"{force_gain_bound(ctl, k_E, observer=obs).g_max:.1f}",
                    f"{force_gain_bound(ctl, k_E, T=T, observer=obs).g_max:.1f}",
                    " / ".join("stable" if v else "UNSTABLE" for v in free),
                ]
            )
    return Table(
        [
            "observer model",
            "speed a (1/s)",
            "max k_f k_E",
            f"max k_f k_E, {T * 1e3:g} ms",
            "free motion (continuous / sampled)",
        ],
        rows,
        title=f"pole set #{pole_set}, k_E = {k_E:,.0f} N/m; observer poles -a (1, 1.2, 1.4, 1.6)",
    )


def observer_mismatch(
    pole_set: int = 1,
    a: float = 50.0,
    k_E: float = 1e5,
    k_f: float = 0.02,
    ratios: Iterable[float] = (1.0, 0.9, 0.5, 2.0, 0.0),
    T: float = paper.T,
) -> Table:
    """How far the loop's poles move off the separated ones when the model's ``k_E`` is off.

    With a matched model the poles in contact are the controller's and the observer's
    (separation); with the model's stiffness ``ratio k_E`` they are not: the largest distance
    from a pole of the loop to the nearest separated one (1/s; sampled: in the z-plane) and the
    largest real part (growth rate).

    Parameters
    ----------
    pole_set : int
        The report's pole set, 1 or 2.
    a : float
        The observer's speed (1/s).
    k_E : float
        Barrier stiffness (N/m).
    k_f : float
        Force-feedback gain (m/N).
    ratios : iterable of float
        The model's stiffness over the barrier's (0: the free-motion model).
    T : float
        Sampling period (s) of the sampled loops beside the continuous ones.
    """
    ctl = paper.controller(pole_set)
    rows = []
    for ratio in ratios:
        obs = design_observer(paper.PLANT, observer_poles(a), k_E=ratio * k_E)
        cells = [f"{ratio:g}"]
        for Ts in (None, T):
            loop = Loop(ctl, k_E=k_E, k_f=k_f, T=Ts, observer=obs)
            got = loop_poles(loop)
            plain = loop_poles(Loop(ctl, k_E=k_E, k_f=k_f, T=Ts))
            sep = np.r_[plain, obs.poles if Ts is None else np.exp(obs.poles * Ts)]
            moved = max(float(np.min(np.abs(sep - p))) for p in got)
            v = loop_verdict(loop)
            # a matched model moves them by rounding only (1e-10 1/s, 1e-13 in z)
            floor = 1e-8 if Ts is None else 1e-11
            cells += [small_text(moved, floor, ".4g"), f"{v.growth_rate:+.4g}"]
        rows.append(cells)
    ms = f"{T * 1e3:g} ms"
    return Table(
        [
            "model k_E / k_E",
            "poles moved (1/s)",
            "growth rate (1/s)",
            f"poles moved, {ms} (z)",
            f"growth rate, {ms} (1/s)",
        ],
        rows,
        title=(
            f"pole set #{pole_set}, k_E = {k_E:,.0f} N/m, k_f = {k_f:g} m/N, fixed model, "
            f"observer poles -{a:g} (1, 1.2, 1.4, 1.6) 1/s"
        ),
    )


# ----------------------------------------------------------------------------- actuator
def actuator_lag_bounds(
    taus: Iterable[float] = ACTUATOR_LAGS, k_E: float = 1e5, T: float = paper.T
) -> Table:
    """The bounds of ``k_f k_E`` as the actuator lag ``tau`` grows, per pole set (exact).

    Parameters
    ----------
    taus : iterable of float
        Actuator lags (s), 0 for none.
    k_E : float
        Barrier stiffness (N/m).
    T : float
        Sampling period (s) of the sampled loops beside the continuous ones.
    """
    rows = []
    for s in paper.POLE_SETS:
        ctl = paper.controller(s)
        ref = [force_gain_bound(ctl, k_E, T=Ts).g_max for Ts in (None, T)]
        for tau in taus:
            cells = [f"#{s}", f"{tau * 1e3:g}"]
            for Ts, g0 in zip((None, T), ref):
                g = force_gain_bound(ctl, k_E, T=Ts, actuator_lag=tau).g_max
                cells += [f"{g:.2f}", f"{g / g0 - 1:+.1%}" if tau else "-"]
            rows.append(cells)
    ms = f"{T * 1e3:g} ms"
    return Table(
        ["pole set", "tau (ms)", "max k_f k_E", "lost", f"max k_f k_E, {ms}", "lost"],
        rows,
        title=f"k_E = {k_E:,.0f} N/m",
    )


def actuator_lag_curves(taus, k_E: float = 1e5, T: float = paper.T) -> dict:
    """The bounds against the actuator lag, relative to none: ``{"set #s, where": [ratio, ...]}``.

    Parameters
    ----------
    taus : iterable of float
        Actuator lags (s), 0 for none.
    k_E : float
        Barrier stiffness (N/m).
    T : float
        Sampling period (s) of the sampled loops beside the continuous ones.
    """
    out = {}
    for s in paper.POLE_SETS:
        ctl = paper.controller(s)
        for Ts, where in ((None, "continuous"), (T, f"{T * 1e3:g} ms")):
            g0 = force_gain_bound(ctl, k_E, T=Ts).g_max
            out[f"set #{s}, {where}"] = [
                force_gain_bound(ctl, k_E, T=Ts, actuator_lag=tau).g_max / g0 for tau in taus
            ]
    return out


def findings(T: float = paper.T, k_E: float = 1e5) -> list[str]:
    """The closing note's numbers, each computed here (notebook 06 prints them).

    Parameters
    ----------
    T : float
        Sampling period (s) of the sampled loops beside the continuous ones.
    k_E : float
        Barrier stiffness (N/m).
    """
    out = []
    for s in paper.POLE_SETS:
        ctl = paper.controller(s)
        rc, rs = integral_region(ctl, k_E), integral_region(ctl, k_E, T=T)
        at = [integral_gain_bound(ctl, k_E, 0.02, T=Ts).k_i_max for Ts in (None, T)]
        out.append(
            f"pole set #{s}, k_E = {k_E:,.0f} N/m: largest stable k_i = {rc.k_i_top:.4g} m/(N s) "
            f"(continuous, at k_f = {rc.k_f_top:.3g} m/N), {rs.k_i_top:.4g} sampled at "
            f"{T * 1e3:g} ms (at k_f = {rs.k_f_top:.3g}); at the report's k_f = 0.02: "
            f"{at[0]:.4g} / {at[1]:.4g}"
        )
    for s in paper.POLE_SETS:
        ctl = paper.controller(s)
        tip = [force_gain_bound(ctl, k_E, T=Ts).g_max for Ts in (None, T)]
        wrist = [force_gain_bound(ctl, k_E, T=Ts, sensor="wrist").g_max for Ts in (None, T)]
        lag = [force_gain_bound(ctl, k_E, T=Ts, actuator_lag=5e-3).g_max for Ts in (None, T)]
        free = free_motion_force_bound(ctl, T=T).k_f_max
        out.append(
            f"pole set #{s}: wrist sensor bound {wrist[0]:.2f} vs tip {tip[0]:.2f} "
            f"({wrist[0] / tip[0] - 1:+.2%}), sampled {wrist[1]:.2f} vs {tip[1]:.2f} "
            f"({wrist[1] / tip[1] - 1:+.2%}); off the barrier the wrist loop needs "
            f"k_f < {free:.4g} m/N ({T * 1e3:g} ms)"
        )
        out.append(
            f"pole set #{s}: a 5 ms actuator lag lowers the bound {tip[0]:.2f} -> {lag[0]:.2f} "
            f"({lag[0] / tip[0] - 1:+.1%}), sampled {tip[1]:.2f} -> {lag[1]:.2f} "
            f"({lag[1] / tip[1] - 1:+.1%})"
        )
    return out

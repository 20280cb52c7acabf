"""Notebook 10's worked design: a force controller for a barrier known only to lie in [1e4, 1e7] N/m, at T = 10 ms with one sample of delay and an actuator limit, step by step."""

from __future__ import annotations

import functools
import math

from .._table import Table
from ..analysis.impact import first_impact
from ..controller import PositionController
from ..montecarlo import monte_carlo
from ..search import best_poles
from ..shortcuts import robust_gain_bound, simulate
from ..simulation.classify import classify
from . import paper

__all__ = [
    "BARRIER",
    "T",
    "DELAY",
    "SETTLING_TIME",
    "OVERSHOOT",
    "U_MAX",
    "PHASE_MARGIN",
    "F_LIMIT",
    "ACTUATOR_LAG",
    "ROUND_DIGITS",
    "contact_mode_table",
    "design",
    "force_gain",
    "chosen_k_f",
    "checks_table",
    "approach_table",
    "largest_approach_speed",
    "verification",
]

#: The barrier the design must hold on (N/m): known only to lie in this range.
BARRIER = (1e4, 1e7)
#: The controller's sampling period (s) and its delay (samples), as the computer runs it.
T = paper.T
DELAY = 1
#: The free-motion step spec: 2 % settling time (s), overshoot, peak actuator force (N) in the
#: report's 0.202 m step.
SETTLING_TIME = 2.5
OVERSHOOT = 0.02
U_MAX = 150.0
#: Phase margin (deg) the force loop keeps on every barrier of the range.
PHASE_MARGIN = 45.0
#: The largest contact force (N) an impact may reach (a sensor's or a part's limit).
F_LIMIT = 20.0
#: The actuator lag (s) checked against.
ACTUATOR_LAG = 0.005
#: Significant digits the gains are rounded to in the check of their rounding.
ROUND_DIGITS = 3


def contact_mode_table(T: float = T) -> Table:
    """Step 1: the contact mode ``sqrt((k_s + k_E)/m_e)`` against the sampling period over
    :data:`BARRIER`, and the barriers where it aliases onto the real axis (``w T = m pi``).

    Parameters
    ----------
    T : float
        Sampling period (s).
    """
    plant = paper.PLANT
    lo, hi = BARRIER
    rows = []
    for k in (lo, hi):
        w = math.sqrt((plant.k_s + k) / plant.m_e)
        rows.append(
            [
                f"contact mode at k_E = {k:.0e} N/m",
                f"{w:.4g} rad/s",
                f"{2 * math.pi / (w * T):.3g} samples a period",
            ]
        )
    rows.append(["Nyquist frequency pi/T", f"{math.pi / T:.4g} rad/s", f"T = {T * 1e3:g} ms"])
    m = 1
    while (k_m := plant.m_e * (m * math.pi / T) ** 2 - plant.k_s) <= hi:
        if k_m >= lo:
            where = "z = -1" if m % 2 else "z = +1"
            rows.append([f"w T = {m} pi ({where})", f"k_E = {k_m:.6g} N/m", "inside the range"])
        m += 1
    return Table(["", "value", "note"], rows, title="The contact mode over the range, at T")


@functools.cache
def design():
    """Step 2: :func:`forcepos.search.best_poles` against :data:`BARRIER` under the step spec,
    at :data:`T` with :data:`DELAY` (computed once per process).

    Returns
    -------
    forcepos.search.BestDesign
    """
    return best_poles(
        paper.PLANT,
        BARRIER,
        settling_time=SETTLING_TIME,
        overshoot=OVERSHOOT,
        u_max=U_MAX,
        T=T,
        delay=DELAY,
    )


def force_gain(controller: PositionController, **options):
    """Step 3: the largest ``k_f`` (m/N) keeping :data:`PHASE_MARGIN` on every barrier of
    :data:`BARRIER` (:func:`forcepos.robust_gain_bound` with ``phase_margin``), at :data:`T`
    with :data:`DELAY`.

    Parameters
    ----------
    controller : PositionController
    **options
        Further loop options (``actuator_lag`` s, ...).

    Returns
    -------
    RobustBound
    """
    return robust_gain_bound(
        controller, BARRIER, T=T, delay=DELAY, phase_margin=PHASE_MARGIN, **options
    )


def chosen_k_f(controller: PositionController) -> float:
    """The design's force gain (m/N): :func:`force_gain` rounded down to two significant
    digits (a number to write into a controller); 0.0 when no ``k_f > 0`` keeps the margin.

    Parameters
    ----------
    controller : PositionController
    """
    k = force_gain(controller).k_f
    if not k > 0.0:
        return 0.0
    scale = 10.0 ** (math.floor(math.log10(k)) - 1)
    return math.floor(k / scale) * scale


def _rounded(controller: PositionController, digits: int) -> PositionController:
    gains = [float(f"{g:.{digits}g}") for g in controller.gains]
    return PositionController.from_gains(controller.plant, gains)


def checks_table(controller: PositionController, k_f: float) -> Table:
    """Step 4: the chosen ``k_f`` against the robust bounds over :data:`BARRIER` as the
    controller really runs: stability alone, the phase margin, without the delay, with an
    :data:`ACTUATOR_LAG` lag, and with the gains rounded to :data:`ROUND_DIGITS` digits.

    Parameters
    ----------
    controller : PositionController
    k_f : float
        The chosen force gain (m/N).
    """
    cases = [
        ("as designed: stability", controller, {"delay": DELAY}, 0.0),
        (f"as designed: phase margin {PHASE_MARGIN:g} deg", controller, {"delay": DELAY}, None),
        ("without the delay: stability", controller, {"delay": 0}, 0.0),
        (f"actuator lag {ACTUATOR_LAG * 1e3:g} ms: stability", controller,
         {"delay": DELAY, "actuator_lag": ACTUATOR_LAG}, 0.0),
        (f"actuator lag {ACTUATOR_LAG * 1e3:g} ms: phase margin {PHASE_MARGIN:g} deg",
         controller, {"delay": DELAY, "actuator_lag": ACTUATOR_LAG}, None),
        (f"gains rounded to {ROUND_DIGITS} digits: stability",
         _rounded(controller, ROUND_DIGITS), {"delay": DELAY}, 0.0),
        (f"gains rounded to {ROUND_DIGITS} digits: phase margin {PHASE_MARGIN:g} deg",
         _rounded(controller, ROUND_DIGITS), {"delay": DELAY}, None),
    ]  # fmt: skip
    rows = []
    for label, ctl, options, pm in cases:
        r = robust_gain_bound(
            ctl, BARRIER, T=T, phase_margin=PHASE_MARGIN if pm is None else pm, **options
        )
        worst = "Go unstable" if not r.stable_at_zero else f"{r.k_E_worst:.4g}"
        rows.append(
            [label, f"{r.k_f:.4g}", worst, f"{r.k_f / k_f:.3g}", "yes" if k_f < r.k_f else "NO"]
        )
    return Table(
        ["check over [1e4, 1e7] N/m", "robust k_f (m/N)", "worst k_E (N/m)",
         "against the chosen k_f", "chosen k_f inside"],
        rows,
        title=f"The chosen k_f = {k_f:g} m/N against the loop as it runs (T = {T * 1e3:g} ms)",
    )  # fmt: skip


def _scenario(k_E: float, k_f: float) -> dict:
    """The report's combined scenario (Fig. 9's set points) on barrier ``k_E`` at force gain
    ``k_f``, run for 10 s."""
    return {**dict(paper.FIG9), "k_E": k_E, "k_f": k_f, "t_end": 10.0}


def approach_table(controller: PositionController, k_f: float, k_E_values=(1e4, 1e5, 1e6, 1e7)):
    """Step 5: the approach and the first impact on barriers across the range, exactly: the
    approach speed, the impact energy ``m_e v^2 / 2``, the peak contact force between samples
    against the elastic estimate ``v sqrt(m_e k_E)``, and the run classified.

    Parameters
    ----------
    controller : PositionController
    k_f : float
        Force gain (m/N).
    k_E_values : sequence of float
        Barrier stiffnesses (N/m).

    Returns
    -------
    Table
    """
    plant = paper.PLANT
    rows = []
    for k in k_E_values:
        run = simulate(controller, **_scenario(k, k_f), delay=DELAY)
        im = first_impact(run)
        c = classify(run, until="rest")
        rows.append(
            [
                f"{k:.0e}",
                f"{im.velocity * 1e3:.4g}",
                f"{0.5 * plant.m_e * im.velocity**2 * 1e3:.4g}",
                f"{im.peak_force:.4g}",
                f"{im.elastic_force:.4g}",
                c.kind + ("" if c.exact else " (not proved)"),
            ]
        )
    return Table(
        ["k_E (N/m)", "approach speed (mm/s)", "impact energy (mJ)",
         "peak f_e, exact (N)", "v sqrt(m_e k_E) (N)", "after the impacts"],
        rows,
        title=f"The approach (x_d = 0.202 m, barrier at 0.2 m), k_f = {k_f:g} m/N",
    )  # fmt: skip


def largest_approach_speed(f_limit: float = F_LIMIT) -> float:
    """The largest approach speed (m/s) whose elastic impact ``v sqrt(m_e k_E)`` stays within
    ``f_limit`` on every barrier of :data:`BARRIER`: set by the stiffest one.

    Parameters
    ----------
    f_limit : float
        The largest contact force allowed (N).
    """
    return f_limit / math.sqrt(paper.PLANT.m_e * BARRIER[1])


def verification(controller: PositionController, k_f: float, n: int = 150, seed: int = 8):
    """Step 6: the Monte Carlo over :data:`BARRIER` (log-uniform) and ``x_E`` 0.2 m +- 1 mm,
    every run classified exactly, with the delay (:func:`forcepos.monte_carlo`).

    Parameters
    ----------
    controller : PositionController
    k_f : float
        Force gain (m/N).
    n : int
        Runs.
    seed : int

    Returns
    -------
    MonteCarloResult
    """
    return monte_carlo(
        controller,
        paper.FIG9,
        n=n,
        seed=seed,
        k_E=BARRIER,
        x_E=(0.199, 0.201),
        k_f=k_f,
        t_end=10.0,
        delay=DELAY,
        progress=False,
        classify=True,
    )

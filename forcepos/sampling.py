"""The force-loop bound against the sampling period, and the period below which each figure of section 5 is stable."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from . import paper
from ._checks import check_array_finite, check_choice, check_integer, check_positive
from .analysis import bouncing, force_gain_bound
from .loop import INTEGRATORS
from .simulation import simulate

__all__ = [
    "PERIODS",
    "PeriodSweep",
    "bound_against_period",
    "PeriodLimit",
    "stabilizing_period",
    "period_limits",
    "RunCheck",
    "confirm",
    "delay_cost",
    "DelayCost",
]

#: The sampling periods of the study (s): 0.1 ms to 20 ms, log-spaced.
PERIODS = np.geomspace(1e-4, 2e-2, 25)

#: Relative width in ``T`` to which :func:`stabilizing_period` brackets the crossing.
PERIOD_RTOL = 1e-9

#: Where :func:`stabilizing_period` scans for the first crossing (s): the envelope's periods.
_SCAN = np.geomspace(1e-5, 1.0, 121)


@functools.lru_cache(maxsize=4096)
def _bound(pole_set: int, k_E: float, T, integrator: str, delay: int = 0):
    ctl = paper.controller(pole_set)
    return force_gain_bound(ctl, k_E, T=T, integrator=integrator, delay=delay)


def _g_max(pole_set: int, k_E: float, T, integrator: str, delay: int = 0) -> float:
    return _bound(pole_set, k_E, T, integrator, delay).g_max


def _stable_at(g: float, pole_set: int, k_E: float, T, integrator: str) -> bool:
    """Whether the loop is stable at ``g`` itself: inside one of the bound's stable intervals
    (at long periods the sampled ``Go`` can be unstable at ``g = 0`` and stable further on)."""
    return any(lo < g < hi for lo, hi in _bound(pole_set, k_E, T, integrator).intervals)


@dataclass(frozen=True)
class PeriodSweep:
    """The exact force-loop bound of one design against the sampling period.

    Attributes
    ----------
    pole_set : int
    k_E : float
        Barrier stiffness (N/m).
    integrator : str
        ``"forward"`` (SPEC's sum) or ``"analog"``.
    periods : ndarray
        Sampling periods (s).
    g_max : ndarray
        ``max k_f k_E`` of the sampled loop at each period.
    g_max_continuous : float
        The continuous-time loop's (the report's tables).
    """

    pole_set: int
    k_E: float
    integrator: str
    periods: np.ndarray
    g_max: np.ndarray
    g_max_continuous: float

    @property
    def ratio(self) -> np.ndarray:
        """Sampled over continuous bound at each period."""
        return self.g_max / self.g_max_continuous


def bound_against_period(
    pole_set: int, k_E: float, periods=PERIODS, integrator: str = "forward"
) -> PeriodSweep:
    """The exact sampled bound of a pole set's controller at each period, and the continuous one.

    Parameters
    ----------
    pole_set : {1, 2}
        The report's pole set (:data:`forcepos.paper.POLE_SETS`).
    k_E : float
        Barrier stiffness (N/m).
    periods : array of float
        Sampling periods (s), inside the envelope (1e-5 to 1 s).
    integrator : {"forward", "analog"}
        The analog integrator's bound is a scan (about a second each here); the bounds are
        cached per setting.
    """
    if pole_set not in paper.POLE_SETS:
        raise ValueError(f"pole_set must be 1 or 2; got {pole_set!r}")
    k_E = check_positive("k_E", k_E, "N/m")
    integrator = check_choice("integrator", integrator, INTEGRATORS)
    periods = check_array_finite("periods", periods)
    g = np.array([_g_max(pole_set, k_E, float(T), integrator) for T in periods])
    return PeriodSweep(
        pole_set, k_E, integrator, periods, g, _g_max(pole_set, k_E, None, "forward")
    )


@dataclass(frozen=True)
class PeriodLimit:
    """The sampling period below which a section-5 figure's loop is stable in contact.

    Attributes
    ----------
    figure : str
    g : float
        ``k_f k_E`` of the figure.
    g_max_continuous : float
        The continuous bound: a figure with ``g`` above it is stable at no period.
    T_max : float
        The loop is stable in contact for every period of the scan below ``T_max`` (s) and
        unstable just above (``0`` when it is stable at none); bracketed to
        :data:`PERIOD_RTOL` relative.
    T_report : float
        The report's period, 10 ms.
    stable_at_report : bool
    integrator : str
    """

    figure: str
    g: float
    g_max_continuous: float
    T_max: float
    T_report: float
    stable_at_report: bool
    integrator: str

    def describe(self) -> str:
        """One line, e.g. ``Fig. 8 (k_f k_E = 2000): stable for T < 6.93 ms (the report: 10 ms)``."""
        head = f"{self.figure} (k_f k_E = {self.g:g})"
        if self.T_max == 0.0:
            return (
                f"{head}: stable at no sampling period, above the continuous bound "
                f"{self.g_max_continuous:.6g}"
            )
        word = "stable" if self.stable_at_report else "unstable"
        return (
            f"{head}: stable for T < {self.T_max * 1e3:.4g} ms ({word} at the report's "
            f"{self.T_report * 1e3:g} ms)"
        )


def stabilizing_period(
    scenario: paper.Scenario, *, integrator: str = "forward", rtol: float = PERIOD_RTOL
) -> PeriodLimit:
    """The period below which a figure's loop is stable in contact, where ``g = k_f k_E`` leaves
    the exact bound's stable intervals.

    Stability at the figure's ``g`` (inside one of :attr:`ForceGainBound.intervals`, which at
    long periods need not start at ``g = 0``) is scanned on 121 log-spaced periods from 1e-5 to
    1 s (the envelope's) from the shortest up, to the first period at which it is lost; the
    crossing is then bisected in ``log T`` to ``rtol`` relative. A stable
    window narrower than the scan's step (10 % in ``T``) above the first crossing would not
    change the answer (the loop is unstable at the crossing's far end).

    Parameters
    ----------
    scenario : forcepos.paper.Scenario
        One of :data:`forcepos.paper.SCENARIOS`.
    integrator : {"forward", "analog"}
    rtol : float
        Relative width of the final bracket in ``T``.
    """
    if not isinstance(scenario, paper.Scenario):
        raise ValueError(f"scenario must be a forcepos.paper.Scenario; got {scenario!r}")
    integrator = check_choice("integrator", integrator, INTEGRATORS)
    rtol = check_positive("rtol", rtol)
    s, k_E, g = scenario.pole_set, scenario.k_E, scenario.g
    cont = _g_max(s, k_E, None, "forward")

    def stable(T):
        return _stable_at(g, s, k_E, float(T), integrator)

    T_max = 0.0
    if g < cont:
        prev = None
        for T in _SCAN:
            if not stable(T):
                break
            prev = T
        else:
            T = None
        if T is None:
            T_max = float(_SCAN[-1])
        elif prev is None:
            raise ValueError(
                f"{scenario.figure}: unstable already at T = {_SCAN[0]:g} s, though below the "
                "continuous bound"
            )
        else:
            lo, hi = math.log(prev), math.log(T)
            while hi - lo > rtol:
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if stable(math.exp(mid)) else (lo, mid)
            T_max = math.exp(lo)
    at_report = _stable_at(g, s, k_E, scenario.T, integrator)
    return PeriodLimit(scenario.figure, g, cont, T_max, scenario.T, at_report, integrator)


def period_limits(integrator: str = "forward") -> tuple[PeriodLimit, ...]:
    """:func:`stabilizing_period` of each figure of section 5 (Figs. 8-15)."""
    return tuple(stabilizing_period(sc, integrator=integrator) for sc in paper.SCENARIOS.values())


@dataclass(frozen=True)
class RunCheck:
    """A short simulation of a figure at one period against the bound's verdict.

    Attributes
    ----------
    figure : str
    T : float
        Sampling period (s).
    stable : bool
        The bound's verdict: ``k_f k_E`` inside a stable interval of the exact bound at ``T``.
    settled : bool
        The run ends on the barrier with no contact event in its last second
        (:func:`forcepos.analysis.bouncing`).
    run : SimulationResult
    """

    figure: str
    T: float
    stable: bool
    settled: bool
    run: object

    @property
    def agrees(self) -> bool:
        """Whether the run says what the bound says (settling iff stable)."""
        return self.stable == self.settled


def confirm(
    scenario: paper.Scenario, T: float, *, t_end: float = 20.0, integrator: str = "forward"
) -> RunCheck:
    """Simulate ``scenario`` at period ``T`` for ``t_end`` seconds and set it against the bound.

    Parameters
    ----------
    scenario : forcepos.paper.Scenario
    T : float
        Sampling period (s).
    t_end : float
        Length of the run (s).
    integrator : {"forward", "analog"}
    """
    T = check_positive("T", T, "s")
    run = simulate(
        scenario.controller(), **{**scenario, "T": T, "t_end": t_end}, integrator=integrator
    )
    stable = _stable_at(scenario.g, scenario.pole_set, scenario.k_E, T, integrator)
    return RunCheck(scenario.figure, T, stable, bouncing(run).settled, run)


@dataclass(frozen=True)
class DelayCost:
    """What whole samples of delay cost the force-loop bound of a pole set.

    Attributes
    ----------
    pole_set : int
    k_E : float
    T : float
    delays : tuple of int
    g_max : ndarray
        Bound at each delay.
    """

    pole_set: int
    k_E: float
    T: float
    delays: tuple
    g_max: np.ndarray

    @property
    def loss(self) -> np.ndarray:
        """Fraction of the no-delay bound lost at each delay."""
        return 1.0 - self.g_max / self.g_max[0]


def delay_cost(pole_set: int, k_E: float, T: float = paper.T, delays=(0, 1, 2)) -> DelayCost:
    """The sampled bound of a pole set at each delay (samples), forward sum.

    Parameters
    ----------
    pole_set : {1, 2}
    k_E : float
        Barrier stiffness (N/m).
    T : float
        Sampling period (s).
    delays : sequence of int
        Samples of delay, starting with 0.
    """
    if pole_set not in paper.POLE_SETS:
        raise ValueError(f"pole_set must be 1 or 2; got {pole_set!r}")
    delays = tuple(check_integer("delays", d) for d in delays)
    g = np.array([_g_max(pole_set, float(k_E), float(T), "forward", d) for d in delays])
    return DelayCost(pole_set, float(k_E), float(T), delays, g)

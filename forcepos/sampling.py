"""The force-loop bound against the sampling period, the period below which a loop is stable in contact, and what delay costs."""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ._checks import check_array_finite, check_choice, check_integer, check_positive
from .analysis import bouncing
from .controller import check_controller
from .options import INTEGRATORS
from .shortcuts import force_gain_bound, simulate

__all__ = [
    "PERIODS",
    "PeriodSweep",
    "bound_against_period",
    "PeriodLimit",
    "stabilizing_period",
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
def _bound(controller, k_E: float, T, integrator: str, delay: int = 0):
    """The exact bound of ``controller`` (kept by identity: a controller is immutable)."""
    return force_gain_bound(controller, k_E, T=T, integrator=integrator, delay=delay)


def _g_max(controller, k_E: float, T, integrator: str, delay: int = 0) -> float:
    return _bound(controller, k_E, T, integrator, delay).g_max


def _stable_at(g: float, controller, k_E: float, T, integrator: str) -> bool:
    """Whether the loop is stable at ``g`` itself: inside one of the bound's stable intervals
    (at long periods the sampled ``Go`` can be unstable at ``g = 0`` and stable further on)."""
    return any(lo < g < hi for lo, hi in _bound(controller, k_E, T, integrator).intervals)


@dataclass(frozen=True)
class PeriodSweep:
    """The exact force-loop bound of one design against the sampling period.

    Attributes
    ----------
    label : str
        What the design is, for legends (``"set #1"``).
    k_E : float
        Barrier stiffness (N/m).
    integrator : str
        ``"forward"`` (SPEC's sum) or ``"analog"``.
    periods : ndarray
        Sampling periods (s).
    g_max : ndarray
        ``max k_f k_E`` of the sampled loop at each period.
    g_max_continuous : float
        The continuous-time loop's.
    """

    label: str
    k_E: float
    integrator: str
    periods: np.ndarray
    g_max: np.ndarray
    g_max_continuous: float

    @property
    def ratio(self) -> np.ndarray:
        """Sampled over continuous bound at each period."""
        return self.g_max / self.g_max_continuous

    def describe(self) -> str:
        """One line, e.g. ``set #1 at k_E = 100000 N/m (forward): max k_f k_E 2035 at T = 0.1
        ms to 0 at T = 20 ms over 25 periods (continuous 2041.34)``; where the sampled loop is
        unstable already at ``g = 0`` the bound is 0."""
        head = f"{self.label or 'the design'} at k_E = {self.k_E:.6g} N/m ({self.integrator})"
        if not len(self.periods):
            return f"{head}: no periods; continuous max k_f k_E {self.g_max_continuous:.6g}"
        ends = " to ".join(
            f"{self.g_max[i]:.6g} at T = {self.periods[i] * 1e3:.4g} ms" for i in (0, -1)
        )
        zero = int(np.count_nonzero(self.g_max == 0.0))
        unstable = f", unstable at g = 0 at {zero} of them" if zero else ""
        return (
            f"{head}: max k_f k_E {ends} over {len(self.periods)} periods{unstable} "
            f"(continuous {self.g_max_continuous:.6g})"
        )


def bound_against_period(
    controller, k_E: float, periods=PERIODS, integrator: str = "forward", *, label: str = ""
) -> PeriodSweep:
    """The exact sampled bound of a controller at each period, and the continuous one.

    Parameters
    ----------
    controller : PositionController
    k_E : float
        Barrier stiffness (N/m).
    periods : array of float
        Sampling periods (s), inside the envelope (1e-5 to 1 s).
    integrator : {"forward", "analog"}
        The analog integrator's bound is a scan (about a second each here); the bounds are
        cached per setting.
    label : str
        What the design is, for legends and tables.
    """
    check_controller(controller)
    k_E = check_positive("k_E", k_E, "N/m")
    integrator = check_choice("integrator", integrator, INTEGRATORS)
    periods = check_array_finite("periods", periods)
    g = np.array([_g_max(controller, k_E, float(T), integrator) for T in periods])
    return PeriodSweep(
        str(label), k_E, integrator, periods, g, _g_max(controller, k_E, None, "forward")
    )


@dataclass(frozen=True)
class PeriodLimit:
    """The sampling period below which a loop is stable in contact.

    Attributes
    ----------
    label : str
        What the loop is, for messages (``"Fig. 8"``).
    g : float
        ``k_f k_E`` of the loop.
    g_max_continuous : float
        The continuous bound: a loop with ``g`` above it is stable at no period.
    T_max : float
        The loop is stable in contact for every period of the scan below ``T_max`` (s) and
        unstable just above (``0`` when it is stable at none); bracketed to
        :data:`PERIOD_RTOL` relative.
    T_nominal : float or None
        The period the loop is meant to run at (s), ``None`` if not given.
    stable_at_nominal : bool or None
        Whether it is stable there.
    integrator : str
    """

    label: str
    g: float
    g_max_continuous: float
    T_max: float
    T_nominal: float | None
    stable_at_nominal: bool | None
    integrator: str

    def describe(self) -> str:
        """One line, e.g. ``Fig. 8 (k_f k_E = 2000): stable for T < 0.4256 ms (unstable at T = 10 ms)``."""
        head = f"{self.label or 'the loop'} (k_f k_E = {self.g:g})"
        if self.T_max == 0.0:
            return (
                f"{head}: stable at no sampling period, above the continuous bound "
                f"{self.g_max_continuous:.6g}"
            )
        limit = f"{head}: stable for T < {self.T_max * 1e3:.4g} ms"
        if self.T_nominal is None:
            return limit
        word = "stable" if self.stable_at_nominal else "unstable"
        return f"{limit} ({word} at T = {self.T_nominal * 1e3:g} ms)"


def stabilizing_period(
    controller,
    k_E: float,
    k_f: float,
    *,
    T: float | None = None,
    integrator: str = "forward",
    rtol: float = PERIOD_RTOL,
    label: str = "",
) -> PeriodLimit:
    """The period below which a loop is stable in contact, where ``g = k_f k_E`` leaves the
    exact bound's stable intervals.

    Stability at the loop's ``g`` (inside one of :attr:`ForceGainBound.intervals`, which at
    long periods need not start at ``g = 0``) is scanned on 121 log-spaced periods from 1e-5 to
    1 s (the envelope's) from the shortest up, to the first period at which it is lost; the
    crossing is then bisected in ``log T`` to ``rtol`` relative. A stable
    window narrower than the scan's step (10 % in ``T``) above the first crossing would not
    change the answer (the loop is unstable at the crossing's far end).

    Parameters
    ----------
    controller : PositionController
    k_E : float
        Barrier stiffness (N/m), > 0.
    k_f : float
        Force gain (m/N), > 0.
    T : float or None
        The period the loop is meant to run at (s), to say whether it is stable there.
    integrator : {"forward", "analog"}
    rtol : float
        Relative width of the final bracket in ``T``.
    label : str
        What the loop is, for messages (``"Fig. 8"``).
    """
    check_controller(controller)
    k_E = check_positive("k_E", k_E, "N/m")
    k_f = check_positive("k_f", k_f, "m/N")
    integrator = check_choice("integrator", integrator, INTEGRATORS)
    rtol = check_positive("rtol", rtol)
    s, g = controller, k_f * k_E
    cont = _g_max(s, k_E, None, "forward")

    def stable(T):
        return _stable_at(g, s, k_E, float(T), integrator)

    T_max = 0.0
    if g < cont:
        prev = None
        for period in _SCAN:
            if not stable(period):
                break
            prev = period
        else:
            period = None
        if period is None:
            T_max = float(_SCAN[-1])
        elif prev is None:
            raise ValueError(
                f"{label or 'the loop'}: unstable already at T = {_SCAN[0]:g} s, though below "
                "the continuous bound"
            )
        else:
            lo, hi = math.log(prev), math.log(period)
            while hi - lo > rtol:
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if stable(math.exp(mid)) else (lo, mid)
            T_max = math.exp(lo)
    at_nominal = None
    if T is not None:
        at_nominal = _stable_at(g, s, k_E, check_positive("T", T, "s"), integrator)
    return PeriodLimit(str(label), g, cont, T_max, T, at_nominal, integrator)


@dataclass(frozen=True)
class RunCheck:
    """A short simulation of a loop at one period against the bound's verdict.

    Attributes
    ----------
    label : str
        What the run is (``"Fig. 8"``).
    T : float
        Sampling period (s).
    stable : bool
        The bound's verdict: ``k_f k_E`` inside a stable interval of the exact bound at ``T``.
    settled : bool
        The run ends on the barrier with no contact event in its last second
        (:func:`forcepos.analysis.bouncing`).
    run : SimulationResult
    """

    label: str
    T: float
    stable: bool
    settled: bool
    run: object

    @property
    def agrees(self) -> bool:
        """Whether the run says what the bound says (settling iff stable)."""
        return self.stable == self.settled

    def describe(self) -> str:
        """Two lines: what the bound says at ``T`` (ms) against what the run did, and whether
        they agree; then the run (:meth:`forcepos.SimulationResult.describe`), whose loop's
        growth rate (1/s) says how fast an unstable one diverges."""
        bound = "stable" if self.stable else "unstable"
        run = "settled" if self.settled else "did not settle"
        agree = "agree" if self.agrees else "DISAGREE"
        return (
            f"{self.label or 'the run'} at T = {self.T * 1e3:.4g} ms: the bound says {bound}, "
            f"the {self.run.t_end:g} s run {run} ({agree})\n{self.run.describe()}"
        )


def confirm(
    controller,
    setting: Mapping,
    T: float,
    *,
    t_end: float = 20.0,
    integrator: str = "forward",
    label: str = "",
) -> RunCheck:
    """Simulate ``setting`` at period ``T`` for ``t_end`` seconds and set it against the bound.

    Parameters
    ----------
    controller : PositionController
    setting : mapping
        The keywords of :func:`forcepos.simulate` (``k_E``, ``k_f``, ``x_E``, ``x_d``, ``f_d``,
        optionally ``x0``; ``T`` and ``t_end`` are replaced), e.g. one of the report's scenarios.
    T : float
        Sampling period (s).
    t_end : float
        Length of the run (s).
    integrator : {"forward", "analog"}
    label : str
        What the run is, for tables (``"Fig. 8"``).
    """
    check_controller(controller)
    if not isinstance(setting, Mapping):
        raise ValueError(f"setting must be a mapping of simulate's keywords; got {setting!r}")
    T = check_positive("T", T, "s")
    run = simulate(controller, **{**setting, "T": T, "t_end": t_end}, integrator=integrator)
    g = setting["k_f"] * setting["k_E"]
    stable = _stable_at(g, controller, setting["k_E"], T, integrator)
    return RunCheck(str(label), T, stable, bouncing(run).settled, run)


@dataclass(frozen=True)
class DelayCost:
    """What whole samples of delay cost the force-loop bound of a controller.

    Attributes
    ----------
    label : str
    k_E : float
    T : float
    delays : tuple of int
    g_max : ndarray
        Bound at each delay.
    """

    label: str
    k_E: float
    T: float
    delays: tuple
    g_max: np.ndarray

    @property
    def loss(self) -> np.ndarray:
        """Fraction of the no-delay bound lost at each delay."""
        return 1.0 - self.g_max / self.g_max[0]

    def describe(self) -> str:
        """One line, e.g. ``set #1 at k_E = 100000 N/m, T = 10 ms: max k_f k_E 1500 with no
        delay, 920 with 1 sample (-38.7 %), ...``."""
        parts = []
        for d, g, loss in zip(self.delays, self.g_max, self.loss):
            samples = "no delay" if d == 0 else f"{d} sample{'s' if d != 1 else ''}"
            change = "" if d == 0 or not np.isfinite(loss) else f" ({-100 * loss:+.3g} %)"
            parts.append(f"{g:.6g} with {samples}{change}")
        return (
            f"{self.label or 'the design'} at k_E = {self.k_E:.6g} N/m, T = {self.T * 1e3:.4g} "
            f"ms: max k_f k_E {', '.join(parts)}"
        )


def delay_cost(controller, k_E: float, T: float, delays=(0, 1, 2), *, label: str = "") -> DelayCost:
    """The sampled bound of a controller at each delay (samples), forward sum.

    Parameters
    ----------
    controller : PositionController
    k_E : float
        Barrier stiffness (N/m).
    T : float
        Sampling period (s).
    delays : sequence of int
        Samples of delay, starting with 0.
    label : str
        What the design is, for tables.
    """
    check_controller(controller)
    delays = tuple(check_integer("delays", d) for d in delays)
    g = np.array([_g_max(controller, float(k_E), float(T), "forward", d) for d in delays])
    return DelayCost(str(label), float(k_E), float(T), delays, g)

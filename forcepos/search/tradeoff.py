"""The speed/force-gain trade-off of pole sets: designs of a pole family, their free-motion step and force-gain bound, the trade-off map."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from .._checks import check_choice, check_positive
from ..analysis import BoundPrecisionError
from ..analysis.response import StepPerformance
from ..analysis.verdict import period_text
from ..controller import PositionController, complex_text
from ..design import design_position_controller
from ..designs import UNSTABLE_AT_ZERO, force_gain_bounds
from ..plant import check_plant
from ..shortcuts import force_gain_bound, step_performance

__all__ = [
    "SEARCH_RANGE",
    "DESIGNS",
    "check_domain",
    "design",
    "pole_family",
    "TradeoffMap",
    "tradeoff_map",
    "Candidate",
    "evaluate",
    "bounds_of",
    "poles_text",
]

#: How a position controller is designed: pole placement of the continuous-time loop
#: (eqs. 7-10, the report's) or of the sampled loop (eigenvalues at ``exp(p T)``).
DESIGNS = ("continuous", "discrete")


#: Pole magnitudes (1/s) the searches draw from.
SEARCH_RANGE = (0.3, 300.0)


def check_domain(domain) -> str:
    """``domain`` if it is one of :data:`DESIGNS`, else a ValueError naming it.

    Parameters
    ----------
    domain : str
        How the controller is designed, one of :data:`DESIGNS`.
    """
    return check_choice("domain", domain, DESIGNS)


def design(plant, poles, *, domain: str = "continuous", T: float | None = None):
    """A position controller for ``poles``, designed in continuous time or for the sampled loop.

    Parameters
    ----------
    plant : Plant
    poles : sequence of 5 numbers (1/s)
        Poles of the free-motion loop ``Gp(s)`` (eq. 10), complex in conjugate pairs.
    domain : {"continuous", "discrete"}
        ``"continuous"``: the report's pole placement, eqs. (7)-(10). ``"discrete"``: the sampled
        free-motion loop's eigenvalues placed at ``exp(p T)`` (needs ``T``).
    T : float or None
        Sampling period (s) of a discrete design.

    Raises
    ------
    ValueError
        For poles without a design, or ``domain="discrete"`` without ``T``.
    """
    domain = check_domain(domain)
    if domain == "continuous":
        return design_position_controller(plant, poles)
    if T is None:
        raise ValueError("domain='discrete' needs the sampling period T (s); got T=None")
    return design_position_controller(plant, poles, T=T)


# ----------------------------------------------------------------------------- pole families
def pole_family(bandwidth, spread, damping=None) -> np.ndarray:
    """Five poles (1/s) from a bandwidth, a spread and optionally the damping of a complex pair.

    The real family: ``p_i = -bandwidth * spread**u_i`` with ``u = -1/2, -1/4, 0, 1/4, 1/2``, a
    geometric progression centred on ``bandwidth`` whose fastest over slowest pole is
    ``spread``. With ``damping`` the two slowest poles become a complex pair of natural
    frequency their geometric mean, ``w_n (-zeta +- j sqrt(1 - zeta^2))``.

    Parameters
    ----------
    bandwidth : float or array
        Geometric centre of the pole magnitudes (1/s), > 0.
    spread : float or array
        Fastest over slowest real pole, >= 1.
    damping : float or array, optional
        Damping ratio ``zeta`` of the complex pair, 0 < zeta < 1.

    Returns
    -------
    ndarray, shape (..., 5)
        Real for the real family, complex with a pair.
    """
    bandwidth = np.asarray(bandwidth, dtype=float)
    spread = np.asarray(spread, dtype=float)
    if np.any(~(bandwidth > 0)) or not np.all(np.isfinite(bandwidth)):
        raise ValueError(f"bandwidth must be positive and finite (1/s); got {bandwidth!r}")
    if np.any(~(spread >= 1)) or not np.all(np.isfinite(spread)):
        raise ValueError(f"spread must be >= 1 (fastest over slowest pole); got {spread!r}")
    u = np.linspace(-0.5, 0.5, 5)
    mags = bandwidth[..., None] * spread[..., None] ** u
    if damping is None:
        return -mags
    zeta = np.asarray(damping, dtype=float)
    if np.any(~((zeta > 0) & (zeta < 1))):
        raise ValueError(f"damping must lie strictly between 0 and 1; got {damping!r}")
    zeta = zeta[..., None] if zeta.ndim else zeta
    w_n = np.sqrt(mags[..., 0] * mags[..., 1])[..., None]
    pair = w_n * (-zeta + 1j * np.sqrt(1 - zeta**2))
    out = np.concatenate([pair, np.conj(pair), -mags[..., 2:].astype(complex)], axis=-1)
    return out


# ----------------------------------------------------------------------------- one candidate
@dataclass(frozen=True)
class Candidate:
    """One pole set, designed and evaluated: its step performance and force-loop bound.

    Attributes
    ----------
    poles : ndarray, shape (5,)
        Poles of ``Gp`` (1/s).
    controller : PositionController or None
        ``None`` when there is no design (``error`` says why).
    step : StepPerformance or None
    g_max : float
        The force-loop bound ``max k_f k_E`` at the evaluation's ``k_E``, ``T``, delay
        (``nan`` when not computed: no design, or the step missed the spec first).
    error : str or None
    """

    poles: np.ndarray
    controller: PositionController | None
    step: StepPerformance | None
    g_max: float
    error: str | None = None

    def meets(self, settling_time=None, overshoot=None, u_max=None) -> bool:
        """Whether the step meets the spec (``None`` for no constraint) and the loop is stable in contact at ``g = 0``.

        Parameters
        ----------
        settling_time : float, optional
            Largest 2 % settling time allowed (s); ``None``: no limit.
        overshoot : float, optional
            Largest overshoot allowed (dimensionless, 0.05 is 5 %); ``None``: no limit.
        u_max : float, optional
            Largest peak ``|u|`` allowed in the 0.202 m step (N); ``None``: no limit.
        """
        s = self.step
        if s is None or not s.stable:
            return False
        ok = settling_time is None or s.settling_time <= settling_time
        ok = ok and (overshoot is None or s.overshoot <= overshoot + 1e-12)
        ok = ok and (u_max is None or s.peak_force <= u_max)
        return bool(ok)

    def describe(self) -> str:
        """One line: the poles (1/s), then the step (:meth:`StepPerformance.describe`) and the
        bound, or why there is none."""
        poles = f"poles {poles_text(self.poles)} 1/s"
        if self.step is None:
            return f"{poles}: {self.error or 'no step'}"
        bound = "bound not computed" if math.isnan(self.g_max) else f"max k_f k_E {self.g_max:.6g}"
        return f"{poles}: {self.step.describe()}; {bound}"


def poles_text(poles) -> str:
    """Poles for a readout, e.g. ``-2, -4, -20, -25, -30`` or ``-3+4j, -3-4j, -20``.

    Parameters
    ----------
    poles : array_like
        Poles (1/s), real or complex.
    """
    return ", ".join(complex_text(p) for p in np.atleast_1d(poles))


def _bound(controller, k_E, T, delay, integrator) -> float:
    try:
        return force_gain_bound(controller, k_E, T=T, integrator=integrator, delay=delay).g_max
    except BoundPrecisionError:
        return math.nan


def bounds_of(
    plant,
    poles,
    k_E: float,
    *,
    T: float | None = None,
    delay: int = 0,
    integrator: str = "forward",
    domain: str = "continuous",
    rows=None,
    controllers=None,
    progress=None,
) -> np.ndarray:
    """The force-loop bounds ``max k_f k_E`` of many pole sets at once (``nan`` where not asked).

    The one place the studies compute bounds in bulk: :func:`forcepos.force_gain_bounds` over all
    rows at once (designs made here, or the analog integrator's designs remade from the poles as
    the batch does), else one :func:`forcepos.force_gain_bound` per row (given controllers).

    Parameters
    ----------
    plant : Plant
    poles : array, shape (N, 5)
        Poles of ``Gp`` (1/s).
    k_E : float
        Barrier stiffness (N/m).
    T, delay, integrator, domain
        How the controllers are designed and run (see :func:`evaluate`).
    rows : array of bool, shape (N,), optional
        Which rows to compute (default all); a row without a design gets ``nan``.
    controllers : sequence of PositionController or None, optional
        The designs of the rows, when the caller has them already.
    progress : callable, optional
        Called as ``progress(done, total)`` (rows) after each bound computed one by one.
    """
    poles = np.asarray(poles)
    rows = np.ones(len(poles), bool) if rows is None else np.asarray(rows, bool)
    g = np.full(len(poles), math.nan)
    if (controllers is None or integrator == "analog") and rows.any():
        # all rows at once (forcepos.force_gain_bounds, equal to the single bounds to 1e-9);
        # the analog integrator's always (its single bound costs most of a map)
        which = np.flatnonzero(rows)
        g_rows, why = force_gain_bounds(
            plant,
            poles[which],
            k_E,
            T=T,
            delay=delay,
            integrator=integrator,
            design_period=T if domain == "discrete" else None,
            reasons=True,
        )
        failed = (why != "") & (why != UNSTABLE_AT_ZERO)  # no design: nan, as one by one
        g[which] = np.where(failed, math.nan, g_rows)
        return g
    which = np.flatnonzero(rows)
    for done, i in enumerate(which, 1):
        ctl = None if controllers is None else controllers[i]
        if ctl is None:
            try:
                ctl = design(plant, poles[i], domain=domain, T=T)
            except ValueError:
                ctl = None
        if ctl is not None:
            g[i] = _bound(ctl, k_E, T, delay, integrator)
        if progress is not None:
            progress(done, len(which))
    return g


def evaluate(
    plant,
    poles,
    k_E: float,
    *,
    T: float | None = None,
    delay: int = 0,
    integrator: str = "forward",
    domain: str = "continuous",
    spec: dict | None = None,
    bound: bool = True,
) -> Candidate:
    """Design ``poles``, measure its free-motion step and its force-loop bound at ``k_E``.

    Parameters
    ----------
    plant : Plant
    poles : sequence of 5 numbers
        Poles of ``Gp`` (1/s).
    k_E : float
        Barrier stiffness (N/m) of the bound.
    T, delay, integrator
        How the controller runs (see :func:`step_performance`).
    domain : {"continuous", "discrete"}
        The design (:func:`design`).
    spec : dict, optional
        ``settling_time``, ``overshoot``, ``u_max``: a candidate that misses them gets no bound
        (``nan``), which saves its computation in searches.
    bound : bool
        Compute the bound (``False``: ``nan``, for a caller that computes the bounds of many
        candidates at once with :func:`bounds_of`).
    """
    poles = np.asarray(poles)
    try:
        ctl = design(plant, poles, domain=domain, T=T)
    except ValueError as err:
        return Candidate(poles, None, None, math.nan, f"no design: {err}")
    try:
        step = step_performance(ctl, T=T, delay=delay, integrator=integrator)
    except ValueError as err:
        return Candidate(poles, ctl, None, math.nan, str(err))
    if not bound or (spec is not None and not Candidate(poles, ctl, step, math.nan).meets(**spec)):
        return Candidate(poles, ctl, step, math.nan)
    return Candidate(poles, ctl, step, _bound(ctl, k_E, T, delay, integrator))


# ----------------------------------------------------------------------------- the map
@dataclass(frozen=True)
class TradeoffMap:
    """Step performance against the force-loop bound over a family of pole sets.

    Attributes
    ----------
    poles : ndarray, shape (N, 5)
    bandwidth, spread : ndarray, shape (N,)
        The family's parameters (1/s, dimensionless).
    damping : float or None
        Damping of the complex pair (``None``: five real poles).
    settling_time, overshoot, peak_force, g_max : ndarray, shape (N,)
        Per pole set (s, dimensionless, N, dimensionless); ``nan`` where there is no design.
    k_E : float
    T : float or None
    delay : int
    integrator, domain : str
    """

    poles: np.ndarray
    bandwidth: np.ndarray
    spread: np.ndarray
    damping: float | None
    settling_time: np.ndarray
    overshoot: np.ndarray
    peak_force: np.ndarray
    g_max: np.ndarray
    k_E: float
    T: float | None
    delay: int
    integrator: str
    domain: str

    def feasible(self, overshoot=None, u_max=None) -> np.ndarray:
        """Mask of the sets with a finite settling time, a positive bound and the given limits.

        Parameters
        ----------
        overshoot : float, optional
            Largest overshoot allowed (dimensionless, 0.05 is 5 %); ``None``: no limit.
        u_max : float, optional
            Largest peak ``|u|`` allowed in the 0.202 m step (N); ``None``: no limit.
        """
        ok = np.isfinite(self.settling_time) & (np.nan_to_num(self.g_max) > 0)
        if overshoot is not None:
            ok &= self.overshoot <= overshoot + 1e-12
        if u_max is not None:
            ok &= self.peak_force <= u_max
        return ok

    def pareto(self, overshoot=None, u_max=None) -> np.ndarray:
        """Indices of the Pareto front (shorter settling, higher bound), by settling time.

        Parameters
        ----------
        overshoot : float, optional
            Largest overshoot allowed (dimensionless).
        u_max : float, optional
            Largest peak ``|u|`` allowed in the 0.202 m step (N).
        """
        idx = np.flatnonzero(self.feasible(overshoot, u_max))
        idx = idx[np.lexsort((-self.g_max[idx], self.settling_time[idx]))]
        front, best = [], -math.inf
        for i in idx:
            if self.g_max[i] > best:
                front.append(i)
                best = self.g_max[i]
        return np.array(front, dtype=int)

    def best(self, settling_time, overshoot=None, u_max=None) -> int | None:
        """Index of the highest bound with settling time <= ``settling_time`` (s), or ``None``.

        Parameters
        ----------
        settling_time : float
            Largest 2 % settling time allowed (s).
        overshoot : float, optional
            Largest overshoot allowed (dimensionless, 0.05 is 5 %); ``None``: no limit.
        u_max : float, optional
            Largest peak ``|u|`` allowed in the 0.202 m step (N); ``None``: no limit.
        """
        ok = self.feasible(overshoot, u_max) & (self.settling_time <= settling_time)
        if not ok.any():
            return None
        return int(np.flatnonzero(ok)[np.argmax(self.g_max[ok])])

    def describe(self) -> str:
        """Two lines: the family (bandwidths in 1/s, spreads, damping), ``k_E`` (N/m) and how
        the controller runs; then how many sets have a design, their settling times (s) and
        the largest bound."""
        family = "five real poles" if self.damping is None else f"damping {self.damping:g}"
        ok = self.feasible()
        how = period_text(self.T) + (f", delay {self.delay}" if self.delay else "")
        head = (
            f"{len(self.poles)} pole sets ({family}; bandwidth {np.min(self.bandwidth):.4g} to "
            f"{np.max(self.bandwidth):.4g} 1/s, spread {np.min(self.spread):.4g} to "
            f"{np.max(self.spread):.4g}) at k_E = {self.k_E:.6g} N/m ({how}, {self.domain} "
            "design)"
        )
        if not ok.any():
            return f"{head}\nno set settles with a positive bound"
        return (
            f"{head}\n{int(ok.sum())} settle with a positive bound: settling "
            f"{np.min(self.settling_time[ok]):.4g} to {np.max(self.settling_time[ok]):.4g} s, "
            f"max k_f k_E up to {np.max(self.g_max[ok]):.6g}"
        )


def tradeoff_map(
    plant,
    k_E: float,
    *,
    bandwidths=None,
    spreads=None,
    damping: float | None = None,
    T: float | None = None,
    delay: int = 0,
    integrator: str = "forward",
    domain: str = "continuous",
    reuse: TradeoffMap | None = None,
    progress=None,
) -> TradeoffMap:
    """Settling time, overshoot, peak force and force-loop bound over a grid of pole sets.

    Parameters
    ----------
    plant : Plant
    k_E : float
        Barrier stiffness (N/m) of the bound.
    bandwidths : array, optional
        Bandwidths (1/s) of :func:`pole_family`; default 16 values from 2 to 200 1/s, log-spaced.
    spreads : array, optional
        Spreads; default 8 values from 1.5 to 30, log-spaced.
    damping : float, optional
        A complex pair of this damping instead of the two slowest real poles.
    T, delay, integrator, domain
        How the controller is designed and runs (see :func:`evaluate`).
    reuse : TradeoffMap, optional
        A map of the same pole sets, ``T``, delay, integrator and domain at another ``k_E``:
        its step performances are taken over (they do not depend on ``k_E``), only the bounds
        are computed.
    progress : callable, optional
        Called as ``progress(done, total)`` as the bounds computed one by one (the analog
        integrator's) are done (:func:`bounds_of`).
    """
    check_plant(plant)
    k_E = check_positive("k_E", k_E, "N/m")
    domain = check_domain(domain)
    bw = np.geomspace(2.0, 200.0, 16) if bandwidths is None else np.asarray(bandwidths, float)
    sp = np.geomspace(1.5, 30.0, 8) if spreads is None else np.asarray(spreads, float)
    B, S = (a.ravel() for a in np.meshgrid(bw, sp, indexing="ij"))
    poles = pole_family(B, S, damping)
    nan = math.nan
    same = (T, delay, integrator, domain)
    if reuse is not None and (
        (reuse.T, reuse.delay, reuse.integrator, reuse.domain) != same
        or reuse.poles.shape != poles.shape
        or not np.array_equal(reuse.poles, poles)
    ):
        raise ValueError("reuse must be a map of the same pole sets, T, delay, integrator, domain")
    if reuse is not None:
        g = bounds_of(plant, poles, k_E, T=T, delay=delay, integrator=integrator, domain=domain,
                      rows=np.isfinite(reuse.settling_time), progress=progress)  # fmt: skip
        return dataclasses.replace(reuse, g_max=g, k_E=k_E)
    cands = [
        evaluate(plant, p, k_E, T=T, delay=delay, integrator=integrator, domain=domain, bound=False)
        for p in poles
    ]
    designed = np.array([c.step is not None for c in cands])
    g = bounds_of(plant, poles, k_E, T=T, delay=delay, integrator=integrator, domain=domain,
                  rows=designed, controllers=[c.controller for c in cands],
                  progress=progress)  # fmt: skip

    def field_of(name):
        return np.array([getattr(c.step, name) if c.step else nan for c in cands], dtype=float)

    return TradeoffMap(
        poles=poles,
        bandwidth=B,
        spread=S,
        damping=damping,
        settling_time=field_of("settling_time"),
        overshoot=field_of("overshoot"),
        peak_force=field_of("peak_force"),
        g_max=g,
        k_E=k_E,
        T=T,
        delay=delay,
        integrator=integrator,
        domain=domain,
    )


# ----------------------------------------------------------------------------- the searches

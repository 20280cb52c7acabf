"""Free-motion step performance of the controller as it runs, the speed/force-gain trade-off map and the search for the best pole set."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize

from ._checks import check_choice, check_integer, check_nonnegative, check_positive
from .analysis import BoundPrecisionError
from .analysis.response import BAND, STEP, StepPerformance
from .analysis.verdict import period_text, rate_text
from .controller import PositionController, complex_text
from .design import design_position_controller
from .designs import UNSTABLE_AT_ZERO, force_gain_bounds
from .envelope import ENVELOPE
from .loop import Loop
from .options import check_delay, check_period
from .plant import check_plant
from .shortcuts import force_gain_bound, stability, step_performance, step_response
from .simulation.run import max_samples

__all__ = [
    "BAND",
    "STEP",
    "DESIGNS",
    "StepPerformance",
    "step_performance",
    "step_response",
    "check_domain",
    "design",
    "pole_family",
    "TradeoffMap",
    "tradeoff_map",
    "Candidate",
    "evaluate",
    "bounds_of",
    "best_poles",
    "BestDesign",
    "random_search",
    "SearchResult",
    "verify_step",
    "StepCheck",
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
@dataclass(frozen=True)
class SearchResult:
    """What :func:`random_search` drew and found.

    Attributes
    ----------
    poles : ndarray, shape (n, 5)
    g_max : ndarray, shape (n,)
        Bound of each draw (``nan`` where it missed the spec, so its bound was not computed).
    feasible : ndarray of bool, shape (n,)
    best : Candidate or None
        The feasible draw with the highest bound.
    seed : int
    """

    poles: np.ndarray
    g_max: np.ndarray
    feasible: np.ndarray
    best: Candidate | None
    seed: int

    def describe(self) -> str:
        """Two lines: the draws, how many are feasible; the best (:meth:`Candidate.describe`)."""
        head = (
            f"random search (seed {self.seed}): {len(self.poles)} draws, "
            f"{int(np.count_nonzero(self.feasible))} feasible"
        )
        if self.best is None:
            return f"{head}; none meets the spec with a positive bound"
        return f"{head}; best:\n{self.best.describe()}"


def _check_spec(settling_time, overshoot, u_max):
    if settling_time is not None:
        settling_time = check_positive("settling_time", settling_time, "s")
    if overshoot is not None:
        overshoot = check_nonnegative("overshoot", overshoot)
    if u_max is not None:
        u_max = check_positive("u_max", u_max, "N")
    return {"settling_time": settling_time, "overshoot": overshoot, "u_max": u_max}


def _draw(rng, n, lo, hi) -> np.ndarray:
    mags = np.exp(rng.uniform(math.log(lo), math.log(hi), size=(n, 5)))
    return -np.sort(mags, axis=1)[:, ::-1]


def random_search(
    plant,
    k_E: float,
    n: int,
    seed: int,
    *,
    settling_time: float | None = None,
    overshoot: float | None = None,
    T: float | None = None,
    delay: int = 0,
    u_max: float | None = None,
    integrator: str = "forward",
    domain: str = "continuous",
    magnitudes=SEARCH_RANGE,
) -> SearchResult:
    """The plain baseline: ``n`` pole sets of five real poles drawn log-uniformly, the best kept.

    Parameters
    ----------
    plant : Plant
    k_E : float
        Barrier stiffness (N/m) of the bound.
    n : int
        Draws.
    seed : int
        Seed of numpy's ``default_rng``.
    settling_time, overshoot, u_max : float, optional
        The spec (s, dimensionless, N); see :func:`best_poles`.
    T, delay, integrator, domain
        How the controller is designed and runs.
    magnitudes : (float, float)
        Range of the pole magnitudes (1/s).
    """
    check_plant(plant)
    k_E = check_positive("k_E", k_E, "N/m")
    n = check_integer("n", n, minimum=1)
    seed = check_integer("seed", seed)
    spec = _check_spec(settling_time, overshoot, u_max)
    domain = check_domain(domain)
    poles = _draw(np.random.default_rng(seed), n, *magnitudes)
    kw = dict(T=T, delay=delay, integrator=integrator, domain=domain)
    cands = [evaluate(plant, p, k_E, bound=False, **kw) for p in poles]
    meets = np.array([c.meets(**spec) for c in cands])
    g = bounds_of(plant, poles, k_E, rows=meets, controllers=[c.controller for c in cands], **kw)
    cands = [dataclasses.replace(c, g_max=float(x)) for c, x in zip(cands, g)]
    ok = meets & (np.nan_to_num(g) > 0)
    best = cands[int(np.flatnonzero(ok)[np.argmax(g[ok])])] if ok.any() else None
    return SearchResult(poles=poles, g_max=g, feasible=ok, best=best, seed=seed)


@dataclass(frozen=True)
class StepCheck:
    """An independent check of a design's free-motion step by simulation (:func:`verify_step`).

    Attributes
    ----------
    settling_time : float
        Last instant (s) of the dense simulated output outside the 2 % band.
    overshoot : float
    peak_force : float
        Largest simulated ``|u|`` (N) in the 0.202 m step.
    stable_below_bound : bool
        :func:`forcepos.stability` in contact at ``0.999 g_max``.
    growth_rate : float
        That verdict's growth rate (1/s); ``nan`` when not given.
    """

    settling_time: float
    overshoot: float
    peak_force: float
    stable_below_bound: bool
    growth_rate: float = field(default=math.nan, repr=False)

    def describe(self) -> str:
        """One line, e.g. ``simulated step: settling 1.23 s (2 %), overshoot 0.5 %, peak |u|
        61.2 N; in contact at 0.999 max k_f k_E stable (growth rate -0.00021 1/s)``."""
        word = "stable" if self.stable_below_bound else "unstable"
        rate = (
            "" if math.isnan(self.growth_rate) else f" (growth rate {rate_text(self.growth_rate)})"
        )
        return (
            f"simulated step: settling {self.settling_time:.4g} s (2 %), overshoot "
            f"{100 * self.overshoot:.3g} %, peak |u| {self.peak_force:.4g} N; in contact at "
            f"0.999 max k_f k_E {word}{rate}"
        )


def verify_step(
    controller, k_E: float, g_max: float, *, T=None, delay=0, integrator="forward", t_end
):
    """Simulate the 0.202 m free-motion step (barrier out of reach) and the contact verdict.

    The run is :meth:`forcepos.Loop.simulate` (the exact hybrid stepper), read at 200 points
    per sample (continuous: every 0.1 ms; fewer on a run too long for that); see
    :class:`StepCheck`.

    Parameters
    ----------
    controller : PositionController
        The design to check.
    k_E : float
        Barrier stiffness (N/m) of the contact verdict.
    g_max : float
        Its bound ``max k_f k_E``: the verdict is at ``0.999 g_max``.
    T : float or None
        Sampling period (s); ``None`` for the continuous-time controller.
    delay : int
        Samples of delay.
    integrator : {"forward", "analog"}
        How a sampled controller runs its integral.
    t_end : float
        Length of the simulated step (s), rounded up to whole samples; at most the samples one
        run holds in memory (:func:`forcepos.simulation.run.max_samples`), read at fewer
        points per sample where 200 would exceed the dense output's budget.
    """
    loop = Loop(
        controller, k_E=k_E, k_f=0.0, x_E=1e3, x_d=STEP, f_d=0.0, T=T, delay=delay,
        integrator=integrator,
    )  # fmt: skip
    hybrid = loop.hybrid()
    step = hybrid.period  # t_end is a whole number of samples (output steps)
    # the run's own size: at most the samples a run holds in memory (and the envelope's t_end)
    most = min(max_samples(len(hybrid.names)), int(ENVELOPE["t_end"].hi / step))
    samples = min(most, max(1, math.ceil(t_end / step - 1e-9)))
    run = loop.simulate(samples * step)
    # points per sample: 200 (continuous: 10), fewer on a long run, within the dense budget
    t, x_e, _ = run.dense(run.dense_points_per_sample(200 if T is not None else 10))
    x_e = x_e / STEP
    out = np.flatnonzero(np.abs(x_e - 1.0) >= BAND)
    verdict = stability(
        controller, k_E, 0.999 * g_max / k_E, T=T, integrator=integrator, delay=delay
    )
    return StepCheck(
        settling_time=float(t[out[-1]]) if out.size else 0.0,
        overshoot=max(0.0, float(np.max(x_e)) - 1.0),
        peak_force=float(np.max(np.abs(run.u))),
        stable_below_bound=verdict.stable,
        growth_rate=verdict.growth_rate,
    )


@dataclass(frozen=True)
class BestDesign:
    """The result of :func:`best_poles`.

    Attributes
    ----------
    candidate : Candidate
        The best pole set found: poles, controller, step performance, bound.
    spec : dict
        ``settling_time`` (s), ``overshoot``, ``u_max`` (N) asked.
    check : StepCheck
        The independent simulation of its step and the contact verdict below its bound.
    evaluations : int
        Pole sets evaluated.
    """

    candidate: Candidate
    spec: dict
    check: StepCheck
    evaluations: int

    @property
    def controller(self) -> PositionController:
        """The position controller."""
        return self.candidate.controller

    @property
    def poles(self) -> np.ndarray:
        """Its poles (1/s)."""
        return self.candidate.poles

    @property
    def g_max(self) -> float:
        """Its bound ``max k_f k_E``."""
        return self.candidate.g_max

    def describe(self) -> str:
        """Three lines: the spec (s, %, N) and the pole sets evaluated; the best
        (:meth:`Candidate.describe`); its independent check (:meth:`StepCheck.describe`)."""
        spec = self.spec
        asked = []
        if spec.get("settling_time") is not None:
            asked.append(f"settling <= {spec['settling_time']:g} s")
        if spec.get("overshoot") is not None:
            asked.append(f"overshoot <= {100 * spec['overshoot']:g} %")
        if spec.get("u_max") is not None:
            asked.append(f"peak |u| <= {spec['u_max']:g} N")
        return (
            f"best of {self.evaluations} pole sets for {', '.join(asked) or 'no spec'}:\n"
            f"{self.candidate.describe()}\n{self.check.describe()}"
        )


def _penalty(c: Candidate, spec) -> float:
    """0 inside the spec, else a positive measure of how far outside."""
    s = c.step
    if s is None or not s.stable:
        return 100.0
    p = 0.0
    if spec["settling_time"] is not None:
        p += max(0.0, s.settling_time / spec["settling_time"] - 1.0)
    if spec["overshoot"] is not None:
        p += max(0.0, s.overshoot - spec["overshoot"]) * 10.0
    if spec["u_max"] is not None:
        p += max(0.0, s.peak_force / spec["u_max"] - 1.0)
    return p


def best_poles(
    plant,
    k_E: float,
    *,
    settling_time: float,
    overshoot: float = 0.0,
    T: float | None = None,
    delay: int = 0,
    u_max: float | None = None,
    integrator: str = "forward",
    domain: str = "continuous",
    seed: int = 0,
    starts: int = 4,
    iterations: int = 160,
) -> BestDesign:
    """The controller with the highest force-loop bound whose free-motion step meets the spec.

    The bound is not monotone in pole speed (slow poles leave the force loop a slow pair
    near -180 degrees, fast ones a loop the sampler cannot follow: the sampled bound vanishes
    for poles much faster than 1/T), so the search is global: the real family of
    :func:`pole_family` on a 12 x 8 grid and 64 random draws of five real poles
    (log-uniform in :data:`SEARCH_RANGE`, ``numpy.random.default_rng(seed)``), then Nelder-Mead
    on the five log-magnitudes from the ``starts`` best feasible ones, the spec as a penalty.
    Deterministic for a given seed. The winner is checked by an independent simulation
    (:func:`verify_step`).

    Parameters
    ----------
    plant : Plant
    k_E : float
        Barrier stiffness (N/m) of the bound.
    settling_time : float
        Largest 2 % settling time (s) of the free-motion step.
    overshoot : float
        Largest overshoot (dimensionless, 0.05 is 5 %).
    T : float or None
        Sampling period (s); ``None`` for the continuous-time controller.
    delay : int
        Samples of delay.
    u_max : float, optional
        Largest ``|u|`` (N) in the report's 0.202 m step.
    integrator : {"forward", "analog"}
    domain : {"continuous", "discrete"}
        How the controller is designed (:func:`design`).
    seed : int
    starts : int
        Local refinements.
    iterations : int
        Function evaluations per refinement.

    Returns
    -------
    BestDesign

    Raises
    ------
    ValueError
        A spec that no pole set of the search meets (naming the argument to relax).
    """
    check_plant(plant)
    k_E = check_positive("k_E", k_E, "N/m")
    spec = _check_spec(settling_time, overshoot, u_max)
    T, integrator = check_period(T, integrator)
    delay = check_delay(delay, T)
    seed = check_integer("seed", seed)
    starts = check_integer("starts", starts, minimum=1)
    iterations = check_integer("iterations", iterations, minimum=1)
    domain = check_domain(domain)
    kw = dict(T=T, delay=delay, integrator=integrator, domain=domain)
    lo, hi = SEARCH_RANGE
    B, S = np.meshgrid(np.geomspace(1.0, 100.0, 12), np.geomspace(1.2, 40.0, 8), indexing="ij")
    seeds = np.vstack(
        [pole_family(B.ravel(), S.ravel()), _draw(np.random.default_rng(seed), 64, lo, hi)]
    )
    seen: dict = {}

    def cand(poles) -> Candidate:
        key = tuple(np.round(np.asarray(poles).real, 12))
        if key not in seen:
            seen[key] = evaluate(plant, poles, k_E, spec=spec, **kw)
        return seen[key]

    first = [cand(p) for p in seeds]
    feasible = [c for c in first if c.meets(**spec) and c.g_max > 0]
    if not feasible:
        _refuse(first, spec)

    def objective(x):
        c = cand(-np.sort(np.exp(np.clip(x, math.log(lo), math.log(hi))))[::-1])
        p = _penalty(c, spec)
        if p > 0 or not c.g_max > 0:
            return 10.0 + p
        return -math.log(c.g_max)

    feasible.sort(key=lambda c: -c.g_max)
    for c in feasible[:starts]:
        minimize(
            objective,
            np.log(-c.poles.real),
            method="Nelder-Mead",
            options={"maxfev": iterations, "xatol": 1e-4, "fatol": 1e-7, "initial_simplex": None},
        )
    ok = [c for c in seen.values() if c.meets(**spec) and c.g_max > 0]
    best = max(ok, key=lambda c: c.g_max)
    check = verify_step(
        best.controller, k_E, best.g_max, t_end=min(1e3, 1.5 * best.step.settling_time + 1.0), **{
            k: v for k, v in kw.items() if k != "domain"
        }
    )  # fmt: skip
    return BestDesign(candidate=best, spec=spec, check=check, evaluations=len(seen))


def _refuse(cands, spec):
    """The ValueError for a spec no candidate meets, naming the argument that binds."""
    steps = [c.step for c in cands if c.step is not None and c.step.stable]
    if not steps:
        raise ValueError("no pole set of the search gives a stable free-motion loop")
    fastest = min(s.settling_time for s in steps)
    if spec["settling_time"] is not None and spec["settling_time"] < fastest:
        raise ValueError(
            f"settling_time = {spec['settling_time']:g} s cannot be met: the fastest pole set "
            f"of the search settles in {fastest:.4g} s"
        )
    ts = spec["settling_time"] or math.inf
    within = [s for s in steps if s.settling_time <= ts]
    if spec["u_max"] is not None:
        least = min(s.peak_force for s in within)
        if spec["u_max"] < least:
            raise ValueError(
                f"u_max = {spec['u_max']:g} N cannot be met with settling_time = {ts:g} s: "
                f"the least peak |u| of the pole sets that settle in time is {least:.4g} N"
            )
    if spec["overshoot"] is not None:
        least = min(s.overshoot for s in within)
        raise ValueError(
            f"overshoot = {spec['overshoot']:g} cannot be met with settling_time = {ts:g} s: the "
            f"least overshoot of the pole sets that settle in time is {least:.4g}"
        )
    raise ValueError("no pole set of the search meets the spec with a positive bound")

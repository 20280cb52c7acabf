"""The search for the best pole set: a random search, ``best_poles`` under a step spec, and the step of a design checked as it runs."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize

from .._checks import check_integer, check_nonnegative, check_positive
from ..analysis.response import BAND, STEP
from ..analysis.robust import RobustBound, check_k_E_range
from ..analysis.verdict import rate_text
from ..controller import PositionController
from ..envelope import ENVELOPE
from ..loop import Loop
from ..options import check_delay, check_period
from ..plant import check_plant
from ..shortcuts import stability
from ..simulation.run import max_samples
from .tradeoff import (
    SEARCH_RANGE,
    Candidate,
    bounds_of,
    check_domain,
    evaluate,
    pole_family,
)

__all__ = [
    "best_poles",
    "BestDesign",
    "random_search",
    "SearchResult",
    "verify_step",
    "StepCheck",
]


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
    robust : RobustBound or None
        Against a range of barriers (``best_poles(plant, (lo, hi), ...)``): the design's
        robust bound over the range, the quantity maximised; ``None`` for the single-``k_E``
        search.
    k_E : float or tuple of float
        The barrier the search was for: ``k_E`` (N/m), or ``(lo, hi)`` (N/m) for a range.
    """

    candidate: Candidate
    spec: dict
    check: StepCheck
    evaluations: int
    robust: RobustBound | None = None
    k_E: float | tuple | None = None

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
        """Its bound ``max k_f k_E`` at the search's ``k_E`` (at the worst barrier of the range
        for the search against a range)."""
        return self.candidate.g_max

    @property
    def k_f(self) -> float:
        """The largest force gain (m/N) the design allows: stable for every ``k_E`` of the range
        (:attr:`robust`), or at the single ``k_E`` searched (``g_max / k_E``)."""
        if self.robust is not None:
            return self.robust.k_f
        return self.candidate.g_max / self.k_E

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
        if self.robust is None:
            where = "" if self.k_E is None else f" at k_E = {self.k_E:.6g} N/m"
            return (
                f"best of {self.evaluations} pole sets for {', '.join(asked) or 'no spec'}"
                f"{where}:\n{self.candidate.describe()}\n{self.check.describe()}"
            )
        lo, hi = self.k_E
        return (
            f"best of {self.evaluations} pole sets for {', '.join(asked) or 'no spec'} over "
            f"k_E in [{lo:.4g}, {hi:.4g}] N/m:\n{self.candidate.describe()} (at the worst "
            f"barrier)\n{self.robust.describe()}\n{self.check.describe()} (at the worst barrier)"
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
    k_E,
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

    Two searches, by what ``k_E`` is:

    - a barrier ``k_E`` (N/m): the highest bound ``g_max = max k_f k_E`` at that one barrier.
      Good for a barrier known well (a test rig, a fixture of known stiffness) and for
      reproducing the study's single-barrier comparisons; the design it finds can be poor on a
      stiffer or softer barrier (its gains are large, and the contact mode
      ``sqrt((k_s + k_E)/m_e)`` may reach ``pi/T`` nearby): check it with
      :func:`forcepos.robust_gain_bound` before using it elsewhere;
    - a range ``(lo, hi)`` (N/m): the highest **robust** bound, the largest ``k_f`` (m/N)
      stable for every ``k_E`` in ``[lo, hi]``
      (:func:`~forcepos.analysis.robust.loop_robust_bound`), the worst barrier decided for each
      candidate. For a barrier known only to lie in a range.

    The bound is not monotone in pole speed (slow poles leave the force loop a slow pair
    near -180 degrees, fast ones a loop the sampler cannot follow: the sampled bound vanishes
    for poles much faster than 1/T), so the search is global: the real family of
    :func:`pole_family` on a 12 x 8 grid and 64 random draws of five real poles
    (log-uniform in :data:`SEARCH_RANGE`, ``numpy.random.default_rng(seed)``), then Nelder-Mead
    on the five log-magnitudes from the ``starts`` best feasible ones, the spec as a penalty.
    Deterministic for a given seed. The winner is checked by an independent simulation
    (:func:`verify_step`; against a range, in contact at the worst barrier).

    Parameters
    ----------
    plant : Plant
    k_E : float or tuple of float
        Barrier stiffness (N/m) of the bound, or ``(lo, hi)``: the range (N/m) every barrier of
        which the bound must hold on (``0 < lo <= hi``, within the validity envelope).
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
        With :attr:`BestDesign.robust` (the range's :class:`RobustBound`) for a range.

    Raises
    ------
    ValueError
        A spec that no pole set of the search meets (naming the argument to relax), a bad
        ``k_E`` or range.
    """
    check_plant(plant)
    if isinstance(k_E, (tuple, list, np.ndarray)):
        k_range = check_k_E_range(k_E)
    else:
        k_range = None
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
    robust: dict = {}

    def cand(poles) -> Candidate:
        key = _key(poles)
        if key not in seen:
            if k_range is None:
                seen[key] = evaluate(plant, poles, k_E, spec=spec, **kw)
            else:
                c = evaluate(plant, poles, k_range[0], bound=False, **kw)
                if c.meets(**spec):
                    r = Loop(
                        c.controller, k_E=k_range[0], T=T, delay=delay, integrator=integrator
                    ).robust_gain_bound(k_range)
                    robust[key] = r
                    c = dataclasses.replace(c, g_max=r.g_worst)
                seen[key] = c
        return seen[key]

    first = [cand(p) for p in seeds]
    feasible = [c for c in first if c.meets(**spec) and c.g_max > 0]
    meeting = [c for c in first if c.meets(**spec)]
    if not feasible and (k_range is None or not meeting):
        _refuse(first, spec)

    def score(c: Candidate) -> float:  # what is maximised: k_f (m/N) robust, g_max single
        if k_range is None:
            return c.g_max
        return robust[_key(c.poles)].k_f

    def unstable_part(c: Candidate) -> float:
        """Against a range: the share of ``ln k_E`` between the least and the largest barrier
        where ``Go`` is unstable (0 to 1), the penalty that leads the search to stable designs."""
        r = robust[_key(c.poles)]
        if r.unstable_k_E is None:
            return 0.0
        a, b = r.unstable_k_E
        return (math.log(b / a) + 1e-3) / (math.log(k_range[1] / k_range[0]) + 1e-3)

    def objective(x):
        c = cand(-np.sort(np.exp(np.clip(x, math.log(lo), math.log(hi))))[::-1])
        p = _penalty(c, spec)
        if p > 0 or not c.g_max > 0:  # against a range, + the unstable share of it
            return 10.0 + p + (unstable_part(c) if k_range is not None and p == 0 else 0.0)
        return -math.log(score(c))

    # from the best feasible sets; against a range with none, from the spec-meeting sets whose
    # Go is unstable on the least part of it (the penalty leads to a stable design, if any)
    if feasible:
        feasible.sort(key=lambda c: -score(c))
        origins = feasible[:starts]
    else:
        origins = sorted(meeting, key=unstable_part)[:starts]
    for c in origins:
        minimize(
            objective,
            np.log(-c.poles.real),
            method="Nelder-Mead",
            options={"maxfev": iterations, "xatol": 1e-4, "fatol": 1e-7, "initial_simplex": None},
        )
    ok = [c for c in seen.values() if c.meets(**spec) and c.g_max > 0]
    if not ok:
        raise ValueError(
            f"no pole set of the search that meets the spec is stable in contact at k_f = 0 "
            f"for every k_E in [{k_range[0]:g}, {k_range[1]:g}] N/m ({len(seen)} evaluated): "
            "narrow the range k_E, relax settling_time or u_max, or sample faster (T)"
        )
    best = max(ok, key=score)
    r = None if k_range is None else robust[_key(best.poles)]
    k_check = k_E if r is None else r.k_E_worst
    check = verify_step(
        best.controller, k_check, best.g_max, t_end=min(1e3, 1.5 * best.step.settling_time + 1.0), **{
            k: v for k, v in kw.items() if k != "domain"
        }
    )  # fmt: skip
    return BestDesign(
        candidate=best,
        spec=spec,
        check=check,
        evaluations=len(seen),
        robust=r,
        k_E=k_E if k_range is None else k_range,
    )


def _key(poles) -> tuple:
    """The search's key of a pole set (its real parts rounded to 12 decimals)."""
    return tuple(np.round(np.asarray(poles).real, 12))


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

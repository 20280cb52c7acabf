"""Free-motion step performance of the controller as it runs, the speed/force-gain trade-off map and the search for the best pole set."""

from __future__ import annotations

import dataclasses
import inspect
import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq, minimize

from ._checks import (
    check_choice,
    check_controller,
    check_integer,
    check_nonnegative,
    check_plant,
    check_positive,
)
from .analysis import (
    UNSTABLE_AT_ZERO,
    BoundPrecisionError,
    force_gain_bound,
    force_gain_bounds,
    stability,
)
from .design import PositionController, design_position_controller
from .loop import Loop, check_period, flow_map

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
]

#: The settling band: ``|x_e - x_d| <= BAND |x_d|`` from the settling time on (2 %).
BAND = 0.02

#: The report's free-motion step (m): ``x_d = 0.202`` m from rest at the origin (section 5).
STEP = 0.202

#: How a position controller is designed: pole placement of the continuous-time loop
#: (eqs. 7-10, the report's) or of the sampled loop (eigenvalues at ``exp(p T)``).
DESIGNS = ("continuous", "discrete")

#: Accuracy (s) to which the settling time is located inside a grid interval.
SETTLING_XTOL = 1e-9

#: Pole magnitudes (1/s) the searches draw from.
SEARCH_RANGE = (0.3, 300.0)

_GRID_PER_MODE = 0.2  # grid spacing times the fastest mode's magnitude
_MAX_SUBSTEPS = 64  # grid points per sample, at most
_HORIZON_DECAYS = 18.0  # horizon in time constants of the slowest mode (e^-18 = 1.5e-8)
_HORIZON_TRIES = 4  # doublings of the horizon when the response is not settled inside it
_MAX_GRID = 400_000  # grid points of one response, at most
_SUBGRID = 64  # sub-grid of a peak's refinement


# ----------------------------------------------------------------------------- design
def _supports_discrete() -> bool:
    return "T" in inspect.signature(design_position_controller).parameters


def check_domain(domain) -> str:
    """``domain`` if it is one of :data:`DESIGNS`, else a ValueError naming it."""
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
        For poles without a design, ``domain="discrete"`` without ``T``, or a core without the
        discrete design.
    """
    domain = check_domain(domain)
    if domain == "continuous":
        return design_position_controller(plant, poles)
    if T is None:
        raise ValueError("domain='discrete' needs the sampling period T (s); got T=None")
    if not _supports_discrete():
        raise ValueError(
            "domain='discrete' needs design_position_controller(plant, poles, T=...), which "
            "this forcepos does not have yet"
        )
    return design_position_controller(plant, poles, T=T)


# ----------------------------------------------------------------------------- step response
@dataclass(frozen=True)
class StepPerformance:
    """Free-motion step performance of a position controller as it runs.

    Attributes
    ----------
    settling_time : float
        Last instant (s) at which ``|x_e - x_d| = BAND x_d`` after a step of ``x_d`` from rest
        (2 % settling), located to :data:`SETTLING_XTOL`; ``inf`` for a loop unstable in free
        motion.
    overshoot : float
        ``max(x_e) / x_d - 1`` (dimensionless, 0 if ``x_e`` never passes ``x_d``).
    peak_force : float
        Largest ``|u|`` (N) in the report's step ``x_d = STEP`` = 0.202 m: over the sample
        instants for a sampled controller (the held value), over time for a continuous one.
    peak_time : float
        When ``x_e`` is largest (s).
    T : float or None
        Sampling period (s), ``None`` for the continuous-time controller.
    delay : int
        Samples of delay.
    integrator : str
    stable : bool
        Whether the free-motion loop is stable.
    decay_rate : float
        Slowest decay rate of the free-motion loop (1/s): ``-max Re(s)``, or ``-ln(rho)/T``.
    """

    settling_time: float
    overshoot: float
    peak_force: float
    peak_time: float
    T: float | None
    delay: int
    integrator: str
    stable: bool
    decay_rate: float

    def describe(self) -> str:
        """E.g. ``settling 1.23 s (2 %), overshoot 0.5 %, peak |u| 61.2 N``."""
        if not self.stable:
            return f"unstable in free motion (growth rate {-self.decay_rate:+.3g} 1/s)"
        return (
            f"settling {self.settling_time:.4g} s (2 %), overshoot {100 * self.overshoot:.3g} %, "
            f"peak |u| {self.peak_force:.4g} N for the {STEP} m step"
        )


def _free_loop(ctl, T, delay, integrator):
    return Loop(ctl, k_E=0.0, x_d=1.0, T=T, integrator=integrator, delay=delay)


def _decay_rate(loop) -> float:
    if loop.T is None:
        return -float(np.max(np.linalg.eigvals(loop.closed_loop_matrix(contact=False)).real))
    rho = float(np.max(np.abs(np.linalg.eigvals(loop.sample_matrix(contact=False)))))
    return -math.log(rho) / loop.T if rho > 0 else math.inf


@dataclass
class _Grid:
    """The unit step on a grid: post-jump states ``Z[i]`` at ``t[i]``, flow ``G`` between."""

    t: np.ndarray
    Z: np.ndarray
    G: np.ndarray
    h: float
    x_e: np.ndarray
    u_rows: np.ndarray = field(default=None)


def _powers(P: np.ndarray, n: int) -> np.ndarray:
    """``P^0 .. P^(n-1)``, shape ``(n, d, d)``."""
    out = np.empty((n, *P.shape))
    out[0] = np.eye(len(P))
    for k in range(1, n):
        out[k] = P @ out[k - 1]
    return out


def _states(P: np.ndarray, z0: np.ndarray, n: int) -> np.ndarray:
    """``P^k z0`` for ``k < n`` (rows), by blocks of 64 powers."""
    b = min(64, n)
    Pb = _powers(P, b)
    step = Pb[-1] @ P
    blocks = -(-n // b)
    heads = np.empty((blocks, len(z0)))
    heads[0] = z0
    for a in range(1, blocks):
        heads[a] = step @ heads[a - 1]
    Z = (heads @ Pb.reshape(-1, len(z0)).T).reshape(-1, len(z0))  # Z[a b + j] = Pb[j] heads[a]
    return Z[:n]


def _grid(loop, horizon: float) -> _Grid:
    hy = loop.hybrid()
    G, J = hy.flow[0], hy.jump[0]
    d = len(G)
    fastest = float(np.max(np.abs(np.linalg.eigvals(G))))
    h = _GRID_PER_MODE / max(fastest, 1e-12)
    if loop.T is None:
        m = 32
        period = m * h
    else:
        period = loop.T
        m = int(min(_MAX_SUBSTEPS, max(2, math.ceil(period / h))))
        h = period / m
    n_samples = int(min(math.ceil(horizon / period) + 1, _MAX_GRID // m + 1))
    Eh = flow_map(G, h)
    E = flow_map(G, period)
    z0 = -np.asarray(hy.offsets, dtype=float)
    z0[hy.index("one")] = 1.0
    post = _states(J @ E, J @ z0, n_samples)  # post-jump states at the samples
    sub = _powers(Eh, m)
    Z = (post @ sub.reshape(-1, d).T).reshape(-1, d)  # Z[n m + j] = sub[j] post[n]
    t = (np.arange(n_samples)[:, None] * period + np.arange(m)[None, :] * h).ravel()
    grid = _Grid(t=t, Z=Z, G=G, h=h, x_e=Z[:, hy.index("x_e")])
    row = hy.signals["u"][0]
    if loop.T is None:
        grid.u_rows = Z @ row
    else:  # the command computed at each sample from the state before the jump
        pre = np.vstack([z0, post[:-1] @ E.T])
        grid.u_rows = pre @ row
    return grid


def _refine_settling(grid: _Grid, i: int, ie: int) -> float:
    """Where ``|x_e - 1| = BAND`` inside ``[t_i, t_i + h]`` (brentq on the exact flow)."""
    z = grid.Z[i]

    def excess(tau):
        return abs(flow_map(grid.G, tau)[ie] @ z - 1.0) - BAND

    if excess(grid.h) >= 0.0:  # the next grid point is a sample: it counts as inside
        return float(grid.t[i] + grid.h)
    return float(grid.t[i] + brentq(excess, 0.0, grid.h, xtol=SETTLING_XTOL))


def _refine_peak(grid: _Grid, i: int, row) -> tuple[float, float]:
    """Largest ``row @ z`` near grid point ``i``: the two neighbouring intervals on a 64-point
    sub-grid of their exact flow, then the vertex of the parabola through the best three."""
    fine = _powers(flow_map(grid.G, grid.h / _SUBGRID), _SUBGRID + 1)
    best = (float(grid.Z[i] @ row), float(grid.t[i]))
    for j in (i - 1, i):
        if j < 0 or j + 1 >= len(grid.t):
            continue
        y = np.einsum("k,nkl,l->n", row, fine, grid.Z[j])
        k = int(np.clip(np.argmax(y), 1, _SUBGRID - 1))
        y0, y1, y2 = y[k - 1 : k + 2]
        curv = y0 - 2 * y1 + y2
        shift = 0.5 * (y0 - y2) / curv if curv < 0 else 0.0
        shift = float(np.clip(shift, -1.0, 1.0))
        peak = y1 - 0.25 * (y0 - y2) * shift
        if peak > best[0]:
            best = (float(peak), float(grid.t[j] + (k + shift) * grid.h / _SUBGRID))
    return best


def step_performance(
    ctl, *, T: float | None = None, delay: int = 0, integrator: str = "forward"
) -> StepPerformance:
    """Free-motion step performance of ``ctl`` as implemented: settling, overshoot, peak force.

    The loop of Fig. 3 (:class:`forcepos.Loop` with no barrier, ``x_d`` a unit step at
    ``t = 0`` from rest) is stepped exactly: its post-jump states at the samples by powers of
    the sample map, the states between them by the exact flow on a grid of spacing at most
    0.2 over the fastest mode's magnitude (at most 64 points per sample). The last grid interval
    where ``|x_e - 1| >= BAND`` is refined by Brent's method on the exact flow to
    :data:`SETTLING_XTOL`; the overshoot and the continuous controller's peak force are refined
    on a 64-point sub-grid of the exact flow and a parabola. An excursion out of the band and back inside one grid interval
    would be missed. The horizon is 18 time constants of the slowest mode, doubled up to four
    times until the last fifth stays inside the band.

    Parameters
    ----------
    ctl : PositionController
    T : float or None
        Sampling period (s); ``None`` for the continuous-time controller.
    delay : int
        Whole samples between reading the state and applying the command (with ``T``).
    integrator : {"forward", "analog"}
        How the sampled controller forms the integral of eq. (9).

    Returns
    -------
    StepPerformance
    """
    check_controller(ctl)
    T, integrator = check_period(T, integrator)
    delay = check_integer("delay", delay)
    loop = _free_loop(ctl, T, delay, integrator)
    rate = _decay_rate(loop)
    if not rate > 0.0:
        inf = math.inf
        return StepPerformance(inf, inf, inf, inf, T, delay, integrator, False, rate)
    horizon = _HORIZON_DECAYS / rate
    ie = loop.hybrid().index("x_e")
    for _ in range(_HORIZON_TRIES + 1):
        grid = _grid(loop, horizon)
        outside = np.flatnonzero(np.abs(grid.x_e - 1.0) >= BAND)
        tail = int(np.searchsorted(grid.t, 0.8 * grid.t[-1]))
        if outside.size and outside[-1] < tail:
            break
        horizon *= 2.0
    else:
        raise ValueError(
            f"the step response of this controller does not settle within {horizon:.3g} s "
            f"(slowest decay rate {rate:.3g} 1/s): too slow for the grid of {_MAX_GRID} points"
        )
    settling = _refine_settling(grid, int(outside[-1]), ie)
    i_max = int(np.argmax(grid.x_e))
    row_x = np.zeros(grid.Z.shape[1])
    row_x[ie] = 1.0
    peak_x, peak_t = float(grid.x_e[i_max]), float(grid.t[i_max])
    if peak_x > 1.0 - BAND:  # the maximum may pass x_d: locate it
        peak_x, peak_t = _refine_peak(grid, i_max, row_x)
    u = grid.u_rows
    if T is None:
        row = loop.hybrid().signals["u"][0]
        i_u = int(np.argmax(np.abs(u)))
        sign = 1.0 if u[i_u] >= 0 else -1.0
        peak_u = abs(_refine_peak(grid, i_u, sign * row)[0])
    else:
        peak_u = float(np.max(np.abs(u)))
    return StepPerformance(
        settling_time=settling,
        overshoot=max(0.0, peak_x - 1.0),
        peak_force=STEP * peak_u,
        peak_time=peak_t,
        T=T,
        delay=delay,
        integrator=integrator,
        stable=True,
        decay_rate=rate,
    )


def step_response(
    ctl, *, T: float | None = None, delay: int = 0, integrator: str = "forward", t_end=None
):
    """The free-motion unit step of ``ctl`` as it runs, on the grid of :func:`step_performance`.

    Parameters
    ----------
    ctl : PositionController
    T, delay, integrator
        How the controller runs (see :func:`step_performance`).
    t_end : float, optional
        Length (s); default 18 time constants of the slowest mode (at most 1000 s).

    Returns
    -------
    t : ndarray
        Times (s).
    x_e : ndarray
        End-effector position per unit of ``x_d`` (m/m); ``nan`` for a loop unstable in free
        motion.
    """
    check_controller(ctl)
    T, integrator = check_period(T, integrator)
    delay = check_integer("delay", delay)
    loop = _free_loop(ctl, T, delay, integrator)
    rate = _decay_rate(loop)
    if t_end is None:
        t_end = min(1e3, _HORIZON_DECAYS / rate) if rate > 0 else 5.0
    t_end = check_positive("t_end", t_end, "s")
    grid = _grid(loop, t_end)
    keep = grid.t <= t_end
    x_e = grid.x_e[keep] if rate > 0 else np.full(np.count_nonzero(keep), math.nan)
    return grid.t[keep], x_e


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
        """Whether the step meets the spec (``None`` for no constraint) and the loop is stable in contact at ``g = 0``."""
        s = self.step
        if s is None or not s.stable:
            return False
        ok = settling_time is None or s.settling_time <= settling_time
        ok = ok and (overshoot is None or s.overshoot <= overshoot + 1e-12)
        ok = ok and (u_max is None or s.peak_force <= u_max)
        return bool(ok)


def _bound(ctl, k_E, T, delay, integrator) -> float:
    try:
        return force_gain_bound(ctl, k_E, T=T, integrator=integrator, delay=delay).g_max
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
) -> np.ndarray:
    """The force-loop bounds ``max k_f k_E`` of many pole sets at once (``nan`` where not asked).

    The one place the studies compute bounds in bulk: :func:`forcepos.force_gain_bounds` over all
    rows at once (forward-rectangle or continuous controllers, designs made here), else one
    :func:`forcepos.force_gain_bound` per row (the analog integrator, or given controllers).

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
    """
    poles = np.asarray(poles)
    rows = np.ones(len(poles), bool) if rows is None else np.asarray(rows, bool)
    g = np.full(len(poles), math.nan)
    if controllers is None and integrator == "forward" and rows.any():
        # all rows at once (forcepos.force_gain_bounds, equal to the single bounds to 1e-9)
        which = np.flatnonzero(rows)
        g_rows, why = force_gain_bounds(
            plant,
            poles[which],
            k_E,
            T=T,
            delay=delay,
            design_period=T if domain == "discrete" else None,
            reasons=True,
        )
        failed = (why != "") & (why != UNSTABLE_AT_ZERO)  # no design: nan, as one by one
        g[which] = np.where(failed, math.nan, g_rows)
        return g
    for i in np.flatnonzero(rows):
        ctl = None if controllers is None else controllers[i]
        if ctl is None:
            try:
                ctl = design(plant, poles[i], domain=domain, T=T)
            except ValueError:
                continue
        g[i] = _bound(ctl, k_E, T, delay, integrator)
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
        """Mask of the sets with a finite settling time, a positive bound and the given limits."""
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
        """Index of the highest bound with settling time <= ``settling_time`` (s), or ``None``."""
        ok = self.feasible(overshoot, u_max) & (self.settling_time <= settling_time)
        if not ok.any():
            return None
        return int(np.flatnonzero(ok)[np.argmax(self.g_max[ok])])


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
                      rows=np.isfinite(reuse.settling_time))  # fmt: skip
        return dataclasses.replace(reuse, g_max=g, k_E=k_E)
    cands = [
        evaluate(plant, p, k_E, T=T, delay=delay, integrator=integrator, domain=domain, bound=False)
        for p in poles
    ]
    designed = np.array([c.step is not None for c in cands])
    g = bounds_of(plant, poles, k_E, T=T, delay=delay, integrator=integrator, domain=domain,
                  rows=designed, controllers=[c.controller for c in cands])  # fmt: skip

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
    """

    settling_time: float
    overshoot: float
    peak_force: float
    stable_below_bound: bool


def verify_step(ctl, k_E: float, g_max: float, *, T=None, delay=0, integrator="forward", t_end):
    """Simulate the 0.202 m free-motion step (barrier out of reach) and the contact verdict.

    The run is :func:`forcepos.simulate` (the exact hybrid stepper), read at 200 points per
    sample (continuous: every 0.1 ms); see :class:`StepCheck`.
    """
    from .simulation import simulate

    step = 1e-3 if T is None else T  # t_end is a whole number of samples (output steps)
    t_end = math.ceil(t_end / step - 1e-9) * step
    run = simulate(
        ctl, k_E=k_E, k_f=0.0, x_E=1e3, x_d=STEP, f_d=0.0, T=T, delay=delay,
        integrator=integrator, t_end=t_end,
    )  # fmt: skip
    t, x_e, _ = run.dense(200 if T is not None else 10)
    x_e = x_e / STEP
    out = np.flatnonzero(np.abs(x_e - 1.0) >= BAND)
    verdict = stability(ctl, k_E, 0.999 * g_max / k_E, T=T, integrator=integrator, delay=delay)
    return StepCheck(
        settling_time=float(t[out[-1]]) if out.size else 0.0,
        overshoot=max(0.0, float(np.max(x_e)) - 1.0),
        peak_force=float(np.max(np.abs(run.u))),
        stable_below_bound=verdict.stable,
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
    delay = check_integer("delay", delay)
    seed = check_integer("seed", seed)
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

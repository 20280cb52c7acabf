"""The free-motion step of a position loop as its controller runs (``Gp(s)``, eq. 10, when continuous): exact at its instants, settling time, overshoot and peak force."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.optimize import brentq

from .._checks import check_integer, check_positive
from ..envelope import check_envelope
from ..linalg import flow_map
from ..options import check_loop

__all__ = [
    "BAND",
    "STEP",
    "SETTLING_XTOL",
    "MAX_RESPONSE_POINTS",
    "StepPerformance",
    "step_loop",
    "step_performance",
    "step_response",
]

#: Largest ``n`` of :func:`step_response`'s uniform instants: its two float arrays then take
#: 160 MB.
MAX_RESPONSE_POINTS = 10_000_000


def step_loop(loop):
    """The loop of the free-motion unit step of ``loop``'s controller and parts: no barrier
    (``k_E = 0``), ``x_d = 1`` m from rest at ``x = 0``, no force set point; its ``T``,
    ``delay``, ``integrator`` and options kept.

    Parameters
    ----------
    loop : Loop
        Any loop: its controller, parts and implementation are kept.
    """
    check_loop(loop)
    return replace(loop, k_E=0.0, x_E=0.0, x_d=1.0, f_d=0.0, f_res=0.0)


#: The settling band: ``|x_e - x_d| <= BAND |x_d|`` from the settling time on (2 %).
BAND = 0.02


#: The report's free-motion step (m): ``x_d = 0.202`` m from rest at the origin (section 5).
STEP = 0.202


#: Accuracy (s) to which the settling time is located inside a grid interval.
SETTLING_XTOL = 1e-9


_GRID_PER_MODE = 0.2  # grid spacing times the fastest mode's magnitude


_MAX_SUBSTEPS = 64  # grid points per sample, at most


_HORIZON_DECAYS = 18.0  # horizon in time constants of the slowest mode (e^-18 = 1.5e-8)


_HORIZON_TRIES = 4  # doublings of the horizon when the response is not settled inside it


_MAX_GRID = 400_000  # grid points of one response, at most


_SUBGRID = 64  # sub-grid of a peak's refinement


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


def _decay_rate(loop) -> float:
    if loop.T is None:
        return -float(np.max(np.linalg.eigvals(loop.closed_loop_matrix(contact=False)).real))
    rho = float(np.max(np.abs(np.linalg.eigvals(loop.sample_matrix(contact=False)))))
    return -math.log(rho) / loop.T if rho > 0 else math.inf


@dataclass
class _Grid:
    """The unit step on a grid ``t``: the post-jump states ``post[n]`` at the samples and the
    sub-sample flows ``sub[j]`` (``Z[n m + j] = sub[j] post[n]``, formed only where asked:
    :meth:`state`), flow ``G`` between grid points of spacing ``h``; ``x_e`` and the command
    on the whole grid."""

    t: np.ndarray
    post: np.ndarray
    sub: np.ndarray
    G: np.ndarray
    h: float
    x_e: np.ndarray
    u_rows: np.ndarray = field(default=None)
    #: Samples between grid points (more than 1 only when the sampled controller's period is
    #: far below the grid spacing the modes need: the grid then steps whole samples, and
    #: :func:`_fine` gives the samples between two grid points).
    stride: int = 1
    #: The sample map ``J E``, the flow over one period ``E`` and the command's row (sampled).
    P: np.ndarray = None
    E: np.ndarray = None
    row: np.ndarray = None

    def state(self, i: int) -> np.ndarray:
        """The state at grid point ``i``."""
        m = len(self.sub)
        return self.sub[i % m] @ self.post[i // m]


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
    fastest = float(np.max(np.abs(np.linalg.eigvals(G))))
    h = _GRID_PER_MODE / max(fastest, 1e-12)
    stride = 1
    if loop.T is None:
        m = 32
        period = m * h
    else:
        period = loop.T
        m = int(min(_MAX_SUBSTEPS, max(2, math.ceil(period / h))))
        needed = math.ceil(horizon / period) + 1
        if needed * m > _MAX_GRID and 2.0 * period <= h:
            # many samples per grid spacing (a period far below the modes' time scales): grid
            # points every `stride` samples, at most h apart; _fine fills them in
            m = 1
            stride = max(1, int(h // period))
        else:
            h = period / m
    E = flow_map(G, period)
    P = J @ E
    spacing = period * stride
    n_grid = int(min(math.ceil(horizon / spacing) + 1, _MAX_GRID // m + 1))
    z0 = -np.asarray(hy.offsets, dtype=float)
    z0[hy.index("one")] = 1.0
    step = np.linalg.matrix_power(P, stride)
    post = _states(step, J @ z0, n_grid)  # post-jump states at the grid's samples
    sub = _powers(flow_map(G, h), m)
    t = (np.arange(n_grid)[:, None] * spacing + np.arange(m)[None, :] * h).ravel()
    ie = hy.index("x_e")
    x_e = (post @ sub[:, ie, :].T).ravel()  # x_e[n m + j] = sub[j][ie] post[n]
    row = hy.signals["u"][0]
    grid = _Grid(t=t, post=post, sub=sub, G=G, h=h, x_e=x_e, stride=stride, P=P, E=E, row=row)
    if loop.T is None:
        grid.u_rows = (post @ np.einsum("jkl,k->lj", sub, row)).ravel()  # row @ sub[j] @ post[n]
    else:  # the command computed at each sample from the state before the jump
        before = E @ np.linalg.matrix_power(P, stride - 1)  # post-jump grid state -> next pre
        grid.u_rows = np.concatenate([[z0 @ row], post[:-1] @ (before.T @ row)])
    return grid


def _fine(grid: _Grid, i0: int, i1: int, ie: int) -> _Grid:
    """The samples between grid points ``i0`` and ``i1`` of a strided grid, as a grid of two
    points per sample, starting at grid point ``i0`` (``x_e`` at index ``ie`` of the state)."""
    i0, i1 = max(i0, 0), min(i1, len(grid.post) - 1)
    n = (i1 - i0) * grid.stride + 1
    post = _states(grid.P, grid.post[i0], n)
    h = grid.t[1] / grid.stride / 2.0  # half a sample
    sub = _powers(flow_map(grid.G, h), 2)
    t = grid.t[i0] + (np.arange(n)[:, None] * 2 * h + np.arange(2)[None, :] * h).ravel()
    x_e = (post @ sub[:, ie, :].T).ravel()
    fine = _Grid(t=t, post=post, sub=sub, G=grid.G, h=h, x_e=x_e, P=grid.P, E=grid.E)
    u = np.empty(n)
    u[0] = grid.u_rows[i0]
    u[1:] = post[:-1] @ (grid.E.T @ grid.row)
    fine.u_rows = u
    return fine


def _refine_settling(grid: _Grid, i: int, ie: int) -> float:
    """Where ``|x_e - 1| = BAND`` inside ``[t_i, t_i + h]`` (brentq on the exact flow)."""
    z = grid.state(i)

    def excess(tau):
        return abs(flow_map(grid.G, tau)[ie] @ z - 1.0) - BAND

    if excess(grid.h) >= 0.0:  # the next grid point is a sample: it counts as inside
        return float(grid.t[i] + grid.h)
    return float(grid.t[i] + brentq(excess, 0.0, grid.h, xtol=SETTLING_XTOL))


def _refine_peak(grid: _Grid, i: int, row) -> tuple[float, float]:
    """Largest ``row @ z`` near grid point ``i``: the two neighbouring intervals on a 64-point
    sub-grid of their exact flow, then the vertex of the parabola through the best three."""
    fine = _powers(flow_map(grid.G, grid.h / _SUBGRID), _SUBGRID + 1)
    best = (float(grid.state(i) @ row), float(grid.t[i]))
    for j in (i - 1, i):
        if j < 0 or j + 1 >= len(grid.t):
            continue
        y = np.einsum("k,nkl,l->n", row, fine, grid.state(j))
        k = int(np.clip(np.argmax(y), 1, _SUBGRID - 1))
        y0, y1, y2 = y[k - 1 : k + 2]
        curv = y0 - 2 * y1 + y2
        shift = 0.5 * (y0 - y2) / curv if curv < 0 else 0.0
        shift = float(np.clip(shift, -1.0, 1.0))
        peak = y1 - 0.25 * (y0 - y2) * shift
        if peak > best[0]:
            best = (float(peak), float(grid.t[j] + (k + shift) * grid.h / _SUBGRID))
    return best


def step_performance(loop) -> StepPerformance:
    """Free-motion step performance of a loop's controller as implemented: settling, overshoot, peak force.

    The loop of Fig. 3 (:class:`forcepos.Loop` with no barrier, ``x_d`` a unit step at
    ``t = 0`` from rest) is stepped exactly: its post-jump states at the samples by powers of
    the sample map, the states between them by the exact flow on a grid of spacing at most
    0.2 over the fastest mode's magnitude (at most 64 points per sample; a controller sampled
    so fast that two points per sample would exceed 400,000 points is gridded every few
    samples, still at most that spacing apart, and the samples around the settling time and the
    peaks are filled in). The last grid interval
    where ``|x_e - 1| >= BAND`` is refined by Brent's method on the exact flow to
    :data:`SETTLING_XTOL`; the overshoot and the continuous controller's peak force are refined
    on a 64-point sub-grid of the exact flow and a parabola. An excursion out of the band and back inside one grid interval
    would be missed. The horizon is 18 time constants of the slowest mode, doubled up to four
    times until the last fifth stays inside the band.

    Parameters
    ----------
    loop : Loop
        The loop of the step (:func:`step_loop`): no barrier, ``x_d = 1`` m, from rest at 0;
        its ``T``, ``delay`` and ``integrator`` say how the controller runs.

    Returns
    -------
    StepPerformance
    """
    check_loop(loop)
    T, delay, integrator = loop.T, loop.delay, loop.integrator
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
    last = int(outside[-1])
    if grid.stride > 1:  # the samples between the last grid point outside and the next
        fine = _fine(grid, last, last + 1, ie)
        settling = _refine_settling(
            fine, int(np.flatnonzero(np.abs(fine.x_e - 1.0) >= BAND)[-1]), ie
        )
    else:
        settling = _refine_settling(grid, last, ie)
    i_max = int(np.argmax(grid.x_e))
    row_x = np.zeros(grid.post.shape[1])
    row_x[ie] = 1.0
    near = grid if grid.stride == 1 else _fine(grid, i_max - 1, i_max + 1, ie)
    if near is not grid:
        i_max = int(np.argmax(near.x_e))
    peak_x, peak_t = float(near.x_e[i_max]), float(near.t[i_max])
    if peak_x > 1.0 - BAND:  # the maximum may pass x_d: locate it
        peak_x, peak_t = _refine_peak(near, i_max, row_x)
    u = grid.u_rows
    if T is None:
        row = loop.hybrid().signals["u"][0]
        i_u = int(np.argmax(np.abs(u)))
        sign = 1.0 if u[i_u] >= 0 else -1.0
        peak_u = abs(_refine_peak(grid, i_u, sign * row)[0])
    else:
        peak_u = float(np.max(np.abs(u)))
        if grid.stride > 1:  # the samples around the largest grid command
            i_u = int(np.argmax(np.abs(u)))
            peak_u = max(peak_u, float(np.max(np.abs(_fine(grid, i_u - 1, i_u + 1, ie).u_rows))))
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


def step_response(loop, t_end=None, *, n: int | None = None):
    """The free-motion unit step of a loop's controller as it runs, exact at its instants.

    With ``n=None``, on the grid of :func:`step_performance` (the samples and up to 64 points
    between them); with ``n`` (continuous-time controller only), at ``n`` uniform instants from
    0 to ``t_end``. Both are the same solver: the exact flow's powers from the initial state.

    Parameters
    ----------
    loop : Loop
        The loop of the step (:func:`step_loop`).
    t_end : float, optional
        Length (s); default 18 time constants of the slowest mode (at most 1000 s); with ``n``,
        ``10 / min|Re p_i|`` of the controller's poles (settled to 0.03 % for the report's pole
        sets; repeated poles settle more slowly: 3 % for five poles at -5 1/s).
    n : int, optional
        Uniform instants, 2 to :data:`MAX_RESPONSE_POINTS` (``T=None`` only).

    Returns
    -------
    t : ndarray
        Times (s).
    x_e : ndarray
        End-effector position per unit of ``x_d`` (m/m); ``nan`` for a loop unstable in free
        motion.
    """
    check_loop(loop)
    if n is not None:
        return _uniform(loop, t_end, n)
    rate = _decay_rate(loop)
    if t_end is None:
        t_end = min(1e3, _HORIZON_DECAYS / rate) if rate > 0 else 5.0
    t_end = check_positive("t_end", t_end, "s")
    grid = _grid(loop, t_end)
    keep = grid.t <= t_end
    x_e = grid.x_e[keep] if rate > 0 else np.full(np.count_nonzero(keep), math.nan)
    return grid.t[keep], x_e


def _uniform(loop, t_end, n):
    """:func:`step_response` at ``n`` uniform instants (continuous-time controller)."""
    n = check_integer("n", n, minimum=2)
    if n > MAX_RESPONSE_POINTS:
        raise ValueError(
            f"n must be at most {MAX_RESPONSE_POINTS:,} instants (two float arrays of 160 MB, "
            f"about 10 s to step); got {n:,}"
        )
    if loop.T is not None:
        raise ValueError(
            "n (uniform instants) is for the continuous-time controller (T=None); a sampled "
            "loop's step is on its own grid (n=None)"
        )
    if t_end is None:
        t_end = 10.0 / float(np.min(np.abs(np.real(loop.controller.poles))))
    t_end = check_envelope("t_end", t_end)
    hybrid = loop.hybrid()
    t = np.linspace(0.0, t_end, n)
    z0 = -np.asarray(hybrid.offsets, dtype=float)
    z0[hybrid.index("one")] = 1.0
    states = _states(flow_map(hybrid.flow[0], t[1] - t[0]), z0, n)
    return t, states[:, hybrid.index("x_e")]

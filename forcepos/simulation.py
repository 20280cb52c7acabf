"""Exact hybrid simulation of the force loop with unilateral contact and a sampled controller (section 5)."""

from __future__ import annotations

import math
import operator
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import expm
from scipy.linalg.lapack import dgebal
from scipy.optimize import brentq

from ._checks import check_array_finite, check_positive, check_real
from ._poly import horner as _horner
from .analysis import (
    SteadyState,
    Verdict,
    _check_ctl,
    _check_gains,
    _check_T,
    stability,
    steady_state,
)
from .design import PositionController

__all__ = [
    "HybridLoop",
    "build_loop",
    "SimulationResult",
    "ContactEvent",
    "simulate",
    "MAX_SAMPLES",
    "DIVERGENCE_LIMIT",
]

#: Largest number of samples (or output steps) a run may have: the result keeps a few dozen
#: floats per sample, so 2e7 samples take a few GB.
MAX_SAMPLES = 20_000_000

#: A run stops, flagged as diverged, when ``|x_r - x_E|`` or ``|x_e - x_E|`` exceeds this many
#: times the problem's own scale: the largest of 1 mm, the set-point offset ``|x_d - x_E| +
#: k_f |f_d|`` and the initial distances ``|x_r(0) - x_E|``, ``|x_e(0) - x_E|``.
DIVERGENCE_LIMIT = 1e6

_TAYLOR_ORDER = 12  # degree of the local polynomial of the switching function on a sub-step
_SUBSTEP_NORM = 0.25  # sub-steps are short enough that ||G_balanced|| * width <= this
_EPS = float(np.finfo(float).eps)
_MAX_BLOCK = 64  # most samples stepped at once while no contact event can occur
_MAX_EVENTS_PER_CELL = 10_000


# ----------------------------------------------------------------------------- the loop
@dataclass(frozen=True)
class HybridLoop:
    """The closed loop as a piecewise-affine hybrid system; ``z`` holds states and a constant 1.

    Between samples ``dz/dt = flow[s] z`` in contact mode ``s`` (0: free, 1: in contact, i.e.
    ``x_e >= x_E``); at each sample instant the controller acts as ``z <- jump[s] z`` with ``s``
    the mode it measures. Positions in ``z`` are measured from the barrier, ``origin = x_E``, so
    the switching function is the component ``x_e`` itself and the barrier force carries no
    large constant. The last component of ``z`` is the constant 1, which carries the set points.

    This is the seam for extensions (integral force control, a residual force, a wrist sensor,
    an observer): they change ``flow``, ``jump`` and the components of ``z``, not the stepping.

    Attributes
    ----------
    names : tuple of str
        Component names of ``z``; always ``x_r, v_r, x_e, v_e`` first and ``one`` last.
    flow : tuple of ndarray
        ``(G_free, G_contact)``, each ``(d, d)``.
    jump : tuple of ndarray
        ``(J_free, J_contact)``, each ``(d, d)``; identity matrices for a continuous controller.
    origin : float
        ``x_E`` (m): positions in ``z`` are ``x - origin``.
    period : float
        Sampling period ``T`` (s), or the output step of a continuous controller.
    """

    names: tuple
    flow: tuple
    jump: tuple
    origin: float
    period: float

    @property
    def sampled(self) -> bool:
        """Whether a controller acts at the sample instants: False when every ``jump`` is the
        identity, as for the continuous-time controller (``T=None``)."""
        return any(not np.array_equal(J, np.eye(len(J))) for J in self.jump)

    def index(self, name: str) -> int:
        """Position of component ``name`` in ``z``."""
        return self.names.index(name)


def build_loop(
    ctl: PositionController,
    *,
    k_E: float,
    k_f: float,
    x_E: float,
    x_d: float,
    f_d: float,
    T: float | None,
    integrator: str = "forward",
    output_step: float = 1e-3,
) -> HybridLoop:
    """The closed loop of Fig. 4 with ``H = k_f`` as a :class:`HybridLoop` (SPEC's semantics).

    ``"forward"`` (default), at each sample ``t_k``::

        f_e[k] = k_E (x_e - x_E) if x_e >= x_E else 0
        x_i[k] = x_d + k_f (f_d - f_e[k])
        u[k]   = k5 q[k] - k1 x_r - k2 v_r - k3 x_e - k4 v_e          (eq. 9)
        q[k+1] = q[k] + T (x_i[k] - x_e)

    and ``u[k]`` is held while the plant (eqs. 1-6) switches modes in continuous time.
    ``"continuous"``: ``q' = x_i - x_e`` integrated in continuous time with ``x_i`` formed from the
    continuous ``f_e``; ``u[k] = k5 q(t_k) - k x(t_k)`` held. ``T=None``: the continuous-time
    controller of the report's analysis, ``u = k5 q - k x`` at all times, reported every
    ``output_step`` seconds.
    """
    _check_ctl(ctl)
    k_E, k_f = _check_gains(k_E, k_f)
    x_E, x_d, f_d = (check_real(n, v) for n, v in (("x_E", x_E), ("x_d", x_d), ("f_d", f_d)))
    T = _check_T(T, integrator)
    if T is None:
        output_step = check_positive("output_step", output_step, "s")
    plant = ctl.plant
    K4, k5 = ctl.gains[:4], ctl.k5
    # In barrier-relative positions the plant is x' = A(s k_E) x + B u exactly: the constant
    # D k_E x_E of eq. (5) cancels against A's position columns.
    A = (plant.A(0.0), plant.A(k_E))
    B = plant.B[:, 0]
    offset = x_d - x_E + k_f * f_d  # x_i - x_E when f_e = 0
    u_const = -(K4[0] + K4[2]) * x_E  # from -k1 x_r - k3 x_e with x = xi + x_E
    if T is None:
        names = ("x_r", "v_r", "x_e", "v_e", "q", "one")
        d = 6
        flows = []
        for s in (0, 1):
            G = np.zeros((d, d))
            G[:4, :4] = A[s] - np.outer(B, K4)  # u = k5 q - K4 x, eq. (9)
            G[:4, 4] = B * k5
            G[:4, 5] = B * u_const
            G[4, 2] = -(1.0 + s * k_f * k_E)  # q' = x_i - x_e, f_e = s k_E (x_e - x_E)
            G[4, 5] = offset
            flows.append(G)
        jumps = (np.eye(d), np.eye(d))
        period = output_step
    else:
        names = ("x_r", "v_r", "x_e", "v_e", "q", "u", "one")
        d = 7
        flows, jumps = [], []
        for s in (0, 1):
            G = np.zeros((d, d))
            G[:4, :4] = A[s]
            G[:4, 5] = B  # held u
            J = np.eye(d)
            J[5, :] = 0.0
            J[5, :4] = -K4  # u[k] = k5 q[k] - K4 x(t_k)
            J[5, 4] = k5
            J[5, 6] = u_const
            if integrator == "forward":
                # q[k+1] = q[k] + T (x_i[k] - x_e(t_k))
                J[4, 2] -= T * (1.0 + s * k_f * k_E)
                J[4, 6] += T * offset
            else:
                G[4, 2] = -(1.0 + s * k_f * k_E)
                G[4, 6] = offset
            flows.append(G)
            jumps.append(J)
        period = T
    return HybridLoop(
        names=names,
        flow=tuple(flows),
        jump=tuple(jumps),
        origin=float(x_E),
        period=float(period),
    )


# ----------------------------------------------------------------------------- per-mode data
def _powers(M: np.ndarray, count: int) -> np.ndarray:
    """``[I, M, M^2, ..., M^(count-1)]`` by doubling (batched products).

    ``M`` has shape (..., d, d), a stack of matrices; the result has shape (count, ..., d, d).
    """
    d = M.shape[-1]
    out = np.empty((count, *M.shape))
    out[0] = np.eye(d)
    have, step = 1, M
    while have < count:
        take = min(have, count - have)
        out[have : have + take] = out[:take] @ step  # M^(have + j) = M^j M^have
        have += take
        step = out[have - 1] @ M if have < count else step
    return out


class _Mode:
    """Precomputed exponentials, Taylor matrices and certified bounds of one contact mode.

    Built for all the loop's modes at once by :func:`_build_modes` (batched products).
    """

    J: np.ndarray  # the jump map at a sample instant
    dt: float  # sub-step (s)
    grid: np.ndarray  # e^{G i dt}, i = 0 .. n_sub (the last one e^{G period} exactly)
    grid_flat: np.ndarray  # z_grid.reshape(L, -1) = post @ grid_flat for a batch of states
    powers: np.ndarray  # G^k / k!, k = 0 .. K
    powers_flat: np.ndarray
    k_range: np.ndarray
    h_rows: np.ndarray  # Taylor coefficients of h: h_rows @ z, (K+1, d)
    h_rows_dt: np.ndarray  # the same in u = fraction of a whole sub-step: a_k dt^k
    inv_scale_max: float
    c_norm: float
    g_norm: float
    remainder_dt: float
    floor_weights: np.ndarray
    block: int
    post_from: np.ndarray
    rest_from: list
    buffer: np.ndarray


def _balance(G: np.ndarray) -> tuple[float, np.ndarray]:
    """Diagonal balancing (LAPACK gebal, no permutation), ``G_b = D^-1 G D``: ``(||G_b||_inf,
    diag(D))``. Remainder bounds use ``|e_h G^k z| <= D_hh ||G_b||^k |D^-1 z|_inf``."""
    Gb, _, _, scale, info = dgebal(G, permute=0, scale=1)
    if info != 0:  # pragma: no cover - gebal fails only on invalid arguments
        raise RuntimeError(f"LAPACK dgebal failed (info = {info})")
    return float(np.abs(Gb).sum(axis=1).max()), scale


def _build_modes(flows, jumps, balanced, i_h, period, n_sub, block, h_tol) -> tuple:
    """The :class:`_Mode` data of every contact mode, computed together (batched products).

    ``balanced`` holds :func:`_balance` of each flow; ``h_tol`` (m) is the rounding tolerance
    of the switching function; the last component of the state is the augmented constant 1.
    """
    K = _TAYLOR_ORDER
    m, d = len(flows), len(flows[0])
    Gs, Js = np.stack(flows), np.stack(jumps)
    dt = period / n_sub
    # all the exponentials in one batched call: e^{G dt} and e^{G period} for each mode
    exps = expm(np.concatenate([Gs * dt, Gs * period]))
    grid = _powers(exps[:m], n_sub + 1)  # (n_sub + 1, m, d, d): e^{G i dt}
    grid[n_sub] = exps[m:]  # the full sample exactly, not as a product
    grid_flat = grid.transpose(1, 3, 0, 2).reshape(m, d, -1)  # grid_flat[j][a, i d + b]
    gk = _powers(Gs, K + 3)  # G^k, k = 0 .. K+2
    inv_fact = np.array([1.0 / math.factorial(k) for k in range(K + 3)])
    powers = gk[: K + 1] * inv_fact[: K + 1, None, None, None]  # G^k / k!
    dt_k = dt ** np.arange(K + 1)
    # Componentwise bound on |h''| over a sub-step from its left end z: curvature @ |z|, with
    # h''(dt u) = sum_k e_h G^(k+2) z (dt u)^k / k! (K+1 terms exactly, the rest bounded).
    w = ((dt_k * inv_fact[: K + 1]) @ np.abs(gk[2 : K + 3, :, i_h, :]).reshape(K + 1, -1)).reshape(
        m, d
    )
    # Sample map (jump, then flow over one period) and its powers for bulk stepping.
    pw = _powers(grid[n_sub] @ Js, block)  # (block, m, d, d)
    finite = np.isfinite(pw).all(axis=(2, 3))  # (block, m)
    post = Js[None] @ pw  # w_{k+j} = post[j] z_k (z_k pre-jump at sample k)
    # From grid point c of a sample: post-jump states of the next samples, post_from[c] @ z.
    post_flat = post.transpose(1, 0, 2, 3).reshape(m, 1, block * d, d)
    post_from = post_flat @ grid[::-1].transpose(1, 0, 2, 3)  # (m, n_sub + 1, block d, d)
    modes = []
    for j in range(m):
        mode = _Mode()
        mode.J = Js[j]
        mode.dt = dt
        mode.grid = np.ascontiguousarray(grid[:, j])
        mode.grid_flat = grid_flat[j]
        mode.powers = np.ascontiguousarray(powers[:, j])
        mode.powers_flat = mode.powers.reshape(-1, d)
        mode.k_range = np.arange(K + 1, dtype=float)
        mode.h_rows = mode.powers[:, i_h, :]
        mode.h_rows_dt = mode.h_rows * dt_k[:, None]
        g_norm, scale = balanced[j]
        inv_scale = 1.0 / scale
        mode.inv_scale_max = float(np.max(inv_scale))
        mode.c_norm = float(scale[i_h])
        mode.g_norm = g_norm
        x = g_norm * dt
        mode.remainder_dt = mode.c_norm * math.exp(x) * x ** (K + 1)  # per unit |z / scale|_inf
        tail = mode.remainder_dt / math.factorial(K + 1)
        curvature = w[j] * (1 + 1e-12) + tail * g_norm**2 * inv_scale
        bend = curvature * dt**2 / 8.0  # chord test on a whole sub-step
        # the chord test's floor |z| @ bend + h_tol in one product (z[-1] is the constant 1)
        mode.floor_weights = bend
        mode.floor_weights[-1] += h_tol
        ok = finite[:, j]
        mode.block = max(1, block if ok.all() else int(np.argmin(ok)))
        mode.post_from = post_from[j][:, : mode.block * d]
        # The rest of a sample from grid point c: rest_from[c] @ z gives grid points c .. n_sub.
        mode.rest_from = [
            np.ascontiguousarray(mode.grid_flat[:, : (n_sub - c + 1) * d].T)
            for c in range(n_sub + 1)
        ]
        # One buffer for the grid states of a pass: the rest of a sample, then whole samples.
        mode.buffer = np.empty(((n_sub + 1) * (mode.block + 1), d))
        modes.append(mode)
    return tuple(modes)


# ----------------------------------------------------------------------------- results
@dataclass(frozen=True)
class ContactEvent:
    """A crossing of ``x_e = x_E``: ``kind`` is ``"make"`` (into contact) or ``"break"``."""

    time: float
    kind: str


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """Result of :func:`simulate`.

    Attributes
    ----------
    t : ndarray, shape (n+1,)
        Sample instants ``k T`` (s); for ``T=None`` the output instants.
    x : ndarray, shape (n+1, 4)
        Plant state ``[x_r, v_r, x_e, v_e]`` at the samples (m, m/s).
    x_e : ndarray, shape (n+1,)
        End-effector position at the samples (m).
    f_e : ndarray, shape (n+1,)
        Contact force ``k_E max(0, x_e - x_E)`` at the samples (N).
    u : ndarray, shape (n+1,)
        Actuator force (N): ``u[k]`` is computed at ``t[k]`` and held on ``[t[k], t[k+1])``;
        ``u[n]`` is what the controller outputs at the last instant.
    q : ndarray, shape (n+1,)
        The controller's integral of ``x_i - x_e`` at the samples (m s), the value ``u[k]`` uses.
    contact_times : ndarray
        Every crossing of ``x_e = x_E`` (s), in order.
    contact_kinds : tuple of str
        ``"make"`` or ``"break"`` for each crossing.
    diverged : bool
        Whether the run was stopped because the state left :data:`DIVERGENCE_LIMIT`.
    message : str
        What happened, e.g. ``"completed: 5 s, 52 contact events"`` or when and why it stopped.
    """

    t: np.ndarray
    x: np.ndarray
    x_e: np.ndarray
    f_e: np.ndarray
    u: np.ndarray
    q: np.ndarray
    contact_times: np.ndarray
    contact_kinds: tuple
    diverged: bool
    message: str
    k_E: float
    k_f: float
    x_E: float
    x_d: float
    f_d: float
    T: float | None
    integrator: str
    controller: PositionController = field(repr=False)
    _loop: HybridLoop = field(repr=False)
    _modes: tuple = field(repr=False)
    _seg_t: np.ndarray = field(repr=False)
    _seg_z: np.ndarray = field(repr=False)
    _seg_mode: np.ndarray = field(repr=False)

    @property
    def contacts(self) -> list[ContactEvent]:
        """The crossings as :class:`ContactEvent` objects."""
        return [ContactEvent(float(t), k) for t, k in zip(self.contact_times, self.contact_kinds)]

    @property
    def t_end(self) -> float:
        """Last instant simulated (s); earlier than requested if the run diverged."""
        return float(self.t[-1])

    def _z_at(self, t, component: int | None = None) -> np.ndarray:
        """Exact states at times ``t`` (all components, or just ``component`` of ``z``)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if t.ndim != 1:
            raise ValueError(f"t must be a number or a 1-D array of times (s); got shape {t.shape}")
        if not np.all(np.isfinite(t)) or np.any((t < 0) | (t > self.t_end * (1 + 1e-12))):
            raise ValueError(
                f"t must lie within the simulated span [0, {self.t_end:g}] s; got values from "
                f"{np.min(t):g} to {np.max(t):g}"
            )
        seg = np.clip(np.searchsorted(self._seg_t, t, side="right") - 1, 0, len(self._seg_t) - 1)
        tau = np.maximum(t - self._seg_t[seg], 0.0)
        width = self._seg_z.shape[1] if component is None else 1
        out = np.empty((len(t), width))
        for s, mode in enumerate(self._modes):
            sel = np.flatnonzero(self._seg_mode[seg] == s)
            if not len(sel):
                continue
            i = np.minimum((tau[sel] / mode.dt).astype(int), len(mode.grid) - 1)
            delta = tau[sel] - i * mode.dt
            z_grid = np.matmul(mode.grid[i], self._seg_z[seg[sel], :, None])[:, :, 0]
            # Taylor from the grid point, by Horner's rule in delta
            if component is None:
                terms = (z_grid @ mode.powers_flat.T).reshape(len(sel), _TAYLOR_ORDER + 1, -1)
            else:
                terms = (z_grid @ mode.powers[:, component, :].T)[:, :, None]  # (n, K+1, 1)
            acc = terms[:, -1, :]
            for k in range(_TAYLOR_ORDER - 1, -1, -1):
                acc = acc * delta[:, None] + terms[:, k, :]
            out[sel] = acc
        if component is None:
            out[:, [0, 2]] += self._loop.origin
        elif component in (0, 2):
            out += self._loop.origin
        return out

    def state_at(self, t) -> np.ndarray:
        """Exact plant state ``[x_r, v_r, x_e, v_e]`` at any times within the run, shape (len(t), 4).

        Between samples the state comes from the exact piecewise solution (matrix exponentials and
        the certified local polynomials), so bouncing inside a sample is resolved.
        """
        return self._z_at(t)[:, :4]

    def x_e_at(self, t) -> np.ndarray:
        """End-effector position (m) at any times within the run."""
        return self._z_at(t, component=2)[:, 0]

    def f_e_at(self, t) -> np.ndarray:
        """Contact force ``k_E max(0, x_e - x_E)`` (N) at any times within the run."""
        return self.k_E * np.maximum(self.x_e_at(t) - self.x_E, 0.0)

    def dense(self, points_per_sample: int = 20):
        """A fine time grid with every contact instant included, for plots.

        Returns
        -------
        t : ndarray
            Times (s): ``points_per_sample`` per sample plus the contact instants.
        x_e : ndarray
            End-effector position (m).
        f_e : ndarray
            Contact force (N).
        """
        if (
            isinstance(points_per_sample, bool)
            or not isinstance(points_per_sample, (int, np.integer))
            or points_per_sample < 1
        ):
            raise ValueError(
                f"points_per_sample must be an integer >= 1; got {points_per_sample!r}"
            )
        n = len(self.t) - 1
        grid = np.linspace(0.0, self.t_end, n * points_per_sample + 1)
        t = np.union1d(grid, self.contact_times)
        x_e = self.x_e_at(t)
        return t, x_e, self.k_E * np.maximum(x_e - self.x_E, 0.0)

    @property
    def expected(self) -> SteadyState:
        """The steady state of eqs. (19)-(24) for this run's set points."""
        return steady_state(x_d=self.x_d, f_d=self.f_d, x_E=self.x_E, k_E=self.k_E, k_f=self.k_f)

    @property
    def verdict(self) -> Verdict:
        """Linear stability of the loop in permanent contact, as this run's controller samples it."""
        return stability(self.controller, self.k_E, self.k_f, T=self.T, integrator=self.integrator)


# ----------------------------------------------------------------------------- the stepper
def _horner_with_derivative(p, u):
    """``p(u)`` and ``p'(u)`` together."""
    f, df = 0.0, 0.0
    for c in p:
        df = df * u + f
        f = f * u + c
    return f, df


class _Stepper:
    """Steps a HybridLoop exactly: bulk sample maps while no event can occur, events otherwise.

    Inside a sample, time is cut into sub-steps short enough (``||G_balanced|| dt <= 0.25``) that
    the switching function ``h = x_e - x_E`` is its degree-12 Taylor polynomial to rounding level,
    with a rigorous remainder bound. A sub-step is cleared (proved free of crossings) by

    1. the chord test: ``h`` has one sign at both ends and ``|h''| dt^2 / 8`` (bounded
       componentwise from the state) is smaller than both end values; or
    2. the Taylor test: the polynomial cannot reach zero, or it is monotone with one sign at both
       ends.

    A monotone sub-step with a sign change holds exactly one crossing (safeguarded Newton); any
    other has the roots of its polynomial isolated and the first sign change located by Brent's
    method. A touch whose penetration stays within the rounding tolerance ``64 eps`` times the
    problem's scale (about 1e-17 to 1e-14 m) counts as a graze: no contact.
    """

    def __init__(self, loop: HybridLoop, h_scale: float):
        self.period = loop.period
        self.i_h = loop.index("x_e")
        self.i_xr = loop.index("x_r")
        # the components watched for divergence, x_r and x_e, as a basic slice (no copy)
        self.size_cols = slice(self.i_xr, self.i_h + 1, self.i_h - self.i_xr)
        # Sub-steps short enough that ||G_balanced|| dt <= _SUBSTEP_NORM in every mode.
        balanced = [_balance(G) for G in loop.flow]
        self.n_sub = max(1, math.ceil(max(b[0] for b in balanced) * loop.period / _SUBSTEP_NORM))
        # Positions within this of the barrier are on it: the rounding level of x_e - x_E.
        self.h_tol = 64 * _EPS * h_scale
        if loop.names[-1] != "one":  # pragma: no cover - build_loop always ends with it
            raise ValueError(f"the loop's last state must be the constant 'one'; got {loop.names}")
        self.modes = _build_modes(
            loop.flow,
            loop.jump,
            balanced,
            self.i_h,
            loop.period,
            self.n_sub,
            _MAX_BLOCK,
            self.h_tol,
        )
        K = _TAYLOR_ORDER
        self._fact0 = 1.0 / math.factorial(K + 1)
        self._fact1 = 1.0 / math.factorial(K)
        self._k2 = tuple(float(k) for k in range(2, K + 1))

    # -- certified tests on sub-steps ---------------------------------------------------------
    def taylor_classify_one(self, mode: _Mode, scaled, h_right, r):
        """Test 2 for one sub-step in plain Python (cheaper than numpy for a handful).

        ``scaled`` is the list of the K+1 Taylor coefficients of ``h`` in u = fraction of the
        sub-step, lowest power first (``a_k w^k``, w the sub-step's width); ``r`` the remainder
        factor ``c_norm |z / scale|_inf e^x x^(K+1)``, x = ``g_norm w`` (see :meth:`remainder`).
        Returns ``(clear, single, remainder, p)`` with ``p`` the polynomial highest power first.
        """
        size = list(map(abs, scaled))
        variation = r * self._fact0 + sum(size[1:])  # bounds |h(u) - h(0)| on [0, 1]
        rest = r * self._fact1 + sum(map(operator.mul, self._k2, size[2:]))  # |h' - a_1 w|
        a0, tol = size[0], self.h_tol
        monotone = size[1] > rest
        away = a0 > tol and abs(h_right) > tol
        product = scaled[0] * h_right
        clear = a0 > variation + tol or (monotone and away and product > 0)
        single = monotone and away and product < 0
        return clear, single, r * self._fact0, scaled[::-1]

    @staticmethod
    def remainder(mode: _Mode, width, znorm):
        """The remainder factor of :meth:`taylor_classify_one` for a sub-step of ``width`` s."""
        x = mode.g_norm * width
        return mode.c_norm * znorm * math.exp(x) * x ** (_TAYLOR_ORDER + 1)

    def leading_sign(self, mode: _Mode, z) -> float:
        """Sign of h just after a point where h = 0, from its first significant Taylor term."""
        a = mode.h_rows @ z
        terms = np.abs(a[1:]) * mode.dt ** mode.k_range[1:]
        big = float(np.max(terms))
        if big <= self.h_tol:
            return 0.0  # at rest on the surface
        j = int(np.argmax(terms > 1e-8 * big)) + 1
        return math.copysign(1.0, a[j])

    @staticmethod
    def single_root(p):
        """The one root in (0, 1) of a monotone polynomial with a sign change: safeguarded Newton."""
        lo, hi = 0.0, 1.0
        flo, fhi = p[-1], sum(p)  # p(0), p(1)
        u = flo / (flo - fhi)  # secant start
        for _ in range(100):
            f, df = _horner_with_derivative(p, u)
            if f == 0.0:
                return u
            if (f > 0) == (flo > 0):
                lo = u
            else:
                hi = u
            new = u - f / df if df != 0 else 0.5 * (lo + hi)
            if not lo <= new <= hi:
                new = 0.5 * (lo + hi)
            if abs(new - u) <= 1e-15:  # quadratic convergence: this step's error is ~1e-30
                return new
            u = new
        return u  # pragma: no cover

    def first_crossing(self, p, start_sign, remainder=0.0):
        """First crossing in (0, 1] of a sub-step polynomial ``p`` (u = fraction), or None.

        ``start_sign`` is the sign of h just after u = 0; ``remainder`` bounds ``|h - p|`` (m).
        The roots of ``p`` are isolated first, so that a crossing after a near-graze is not
        missed and a graze is not taken for one. Values of ``p`` within the tolerance plus the
        remainder of zero count as on the surface.
        """
        tol = self.h_tol + remainder
        if max(abs(c) for c in p) <= tol:
            return None  # resting on the surface
        roots = np.roots(p)
        real = sorted({r.real for r in roots if abs(r.imag) <= 1e-6 and 0.0 < r.real < 1.0})
        edges = [0.0, *real, 1.0]
        checks = [0.5 * (a + b) for a, b in zip(edges, edges[1:])] + [1.0]
        lo = 0.0
        for c in checks:
            val = _horner(p, c)
            if abs(val) <= tol:
                continue
            if math.copysign(1.0, val) != start_sign:
                return self._refine(p, lo, c, start_sign)
            lo = c
        return None

    @staticmethod
    def _refine(p, lo, hi, sign_lo):
        """The point in ``[lo, hi]`` where ``p`` leaves ``sign_lo``, by Brent's method."""
        if _horner(p, lo) * sign_lo <= 0:  # lo is on the surface: step inwards to the right sign
            step = (hi - lo) * 1e-12
            while step < hi - lo and _horner(p, lo + step) * sign_lo <= 0:
                step *= 4.0
            if step >= hi - lo:
                return lo  # leaves at once
            lo += step
        return brentq(lambda u: _horner(p, u), lo, hi, xtol=1e-16, rtol=4 * _EPS)

    def surface_start(self, p, mode_sign, remainder):
        """On a sub-step that starts on the surface (h(0) = 0): its first crossing, or None.

        ``p(u) = u q(u)``; the crossings in (0, 1] are those of ``q``, which starts with the mode's
        sign. ``q`` is cleared when its constant term dominates the rest and the remainder
        (``|R(u)/u|`` is bounded by the remainder bound at ``u = 1``, all its terms being
        ``|a_k| w^k u^(k-1)`` with ``k > K``).
        """
        q = p[:-1]
        q0 = q[-1]
        if q0 * mode_sign > 0 and abs(q0) > sum(map(abs, q[:-1])) + remainder:
            return None
        return self.first_crossing(p, mode_sign, remainder)

    @staticmethod
    def taylor_state(mode: _Mode, z, delta):
        """``e^{G delta} z`` for ``delta`` within one sub-step: ``sum_k delta^k (G^k/k!) z``."""
        terms = mode.powers_flat @ z
        return (delta**mode.k_range) @ terms.reshape(_TAYLOR_ORDER + 1, -1)

    # -- the run ------------------------------------------------------------------------------
    def _partial(self, s, z, width, t0, events):
        """From an event state ``z`` on the surface (mode ``s``), the rest of its grid cell.

        The cell's remainder (``width`` seconds) is certified on the local polynomial; further
        crossings in it are located and recorded. Returns the state at the cell's end and the mode.
        """
        i_h, K = self.i_h, _TAYLOR_ORDER
        done = 0.0
        for _ in range(_MAX_EVENTS_PER_CELL):
            mode = self.modes[s]
            left = width - done
            if left <= 1e-12 * mode.dt:
                return z, s
            terms = (mode.powers_flat @ z).reshape(K + 1, -1)  # (G^k/k!) z: Taylor terms
            widths = left**mode.k_range
            scaled = (terms[:, i_h] * widths).tolist()
            znorm = max(map(abs, z.tolist())) * mode.inv_scale_max  # >= |z / scale|_inf
            rem = self.remainder(mode, left, znorm) * self._fact0  # bounds |h - p| on the cell
            u = self.surface_start(scaled[::-1], 1.0 if s == 1 else -1.0, rem)
            if u is None:
                return widths @ terms, s
            z = ((u * left) ** mode.k_range) @ terms
            z[i_h] = 0.0
            done += u * left
            s = 1 - s
            events.append((t0 + done, "make" if s else "break", z, s))
        raise RuntimeError(f"more than {_MAX_EVENTS_PER_CELL} contact events in one cell")

    def _cell_hit(self, mode, mode_sign, left, coeffs, h_right, znorm, surface):
        """The first crossing in one sub-step (``u`` in (0, 1]) from its left state, or None."""
        r = mode.remainder_dt * znorm
        clear, single, rem, p = self.taylor_classify_one(mode, coeffs, h_right, r)
        if clear and not surface:
            return None
        if surface:
            return self.surface_start(p, mode_sign, rem)
        if single:
            return self.single_root(p)
        if abs(coeffs[0]) > self.h_tol:
            return self.first_crossing(p, math.copysign(1.0, coeffs[0]), rem)
        # the cell starts on the surface: a crossing exactly at a grid point?
        sign = self.leading_sign(mode, left)
        if sign != 0 and sign != mode_sign:
            return 0.0
        return self.surface_start(p, mode_sign, rem)

    def _first_hit(self, mode, s, lefts, h_right, unclear, first, on_surface):
        """Among the cells not cleared by the chord test (``unclear``, a boolean mask whose first
        True is at ``first``) the first crossing: ``(cell, u)``, or None.

        The first is usually the crossing and is taken alone; the rest a few at a time (the
        cells after a crossing, the block's prediction in the wrong mode, need no look).
        """
        if not unclear[first]:
            return None  # all cleared
        mode_sign = 1.0 if s == 1 else -1.0
        i = first
        left = lefts[i]
        coeffs = (mode.h_rows_dt @ left).tolist()
        znorm = max(map(abs, left.tolist())) * mode.inv_scale_max  # >= |z / scale|_inf
        surface = on_surface and i == 0
        u = self._cell_hit(mode, mode_sign, left, coeffs, float(h_right[i]), znorm, surface)
        if u is not None:
            return i, u
        bad = np.flatnonzero(unclear[first + 1 :]) + (first + 1)
        for start in range(0, len(bad), 4):
            chunk = bad[start : start + 4]
            chosen = lefts[chunk]
            coeffs_all = (chosen @ mode.h_rows_dt.T).tolist()
            znorm = float(np.abs(chosen).max()) * mode.inv_scale_max
            rights = h_right[chunk].tolist()
            for j, i in enumerate(chunk.tolist()):
                u = self._cell_hit(
                    mode, mode_sign, lefts[i], coeffs_all[j], rights[j], znorm, False
                )
                if u is not None:
                    return i, u
        return None

    def run(self, z0, s, n, limit):
        """Step ``n`` samples from the pre-jump state ``z0`` at t = 0 in mode ``s``.

        The run stops, flagged as diverged, where ``|x_r - x_E|`` or ``|x_e - x_E|`` would
        exceed ``limit`` (m).

        Each pass takes the rest of the current sample (from grid point ``c``) and up to ``L``
        whole samples after it, all by matrix products; the cells are certified by the chord test
        (vectorized) and the failing ones by the Taylor test in order, until the first crossing.
        The crossing is located, the rest of its cell certified from the event state, and the
        next pass starts at the following grid point. Returns a dict of arrays.
        """
        N, tol, i_h, T = self.n_sub, self.h_tol, self.i_h, self.period
        dt = self.modes[0].dt  # the same sub-step in every mode
        d = len(z0)
        pre = np.empty((n + 1, d))
        post = np.empty((n + 1, d))
        sample_mode = np.empty(n + 1, dtype=np.int8)
        events: list = []  # (time, kind, state, new mode)
        pre[0] = z0
        z = self.modes[s].J @ z0
        post[0] = z
        k, c, L = 0, 0, 16  # z sits at grid point c of sample k
        decided = False  # after an event the mode on the surface is known
        diverged = False
        n_done = n
        while True:
            mode = self.modes[s]
            on_surface = abs(z[i_h]) <= tol
            if on_surface and not decided:  # where does the motion go next?
                sign = self.leading_sign(mode, z)
                want = s if sign == 0 else (1 if sign > 0 else 0)
                if want != s:
                    s = want
                    events.append((k * T + c * dt, "make" if s else "break", z.copy(), s))
                    mode = self.modes[s]
            decided = False
            if c == 0:
                sample_mode[k] = s
            n_rest = N - c
            Lb = max(0, min(L, mode.block, n - k - 1))
            # Grid states in one buffer: rows 0..n_rest are the rest of sample k (grid points
            # c..N), then N + 1 rows per whole sample (post-jump start .. pre-jump end).
            n_R, total = n_rest + 1, n_rest + 1 + Lb * (N + 1)
            states = mode.buffer[:total]
            np.matmul(mode.rest_from[c], z, out=states[:n_R].reshape(-1))
            if Lb:  # W: post-jump states of this pass's whole samples
                W = (mode.post_from[c][: Lb * d] @ z).reshape(Lb, d)
                np.matmul(W, mode.grid_flat, out=states[n_R:].reshape(Lb, -1))
            ends = states[n_rest :: N + 1]  # pre-jump states of samples k+1 .. k+Lb+1
            lefts, h = states[:-1], states[:, i_h]
            # Chord test with the mode's sign: h stays beyond the curvature bound at both ends.
            sh = h if s == 1 else -h
            floor = np.abs(lefts) @ mode.floor_weights  # curvature bound + tolerance
            unclear = ~(np.minimum(sh[:-1], sh[1:]) > floor)  # nan is unclear too
            h_right = h[1:]
            unclear[0] |= on_surface
            unclear[n_rest :: N + 1] = False  # pairs straddling a sample instant (the jump)
            first = int(unclear.argmax())
            hit = self._first_hit(mode, s, lefts, h_right, unclear, first, on_surface)
            stop = hit[0] if hit is not None else len(lefts)
            # samples k+1 .. k+entered have begun before the stop
            entered = 0 if stop < n_rest else min(Lb, (stop - n_R) // (N + 1) + 1)
            if hit is None:
                entered = Lb + 1  # Lb <= n - k - 1: the pass ends at a sample instant
            if entered and not np.abs(ends[:entered, self.size_cols]).max() <= limit:
                # also catches inf and nan
                sizes = np.abs(ends[:entered, self.size_cols]).max(axis=1)
                first_big = int(np.argmin(sizes <= limit))
                n_done, diverged = k + first_big, True
                if first_big:  # first_big <= Lb: those samples' post-jump states are in W
                    pre[k + 1 : k + first_big + 1] = ends[:first_big]
                    post[k + 1 : k + first_big + 1] = W[:first_big]
                    sample_mode[k + 1 : k + first_big + 1] = s
                break
            if entered:
                pre[k + 1 : k + entered + 1] = ends[:entered]
                n_post = min(entered, Lb)
                if n_post:
                    post[k + 1 : k + n_post + 1] = W[:n_post]
                    sample_mode[k + 1 : k + n_post + 1] = s
                if entered > Lb:  # the last sample end of the run, or the start of the next pass
                    post[k + entered] = mode.J @ ends[Lb]
                    sample_mode[k + entered] = s
            if hit is None:
                k += entered
                if k >= n:
                    break
                z, c = post[k], 0
                L = min(2 * L, _MAX_BLOCK)
                continue
            i, u = hit
            if i < n_rest:
                m, cell = k, c + i
            else:
                m, cell = k + 1 + (i - n_R) // (N + 1), (i - n_R) % (N + 1)
            t_cell = m * T + cell * dt
            z = self.taylor_state(mode, lefts[i], u * dt)
            if not abs(z[self.i_xr]) <= limit:  # x_r far out, inf or nan: diverged
                n_done, diverged = m, True
                break
            z[i_h] = 0.0  # exactly on the surface
            s = 1 - s
            events.append((t_cell + u * dt, "make" if s else "break", z, s))
            z, s = self._partial(s, z, (1.0 - u) * dt, t_cell + u * dt, events)
            decided = True
            k, c, L = m, cell + 1, 8
            if c == N:  # the event's cell ends the sample
                pre[k + 1] = z
                k += 1
                if k >= n:
                    post[k] = self.modes[s].J @ z
                    sample_mode[k] = s
                    break
                z = self.modes[s].J @ z
                post[k], c = z, 0
        return {
            "pre": pre[: n_done + 1],
            "post": post[: n_done + 1],
            "sample_mode": sample_mode[: n_done + 1],
            "events": [e for e in events if e[0] <= n_done * T * (1 + 1e-15)],
            "diverged": diverged,
            "mode": s,
        }


# ----------------------------------------------------------------------------- simulate
def simulate(
    ctl: PositionController,
    *,
    k_E: float,
    k_f: float,
    x_E: float,
    x_d: float,
    f_d: float,
    T: float | None = 0.01,
    t_end: float,
    integrator: str = "forward",
    x0=None,
    output_step: float | None = None,
) -> SimulationResult:
    """Simulate the combined position/force loop with unilateral contact, exactly.

    The plant is piecewise linear, so it is stepped exactly: matrix exponentials of the
    augmented ``[state; held input; 1]`` system per contact mode; inside each sample the
    switching function ``x_e - x_E`` is certified on short sub-steps (a chord bound on its
    curvature, or its Taylor polynomial with a remainder bound) and every crossing is located on
    the local polynomial to rounding level. Several make/break events per sample, resting contact
    with zero force and grazing touches are handled; no fixed-step integration is used. While no
    event can occur, blocks of samples advance at once by powers of the sample map.

    Parameters
    ----------
    ctl : PositionController
    k_E : float
        Barrier stiffness (N/m), >= 0.
    k_f : float
        Force-feedback gain ``H = k_f`` (m/N), >= 0.
    x_E : float
        Barrier location (m).
    x_d : float
        Desired position (m).
    f_d : float
        Desired contact force (N).
    T : float or None
        Sampling period (s), default the report's 10 ms; ``None`` for the continuous-time
        controller of the report's analysis.
    t_end : float
        Duration (s), > 0; a whole number of periods (or of ``output_step`` with ``T=None``).
    integrator : {"forward", "continuous"}
        How the sampled controller integrates ``x_i - x_e`` (see :func:`build_loop`).
    x0 : array_like, shape (4,), optional
        Initial plant state ``[x_r, v_r, x_e, v_e]`` (m, m/s); default at rest at the origin.
    output_step : float, optional
        With ``T=None`` only: spacing of the reported instants (s), default 1 ms.

    Returns
    -------
    SimulationResult

    Examples
    --------
    >>> from forcepos import paper, simulate
    >>> run = simulate(paper.FIG14.controller(), **paper.FIG14)
    >>> round(float(run.f_e[-1]), 2)   # eq. (20): k_E k_f f_d / (1 + k_E k_f) = 99.95 N
    99.95
    """
    if T is not None and output_step is not None:
        raise ValueError(
            f"output_step applies to the continuous-time controller (T=None) only; with a "
            f"sampling period the run is reported at its samples; got T = {T!r} s and "
            f"output_step = {output_step!r} s"
        )
    # build_loop checks the controller, the gains, the set points, T and the integrator.
    setting = {"k_E": k_E, "k_f": k_f, "x_E": x_E, "x_d": x_d, "f_d": f_d, "T": T}
    step = 1e-3 if output_step is None else output_step
    loop = build_loop(ctl, **setting, integrator=integrator, output_step=step)
    k_E, k_f, x_d, f_d = (float(setting[k]) for k in ("k_E", "k_f", "x_d", "f_d"))  # checked
    x_E, step = loop.origin, loop.period
    T = step if T is not None else None
    t_end = check_positive("t_end", t_end, "s")
    n_float = t_end / step
    if n_float > MAX_SAMPLES:
        raise ValueError(
            f"t_end = {t_end:g} s with a step of {step:g} s needs {n_float:.3g} samples; at most "
            f"{MAX_SAMPLES:.3g} fit in memory (a few GB)"
        )
    n = int(round(n_float))
    if n < 1 or abs(n * step - t_end) > 1e-9 * t_end:
        raise ValueError(
            f"t_end must be a whole number of steps of {step:g} s; got t_end = {t_end!r} s "
            f"({n_float:.6g} steps)"
        )
    x0 = np.zeros(4) if x0 is None else check_array_finite("x0", x0, shape=(4,))
    d = len(loop.names)
    z = np.zeros(d)
    z[:4] = x0
    z[[0, 2]] -= x_E  # barrier-relative positions
    z[-1] = 1.0
    # the problem's length scale (m): set-point offset and initial distances from the barrier
    scale = max(1e-3, abs(x_d - x_E) + k_f * abs(f_d), abs(z[0]), abs(z[2]))
    stepper = _Stepper(loop, scale)
    limit = DIVERGENCE_LIMIT * scale
    i_h = stepper.i_h
    # In contact if x_e >= x_E (SPEC); on the surface the stepper decides by where the motion
    # goes next.
    out = stepper.run(z, 1 if z[i_h] >= 0 else 0, n, limit)
    pre, post, diverged = out["pre"], out["post"], out["diverged"]
    t = np.arange(len(pre)) * step
    events = out["events"]
    # Dense-output segments: every sample start and every event, in time order.
    seg_t = np.concatenate([t, [e[0] for e in events]])
    seg_z = np.concatenate([post, np.array([e[2] for e in events]).reshape(-1, d)])
    seg_mode = np.concatenate([out["sample_mode"], np.array([e[3] for e in events], np.int8)])
    order = np.argsort(seg_t, kind="stable")
    seg_t, seg_z, seg_mode = seg_t[order], seg_z[order], seg_mode[order]
    # an event at a sample instant (deciding the mode on the surface) supersedes the sample start
    keep = np.append(np.diff(seg_t) > 0, True)
    seg_t, seg_z, seg_mode = seg_t[keep], seg_z[keep], seg_mode[keep]
    if diverged:
        message = (
            f"diverged: stopped at t = {t[-1]:.6g} s, where x_r or x_e would leave the simulated "
            f"region ({limit:.3g} m from the barrier) within the next sample; "
            + _why(ctl, k_E, k_f, T, integrator, out["mode"])
        )
    else:
        message = f"completed: {t[-1]:g} s, {len(events)} contact events"
    x = pre[:, :4].copy()
    x[:, [0, 2]] += x_E
    if loop.sampled:
        u = post[:, loop.index("u")]
    else:
        u = ctl.k5 * pre[:, loop.index("q")] - x @ ctl.gains[:4]
    return SimulationResult(
        t=t,
        x=x,
        x_e=x[:, 2],
        f_e=k_E * np.maximum(pre[:, i_h], 0.0),
        u=u,
        q=pre[:, loop.index("q")],
        contact_times=np.array([e[0] for e in events]),
        contact_kinds=tuple(e[1] for e in events),
        diverged=diverged,
        message=message,
        k_E=k_E,
        k_f=k_f,
        x_E=x_E,
        x_d=x_d,
        f_d=f_d,
        T=T,
        integrator=integrator,
        controller=ctl,
        _loop=loop,
        _modes=stepper.modes,
        _seg_t=seg_t,
        _seg_z=seg_z,
        _seg_mode=seg_mode,
    )


def _why(ctl, k_E, k_f, T, integrator, mode) -> str:
    """The linear verdict of the loop the run was in when it stopped (free motion or contact)."""
    if mode == 0:
        v = stability(ctl, 0.0, 0.0, T=T, integrator=integrator)
        return f"it was in free motion, where the position loop is {v.message}"
    v = stability(ctl, k_E, k_f, T=T, integrator=integrator)
    return f"it was in contact, where the loop is {v.message}"

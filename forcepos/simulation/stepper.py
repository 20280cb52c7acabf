"""The exact stepper of a hybrid loop: matrix exponentials per contact mode, certified event location inside each sample."""

from __future__ import annotations

import math
import operator

import numpy as np
from scipy.linalg import expm
from scipy.linalg.lapack import dgebal
from scipy.optimize import brentq

from .._poly import horner

__all__ = [
    "TAYLOR_ORDER",
    "ModeData",
    "Stepper",
    "matrix_powers",
    "balance",
    "build_modes",
]

TAYLOR_ORDER = 12  # degree of the local polynomial of the switching function on a sub-step
_SUBSTEP_NORM = 0.25  # sub-steps are short enough that ||G_balanced|| * width <= this
_EPS = float(np.finfo(float).eps)
_MAX_BLOCK = 64  # most samples stepped at once while no contact event can occur
_MAX_EVENTS_PER_CELL = 10_000


def matrix_powers(M: np.ndarray, count: int) -> np.ndarray:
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


class ModeData:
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


def balance(G: np.ndarray) -> tuple[float, np.ndarray]:
    """Diagonal balancing (LAPACK gebal, no permutation), ``G_b = D^-1 G D``: ``(||G_b||_inf,
    diag(D))``. Remainder bounds use ``|e_h G^k z| <= D_hh ||G_b||^k |D^-1 z|_inf``."""
    Gb, _, _, scale, info = dgebal(G, permute=0, scale=1)
    if info != 0:  # pragma: no cover - gebal fails only on invalid arguments
        raise RuntimeError(f"LAPACK dgebal failed (info = {info})")
    return float(np.abs(Gb).sum(axis=1).max()), scale


def build_modes(flows, jumps, balanced, i_h, period, n_sub, block, h_tol) -> tuple:
    """The :class:`ModeData` data of every contact mode, computed together (batched products).

    ``balanced`` holds :func:`_balance` of each flow; ``h_tol`` (m) is the rounding tolerance
    of the switching function; the last component of the state is the augmented constant 1.
    """
    K = TAYLOR_ORDER
    m, d = len(flows), len(flows[0])
    Gs, Js = np.stack(flows), np.stack(jumps)
    dt = period / n_sub
    # all the exponentials in one batched call: e^{G dt} and e^{G period} for each mode
    exps = expm(np.concatenate([Gs * dt, Gs * period]))
    grid = matrix_powers(exps[:m], n_sub + 1)  # (n_sub + 1, m, d, d): e^{G i dt}
    grid[n_sub] = exps[m:]  # the full sample exactly, not as a product
    grid_flat = grid.transpose(1, 3, 0, 2).reshape(m, d, -1)  # grid_flat[j][a, i d + b]
    gk = matrix_powers(Gs, K + 3)  # G^k, k = 0 .. K+2
    inv_fact = np.array([1.0 / math.factorial(k) for k in range(K + 3)])
    powers = gk[: K + 1] * inv_fact[: K + 1, None, None, None]  # G^k / k!
    dt_k = dt ** np.arange(K + 1)
    # Componentwise bound on |h''| over a sub-step from its left end z: curvature @ |z|, with
    # h''(dt u) = sum_k e_h G^(k+2) z (dt u)^k / k! (K+1 terms exactly, the rest bounded).
    w = ((dt_k * inv_fact[: K + 1]) @ np.abs(gk[2 : K + 3, :, i_h, :]).reshape(K + 1, -1)).reshape(
        m, d
    )
    # Sample map (jump, then flow over one period) and its powers for bulk stepping.
    pw = matrix_powers(grid[n_sub] @ Js, block)  # (block, m, d, d)
    finite = np.isfinite(pw).all(axis=(2, 3))  # (block, m)
    post = Js[None] @ pw  # w_{k+j} = post[j] z_k (z_k pre-jump at sample k)
    # From grid point c of a sample: post-jump states of the next samples, post_from[c] @ z.
    post_flat = post.transpose(1, 0, 2, 3).reshape(m, 1, block * d, d)
    post_from = post_flat @ grid[::-1].transpose(1, 0, 2, 3)  # (m, n_sub + 1, block d, d)
    modes = []
    for j in range(m):
        mode = ModeData()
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


def _horner_with_derivative(p, u):
    """``p(u)`` and ``p'(u)`` together."""
    f, df = 0.0, 0.0
    for c in p:
        df = df * u + f
        f = f * u + c
    return f, df


class Stepper:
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

    def __init__(self, loop, h_scale: float):
        self.period = loop.period
        self.i_h = loop.index("x_e")
        self.i_xr = loop.index("x_r")
        # the components watched for divergence, x_r and x_e, as a basic slice (no copy)
        self.size_cols = slice(self.i_xr, self.i_h + 1, self.i_h - self.i_xr)
        # Sub-steps short enough that ||G_balanced|| dt <= _SUBSTEP_NORM in every mode.
        balanced = [balance(G) for G in loop.flow]
        self.n_sub = max(1, math.ceil(max(b[0] for b in balanced) * loop.period / _SUBSTEP_NORM))
        # Positions within this of the barrier are on it: the rounding level of x_e - x_E.
        self.h_tol = 64 * _EPS * h_scale
        if loop.names[-1] != "one":  # pragma: no cover - build_loop always ends with it
            raise ValueError(f"the loop's last state must be the constant 'one'; got {loop.names}")
        self.modes = build_modes(
            loop.flow,
            loop.jump,
            balanced,
            self.i_h,
            loop.period,
            self.n_sub,
            _MAX_BLOCK,
            self.h_tol,
        )
        K = TAYLOR_ORDER
        self._fact0 = 1.0 / math.factorial(K + 1)
        self._fact1 = 1.0 / math.factorial(K)
        self._k2 = tuple(float(k) for k in range(2, K + 1))

    # -- certified tests on sub-steps ---------------------------------------------------------
    def taylor_classify_one(self, mode: ModeData, scaled, h_right, r):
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
    def remainder(mode: ModeData, width, znorm):
        """The remainder factor of :meth:`taylor_classify_one` for a sub-step of ``width`` s."""
        x = mode.g_norm * width
        return mode.c_norm * znorm * math.exp(x) * x ** (TAYLOR_ORDER + 1)

    def leading_sign(self, mode: ModeData, z) -> float:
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
            val = horner(p, c)
            if abs(val) <= tol:
                continue
            if math.copysign(1.0, val) != start_sign:
                return self._refine(p, lo, c, start_sign)
            lo = c
        return None

    @staticmethod
    def _refine(p, lo, hi, sign_lo):
        """The point in ``[lo, hi]`` where ``p`` leaves ``sign_lo``, by Brent's method."""
        if horner(p, lo) * sign_lo <= 0:  # lo is on the surface: step inwards to the right sign
            step = (hi - lo) * 1e-12
            while step < hi - lo and horner(p, lo + step) * sign_lo <= 0:
                step *= 4.0
            if step >= hi - lo:
                return lo  # leaves at once
            lo += step
        return brentq(lambda u: horner(p, u), lo, hi, xtol=1e-16, rtol=4 * _EPS)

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
    def taylor_state(mode: ModeData, z, delta):
        """``e^{G delta} z`` for ``delta`` within one sub-step: ``sum_k delta^k (G^k/k!) z``."""
        terms = mode.powers_flat @ z
        return (delta**mode.k_range) @ terms.reshape(TAYLOR_ORDER + 1, -1)

    # -- the run ------------------------------------------------------------------------------
    def _partial(self, s, z, width, t0, events):
        """From an event state ``z`` on the surface (mode ``s``), the rest of its grid cell.

        The cell's remainder (``width`` seconds) is certified on the local polynomial; further
        crossings in it are located and recorded. Returns the state at the cell's end and the mode.
        """
        i_h, K = self.i_h, TAYLOR_ORDER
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

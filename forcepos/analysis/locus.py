"""Root loci of the force loop in ``g = k_f k_E`` (Figs. 6, 7), s-plane and sampled z-plane: smooth branches, the exact crossing and breakaway points."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import eigvals

from .._assign import match_roots
from .._checks import check_integer, check_positive
from .._poly import pmul, psub, strip
from ..options import check_loop
from .bounds import ForceGainBound, loop_gain_bound
from .margins import rank_one_factors
from .roots import companion_roots, eigenvalues, polished, poly_roots

__all__ = [
    "RootLocus",
    "Asymptotes",
    "loop_root_locus",
    "batched_roots",
    "refine_branches",
    "transmission_zeros",
]


@dataclass(frozen=True)
class Asymptotes:
    """Where the branches of a root locus go as ``g -> inf``: ``count`` of them, at ``angles``.

    With ``n`` poles and ``m`` finite zeros, ``n - m`` branches leave along straight lines from
    the ``centroid`` ``(sum p - sum z)/(n - m)`` at angles ``(2k + 1) 180/(n - m)`` degrees
    (positive high-frequency gain). Three or more of them always reach the unstable region, so
    every constant gain destabilizes the loop eventually.

    Attributes
    ----------
    poles, zeros : int
        ``n`` and ``m``.
    count : int
        ``n - m``.
    centroid : float
        Where the asymptotes meet (1/s in the s-plane; dimensionless in the z-plane).
    angles : tuple of float
        Their angles (degrees), in ``[0, 360)``.
    """

    poles: int
    zeros: int
    count: int
    centroid: float
    angles: tuple

    def describe(self, unit: str = "1/s") -> str:
        """One line, e.g. ``4 asymptotes (5 poles, 1 zero) from -17.25 1/s at 45, 135, 225,
        315 deg``.

        Parameters
        ----------
        unit : str
            The centroid's unit: ``"1/s"`` in the s-plane, ``""`` in the z-plane.
        """
        counts = f"{self.poles} poles, {self.zeros} finite zeros"
        if not self.count:
            return f"no asymptotes ({counts})"
        angles = ", ".join(f"{a:.4g}" for a in self.angles)
        where = f"{self.centroid:.4g} {unit}".rstrip()
        return f"{self.count} asymptotes ({counts}) from {where} at {angles} deg"


@dataclass(frozen=True)
class RootLocus:
    """Root locus of the force loop in ``g = k_f k_E`` for one ``k_E`` (Figs. 6, 7).

    Attributes
    ----------
    gains : ndarray, shape (n,)
        Values of ``k_f k_E``, increasing from 0.
    roots : ndarray of complex, shape (n, m)
        ``roots[:, j]`` is branch ``j``, continuous in ``g``.
    poles : ndarray, shape (5,)
        Open-loop poles (``g = 0``): the poles of ``Go``.
    zeros : ndarray
        Finite zero of ``Go`` (``-k_s/c_s``), where one branch ends; z-plane: the finite zeros
        of ``c^T (zI - M0)^-1 b`` (:func:`transmission_zeros`).
    bound : ForceGainBound
        The bound of the same loop (continuous or sampled); its ``g_max`` is among ``gains``
        when in range.
    breakaway : ndarray
        Real-axis break-in/breakaway points inside the range (1/s; empty in the z-plane).
    k_E : float
    T : float or None
        ``None`` for the s-plane locus (1/s); the sampling period (s) for the z-plane locus of the
        sampled loop (roots dimensionless, ``poles`` the eigenvalues of ``M(0)``).
    leading_sign : float
        Sign of the open loop's high-frequency gain (``+1`` for ``Go``), which sets the
        asymptotes' angles.
    """

    gains: np.ndarray
    roots: np.ndarray
    poles: np.ndarray
    zeros: np.ndarray
    bound: ForceGainBound
    breakaway: np.ndarray
    k_E: float
    T: float | None = None
    leading_sign: float = 1.0

    @property
    def plane(self) -> str:
        """``"s"`` for the continuous-time loop, ``"z"`` for the sampled one."""
        return "s" if self.T is None else "z"

    def crossing_points(self) -> np.ndarray:
        """Where the critical roots cross the stability boundary at ``bound.g_max``.

        ``+-j omega`` (s-plane) or ``exp(+-j omega T)`` (z-plane); one point for a real
        crossing; empty when the bound is 0, infinite or beyond the locus's range.
        """
        b = self.bound
        if not (0.0 < b.g_max <= self.gains[-1]) or not math.isfinite(b.omega):
            return np.empty(0, complex)
        s = np.array([1j * b.omega] if b.omega == 0.0 else [1j * b.omega, -1j * b.omega])
        if self.T is None:
            return s
        z = np.exp(s * self.T)
        return z[:1] if b.omega * self.T in (0.0, math.pi) else z

    @property
    def critical_branches(self) -> tuple:
        """Indices of the branches that cross the stability boundary at ``bound.g_max``."""
        points = self.crossing_points()
        if not points.size:
            return ()
        k = int(np.argmin(np.abs(self.gains - self.bound.g_max)))
        return tuple(sorted({int(np.argmin(np.abs(self.roots[k] - p))) for p in points}))

    @property
    def asymptotes(self) -> Asymptotes:
        """The :class:`Asymptotes` of the locus (from its poles and finite zeros)."""
        n, m = len(self.poles), len(self.zeros)
        count = n - m
        centroid = (
            float((np.sum(self.poles) - np.sum(self.zeros)).real / count) if count else math.nan
        )
        odd = 1 if self.leading_sign > 0 else 0  # 1 + g K/s^r = 0: s^r = -g K
        angles = tuple(float((2 * k + odd) * 180.0 / count) for k in range(count))
        return Asymptotes(poles=n, zeros=m, count=count, centroid=centroid, angles=angles)

    def describe(self) -> str:
        """Two lines: the locus (plane, ``k_E`` in N/m, the range of ``k_f k_E``, branches,
        asymptotes), then its bound (:meth:`ForceGainBound.describe`)."""
        plane = "s-plane" if self.T is None else f"z-plane (T = {self.T * 1e3:.3g} ms)"
        branches = self.roots.shape[1] if self.roots.ndim == 2 else 0
        asymptotes = self.asymptotes.describe("1/s" if self.T is None else "")
        breakaway = ""
        if len(self.breakaway):
            points = ", ".join(f"{b:.4g}" for b in self.breakaway)
            breakaway = f"; breakaway at {points} 1/s"
        return (
            f"{plane} root locus at k_E = {self.k_E:.6g} N/m: {branches} branches over "
            f"0 <= k_f k_E <= {self.gains[-1]:.6g} ({len(self.gains)} gains); {asymptotes}"
            f"{breakaway}\n{self.bound.describe()}"
        )


def batched_roots(P, N, gains):
    """Roots of ``P + g N`` for many ``g`` at once (:func:`~forcepos.analysis.roots.companion_roots`).

    Parameters
    ----------
    P : ndarray
        Polynomial coefficients, highest power first.
    N : ndarray
        Coefficients of the gain's polynomial, highest power first, of degree at most ``P``'s.
    gains : ndarray, shape (n,)
        The gains ``g``.
    """
    Nf = np.concatenate([np.zeros(len(P) - len(N)), N])
    return companion_roots(P[None, :] + gains[:, None] * Nf[None, :])


def loop_root_locus(
    loop,
    g_max: float | None = None,
    *,
    rel_step: float = 0.03,
    max_points: int = 3000,
    bound: ForceGainBound | None = None,
) -> RootLocus:
    """:func:`root_locus` of a :class:`~forcepos.loop.Loop` (its ``k_f`` ignored).

    Continuous time (``loop.T is None``): the roots of ``P(s) + g N(s)``. Sampled: the
    eigenvalues of the sample-to-sample matrix ``M(g)`` in the z-plane (``M0 + g (M1 - M0)``
    for the forward-rectangle controller, :meth:`~forcepos.loop.Loop.sample_matrix_at` with an
    analog integrator), the same refinement measured against ``|z - 1|`` (``z - 1 ~ sT`` near
    ``z = 1``, where the slow poles sit).

    Any number of roots: consecutive gains' roots are matched by an assignment
    (:func:`forcepos._assign.match_roots`), so a loop with more parts costs about what the
    report's five-root loop does.

    Parameters
    ----------
    loop : Loop
        The loop (its ``k_f`` ignored), ``k_E > 0``; continuous time: s-plane, sampled: z-plane.
    g_max : float, optional
        Largest ``k_f k_E`` of the locus; default 1.05 times the bound (1e4 when the bound is
        0 or infinite).
    rel_step : float
        Largest relative move of a root between consecutive gains.
    max_points : int
        Cap on the number of gains, >= 2.
    bound : ForceGainBound, optional
        The loop's bound (same ``k_E`` and ``T``), if already computed.
    """
    check_loop(loop)
    k_E = check_positive("k_E", loop.k_E, "N/m (at k_E = 0 there is no force loop, hence no locus)")
    max_points = check_integer("max_points", max_points, minimum=2)
    if bound is None:
        bound = loop_gain_bound(loop)
    elif not isinstance(bound, ForceGainBound) or bound.T != loop.T or bound.k_E != k_E:
        raise ValueError(
            "bound must be the ForceGainBound of this k_E and T (from "
            f"force_gain_bound(ctl, k_E, T=T)); got {bound!r}"
        )
    if g_max is None:
        g_max = 1.05 * bound.g_max if 0 < bound.g_max < math.inf else 1e4
    g_max = check_positive("g_max", g_max)
    rel_step = check_positive("rel_step", rel_step)
    if loop.T is None:
        return _s_plane_locus(loop, g_max, rel_step, max_points, bound)
    return _z_plane_locus(loop, g_max, rel_step, max_points, bound)


def _s_plane_locus(loop, g_max, rel_step, max_points, bound) -> RootLocus:
    poly = loop.polynomials()
    P, N = poly.P, poly.N

    # Breakaway points: real roots of P'N - PN' = 0 with a real gain in range.
    dP, dN = np.polyder(P), np.polyder(N)
    cand = poly_roots(psub(pmul(dP, N), pmul(P, dN)))
    brk, brk_g = [], []
    for s in cand:
        if abs(s.imag) <= 1e-9 * max(1.0, abs(s)):
            g = -np.polyval(P, s.real) / np.polyval(N, s.real)
            if 0 < g <= g_max:
                brk.append(s.real)
                brk_g.append(g)
    raw_poles = poly_roots(P)  # the roots open_loop_poles gives, without solving P again
    floor = 1e-9 * max(1.0, float(np.max(np.abs(raw_poles))))
    gains, roots = refine_branches(
        lambda g: batched_roots(P, N, g),
        _gain_grid(g_max, [bound.g_max, *brk_g]),
        lambda r: np.maximum(np.abs(r), floor),
        rel_step=rel_step,
        max_points=max_points,
    )
    return RootLocus(
        gains=gains,
        roots=roots,
        poles=polished(P, raw_poles),  # open_loop_poles(ctl, k_E), without solving P again
        zeros=poly_roots(N),
        bound=bound,
        breakaway=np.array(brk),
        k_E=loop.k_E,
        leading_sign=float(np.sign(strip(N)[0] * P[0])),
    )


def _z_plane_locus(loop, g_max, rel_step, max_points, bound) -> RootLocus:
    if loop.integrator == "forward":
        M0, M1 = loop.sample_matrices_in_g()
        dM = M1 - M0

        def solve(g):
            return eigenvalues(M0[None] + g[:, None, None] * dM[None])

        b, c = rank_one_factors(M0, M1)
        zeros = transmission_zeros(M0, b, c)
        markov = [c @ np.linalg.matrix_power(M0, k) @ b for k in range(len(M0))]
        sign = float(
            np.sign(next((x for x in markov if abs(x) > 1e-14 * np.max(np.abs(markov))), 1.0))
        )
    else:  # g inside the exponential: one matrix per gain
        M0 = loop.sample_matrix_at(0.0)

        def solve(g):
            return eigenvalues(np.array([loop.sample_matrix_at(x) for x in g]))

        zeros, sign = np.empty(0, complex), 1.0
    gains, roots = refine_branches(
        solve,
        _gain_grid(g_max, [bound.g_max]),
        lambda z: np.maximum(np.abs(z - 1.0), 1e-9),
        rel_step=rel_step,
        max_points=max_points,
    )
    poles = eigenvalues(M0)
    return RootLocus(
        gains=gains,
        roots=roots,
        poles=poles[np.lexsort((poles.imag, poles.real))],
        zeros=zeros,
        bound=bound,
        breakaway=np.empty(0),
        k_E=loop.k_E,
        T=loop.T,
        leading_sign=sign,
    )


def transmission_zeros(A: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Finite zeros of ``c^T (zI - A)^-1 b``: the finite generalized eigenvalues of the pencil
    ``([[A, b], [c^T, 0]], [[I, 0], [0, 0]])``, where the branches of ``A - g b c^T`` end.

    Parameters
    ----------
    A : ndarray, shape (n, n)
        The state matrix (``M0`` of the sampled loop).
    b : ndarray, shape (n,)
        The input vector.
    c : ndarray, shape (n,)
        The output vector.
    """
    n = len(A)
    lhs = np.block([[A, b[:, None]], [c[None, :], np.zeros((1, 1))]])
    rhs = np.zeros((n + 1, n + 1))
    rhs[:n, :n] = np.eye(n)
    z = eigvals(lhs, rhs)
    z = z[np.isfinite(z) & (np.abs(z) < 1e8)]
    return z[np.lexsort((z.imag, z.real))]


def _gain_grid(g_max, special):
    """The starting gains: 0, a logarithmic and a linear grid to ``g_max``, ``special`` inserted."""
    special = [g for g in special if 0 < g <= g_max]
    return np.unique(
        np.concatenate(
            [[0.0], np.geomspace(g_max * 1e-7, g_max, 80), np.linspace(0, g_max, 41), special]
        )
    )


def refine_branches(solve, gains, scale, *, rel_step: float, max_points: int):
    """Roots of a one-parameter family on a gain grid fine enough to draw, matched into branches.

    ``solve(g)`` returns the roots for an array of gains, shape ``(len(g), m)``; ``scale(r)`` the
    size each root's move is measured against (``|s|`` in the s-plane, ``|z - 1|`` in the
    z-plane). Steps where a root moves more than ``rel_step`` of its scale are halved (only the
    new gains are solved) until none is, or ``max_points`` gains are reached. Consecutive rows
    are matched by :func:`forcepos._assign.match_roots`.

    Parameters
    ----------
    solve : callable
        ``solve(g)``: the roots for an array of gains, shape ``(len(g), m)``.
    gains : ndarray
        The starting gains, increasing.
    scale : callable
        ``scale(r)``: the size a root's move is measured against.
    rel_step : float
        Largest move of a root between consecutive gains, relative to its scale.
    max_points : int
        Cap on the number of gains.

    Returns
    -------
    gains : ndarray, shape (n,)
    roots : ndarray of complex, shape (n, m)
        ``roots[:, j]`` is branch ``j``, continuous in the gain.
    """

    def too_coarse(A, B):  # a step is too coarse if a root moved more than rel_step of itself
        _, moved = match_roots(A, B)
        return np.any(moved > rel_step * scale(A), axis=1)

    raw = solve(gains)
    coarse = too_coarse(raw[:-1], raw[1:])
    for _ in range(40):  # halve the coarse steps; only new gains are solved
        idx = np.flatnonzero(coarse)[: max(0, max_points - len(gains))]
        if len(idx) == 0:
            break
        mids = 0.5 * (gains[idx] + gains[idx + 1])
        new = solve(mids)
        left, right = too_coarse(raw[idx], new), too_coarse(new, raw[idx + 1])
        coarse[idx] = left
        coarse = np.insert(coarse, idx + 1, right)
        gains = np.insert(gains, idx + 1, mids)
        raw = np.insert(raw, idx + 1, new, axis=0)
    best, _ = match_roots(raw[:-1], raw[1:])
    idx = np.empty(raw.shape, dtype=int)
    idx[0] = np.arange(raw.shape[1])
    for k in range(len(gains) - 1):
        idx[k + 1] = best[k][idx[k]]
    return gains, np.take_along_axis(raw, idx, axis=1)


# ----------------------------------------------------------------------------- steady state

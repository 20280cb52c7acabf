"""Root loci of the force loop in ``g = k_f k_E`` (Figs. 6, 7): smooth branches, the exact crossing and breakaway points."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._assign import match_roots
from .._checks import check_controller, check_integer, check_positive
from .._poly import pmul, psub, strip
from .bounds import ForceGainBound, loop_gain_bound
from .loops import analysis_loop
from .roots import polished

__all__ = ["RootLocus", "root_locus", "loop_root_locus", "batched_roots"]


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
        Finite zero of ``Go`` (``-k_s/c_s``), where one branch ends.
    bound : ForceGainBound
        The continuous-time bound; its ``g_max`` is among ``gains`` when in range.
    breakaway : ndarray
        Real-axis break-in/breakaway points inside the range (1/s).
    k_E : float
    """

    gains: np.ndarray
    roots: np.ndarray
    poles: np.ndarray
    zeros: np.ndarray
    bound: ForceGainBound
    breakaway: np.ndarray
    k_E: float


def batched_roots(P, N, gains):
    """Roots of ``P + g N`` for many ``g`` at once, from balanced companion matrices."""
    n = len(P) - 1
    Nf = np.concatenate([np.zeros(len(P) - len(N)), N])
    coeffs = P[None, :] + gains[:, None] * Nf[None, :]
    comp = np.zeros((len(gains), n, n))
    comp[:, 0, :] = -coeffs[:, 1:] / coeffs[:, :1]
    comp[:, np.arange(1, n), np.arange(n - 1)] = 1.0
    return np.linalg.eigvals(comp)


def root_locus(
    ctl,
    k_E: float,
    g_max: float | None = None,
    *,
    rel_step: float = 0.03,
    max_points: int = 3000,
    bound: ForceGainBound | None = None,
    **options,
) -> RootLocus:
    """Root locus of ``P(s) + g N(s)`` for ``0 <= g <= g_max`` with smooth branches.

    The gain grid is built here rather than by ``control.root_locus_map``: its automatic gains
    are refined against an *absolute* tolerance of 5 % of the plot extent, so with poles spanning
    -0.003 to +-j226 (pole set #2, ``k_E = 1e5``) the near-origin branches get almost no points,
    and it finds roots from ``ss2tf``-style coefficients which here carry rounding residues where
    the cancelled ``1/s`` used to be. Instead, a logarithmic plus linear grid is refined until
    every root moves by at most ``rel_step`` of its own magnitude per step (so fast and
    near-origin poles are resolved alike), with the exact stability crossing and the real-axis
    breakaway points inserted.

    Parameters
    ----------
    ctl : PositionController
    k_E : float
        Barrier stiffness (N/m), >= 0.
    g_max : float, optional
        Upper end of ``k_f k_E``; default 1.05 times the stability bound (the report's figures
        run a little past it), or 1e4 when the bound is 0 or infinite.
    rel_step : float
        Largest relative move of a root between consecutive gains.
    max_points : int
        Cap on the number of gains.
    bound : ForceGainBound, optional
        The continuous-time bound of this ``ctl`` and ``k_E`` if already computed (it is not
        computed again).
    **options
        The loop's further parts, :data:`forcepos.loop.LOOP_OPTIONS`: ``k_i`` (integral force
        gain, m/(N s)), ``actuator_lag`` (s), ``delay`` (whole samples); see
        :class:`forcepos.Loop`.

    Returns
    -------
    RootLocus
    """
    check_controller(ctl)
    k_E = check_positive("k_E", k_E, "N/m (at k_E = 0 there is no force loop, hence no locus)")
    return loop_root_locus(
        analysis_loop(ctl, k_E, **options),
        g_max,
        rel_step=rel_step,
        max_points=max_points,
        bound=bound,
    )


def loop_root_locus(
    loop,
    g_max: float | None = None,
    *,
    rel_step: float = 0.03,
    max_points: int = 3000,
    bound: ForceGainBound | None = None,
) -> RootLocus:
    """:func:`root_locus` of a :class:`~forcepos.loop.Loop` (continuous time, its ``k_f`` ignored).

    Any number of roots: consecutive gains' roots are matched by an assignment
    (:func:`forcepos._assign.match_roots`), so a loop with more parts costs about what the
    report's five-root loop does.
    """
    k_E = check_positive("k_E", loop.k_E, "N/m (at k_E = 0 there is no force loop, hence no locus)")
    max_points = check_integer("max_points", max_points, minimum=2)
    if loop.T is not None:
        raise ValueError("the root locus is the continuous-time loop's: T must be None")
    if bound is None:
        bound = loop_gain_bound(loop)
    elif not isinstance(bound, ForceGainBound) or bound.T is not None or bound.k_E != k_E:
        raise ValueError(
            "bound must be the continuous-time ForceGainBound of this k_E (from "
            f"force_gain_bound(ctl, k_E)); got {bound!r}"
        )
    if g_max is None:
        g_max = 1.05 * bound.g_max if 0 < bound.g_max < math.inf else 1e4
    g_max = check_positive("g_max", g_max)
    rel_step = check_positive("rel_step", rel_step)
    poly = loop.polynomials()
    P, N = poly.P, poly.N

    # Breakaway points: real roots of P'N - PN' = 0 with a real gain in range.
    dP, dN = np.polyder(P), np.polyder(N)
    cand = np.roots(psub(pmul(dP, N), pmul(P, dN)))
    brk, brk_g = [], []
    for s in cand:
        if abs(s.imag) <= 1e-9 * max(1.0, abs(s)):
            g = -np.polyval(P, s.real) / np.polyval(N, s.real)
            if 0 < g <= g_max:
                brk.append(s.real)
                brk_g.append(g)
    special = [g for g in [bound.g_max, *brk_g] if 0 < g <= g_max]
    gains = np.unique(
        np.concatenate(
            [[0.0], np.geomspace(g_max * 1e-7, g_max, 80), np.linspace(0, g_max, 41), special]
        )
    )
    raw_poles = np.roots(P)  # the roots open_loop_poles gives, without solving P again
    scale_floor = 1e-9 * max(1.0, float(np.max(np.abs(raw_poles))))

    def too_coarse(A, B):  # a step is too coarse if a root moved more than rel_step of itself
        _, moved = match_roots(A, B)
        return np.any(moved > rel_step * np.maximum(np.abs(A), scale_floor), axis=1)

    raw = batched_roots(P, N, gains)
    coarse = too_coarse(raw[:-1], raw[1:])
    for _ in range(40):  # halve the coarse steps; only new gains are solved
        idx = np.flatnonzero(coarse)[: max(0, max_points - len(gains))]
        if len(idx) == 0:
            break
        mids = 0.5 * (gains[idx] + gains[idx + 1])
        new = batched_roots(P, N, mids)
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
    roots = np.take_along_axis(raw, idx, axis=1)
    zeros = np.roots(strip(N))
    return RootLocus(
        gains=gains,
        roots=roots,
        poles=polished(P, raw_poles),  # open_loop_poles(ctl, k_E), without solving P again
        zeros=zeros,
        bound=bound,
        breakaway=np.array(brk),
        k_E=k_E,
    )


# ----------------------------------------------------------------------------- steady state

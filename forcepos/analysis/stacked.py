"""Force-gain bounds of stacks of loops at once: each row's first crossing, certified as the single bound is.

The single bound (:func:`forcepos.analysis.bounds.loop_gain_bound`) and the batches over pole
sets (:func:`forcepos.designs.force_gain_bounds`) and over barriers
(:func:`forcepos.analysis.robust.loop_robust_bound`) share these functions: the crossings of
every row of a stack, the first positive one, and its certification by the loop's own
eigenvalues at ``g_max (1 -+ BOUND_RTOL)``. What a row cannot settle here (no crossing, a
margin within rounding of 0, an unsure polynomial) is left to the single bound.
"""

from __future__ import annotations

import numpy as np

from ..envelope import BOUND_RTOL
from .crossings import polish_crossings, spectral_radius, unit_circle_crossings_batch

__all__ = [
    "CLEAR",
    "first_positive",
    "unsettled_rows",
    "settle_bounds",
    "first_unit_circle_crossings",
    "sampled_bounds",
]

#: A margin (spectral radius - 1, or largest real part over the largest root) this close to 0
#: at ``g_max (1 -+ BOUND_RTOL)`` is left to the single bound's certification.
CLEAR = 1e-11


def first_positive(g: np.ndarray):
    """Index and value of each row's smallest positive finite candidate (``inf`` if none).

    Parameters
    ----------
    g : ndarray, shape (R, k)
        Candidate gains (NaN where a column has none).

    Returns
    -------
    j : ndarray of int, shape (R,)
    first : ndarray, shape (R,)
    """
    c = np.where(np.isfinite(g) & (g > 0.0), g, np.inf)
    j = np.argmin(c, axis=1) if c.shape[1] else np.zeros(len(g), dtype=int)
    first = c[np.arange(len(c)), j] if c.shape[1] else np.full(len(g), np.inf)
    return j, first


def unsettled_rows(margin0: np.ndarray):
    """``(first, unsure, live)``: no crossing yet (``inf``), nothing unsure, and the rows
    clearly stable at ``g = 0`` (margin below ``-CLEAR``), whose crossings are sought.

    Parameters
    ----------
    margin0 : ndarray, shape (R,)
        Each row's margin at ``g = 0`` (largest real part, or spectral radius - 1).
    """
    n = len(margin0)
    return np.full(n, np.inf), np.zeros(n, dtype=bool), np.flatnonzero(margin0 < -CLEAR)


def settle_bounds(first, margin0, unsure, margin):
    """``(g_max, settled)`` of each row.

    0 where unstable at ``g = 0`` (settled when the margin there is clearly positive); the first
    crossing where the margin is clearly negative at ``first (1 - BOUND_RTOL)`` and clearly
    positive at ``first (1 + BOUND_RTOL)`` (the certification of the single bound, at
    :data:`~forcepos.envelope.BOUND_RTOL`); the rest (no crossing, a margin within rounding of
    0, an unsure polynomial) is left unsettled.

    Parameters
    ----------
    first : ndarray, shape (R,)
        Each row's first crossing gain (``inf`` for none).
    margin0 : ndarray, shape (R,)
        Each row's margin at ``g = 0``.
    unsure : ndarray of bool, shape (R,)
        Rows whose crossing polynomial could not be trusted.
    margin : callable
        ``margin(g, rows)``: the margins of ``rows`` at the gains ``g``.
    """
    stable0 = margin0 < 0.0
    g_max = np.where(stable0, first, 0.0)
    check = (margin0 < -CLEAR) & np.isfinite(first) & ~unsure
    settled = margin0 > CLEAR
    if check.any():
        rows = np.flatnonzero(check)
        inside = margin(first[rows] * (1.0 - BOUND_RTOL), rows)
        outside = margin(first[rows] * (1.0 + BOUND_RTOL), rows)
        settled[rows] = (inside < -CLEAR) & (outside > CLEAR)
    return g_max, settled


def first_unit_circle_crossings(M0, dM, T: float):
    """Each row's first positive ``g`` where ``M0 + g dM`` has an eigenvalue on the unit circle.

    The candidates of :func:`~forcepos.analysis.crossings.unit_circle_crossings_batch`, the
    first polished on the eigenvalue that crosses
    (:func:`~forcepos.analysis.crossings.polish_crossings`).

    Parameters
    ----------
    M0, dM : ndarray, shape (R, n, n)
        Each row's sample matrix at ``g = 0`` and its slope in ``g``.
    T : float
        Sampling period (s).

    Returns
    -------
    first : ndarray, shape (R,)
        ``inf`` where a row has none.
    theta : ndarray, shape (R,)
        The angle (rad) of the crossing eigenvalue (NaN where none).
    unsure : ndarray of bool, shape (R,)
        Rows whose crossing polynomial was identically zero.
    """
    cand, thetas, unsure = unit_circle_crossings_batch(M0, M0 + dM, T)
    j, first = first_positive(cand)
    theta = np.full(len(first), np.nan)
    rows = np.flatnonzero(np.isfinite(first))
    if rows.size:
        theta[rows] = thetas[rows, j[rows]]
        near = np.exp(1j * theta[rows])
        first[rows] = polish_crossings(M0[rows], dM[rows], first[rows], near)
    return first, theta, unsure


def sampled_bounds(M0, dM, T: float):
    """The bounds ``g_max`` of a stack of forward-rectangle sampled loops ``M(g) = M0 + g dM``.

    Parameters
    ----------
    M0, dM : ndarray, shape (R, n, n)
        Each loop's contact sample matrix at ``g = k_f k_E = 0`` and ``dM/dg``
        (:meth:`forcepos.Loop.sample_matrix_at`, :meth:`forcepos.Loop.sample_matrix_slope`).
    T : float
        Sampling period (s).

    Returns
    -------
    g_max : ndarray, shape (R,)
        0 where unstable at ``g = 0``; ``inf`` where no crossing was found.
    theta : ndarray, shape (R,)
        Angle (rad) of the crossing eigenvalue (NaN where none).
    settled : ndarray of bool, shape (R,)
        Rows certified here; the others are for the single bound.
    """

    def margin(g, rows=slice(None)):
        return spectral_radius(M0[rows] + g[:, None, None] * dM[rows]) - 1.0

    margin0 = margin(np.zeros(len(M0)))
    first, unsure, live = unsettled_rows(margin0)
    theta = np.full(len(M0), np.nan)
    if live.size:  # the crossings of the loops stable at g = 0 only
        first[live], theta[live], unsure[live] = first_unit_circle_crossings(M0[live], dM[live], T)
    g_max, settled = settle_bounds(first, margin0, unsure, margin)
    return g_max, theta, settled

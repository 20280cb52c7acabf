"""Matching two sets of roots by the least total distance (an assignment problem)."""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment

__all__ = ["match_roots"]


def match_roots(A, B):
    """Best matching (by total distance) from each row of roots ``A`` to the same row of ``B``.

    ``A`` and ``B`` have shape ``(n, m)`` (or ``(m,)`` for one row). Returns ``best``
    (``best[k, i] = j``: root ``i`` of ``A[k]`` goes to root ``j`` of ``B[k]``) and how far each
    root moved. Where every root's nearest neighbour in ``B[k]`` is a different root, that is the
    optimal assignment (each term of the total is at its minimum); the other rows are solved by
    ``scipy.optimize.linear_sum_assignment``. The cost grows with the number of roots ``m`` like
    an assignment problem (``m^3``), not like ``m!``.
    """
    A, B = np.asarray(A), np.asarray(B)
    one = A.ndim == 1
    if one:
        A, B = A[None, :], B[None, :]
    D = np.abs(B[:, None, :] - A[:, :, None])  # D[k, i, j] = |B[k, j] - A[k, i]|
    best = np.argmin(D, axis=2)
    m = A.shape[1]
    for k in np.flatnonzero(np.any(np.sort(best, axis=1) != np.arange(m)[None, :], axis=1)):
        rows, cols = linear_sum_assignment(D[k])
        best[k, rows] = cols
    moved = np.take_along_axis(D, best[:, :, None], axis=2)[:, :, 0]
    return (best[0], moved[0]) if one else (best, moved)

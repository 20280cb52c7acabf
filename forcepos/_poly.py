"""Small, fast helpers for real polynomials stored highest power first (numpy.polyval order)."""

from __future__ import annotations

import numpy as np

__all__ = ["pmul", "padd", "psub", "pad_to", "strip", "horner"]

pmul = np.convolve


def pad_to(p: np.ndarray, n: int) -> np.ndarray:
    """``p`` with leading zeros so that it has ``n`` coefficients."""
    p = np.asarray(p, dtype=float)
    if len(p) >= n:
        return p
    out = np.zeros(n)
    out[n - len(p) :] = p
    return out


def padd(a, b) -> np.ndarray:
    """``a + b`` (coefficient arrays of any lengths)."""
    n = max(len(a), len(b))
    return pad_to(a, n) + pad_to(b, n)


def psub(a, b) -> np.ndarray:
    """``a - b`` (coefficient arrays of any lengths)."""
    n = max(len(a), len(b))
    return pad_to(a, n) - pad_to(b, n)


def strip(poly) -> np.ndarray:
    """``poly`` without leading zero coefficients (the zero polynomial keeps one coefficient)."""
    poly = np.asarray(poly)
    n = len(poly)
    i = 0
    while i < n - 1 and poly[i] == 0:
        i += 1
    return poly[i:] if n else poly


def horner(coeffs, x):
    """``coeffs`` (a list of Python floats, highest power first) at a scalar ``x``: Horner's rule.

    For the scalar evaluations in Newton iterations, where ``numpy.polyval`` costs more in
    overhead than in arithmetic.
    """
    acc = 0.0
    for c in coeffs:
        acc = acc * x + c
    return acc

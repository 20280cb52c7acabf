"""Roots of real polynomials, polished and sorted, and the polynomial of ``p(j omega)``."""

from __future__ import annotations

import numpy as np

from .._poly import strip

__all__ = ["roots", "polished", "jw_poly"]


def roots(poly) -> np.ndarray:
    """Roots of a real polynomial, polished by one Newton step, sorted by real then imaginary part.

    ``numpy.roots`` takes the eigenvalues of the balanced companion matrix; the Newton step on
    the polynomial itself recovers the last digits of the small roots (here down to -0.003 1/s
    beside +-j226 1/s).

    Parameters
    ----------
    poly : array_like
        Real coefficients, highest power first (leading zeros dropped).
    """
    poly = strip(np.asarray(poly, float))
    return polished(poly, np.roots(poly))


def polished(poly: np.ndarray, r: np.ndarray) -> np.ndarray:
    """The roots ``r = numpy.roots(poly)`` polished and sorted as :func:`roots` returns them.

    Parameters
    ----------
    poly : ndarray
        Real coefficients, highest power first.
    r : ndarray
        Its roots as ``numpy.roots(poly)`` gives them.
    """
    if r.size:
        d = np.polyval(np.polyder(poly), r)
        f = np.polyval(poly, r)
        with np.errstate(divide="ignore", invalid="ignore"):
            cand = r - f / d
        better = np.isfinite(cand) & (np.abs(np.polyval(poly, cand)) < np.abs(f))
        r = np.where(better, cand, r)
        r = np.where(np.abs(r.imag) <= 1e-14 * np.abs(r), r.real + 0j, r)
    return r[np.lexsort((r.imag, r.real))]


def jw_poly(poly: np.ndarray) -> np.ndarray:
    """Coefficients (in omega, highest first) of ``poly(j omega)``.

    Parameters
    ----------
    poly : ndarray
        Coefficients in ``s``, highest power first.
    """
    n = len(poly) - 1
    return np.asarray(poly, complex) * (1j ** np.arange(n, -1, -1))

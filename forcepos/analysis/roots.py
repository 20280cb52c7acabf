"""The one root finder of forcepos: eigenvalues of (stacks of) real matrices, roots of (stacks of) real polynomials by their companion matrices, polished and sorted, and the polynomial of ``p(j omega)``."""

from __future__ import annotations

import numpy as np
from scipy.linalg.lapack import dgeev

from .._poly import strip

__all__ = [
    "eigentriple",
    "eigenvalues",
    "companion_roots",
    "poly_roots",
    "poly_rows",
    "roots",
    "polished",
    "jw_poly",
]


def eigenvalues(M) -> np.ndarray:
    """Eigenvalues of a real square matrix, or of each matrix of a stack.

    LAPACK ``dgeev`` (balanced, as :func:`numpy.linalg.eigvals`) for one matrix, without numpy's
    overhead; :func:`numpy.linalg.eigvals` for a stack. Every bound, verdict and locus of
    forcepos takes its eigenvalues here.

    Parameters
    ----------
    M : array_like, shape (n, n) or (..., n, n)
        Real matrix or stack of matrices.

    Returns
    -------
    ndarray of complex, shape (n,) or (..., n)
        The eigenvalues (of each matrix), in LAPACK's order.

    Raises
    ------
    numpy.linalg.LinAlgError
        If an entry is not finite, or the QR iteration does not converge.
    """
    M = np.asarray(M, dtype=float)
    if not np.all(np.isfinite(M)):
        raise np.linalg.LinAlgError(
            "the matrix has entries that are not finite (inf or nan): its eigenvalues are undefined"
        )
    if M.ndim > 2:
        return np.linalg.eigvals(M)
    if M.shape[0] == 0:
        return np.zeros(0, dtype=complex)
    wr, wi, _, _, info = dgeev(M, compute_vl=0, compute_vr=0)
    if info != 0:
        raise np.linalg.LinAlgError(f"the eigenvalue iteration did not converge (info {info})")
    return wr + 1j * wi


def companion_roots(polys) -> np.ndarray:
    """Roots of each row of a stack of real polynomials: the eigenvalues of their companion
    matrices (balanced by LAPACK, as :func:`numpy.roots`).

    Parameters
    ----------
    polys : array_like, shape (n + 1,) or (..., n + 1)
        Real coefficients, highest power first, one polynomial per row; every leading
        coefficient nonzero (rows of one degree ``n``).

    Returns
    -------
    ndarray of complex, shape (n,) or (..., n)
        The ``n`` roots of each row, unsorted.
    """
    polys = np.asarray(polys, dtype=float)
    n = polys.shape[-1] - 1
    if n < 1:
        return np.zeros(polys.shape[:-1] + (0,), dtype=complex)
    C = np.zeros(polys.shape[:-1] + (n, n))
    C[..., 0, :] = -polys[..., 1:] / polys[..., :1]
    C[..., np.arange(1, n), np.arange(n - 1)] = 1.0
    return eigenvalues(C)


def poly_roots(poly) -> np.ndarray:
    """The roots of one real polynomial as :func:`numpy.roots` gives them (leading zeros dropped,
    the roots at 0 of trailing zeros exact), by :func:`companion_roots`.

    Parameters
    ----------
    poly : array_like
        Real coefficients, highest power first.

    Returns
    -------
    ndarray of complex
        Its roots, unsorted, the exact zeros last.
    """
    poly = strip(np.asarray(poly, dtype=float))
    nonzero = np.flatnonzero(poly)
    zeros = len(poly) - 1 - nonzero[-1] if nonzero.size else 0
    poly = poly[: len(poly) - zeros]
    return np.concatenate([companion_roots(poly), np.zeros(zeros, dtype=complex)])


def poly_rows(roots) -> np.ndarray:
    """``numpy.poly`` of each row of ``roots`` (shape ``(N, n)``): the monic polynomials with
    those roots, shape ``(N, n + 1)``, highest power first (complex if the roots are).

    Parameters
    ----------
    roots : array_like, shape (N, n)
        The roots of each polynomial, one row each.
    """
    roots = np.asarray(roots)
    out = np.zeros((roots.shape[0], roots.shape[1] + 1), dtype=roots.dtype)
    out[:, 0] = 1.0
    for j in range(roots.shape[1]):  # multiply by (s - r_j)
        out[:, 1 : j + 2] = out[:, 1 : j + 2] - roots[:, j : j + 1] * out[:, : j + 1]
    return out


def roots(poly) -> np.ndarray:
    """Roots of a real polynomial, polished by one Newton step, sorted by real then imaginary part.

    :func:`poly_roots` takes the eigenvalues of the balanced companion matrix; the Newton step on
    the polynomial itself recovers the last digits of the small roots (here down to -0.003 1/s
    beside +-j226 1/s).

    Parameters
    ----------
    poly : array_like
        Real coefficients, highest power first (leading zeros dropped).
    """
    poly = strip(np.asarray(poly, float))
    return polished(poly, poly_roots(poly))


def polished(poly: np.ndarray, r: np.ndarray) -> np.ndarray:
    """The roots ``r = poly_roots(poly)`` polished and sorted as :func:`roots` returns them.

    Parameters
    ----------
    poly : ndarray
        Real coefficients, highest power first.
    r : ndarray
        Its roots as :func:`poly_roots` gives them.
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


def eigentriple(M: np.ndarray, near: complex | None):
    """``(lam, u, v)``: the eigenvalue of ``M`` nearest ``near`` (``None``: nearest the unit
    circle) with its left and right eigenvectors (``u^H M = lam u^H``, ``M v = lam v``), from
    one ``dgeev``.

    Parameters
    ----------
    M : ndarray
        A real square matrix.
    near : complex or None
        Where to look for the eigenvalue; ``None``: the one nearest the unit circle.
    """
    wr, wi, vl, vr, info = dgeev(M, compute_vl=1, compute_vr=1)
    if info != 0:
        raise np.linalg.LinAlgError(f"the eigenvalue iteration did not converge (info {info})")
    lam = wr + 1j * wi
    distance = np.abs(np.abs(lam) - 1.0) if near is None else np.abs(lam - near)
    j = int(np.argmin(distance))
    if wi[j] == 0.0:
        return complex(lam[j]), vl[:, j].astype(complex), vr[:, j].astype(complex)
    k = j if wi[j] > 0 else j - 1  # LAPACK stores a pair as (re, im) columns at k, k + 1
    sign = 1.0 if wi[j] > 0 else -1.0
    u = vl[:, k] + sign * 1j * vl[:, k + 1]
    v = vr[:, k] + sign * 1j * vr[:, k + 1]
    return complex(lam[j]), u, v

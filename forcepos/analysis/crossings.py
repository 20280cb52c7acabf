"""Where a family of loops affine in one gain crosses the stability boundary: imaginary-axis crossings of ``P(s) + g N(s)`` and unit-circle crossings of ``M0 + g dM``, on stacks of loops."""

from __future__ import annotations

import math

import numpy as np

from .roots import companion_roots, eigenvalues, poly_rows

__all__ = [
    "spectral_radius",
    "root_margin",
    "axis_crossings",
    "axis_crossings_batch",
    "unit_circle_crossings",
    "unit_circle_crossings_batch",
    "tustin_polynomial",
    "tustin_polynomials",
    "polish_crossings",
]

_EPS = float(np.finfo(float).eps)


def spectral_radius(M) -> float | np.ndarray:
    """Largest ``|z|`` over the eigenvalues of ``M``: the sampled loop is stable iff it is < 1.

    Parameters
    ----------
    M : array_like, shape (n, n) or (N, n, n)
        A sample-to-sample matrix, or a stack of them.

    Returns
    -------
    float or ndarray of shape (N,)
        The spectral radius (of each matrix), dimensionless.
    """
    r = np.max(np.abs(eigenvalues(M)), axis=-1)
    return float(r) if np.ndim(r) == 0 else r


def root_margin(r) -> float | np.ndarray:
    """The continuous loop's stability margin from its roots: the largest real part over the
    largest root (at least 1 1/s); ``< 0`` means stable.

    Parameters
    ----------
    r : array_like, shape (n,) or (N, n)
        The roots (1/s) of a characteristic polynomial, or of each row of a stack.

    Returns
    -------
    float or ndarray of shape (N,)
        ``max Re r / max(1, max |r|)`` (of each row), dimensionless.
    """
    r = np.asarray(r)
    m = np.max(r.real, axis=-1) / np.maximum(1.0, np.max(np.abs(r), axis=-1))
    return float(m) if np.ndim(m) == 0 else m


# ----------------------------------------------------------------------------- the crossings
# One algorithm for one loop and for a batch of loops: every function below works on stacks
# (rows); the bound of one loop is a batch of one.


def _polyval_rows(polys: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Each row's polynomial (highest power first) at the points ``x[row, :]`` (Horner)."""
    out = np.zeros(x.shape, dtype=np.result_type(polys, x))
    for j in range(polys.shape[1]):
        out = out * x + polys[:, j : j + 1]
    return out


def _derivative_rows(polys: np.ndarray) -> np.ndarray:
    n = polys.shape[1] - 1
    return polys[:, :-1] * np.arange(n, 0, -1)


def _jw_parts(P: np.ndarray):
    """``(r, i)``, lowest power first in ``v = w^2``: ``P(jw) = r(w^2) + j w i(w^2)`` for each
    row of real ``P`` (highest power first), in real arithmetic (no rounding residue of ``j^k``)."""
    c = P[:, ::-1]
    r, i = c[:, 0::2].copy(), c[:, 1::2].copy()
    r[:, 1::2] *= -1.0
    i[:, 1::2] *= -1.0
    return r, i


def _convolve_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-by-row products of polynomials (any power order, the same for both)."""
    out = np.zeros((len(a), max(a.shape[1] + b.shape[1] - 1, 0)))
    for j in range(b.shape[1]):
        out[:, j : j + a.shape[1]] += a * b[:, j : j + 1]
    return out


def _crossing_polynomial(P: np.ndarray, N: np.ndarray) -> np.ndarray:
    """``q(v)``, highest power first: ``Im(P(jw) conj N(jw)) = w q(w^2)`` for each row.

    The imaginary part is odd in ``w`` for real ``P``, ``N``; formed from the real and imaginary
    parts of ``P(jw)`` and ``N(jw)`` it has no even powers to round, and a coefficient is set to
    0 only where it is below the rounding of the products that form it.
    """
    rP, iP = _jw_parts(P)
    rN, iN = _jw_parts(N)
    q = _convolve_rows(iP, rN) - _convolve_rows(rP, iN)
    size = _convolve_rows(np.abs(iP), np.abs(rN)) + _convolve_rows(np.abs(rP), np.abs(iN))
    q = np.where(np.abs(q) <= 4.0 * _EPS * size, 0.0, q)
    return q[:, ::-1]


def axis_crossings_batch(P, N, *, unit: float = 1.0):
    """Every row's ``(g, w)`` where ``P(s) + g N(s)`` has a root ``s = j w``: :func:`axis_crossings`
    for a stack of polynomials.

    ``g = -P(jw)/N(jw)`` must be real, i.e. ``Im(P(jw) conj N(jw)) = w q(w^2) = 0``: the positive
    real roots ``v`` of ``q`` (:func:`~forcepos.analysis.roots.companion_roots`) give the
    candidate frequencies ``w = sqrt(v)``. Their coefficients span many decades, so the roots are
    only good to about 1e-7; each candidate is refined by Newton's method on
    ``P(jw) + g N(jw) = 0`` itself (two real equations in ``w`` and ``g``), to rounding level.
    The last column is ``s = 0``, ``g = -P(0)/N(0)``.

    Parameters
    ----------
    P : array_like, shape (R, n + 1)
        One polynomial per row, highest power first.
    N : array_like, shape (R, m + 1)
        The gain's polynomial of each row, highest power first (padded to ``P``'s width).
    unit : float
        One rad/s in the unit of ``w`` (``T/2`` for the Tustin variable ``nu = wT/2``): a root
        ``v`` counts as real when ``|Im w| <= 1e-6 max(unit, |w|)``.

    Returns
    -------
    g : ndarray, shape (R, k)
        The crossing gains (NaN where a column has none); the last column ``s = 0``.
    w : ndarray, shape (R, k)
        Their frequencies ``w >= 0`` (in the unit of ``P``'s variable).
    unsure : ndarray of bool, shape (R,)
        Rows whose crossing polynomial is identically zero (no candidate but ``s = 0``).
    """
    P, N = np.atleast_2d(np.asarray(P, dtype=float)), np.atleast_2d(np.asarray(N, dtype=float))
    width = max(P.shape[1], N.shape[1])
    if P.shape[1] < width:
        P = np.concatenate([np.zeros((len(P), width - P.shape[1])), P], axis=1)
    if N.shape[1] < width:
        N = np.concatenate([np.zeros((len(N), width - N.shape[1])), N], axis=1)
    q = _crossing_polynomial(P, N)
    nonzero = q != 0.0
    unsure = ~np.any(nonzero, axis=1)
    lead = np.where(unsure, 0, np.argmax(nonzero, axis=1))
    tail = q.shape[1] - 1 - np.where(unsure, q.shape[1] - 1, np.argmax(nonzero[:, ::-1], axis=1))
    # each row's leading zeros moved to the end (roots at w = 0, which do not count); the roots
    # at w = 0 every row has dropped
    columns = np.arange(q.shape[1])[None, :] + lead[:, None]
    q = np.where(
        columns < q.shape[1], np.take_along_axis(q, np.minimum(columns, q.shape[1] - 1), axis=1), 0
    )
    keep = q.shape[1] - int(np.min(lead + (q.shape[1] - 1 - tail)))
    q = q[:, : max(keep, 1)]
    q[unsure] = 1.0  # placeholders
    if q.shape[1] > 1:
        w = np.sqrt(companion_roots(q).astype(complex))
        real = (np.abs(w.imag) <= 1e-6 * np.maximum(unit, np.abs(w))) & (w.real > 0)
        w = np.where(real & ~unsure[:, None], w.real, np.nan)
        g, w = _newton_crossings(P, N, w)
    else:
        g = w = np.full((len(P), 0), np.nan)
    N0 = N[:, -1]
    with np.errstate(divide="ignore", invalid="ignore"):
        g0 = np.where(N0 != 0.0, -P[:, -1] / N0, np.nan)
    return np.column_stack([g, g0]), np.column_stack([w, np.zeros(len(P))]), unsure


def _newton_crossings(P, N, w, steps=10):
    """Refine every candidate ``(g, w)`` of ``P(jw) + g N(jw) = 0`` by Newton's method (each
    until its step is at rounding level); NaN where it does not converge."""
    g_out, w_out = np.full(w.shape, np.nan), np.full(w.shape, np.nan)
    cols = np.flatnonzero(np.any(np.isfinite(w), axis=0))  # the columns with a candidate
    if not cols.size:
        return g_out, w_out
    w = w[:, cols]
    R, n = P.shape
    # P, N, P', N' evaluated by one Horner pass: rows [P; N; P'; N'], each point set repeated
    stack = np.zeros((4 * R, n))
    stack[:R], stack[R : 2 * R] = P, N
    stack[2 * R : 3 * R, 1:], stack[3 * R :, 1:] = _derivative_rows(P), _derivative_rows(N)

    def values(s):
        v = _polyval_rows(stack, np.tile(s, (4, 1)))
        return v[:R], v[R : 2 * R], v[2 * R : 3 * R], v[3 * R :]

    active = np.isfinite(w)
    with np.errstate(all="ignore"):
        Ps, Ns, _, _ = values(1j * w)
        g = -(Ps / Ns).real
        for _ in range(steps):
            if not active.any():
                break
            Ps, Ns, dPs, dNs = values(1j * w)
            F = Ps + g * Ns
            dF = 1j * (dPs + g * dNs)
            # Newton step for [Re F, Im F] = 0 in (w, g): J = [[Re dF/dw, Re N], [Im dF/dw, Im N]]
            det = dF.real * Ns.imag - Ns.real * dF.imag
            active &= det != 0.0
            dw = (F.real * Ns.imag - Ns.real * F.imag) / det
            dg = (dF.real * F.imag - F.real * dF.imag) / det
            w = np.where(active, w - dw, w)
            g = np.where(active, g - dg, g)
            active &= ~(
                (np.abs(dw) <= 1e-14 * np.maximum(1.0, np.abs(w)))
                & (np.abs(dg) <= 1e-14 * np.maximum(1.0, np.abs(g)))
            )
        Ps, Ns, _, _ = values(1j * w)
        residual = np.abs(Ps + g * Ns)
        sizes = _polyval_rows(np.abs(stack[: 2 * R]), np.tile(np.abs(w), (2, 1)))
        size = np.abs(sizes[:R]) + np.abs(g) * np.abs(sizes[R:])
        good = np.isfinite(w) & np.isfinite(g) & (w >= 0) & (residual <= 1e-8 * size)
    g_out[:, cols] = np.where(good, g, np.nan)
    w_out[:, cols] = np.where(good, w, np.nan)
    return g_out, w_out


def axis_crossings(P: np.ndarray, N: np.ndarray):
    """All ``(g, omega)``, ``omega >= 0``, where ``P(s) + g N(s)`` has a root at ``s = j omega``.

    :func:`axis_crossings_batch` of one row: the real roots of ``Im(P(jw) conj N(jw)) = 0``,
    each refined by Newton's method on ``P(jw) + g N(jw) = 0``; ``s = 0`` gives
    ``g = -P(0)/N(0)``.

    Parameters
    ----------
    P : array_like
        Coefficients in ``s``, highest power first.
    N : array_like
        Coefficients of the gain's polynomial in ``s``, highest power first.

    Returns
    -------
    list of (float, float)
        ``(g, omega)`` of each crossing (omega in rad/s, or in the unit of the variable).
    """
    g, w, _ = axis_crossings_batch(np.ravel(P)[None], np.ravel(N)[None])
    ok = np.isfinite(g[0])
    return [(float(a), float(b)) for a, b in zip(g[0][ok], w[0][ok])]


def tustin_polynomials(M, scale: float = 1.0) -> np.ndarray:
    """``det(I + M) det(nu I - W)``, ``W = scale (I + M)^-1 (M - I)``, for each matrix of a stack.

    Under the Tustin map ``z = (1 + nu/scale)/(1 - nu/scale)``, ``det(zI - M)`` is this
    polynomial in ``nu`` over ``(scale (1 - nu/scale))^n``: the unit circle of ``z`` is the
    imaginary axis of ``nu``. With ``scale = 1`` the variable is ``nu = tan(theta/2)``, whose
    polynomial keeps finite coefficients whatever the sampling period and the number of states
    (a delay of ``d`` samples adds ``d`` roots near ``nu = -1``); ``scale = 2/T`` gives the
    frequency-like ``w = (2/T) tan(theta/2)`` (rad/s). Built from the eigenvalues of ``W`` (close
    to ``s T/2`` for the slow poles) rather than from those of ``M`` (clustered near ``z = 1`` for
    small ``T``, where the z-domain coefficients lose every digit).

    Parameters
    ----------
    M : array_like, shape (n, n) or (N, n, n)
        Sample-to-sample matrices.
    scale : float
        The variable's scale (``2/T`` for ``w`` in rad/s).

    Returns
    -------
    ndarray, shape (n + 1,) or (N, n + 1)
        The coefficients, highest power first.
    """
    M = np.asarray(M, dtype=float)
    one = M.ndim == 2
    M = M[None] if one else M
    eye = np.eye(M.shape[-1])
    W = np.linalg.solve(eye + M, M - eye) * scale
    out = poly_rows(eigenvalues(W)).real * np.linalg.det(eye + M)[:, None]
    return out[0] if one else out


def tustin_polynomial(M: np.ndarray, T: float) -> np.ndarray:
    """``Q(w) = det(I + M) det(wI - W)``, ``W = (2/T)(I + M)^-1 (M - I)``: ``det(zI - M)`` in ``w``.

    Under the Tustin map ``z = (1 + wT/2)/(1 - wT/2)``,
    ``det(zI - M) = (T/2)^n Q(w) / (1 - wT/2)^n``: the unit circle of ``z`` is the imaginary axis
    of ``w``. :func:`tustin_polynomials` with ``scale = 2/T``; highest power first.

    Parameters
    ----------
    M : ndarray, shape (n, n)
        A sample-to-sample matrix.
    T : float
        The sampling period (s).
    """
    return tustin_polynomials(M, 2.0 / T)


def unit_circle_crossings_batch(M0, M1, T: float):
    """Every row's ``(g, theta)`` where ``M(g) = M0 + g (M1 - M0)`` has an eigenvalue
    ``exp(j theta)``: :func:`unit_circle_crossings` for a stack of matrices.

    ``M(g)`` is affine in ``g`` with a rank-one term, so ``det(zI - M(g))`` is affine in ``g``,
    and so is its Tustin polynomial in ``nu = tan(theta/2)`` (:func:`tustin_polynomials`):
    ``Q_0(nu) + g (Q_1(nu) - Q_0(nu))``, whose imaginary-axis crossings
    (:func:`axis_crossings_batch`) are the unit-circle crossings. ``z = -1`` (``nu = inf``, the
    last column) is where ``det(I + M(g)) = 0``.

    Parameters
    ----------
    M0, M1 : array_like, shape (R, n, n)
        The sample matrices at ``g = 0`` and ``g = 1`` of each row.
    T : float
        The sampling period (s).

    Returns
    -------
    g : ndarray, shape (R, k)
        The crossing gains (NaN where a column has none).
    theta : ndarray, shape (R, k)
        The angles (rad) of the crossing eigenvalues.
    unsure : ndarray of bool, shape (R,)
        Rows whose crossing polynomial is identically zero.
    """
    M0, M1 = np.asarray(M0, dtype=float), np.asarray(M1, dtype=float)
    eye = np.eye(M0.shape[-1])
    Q0, Q1 = tustin_polynomials(M0), tustin_polynomials(M1)
    d0, d1 = np.linalg.det(eye + M0), np.linalg.det(eye + M1)
    g, nu, unsure = axis_crossings_batch(Q0, Q1 - Q0, unit=T / 2.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        g_pi = np.where(d1 != d0, -d0 / (d1 - d0), np.nan)
    theta = np.column_stack([2.0 * np.arctan(nu), np.full(len(M0), math.pi)])
    return np.column_stack([g, g_pi]), theta, unsure


def unit_circle_crossings(M0: np.ndarray, M1: np.ndarray, T: float):
    """All ``(g, theta)`` where ``M(g) = M0 + g (M1 - M0)`` has an eigenvalue ``exp(j theta)``.

    :func:`unit_circle_crossings_batch` of one row: the Tustin map takes the unit circle of
    ``z`` to the imaginary axis of ``nu = tan(theta/2)``, where the crossings are those of
    :func:`axis_crossings`; ``z = -1`` is where ``det(I + M(g)) = 0``.

    Parameters
    ----------
    M0 : ndarray, shape (n, n)
        The sample matrix at ``g = 0``.
    M1 : ndarray, shape (n, n)
        The sample matrix at ``g = 1``.
    T : float
        The sampling period (s).

    Returns
    -------
    list of (float, float)
        ``(g, theta)`` of each crossing (theta in rad).
    """
    g, theta, _ = unit_circle_crossings_batch(M0[None], M1[None], T)
    ok = np.isfinite(g[0])
    return [(float(a), float(b)) for a, b in zip(g[0][ok], theta[0][ok])]


def polish_crossings(M0, dM, g, near, *, steps: int = 8) -> np.ndarray:
    """Newton's method on ``log|lam(g)| = 0`` for the eigenvalue of ``M0 + g dM`` nearest
    ``near``, for every row at once.

    ``d lam/dg = u^H dM v / (u^H v)`` (left eigenvectors ``u^H`` the rows of ``V^-1``), so
    ``d log|lam|/dg = Re(lam'/lam)``; each row stops when its step is below 1e-9 of ``g``
    (quadratic convergence: ``g`` is then good to rounding). This puts the bound where the
    matrix's own eigenvalue crosses the unit circle, to rounding level: the candidates of the
    Tustin polynomial are good to its coefficients' accuracy only (about 1e-6 relative at
    ``k_E = 1e10`` N/m). A row whose iteration fails (a step that is not finite, or leaves ``g > 0``) keeps its
    starting ``g`` (the
    certification then judges it).

    Parameters
    ----------
    M0 : array_like, shape (R, n, n) or (n, n)
        The sample matrices at ``g = 0`` (one for all rows, or one per row).
    dM : array_like, shape (R, n, n) or (n, n)
        ``dM/dg``, likewise.
    g : array_like, shape (R,)
        The starting gains.
    near : array_like of complex, shape (R,)
        Where each row's crossing eigenvalue starts (``exp(j theta)`` of the candidate).
    steps : int
        Most Newton steps per row.

    Returns
    -------
    ndarray, shape (R,)
        The polished gains.
    """
    g = np.array(g, dtype=float)
    near = np.array(near, dtype=complex)
    M0 = np.broadcast_to(M0, (len(g),) + np.shape(M0)[-2:])
    dM = np.broadcast_to(dM, (len(g),) + np.shape(dM)[-2:])
    start = g.copy()
    active = np.isfinite(g)
    with np.errstate(all="ignore"):
        for _ in range(steps):
            idx = np.flatnonzero(active)
            if not idx.size:
                break
            lam, V = np.linalg.eig(M0[idx] + g[idx, None, None] * dM[idx])
            rows = np.arange(len(idx))
            k = np.argmin(np.abs(lam - near[idx, None]), axis=1)
            v = V[rows, :, k]
            u = np.linalg.solve(V, np.broadcast_to(np.eye(V.shape[1]), V.shape))[rows, k, :]
            lam = lam[rows, k]
            slope = (np.einsum("ri,rij,rj->r", u, dM[idx], v) / lam).real
            step = np.log(np.abs(lam)) / slope
            new = g[idx] - step
            bad = ~(np.isfinite(step) & (slope != 0.0) & np.isfinite(new) & (new > 0.0))
            g[idx] = np.where(bad, start[idx], new)
            near[idx] = lam
            active[idx] = ~bad & ~(np.abs(step) <= 1e-9 * np.abs(new))
    return g

"""The exact stepper's inner loop: plain numeric functions on arrays and scalars, which numba compiles.

Everything here works on numpy arrays and scalars only, so that one source serves two ways:
:mod:`forcepos.simulation.jit` compiles it with numba (cached on disk, built in a background
thread on first use) and the same functions run as plain Python while the compiled version is
not ready, or where numba is missing (``FORCEPOS_JIT=0`` forces that). The method, the tables
and their bounds are described in :mod:`forcepos.simulation.stepper`, which builds the tables
and calls :func:`run`.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "TAYLOR_ORDER",
    "COMPLETED",
    "DIVERGED",
    "EVENT_CAP",
    "CELL_CAP",
    "MAX_EVENTS_PER_CELL",
    "run",
    "run_many",
    "COMPILED",
    "ALLOCATING",
]

TAYLOR_ORDER = 12  # degree of the local polynomial of the switching function on a sub-step
MAX_EVENTS_PER_CELL = 10_000
COMPLETED, DIVERGED, EVENT_CAP, CELL_CAP = 0, 1, 2, 3  # what ended a run
_K = TAYLOR_ORDER
_EPS = 2.220446049250313e-16
_FACT0 = 1.0 / math.factorial(_K + 1)
_FACT1 = 1.0 / math.factorial(_K)


# ----------------------------------------------------------------------------- small algebra
def _dot(a, b):
    acc = 0.0
    for j in range(a.shape[0]):
        acc += a[j] * b[j]
    return acc


def _matvec_at(M, a, z, out):
    """``out = M[a] z`` (indexed in place: no view)."""
    d = z.shape[0]
    for i in range(d):
        acc = 0.0
        for j in range(d):
            acc += M[a, i, j] * z[j]
        out[i] = acc


def _matvec_at2(M, a, b, z, out):
    """``out = M[a, b] z`` (indexed in place: no view)."""
    d = z.shape[0]
    for i in range(d):
        acc = 0.0
        for j in range(d):
            acc += M[a, b, i, j] * z[j]
        out[i] = acc


def _advance(P, E, s, z, m, out, tmp):
    """``out = e^{G m dt} z`` in mode ``s``: one product with ``P[s, m] = e^{G m dt}`` for the
    first grid points, else from the binary table ``E[s, b] = e^{G 2^b dt}`` (at most
    ``E.shape[1]`` products, whatever ``m``)."""
    if m < P.shape[1]:
        _matvec_at2(P, s, m, z, out)
        return
    for j in range(z.shape[0]):
        out[j] = z[j]
    b = 0
    while m > 0:
        if m & 1:
            _matvec_at2(E, s, b, out, tmp)
            for j in range(out.shape[0]):
                out[j] = tmp[j]
        m >>= 1
        b += 1


def _abs_max(z):
    big = 0.0
    for j in range(z.shape[0]):
        v = abs(z[j])
        if not v <= big:  # nan propagates
            big = v
    return big


def _horner(p, u):
    """``p(u)``, ``p`` highest power first."""
    acc = 0.0
    for i in range(p.shape[0]):
        acc = acc * u + p[i]
    return acc


def _horner_d(p, u):
    """``p(u)`` and ``p'(u)`` together."""
    f, df = 0.0, 0.0
    for i in range(p.shape[0]):
        df = df * u + f
        f = f * u + p[i]
    return f, df


def _active(powers, s, rows, cols):
    """The rows and the columns of mode ``s``'s ``G^k/k!``, ``k >= 1``, that hold a nonzero
    (the states the flow moves, and the states it depends on), into ``rows[s]``/``cols[s]``;
    returns their counts. Held signals and the constant have zero rows, so the flow's Taylor
    series needs only this block."""
    K1, d = powers.shape[1], powers.shape[2]
    row_hit = np.zeros(d, dtype=np.bool_)
    col_hit = np.zeros(d, dtype=np.bool_)
    for k in range(1, K1):
        for i in range(d):
            for j in range(d):
                if powers[s, k, i, j] != 0.0:
                    row_hit[i] = True
                    col_hit[j] = True
    n_rows, n_cols = 0, 0
    for i in range(d):
        if row_hit[i]:
            rows[s, n_rows] = i
            n_rows += 1
        if col_hit[i]:
            cols[s, n_cols] = i
            n_cols += 1
    return n_rows, n_cols


def _compact(powers, s, rows, n_rows, cols, n_cols, block):
    """``block[s, k, a, b] = powers[s, k, rows[s, a], cols[s, b]]``: the active block of each
    ``G^k/k!`` (:func:`_active`), contiguous."""
    for k in range(powers.shape[1]):
        for a in range(n_rows):
            for b in range(n_cols):
                block[s, k, a, b] = powers[s, k, rows[s, a], cols[s, b]]


def _taylor_state(block, s, z, delta, out, rows, n_rows, cols, n_cols, zb):
    """``out = e^{G delta} z = sum_k delta^k (G^k/k!) z`` in mode ``s``, for ``delta`` within
    one sub-step.

    ``G^0/0!`` is the identity; the terms ``k >= 1`` are summed over the active block only
    (:func:`_active`, :func:`_compact`; ``zb``: scratch for z's active part): the products
    left out are exact zeros, so the sums are those of the whole matrices, to the bit.
    """
    for i in range(z.shape[0]):
        out[i] = z[i]
    for b in range(n_cols):
        zb[b] = z[cols[s, b]]
    w = delta
    for k in range(1, block.shape[1]):
        for a in range(n_rows):
            acc = 0.0
            for b in range(n_cols):
                acc += block[s, k, a, b] * zb[b]
            out[rows[s, a]] += w * acc
        w *= delta


def _columns(A, s, cols):
    """The columns ``j`` where some ``A[s, :, j]`` is nonzero, into ``cols[s]``; returns how
    many. Sums over them are the whole rows' sums, to the bit (the terms left out are zeros)."""
    n = 0
    for j in range(A.shape[2]):
        hit = False
        for i in range(A.shape[1]):
            if A[s, i, j] != 0.0:
                hit = True
        if hit:
            cols[s, n] = j
            n += 1
    return n


def _coefficients(rows, s, z, width, out, cols, n_cols):
    """Taylor coefficients of ``h`` in ``u`` = fraction of ``width``, mode ``s``:
    ``(rows[s, k] . z) width^k``, over the columns ``cols[s, :n_cols]`` (:func:`_columns`)."""
    w = 1.0
    for k in range(rows.shape[1]):
        acc = 0.0
        for b in range(n_cols):
            j = cols[s, b]
            acc += rows[s, k, j] * z[j]
        out[k] = acc * w
        w *= width


def _reversed(a, p):
    """The coefficients highest power first, into ``p``."""
    n = a.shape[0]
    for i in range(n):
        p[i] = a[n - 1 - i]


def _remainder(g_norm, c_norm, width, znorm):
    """The remainder factor ``c_norm |z / scale|_inf e^x x^(K+1)``, ``x = g_norm width``."""
    x = g_norm * width
    return c_norm * znorm * math.exp(x) * x ** (_K + 1)


# ----------------------------------------------------------------------------- certified tests
def _unit_roots(p, out, D, ws):
    """The real roots in (0, 1) of ``p`` (highest power first) and of its derivative, sorted,
    into ``out``; returns how many. ``D`` (at least deg x (deg + 1)) and ``ws`` (the run's
    work arrays, :func:`_workspace`) are scratch space.

    Exact isolation without eigenvalues: between consecutive roots of ``p'`` in (0, 1) (found
    the same way, from the highest derivative down) ``p`` is monotone, so each sign change
    there holds one root, located by Brent's method. No LAPACK call (on a busy machine a
    threaded one costs milliseconds) and the same numbers compiled or not.
    """
    n = p.shape[0]
    a = 0
    while a < n - 1 and p[a] == 0.0:
        a += 1
    deg = n - 1 - a
    if deg < 1:
        return 0
    # derivatives D[k] (degree deg - k), stored highest power first from column k
    for i in range(deg + 1):
        D[0, i] = p[a + i]
    for k in range(1, deg):
        m = deg - k + 1  # the degree of D[k - 1], whose coefficients are D[k-1, k-1 .. deg]
        for i in range(m):
            D[k, k + i] = D[k - 1, k - 1 + i] * (m - i)
    pts, found, pts_all = ws[1], ws[2], ws[3]
    n_pts = 0  # roots of the derivative one level up, in (0, 1), sorted
    for k in range(deg - 1, -1, -1):
        q = D[k, k : deg + 1]
        pts_all[0] = 0.0
        for i in range(n_pts):
            pts_all[i + 1] = pts[i]
        pts_all[n_pts + 1] = 1.0
        n_found = 0
        f_lo = _horner(q, 0.0)
        for i in range(n_pts + 1):
            lo, hi = pts_all[i], pts_all[i + 1]
            f_hi = _horner(q, hi)
            if hi > lo and (f_lo < 0.0) != (f_hi < 0.0) and f_lo != 0.0 and f_hi != 0.0:
                r = _brent(q, lo, hi, 1e-16, 4 * _EPS)
                if 0.0 < r < 1.0:
                    found[n_found] = r
                    n_found += 1
            elif f_hi == 0.0 and 0.0 < hi < 1.0:
                found[n_found] = hi
                n_found += 1
            f_lo = f_hi
        if k == 0:  # the roots of p and of p' together, sorted
            m = 0
            i, j = 0, 0
            while i < n_found or j < n_pts:
                if j >= n_pts or (i < n_found and found[i] <= pts[j]):
                    out[m] = found[i]
                    i += 1
                else:
                    out[m] = pts[j]
                    j += 1
                m += 1
            return m
        for i in range(n_found):
            pts[i] = found[i]
        n_pts = n_found
    return 0  # pragma: no cover


def _classify(a, h_right, r, tol):
    """The Taylor test on one sub-step: ``(clear, single, remainder)``.

    ``a`` holds the K+1 Taylor coefficients of ``h`` in u = fraction of the sub-step, lowest
    power first; ``r`` the remainder factor. ``clear``: no crossing; ``single``: exactly one.
    """
    n = a.shape[0]
    variation = 0.0  # bounds |h(u) - h(0)| on [0, 1]
    for k in range(1, n):
        variation += abs(a[k])
    variation += r * _FACT0
    rest = 0.0  # bounds |h'(u) - a_1|
    for k in range(2, n):
        rest += k * abs(a[k])
    rest += r * _FACT1
    a0 = abs(a[0])
    monotone = abs(a[1]) > rest
    away = a0 > tol and abs(h_right) > tol
    product = a[0] * h_right
    clear = a0 > variation + tol or (monotone and away and product > 0)
    single = monotone and away and product < 0
    return clear, single, r * _FACT0


def _leading_sign(rows, s, z, dt, tol, terms, cols, n_cols):
    """Sign of h just after a point where h = 0 in mode ``s``, from its first significant
    Taylor term (``terms``: scratch; ``cols``: :func:`_coefficients`)."""
    n = rows.shape[1]
    big = 0.0
    w = 1.0
    for k in range(1, n):
        w *= dt
        acc = 0.0
        for b in range(n_cols):
            j = cols[s, b]
            acc += rows[s, k, j] * z[j]
        terms[k] = acc
        size = abs(terms[k]) * w
        if size > big:
            big = size
    if big <= tol:
        return 0.0  # at rest on the surface
    w = 1.0
    for k in range(1, n):
        w *= dt
        if abs(terms[k]) * w > 1e-8 * big:
            return math.copysign(1.0, terms[k])
    return 0.0  # pragma: no cover - the largest term passes


def _single_root(p):
    """The one root in (0, 1) of a monotone polynomial with a sign change: safeguarded Newton."""
    lo, hi = 0.0, 1.0
    flo = p[p.shape[0] - 1]  # p(0)
    fhi = 0.0
    for i in range(p.shape[0]):
        fhi += p[i]  # p(1)
    u = flo / (flo - fhi)  # secant start
    for _ in range(100):
        f, df = _horner_d(p, u)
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


def _brent(p, xa, xb, xtol, rtol):
    """The root of ``p`` in ``[xa, xb]`` (a sign change), Brent's method as scipy's brentq."""
    xpre, xcur = xa, xb
    xblk, fblk, spre, scur = 0.0, 0.0, 0.0, 0.0
    fpre, fcur = _horner(p, xpre), _horner(p, xcur)
    if fpre == 0.0:
        return xpre
    if fcur == 0.0:
        return xcur
    for _ in range(100):
        if fpre != 0.0 and fcur != 0.0 and (fpre < 0.0) != (fcur < 0.0):
            xblk, fblk = xpre, fpre
            spre = scur = xcur - xpre
        if abs(fblk) < abs(fcur):
            xpre, xcur, xblk = xcur, xblk, xcur
            fpre, fcur, fblk = fcur, fblk, fcur
        delta = (xtol + rtol * abs(xcur)) / 2
        sbis = (xblk - xcur) / 2
        if fcur == 0.0 or abs(sbis) < delta:
            return xcur
        if abs(spre) > delta and abs(fcur) < abs(fpre):
            if xpre == xblk:  # interpolate
                stry = -fcur * (xcur - xpre) / (fcur - fpre)
            else:  # extrapolate
                dpre = (fpre - fcur) / (xpre - xcur)
                dblk = (fblk - fcur) / (xblk - xcur)
                stry = -fcur * (fblk * dblk - fpre * dpre) / (dblk * dpre * (fblk - fpre))
            if 2 * abs(stry) < min(abs(spre), 3 * abs(sbis) - delta):  # good short step
                spre, scur = scur, stry
            else:
                spre, scur = sbis, sbis
        else:
            spre, scur = sbis, sbis
        xpre, fpre = xcur, fcur
        if abs(scur) > delta:
            xcur += scur
        else:
            xcur += delta if sbis > 0 else -delta
        fcur = _horner(p, xcur)
    return xcur  # pragma: no cover


def _refine(p, lo, hi, sign_lo):
    """The point in ``[lo, hi]`` where ``p`` leaves ``sign_lo``, by Brent's method."""
    if _horner(p, lo) * sign_lo <= 0:  # lo is on the surface: step inwards to the right sign
        step = (hi - lo) * 1e-12
        while step < hi - lo and _horner(p, lo + step) * sign_lo <= 0:
            step *= 4.0
        if step >= hi - lo:
            return lo  # leaves at once
        lo += step
    return _brent(p, lo, hi, 1e-16, 4 * _EPS)


def _first_crossing(p, start_sign, remainder, h_tol, D, ws):
    """First crossing in (0, 1] of a sub-step polynomial ``p`` (highest power first), or -1.

    ``start_sign`` is the sign of h just after u = 0; ``remainder`` bounds ``|h - p|`` (m). The
    roots of ``p`` and ``p'`` are isolated first (:func:`_unit_roots`), so that a crossing after
    a near-graze is not missed and a graze is not taken for one. Values within the tolerance plus the remainder of zero count as
    on the surface.
    """
    tol = h_tol + remainder
    if _abs_max(p) <= tol:
        return -1.0  # resting on the surface
    inner, edges = ws[0], ws[4]
    count = _unit_roots(p, inner, D, ws)
    edges[0] = 0.0
    for i in range(count):
        edges[i + 1] = inner[i]
    edges[count + 1] = 1.0
    m = count + 1
    lo = 0.0
    for j in range(m + 1):
        if j < m:
            if edges[j + 1] == edges[j]:
                continue
            c = 0.5 * (edges[j] + edges[j + 1])
        else:
            c = 1.0
        val = _horner(p, c)
        if abs(val) <= tol:
            continue
        if math.copysign(1.0, val) != start_sign:
            return _refine(p, lo, c, start_sign)
        lo = c
    return -1.0


def _surface_start(p, mode_sign, remainder, h_tol, D, ws):
    """On a sub-step that starts on the surface (h(0) = 0): its first crossing, or -1.

    ``p(u) = u q(u)``; the crossings in (0, 1] are those of ``q``, which starts with the mode's
    sign. ``q`` is cleared when its constant term dominates the rest and the remainder.
    """
    n = p.shape[0]
    q0 = p[n - 2]
    rest = 0.0
    for i in range(n - 2):
        rest += abs(p[i])
    if q0 * mode_sign > 0 and abs(q0) > rest + remainder:
        return -1.0
    return _first_crossing(p, mode_sign, remainder, h_tol, D, ws)


def _cell_hit(
    rows_dt,
    rows,
    s,
    dt,
    scal,
    z,
    h_right,
    surface,
    mode_sign,
    h_tol,
    coeffs,
    poly,
    terms,
    D,
    ws,
    cols,
    n_cols,
):
    """The first crossing in one sub-step of mode ``s`` (``u`` in (0, 1]) from its left state
    ``z``, or -1 (``cols``: the switching function's columns, :func:`_coefficients`)."""
    _coefficients(rows_dt, s, z, 1.0, coeffs, cols, n_cols)
    znorm = _abs_max(z) * scal[s, 0]  # >= |z / scale|_inf
    r = scal[s, 3] * znorm
    clear, single, rem = _classify(coeffs, h_right, r, h_tol)
    if clear and not surface:
        return -1.0
    _reversed(coeffs, poly)
    p = poly
    if surface:
        return _surface_start(p, mode_sign, rem, h_tol, D, ws)
    if single:
        return _single_root(p)
    if abs(coeffs[0]) > h_tol:
        return _first_crossing(p, math.copysign(1.0, coeffs[0]), rem, h_tol, D, ws)
    # the cell starts on the surface: a crossing exactly at a grid point?
    sign = _leading_sign(rows, s, z, dt, h_tol, terms, cols, n_cols)
    if sign != 0 and sign != mode_sign:
        return 0.0
    return _surface_start(p, mode_sign, rem, h_tol, D, ws)


def _workspace(K1):
    """The scratch arrays of the root isolation, made once per run: (the isolated roots, the
    three root lists of :func:`_unit_roots`, the interval edges), and the derivative table of
    :func:`_unit_roots`."""
    size = 2 * K1 + 4
    ws = (np.empty(size), np.empty(size), np.empty(size), np.empty(size), np.empty(size))
    return ws, np.empty((K1, K1))


# ----------------------------------------------------------------------------- the run
def _grow(ev_t, ev_s, ev_z, n_ev):
    """The event arrays with twice the room (the first ``n_ev`` events copied)."""
    cap = 2 * ev_t.shape[0]
    new_t, new_s = np.empty(cap), np.empty(cap, dtype=np.int8)
    new_z = np.empty((cap, ev_z.shape[1]))
    new_t[:n_ev] = ev_t[:n_ev]
    new_s[:n_ev] = ev_s[:n_ev]
    new_z[:n_ev] = ev_z[:n_ev]
    return new_t, new_s, new_z


def _record(ev_t, ev_s, ev_z, n_ev, t, s, z):
    """Write event ``n_ev`` (the arrays have room for it)."""
    ev_t[n_ev] = t
    ev_s[n_ev] = s
    for j in range(z.shape[0]):
        ev_z[n_ev, j] = z[j]


def run(
    z0,
    s0,
    n,
    limit,
    barrier,
    hvec,
    i_h,
    i_xr,
    h_tol,
    T,
    nsub,
    dts,
    chunk,
    J,
    S,
    E,
    P,
    hrow,
    floor,
    powers,
    rows,
    rows_dt,
    scal,
    PJ,
    block,
    max_events,
    pre,
    post,
    smode,
):
    """Step ``n`` samples from the pre-jump state ``z0`` at t = 0 in mode ``s0``.

    The tables are those of :class:`forcepos.simulation.stepper.ModeTables`, stacked over the
    two modes. Fills ``pre``/``post`` (states before and after the jump at each sample) and
    ``smode``; returns ``(n_done, status, mode, event times, event modes, event states)``.

    Parameters
    ----------
    z0 : ndarray, shape (d,)
        The state before the jump at t = 0 (positions from the loop's origin, the constant 1 last).
    s0 : int
        The contact mode at t = 0 (0 free, 1 in contact).
    n : int
        Samples to step.
    limit : float
        The divergence limit (m): ``|x_r - x_E|`` or ``|x_e - x_E|`` beyond it stops the run
        (:data:`DIVERGED`).
    barrier : float
        The barrier's position in ``z`` (m).
    hvec : ndarray, shape (d,)
        The switching function ``h = x_e - x_E`` as a row on ``z``.
    i_h : int
        Index of ``x_e`` in ``z``.
    i_xr : int
        Index of ``x_r`` in ``z``.
    h_tol : float
        Rounding tolerance of ``h`` (m): a touch within it is a graze, no contact.
    T : float
        Sampling period (s), or the output step.
    nsub, dts, chunk, J, S, E, P, hrow, floor, powers, rows, rows_dt, scal, PJ, block : ndarray
        The tables of the two modes, mode first (:class:`forcepos.simulation.stepper.ModeTables`).
    max_events : int
        Most contact events before the run stops (:data:`EVENT_CAP`).
    pre : ndarray, shape (n+1, d)
        Filled with the states before the jump at each sample.
    post : ndarray, shape (n+1, d)
        Filled with the states after it.
    smode : ndarray of int8, shape (n+1,)
        Filled with the contact mode at each sample.
    """
    d = z0.shape[0]
    K1 = powers.shape[1]
    z = np.empty(d)
    zc = np.empty(d)
    zl = np.empty(d)
    za = np.empty(d)
    tmp = np.empty(d)
    coeffs = np.empty(K1)
    ws, D = _workspace(K1)
    poly, terms = np.empty(K1), np.empty(K1)  # a sub-step's polynomial; leading-sign terms
    m_modes = powers.shape[0]
    act_rows = np.empty((m_modes, d), dtype=np.int64)
    act_cols = np.empty((m_modes, d), dtype=np.int64)
    n_rows = np.empty(m_modes, dtype=np.int64)
    n_cols = np.empty(m_modes, dtype=np.int64)
    block_k = np.empty((m_modes, K1, d, d))  # the active blocks of G^k/k!
    # The certificate of whole samples near a reference one (see the scan below): per mode,
    # the reference's start state and least chord margin, and sens[s, j] >= max over the
    # sample of |h(t)| from a unit change of z[j] (grid values plus the chord floor).
    ref_z = np.zeros((m_modes, d))
    ref_m = np.full(m_modes, -1.0)
    sens = np.zeros((m_modes, d))
    for mode in range(m_modes):
        if nsub[mode] <= chunk[mode]:
            for i in range(nsub[mode]):
                for j in range(d):
                    q = max(abs(hrow[mode, i, j]), abs(hrow[mode, i + 1, j])) + floor[mode, i, j]
                    sens[mode, j] = max(sens[mode, j], q)
    zb = np.empty(d)
    r_cols = np.empty((m_modes, d), dtype=np.int64)  # the columns rows, hrow, floor use
    h_cols = np.empty((m_modes, d), dtype=np.int64)
    f_cols = np.empty((m_modes, d), dtype=np.int64)
    n_rc = np.empty(m_modes, dtype=np.int64)
    n_hc = np.empty(m_modes, dtype=np.int64)
    n_fc = np.empty(m_modes, dtype=np.int64)
    for mode in range(m_modes):
        n_rc[mode] = _columns(rows, mode, r_cols)
        n_hc[mode] = _columns(hrow, mode, h_cols)
        n_fc[mode] = _columns(floor, mode, f_cols)
        n_rows[mode], n_cols[mode] = _active(powers, mode, act_rows, act_cols)
        _compact(powers, mode, act_rows, n_rows[mode], act_cols, n_cols[mode], block_k)
    cap = 64
    ev_t, ev_s, ev_z = np.empty(cap), np.empty(cap, dtype=np.int8), np.empty((cap, d))
    n_ev = 0
    s = s0
    for j in range(d):
        pre[0, j] = z0[j]
    _matvec_at(J, s, z0, z)
    for j in range(d):
        post[0, j] = z[j]
    status = COMPLETED
    blk_z = z.copy()  # the first state of the current block of event-free samples
    blk_k, blk_s = 0, s
    k = 0
    while k < n:
        # at the start of sample k: z after the jump, in mode s
        smode[k] = s
        if abs(_dot(hvec, z)) <= h_tol:  # on the surface: where does the motion go next?
            sign = _leading_sign(rows, s, z, dts[s], h_tol, terms, r_cols, n_rc[s])
            want = s if sign == 0 else (1 if sign > 0 else 0)
            if want != s:
                s = want
                if n_ev >= max_events:
                    status = EVENT_CAP
                    break
                if n_ev == ev_t.shape[0]:  # rare: the arrays are reassigned only here
                    ev_t, ev_s, ev_z = _grow(ev_t, ev_s, ev_z, n_ev)
                _record(ev_t, ev_s, ev_z, n_ev, k * T, s, z)
                n_ev += 1
            smode[k] = s
        from_block = False
        c = 0  # z sits at grid point c of mode s's sub-steps in sample k
        while True:
            N, dt, C = nsub[s], dts[s], chunk[s]
            mode_sign = 1.0 if s == 1 else -1.0
            surface = abs(_dot(hvec, z)) <= h_tol
            # scan the cells c .. N-1 for the first crossing: the chord test on whole cells
            # (h at both ends beyond a bound on the curvature), the Taylor test where it fails
            hit_cell, hit_u = -1, -1.0
            base = c
            # A whole sample from its start, scanned in one chunk, whose cells all pass the
            # chord test: its least chord margin certifies the samples that start near it.
            track = c == 0 and not surface and N <= C
            margin = math.inf
            if track and ref_m[s] > 0.0:
                spread = 0.0  # >= max |h(t) - h_ref(t)| over the sample
                for j in range(d):
                    spread += sens[s, j] * abs(z[j] - ref_z[s, j])
                if ref_m[s] - spread * (1.0 + 1e-12) > h_tol:
                    base = N  # no crossing in this sample: certified without a scan
                    track = False
            for j in range(d):
                zc[j] = z[j]
            while base < N and hit_cell < 0:
                m = min(C, N - base)
                for j in range(d):
                    za[j] = abs(zc[j])
                h_prev = 0.0
                for b in range(n_hc[s]):
                    j = h_cols[s, b]
                    h_prev += hrow[s, 0, j] * zc[j]
                for i in range(m):
                    h_next = 0.0
                    for b in range(n_hc[s]):
                        j = h_cols[s, b]
                        h_next += hrow[s, i + 1, j] * zc[j]
                    lo = min(h_prev * mode_sign, h_next * mode_sign)
                    first = surface and base + i == c
                    bound = 0.0
                    for b in range(n_fc[s]):
                        j = f_cols[s, b]
                        bound += floor[s, i, j] * za[j]
                    if track:
                        margin = min(margin, lo - bound)
                    if first or not lo > bound:  # nan is unclear too
                        track = False
                        _advance(P, E, s, zc, i, zl, tmp)  # the state at the cell's left end
                        if not _abs_max(zl) < math.inf:
                            hit_cell = -2
                            break
                        u = _cell_hit(
                            rows_dt,
                            rows,
                            s,
                            dt,
                            scal,
                            zl,
                            h_next,
                            first,
                            mode_sign,
                            h_tol,
                            coeffs,
                            poly,
                            terms,
                            D,
                            ws,
                            r_cols,
                            n_rc[s],
                        )
                        if u >= 0.0:
                            hit_cell, hit_u = base + i, u
                            break
                    h_prev = h_next
                base += m
                if hit_cell == -1 and base < N:
                    _advance(P, E, s, z, base - c, zc, tmp)  # next chunk, from z directly
            if track and hit_cell == -1 and margin > 0.0:  # a new reference for mode s
                ref_m[s] = margin
                for j in range(d):
                    ref_z[s, j] = z[j]
            if hit_cell == -2:
                status = DIVERGED
                break
            if hit_cell < 0:  # no crossing: to the end of the sample
                if c == 0 and s == blk_s and k + 1 - blk_k <= block[s]:
                    from_block = True  # a whole sample of the block: from the sample map's powers
                elif c == 0:
                    _matvec_at(S, s, z, zl)  # the whole sample: e^{G T} exactly
                else:
                    _advance(P, E, s, z, N - c, zl, tmp)
                if not from_block:
                    for j in range(d):
                        z[j] = zl[j]
                break
            # the crossing: the state on the local polynomial, exactly on the surface
            tau = hit_cell * dt + hit_u * dt
            _taylor_state(
                block_k, s, zl, hit_u * dt, z, act_rows, n_rows[s], act_cols, n_cols[s], zb
            )
            if not abs(z[i_xr] - barrier) <= limit:  # x_r far out, inf or nan: diverged
                status = DIVERGED
                break
            z[i_h] = barrier
            s = 1 - s
            if n_ev >= max_events:
                status = EVENT_CAP
                break
            if n_ev == ev_t.shape[0]:  # rare: the arrays are reassigned only here
                ev_t, ev_s, ev_z = _grow(ev_t, ev_s, ev_z, n_ev)
            _record(ev_t, ev_s, ev_z, n_ev, k * T + tau, s, z)
            n_ev += 1
            # From the event state on the surface, the rest of the new mode's cell, certified
            # on its local polynomial (further crossings in it located and recorded).
            reached = False
            for _ in range(MAX_EVENTS_PER_CELL):
                N, dt = nsub[s], dts[s]
                c = min(int(math.ceil(tau / dt)), N)
                left = c * dt - tau
                if left <= 1e-12 * dt:
                    reached = True
                    break
                _coefficients(rows, s, z, left, coeffs, r_cols, n_rc[s])
                znorm = _abs_max(z) * scal[s, 0]
                rem = _remainder(scal[s, 2], scal[s, 1], left, znorm) * _FACT0
                _reversed(coeffs, poly)
                u = _surface_start(poly, 1.0 if s == 1 else -1.0, rem, h_tol, D, ws)
                if u < 0.0:
                    _taylor_state(
                        block_k, s, z, left, zl, act_rows, n_rows[s], act_cols, n_cols[s], zb
                    )
                    for j in range(d):
                        z[j] = zl[j]
                    reached = True
                    break
                _taylor_state(
                    block_k, s, z, u * left, zl, act_rows, n_rows[s], act_cols, n_cols[s], zb
                )
                for j in range(d):
                    z[j] = zl[j]
                z[i_h] = barrier
                tau += u * left
                s = 1 - s
                if n_ev >= max_events:
                    break
                if n_ev == ev_t.shape[0]:  # rare: the arrays are reassigned only here
                    ev_t, ev_s, ev_z = _grow(ev_t, ev_s, ev_z, n_ev)
                _record(ev_t, ev_s, ev_z, n_ev, k * T + tau, s, z)
                n_ev += 1
            if not reached:
                status = EVENT_CAP if n_ev >= max_events else CELL_CAP
                break
            if c == nsub[s]:  # the event's cell ends the sample
                break
        if status != COMPLETED:
            break
        # z: the state at the end of sample k, before the controller acts. Within a block of
        # samples free of events (one mode) the states after the jumps come from powers of the
        # sample map applied to the block's first state, so that rounding does not build up
        # sample by sample (an integrator's small increments would drift); a block restarts
        # after an event.
        if from_block:  # z is still the sample's first state, from the block
            _matvec_at(S, s, z, zl)
            for j in range(d):
                z[j] = zl[j]
        if not (abs(z[i_xr] - barrier) <= limit and abs(z[i_h] - barrier) <= limit):
            status = DIVERGED  # also catches inf and nan
            break
        k += 1
        for j in range(d):
            pre[k, j] = z[j]
        if from_block:
            _matvec_at2(PJ, s, k - blk_k, blk_z, z)
        else:
            for j in range(d):
                tmp[j] = z[j]
            _matvec_at(J, s, tmp, z)
        for j in range(d):
            post[k, j] = z[j]
        if not from_block or k - blk_k == block[s]:
            blk_k, blk_s = k, s
            for j in range(d):
                blk_z[j] = z[j]
    if status == COMPLETED:
        smode[k] = s
    return k, status, s, ev_t[:n_ev], ev_s[:n_ev], ev_z[:n_ev]


def run_many(
    z0,
    s0,
    n,
    limit,
    barrier,
    hvec,
    i_h,
    i_xr,
    h_tol,
    T,
    nsub,
    dts,
    chunk,
    J,
    S,
    E,
    P,
    hrow,
    floor,
    powers,
    rows,
    rows_dt,
    scal,
    PJ,
    block,
    max_events,
    pre,
    post,
    smode,
    info,
    slots,
):
    """:func:`run` for R runs in one call: every argument that differs between runs has the run
    first (``z0`` (R, d), ``s0``, ``limit``, ``barrier``, ``h_tol`` (R,), the tables (R, ...),
    ``smode`` (R, n+1)); run ``r`` writes its states before and after the jumps into
    ``pre[slots[r]]`` and ``post[slots[r]]`` (arrays of shape (N, n+1, d) for N >= R runs, so
    that a batch's runs go straight to their places). Fills ``info[r] = (samples done, status,
    final mode, events)`` and returns every run's events one after the other (times, modes,
    states).

    Parameters
    ----------
    z0 : ndarray, shape (R, d)
        Each run's state before the jump at t = 0.
    s0 : ndarray, shape (R,)
        Each run's contact mode at t = 0.
    n : int
        Samples to step, the same for every run.
    limit, barrier, h_tol : ndarray, shape (R,)
        Each run's divergence limit (m), barrier position in ``z`` (m) and rounding tolerance (m),
        as :func:`run` takes them.
    hvec : ndarray, shape (R, d)
        Each run's switching row.
    i_h, i_xr : int
        Indices of ``x_e`` and ``x_r`` in ``z``.
    T : float
        Sampling period (s), or the output step.
    nsub, dts, chunk, J, S, E, P, hrow, floor, powers, rows, rows_dt, scal, PJ, block : ndarray
        Each run's tables, run first.
    max_events : int
        Most contact events per run.
    pre, post : ndarray, shape (N, n+1, d)
        Filled at ``slots[r]`` with run ``r``'s states before and after the jumps.
    smode : ndarray of int8, shape (R, n+1)
        Filled with each run's contact mode at each sample.
    info : ndarray of int64, shape (R, 4)
        Filled with ``(samples done, status, final mode, events)`` of each run.
    slots : ndarray of int64, shape (R,)
        Where each run's states go in ``pre`` and ``post``.
    """
    R, d = z0.shape[0], z0.shape[1]
    cap = 256
    all_t, all_s, all_z = np.empty(cap), np.empty(cap, dtype=np.int8), np.empty((cap, d))
    total = 0
    for r in range(R):
        k, status, mode, ev_t, ev_s, ev_z = run(
            z0[r],
            s0[r],
            n,
            limit[r],
            barrier[r],
            hvec[r],
            i_h,
            i_xr,
            h_tol[r],
            T,
            nsub[r],
            dts[r],
            chunk[r],
            J[r],
            S[r],
            E[r],
            P[r],
            hrow[r],
            floor[r],
            powers[r],
            rows[r],
            rows_dt[r],
            scal[r],
            PJ[r],
            block[r],
            max_events,
            pre[slots[r]],
            post[slots[r]],
            smode[r],
        )
        m = ev_t.shape[0]
        info[r, 0], info[r, 1], info[r, 2], info[r, 3] = k, status, mode, m
        if total + m > all_t.shape[0]:
            grow = max(2 * all_t.shape[0], total + m)
            new_t, new_s, new_z = np.empty(grow), np.empty(grow, dtype=np.int8), np.empty((grow, d))
            new_t[:total] = all_t[:total]
            new_s[:total] = all_s[:total]
            new_z[:total] = all_z[:total]
            all_t, all_s, all_z = new_t, new_s, new_z
        all_t[total : total + m] = ev_t
        all_s[total : total + m] = ev_s
        all_z[total : total + m] = ev_z
        total += m
    return all_t[:total], all_s[:total], all_z[:total]


# ----------------------------------------------------------------------------- what is compiled
#: The functions :mod:`forcepos.simulation.jit` compiles, in an order in which each one's
#: callees come first.
COMPILED = (
    "_dot",
    "_matvec_at",
    "_matvec_at2",
    "_advance",
    "_active",
    "_columns",
    "_compact",
    "_abs_max",
    "_horner",
    "_horner_d",
    "_taylor_state",
    "_coefficients",
    "_reversed",
    "_remainder",
    "_classify",
    "_leading_sign",
    "_single_root",
    "_brent",
    "_refine",
    "_unit_roots",
    "_first_crossing",
    "_surface_start",
    "_cell_hit",
    "_workspace",
    "_grow",
    "_record",
    "run",
    "run_many",
)
# The functions that make arrays; the others are compiled without numba's reference counting
# (NRT): they only read and write arrays they are given, and a compiled function that passes
# arrays on takes and drops a reference to each (two atomic updates per array per call), more
# than the work of most of these small functions.
ALLOCATING = ("_active", "_workspace", "_grow", "run", "run_many")

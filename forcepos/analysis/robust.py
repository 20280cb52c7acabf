"""Stability over a range of barriers: the largest force gain stable for every ``k_E`` in ``[lo, hi]``, and the stable region in ``(k_E, k_f)``.

The single bound (:mod:`forcepos.analysis.bounds`) answers at one barrier stiffness. A barrier
known only to lie in ``[lo, hi]`` N/m needs the force gain stable for **every** ``k_E`` of the
range, not only at grid points:

- continuous time (``T=None``), exact. In contact the characteristic polynomial is
  ``p(s) = P(s; k_E) + k_f M(s; k_E)`` with ``M = k_E N`` (``P + g N`` of
  :meth:`forcepos.Loop.polynomials`, ``g = k_f k_E``). ``k_E`` enters the plant's matrix in one
  row, so ``P`` and ``M`` are affine in ``k_E`` (checked at three ``k_E``; a loop that is not
  is refused). The stable region's boundary in ``(k_E, k_f)`` is the curve ``p(jw) = 0``: for
  each ``w`` a real quadratic in ``k_E`` and then ``k_f``. The robust bound is the least
  ``k_f > 0`` on that curve over ``[lo, hi]``; it is certified by exact edge tests (see
  :func:`loop_robust_bound`);
- sampled (``T`` given): ``k_E`` enters a matrix exponential, so the least single bound
  ``k_f_max(k_E)`` is found on a logarithmic grid, each local minimum refined by zooming
  grids, and checked on a finer grid around the minimum.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.polynomial import polynomial as npoly
from scipy.optimize import brentq, minimize_scalar

from .._checks import check_integer, check_real
from ..envelope import BOUND_RTOL, ENVELOPE, check_envelope
from ..linalg import balance, expm_stack
from .bounds import BoundPrecisionError
from .margins import check_margins, margin_gain_bound
from .roots import poly_roots
from .stacked import sampled_bounds
from .verdict import period_text

__all__ = [
    "RobustBound",
    "StableRegion",
    "loop_robust_bound",
    "loop_stable_region",
    "check_k_E_range",
    "AffineLoop",
    "affine_polynomials",
    "ROBUST_RTOL",
    "SAMPLED_GRID_PER_DECADE",
]

#: Relative tolerance the robust bound is certified to: the loop is stable at ``k_f (1 - rtol)``
#: for every ``k_E`` in the range and unstable at ``k_f (1 + rtol)`` at the worst ``k_E``.
ROBUST_RTOL = BOUND_RTOL

#: Points a decade of ``k_E`` of the sampled loop's grid of single bounds (at least 16 points).
SAMPLED_GRID_PER_DECADE = 24

#: Points of the continuous loop's logarithmic grid in ``w`` along the boundary curve.
_OMEGA_POINTS = 4000

#: Decades of ``w`` the grid spans below the largest frequency a boundary point can have.
_OMEGA_DECADES = 9.0

#: What a branch's k_f is taken to be off its valid part, for Brent's method (finite).
_OFF = 1e150

#: Relative accuracy to which the coefficients of ``P`` and ``M`` must be affine in ``k_E``.
_AFFINE_RTOL = 1e-8


# ----------------------------------------------------------------------------- results
@dataclass(frozen=True)
class RobustBound:
    """The largest force gain stable for every barrier stiffness of a range.

    Attributes
    ----------
    k_f : float
        The largest ``k_f`` (m/N) such that the loop in contact is stable for every
        ``k_f' in [0, k_f)`` and every ``k_E`` in ``k_E_range``: the least single bound
        ``min k_f_max(k_E)`` over the range. **0.0** when no ``k_f > 0`` is stable on the whole
        range (``Go`` unstable at ``k_f = 0`` somewhere in it).
    k_E_worst : float
        Barrier stiffness (N/m) where the least bound is reached (inside the unstable range
        when ``k_f`` is 0).
    omega : float
        Crossing frequency (rad/s) at ``k_E_worst``: where the critical poles cross the
        imaginary axis (continuous) or ``theta / T`` at the unit circle's ``exp(j theta)``
        (sampled); 0 for a real pole through ``s = 0``; ``nan`` when ``k_f`` is 0 or inf.
    reason : str
        Which mode crosses at the worst ``k_E``, with its frequency (rad/s), or
        ``"unstable at k_f = 0 for k_E in [a, b]"``; with the sampled loop, a note when the
        contact mode ``sqrt((k_s + k_E)/m_e)`` reaches ``pi/T`` inside the range.
    k_E_range : tuple of float
        ``(lo, hi)`` (N/m).
    T : float or None
        Sampling period (s), or ``None`` for the continuous-time loop.
    stable_at_zero : bool
        Whether ``Go`` (the loop at ``k_f = 0``) is stable for every ``k_E`` of the range.
    unstable_k_E : tuple of float or None
        ``(a, b)`` (N/m): the smallest and largest ``k_E`` of the range where ``Go`` is
        unstable; ``None`` when it is stable on the whole range.
    contact_mode_k_E : float or None
        Sampled loop only: the ``k_E`` (N/m) where the contact mode ``sqrt((k_s + k_E)/m_e)``
        reaches ``pi/T``, if it lies at or below ``hi`` (above it the mode is aliased).
    method : str
        How the bound was found and checked.
    rtol : float
        The stated relative tolerance: the loop is stable at ``k_f (1 - rtol)`` over the range
        and unstable at ``k_f (1 + rtol)`` at ``k_E_worst`` (certified exactly between grid
        points in continuous time; on the grids :attr:`method` names when sampled).
    phase_margin, gain_margin : float
        The margins asked for (degrees; a factor on the loop gain): with either, ``k_f`` is the
        least over the range of :func:`~forcepos.analysis.margins.margin_gain_bound` (the
        largest ``k_f`` keeping both margins at every smaller gain), found on the grids
        :attr:`method` names; 0 and 1: stability alone.
    """

    k_f: float
    k_E_worst: float
    omega: float
    reason: str
    k_E_range: tuple
    T: float | None
    stable_at_zero: bool
    unstable_k_E: tuple | None = None
    contact_mode_k_E: float | None = None
    method: str = ""
    rtol: float = ROBUST_RTOL
    phase_margin: float = 0.0
    gain_margin: float = 1.0

    @property
    def g_worst(self) -> float:
        """``k_f k_E`` (dimensionless) at the worst barrier: the single bound ``g_max`` there."""
        return self.k_f * self.k_E_worst

    def describe(self) -> str:
        """One line, e.g. ``robust k_f = 0.0185769 m/N for k_E in [1e+04, 1e+06] N/m
        (continuous): worst at k_E = 1e+04 N/m, ...``."""
        lo, hi = self.k_E_range
        where = period_text(self.T)
        if self.phase_margin or self.gain_margin != 1.0:
            where += (
                f", phase margin >= {self.phase_margin:g} deg, gain margin >= "
                f"{self.gain_margin:g} ({20 * math.log10(self.gain_margin):.3g} dB)"
            )
        return (
            f"robust k_f = {self.k_f:.6g} m/N for k_E in [{lo:.4g}, {hi:.4g}] N/m ({where}): "
            f"worst at k_E = {self.k_E_worst:.6g} N/m; {self.reason} (rtol {self.rtol:.0e})"
        )


@dataclass(frozen=True)
class StableRegion:
    """The stable force gains of a loop in contact, per barrier stiffness, as curves to draw.

    Attributes
    ----------
    k_E : ndarray, shape (n,)
        The barrier stiffnesses (N/m), log-spaced over the range.
    lower, upper : ndarray, shape (n, m)
        Ends of the stable intervals in ``k_f`` (m/N), column ``j`` the ``j``-th interval of
        each ``k_E`` (``nan`` where a ``k_E`` has fewer; ``upper`` may be ``inf``): stable for
        ``lower[i, j] < k_f < upper[i, j]``. Column 0 starts at 0 where ``Go`` is stable.
    g_lower, g_upper : ndarray, shape (n, m)
        The same ends in ``g = k_f k_E`` (dimensionless).
    certified : ndarray of bool, shape (n,)
        False where the single bound refused the point (rounding); its row is ``nan``.
    T : float or None
        Sampling period (s), or ``None`` for the continuous-time loop.
    """

    k_E: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    g_lower: np.ndarray
    g_upper: np.ndarray
    certified: np.ndarray
    T: float | None = None

    @property
    def k_f_max(self) -> np.ndarray:
        """The single bound (m/N) at each ``k_E``: the end of the interval that starts at 0,
        0.0 where ``Go`` is unstable."""
        starts = self.lower[:, 0] == 0.0
        return np.where(starts, self.upper[:, 0], np.where(self.certified, 0.0, np.nan))

    def describe(self) -> str:
        """One line: the range (N/m), the number of points and the least single bound (m/N)."""
        where = period_text(self.T)
        k = self.k_f_max
        i = int(np.nanargmin(k))
        refused = int(np.sum(~self.certified))
        note = f", {refused} point(s) refused by rounding" if refused else ""
        return (
            f"stable region over k_E in [{self.k_E[0]:.4g}, {self.k_E[-1]:.4g}] N/m ({where}), "
            f"{len(self.k_E)} points{note}, up to {self.lower.shape[1]} stable intervals a "
            f"point; least single bound k_f = {k[i]:.6g} m/N at k_E = {self.k_E[i]:.6g} N/m"
        )


# ----------------------------------------------------------------------------- input
def check_k_E_range(k_E) -> tuple:
    """``k_E = (lo, hi)`` as two floats, or a ``ValueError`` naming the argument and value.

    ``0 < lo <= hi`` and ``hi`` inside the validity envelope (:mod:`forcepos.envelope`,
    ``k_E`` up to 1e10 N/m); ``lo == hi`` is one barrier.

    Parameters
    ----------
    k_E : tuple of two real numbers
        ``(lo, hi)``, barrier stiffnesses (N/m).
    """
    if isinstance(k_E, (str, bytes)) or not hasattr(k_E, "__len__") or len(k_E) != 2:
        raise ValueError(f"k_E must be a pair (lo, hi) of barrier stiffnesses in N/m; got {k_E!r}")
    lo = check_real("k_E[0] (lo)", k_E[0])
    hi = check_real("k_E[1] (hi)", k_E[1])
    if lo <= 0.0:
        raise ValueError(
            f"k_E = (lo, hi) needs lo > 0 N/m; got lo = {lo!r} (at k_E = 0 there is no force "
            "loop to bound: give the softest barrier in question)"
        )
    if lo > hi:
        raise ValueError(f"k_E = (lo, hi) needs lo <= hi; got lo = {lo:g} > hi = {hi:g} N/m")
    check_envelope("k_E", hi, name="k_E[1] (hi)")
    return lo, hi


# ----------------------------------------------------------------------------- polynomials
@dataclass(frozen=True)
class AffineLoop:
    """The continuous-time loop in contact as ``p(s) = A + k_E B + k_f (C + k_E D)``.

    Coefficients lowest power first, in the scaled variable ``s / scale`` (so that the
    coefficients of a polynomial in ``w`` stay well conditioned).

    Attributes
    ----------
    A, B, C, D : ndarray
        ``P(s; k_E) = A + k_E B`` and ``M(s; k_E) = k_E N(s; k_E) = C + k_E D`` (``M`` in m/N
        times ``k_f``), same length, lowest power first.
    scale : float
        Frequency scale (rad/s): the polynomials are in ``s / scale``.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    scale: float


def affine_polynomials(loop, lo: float, hi: float) -> AffineLoop:
    """The continuous-time loop's contact polynomials as affine functions of ``k_E``.

    ``P(s; k_E)`` and ``M(s; k_E) = k_E N(s; k_E)`` of :meth:`forcepos.Loop.polynomials` at
    ``k_E = lo`` and ``hi`` define the affine form; it is checked at the geometric mean (and at
    ``(lo + hi)/2``) to :data:`_AFFINE_RTOL` of each coefficient's size.

    Parameters
    ----------
    loop : Loop
        The loop (its ``k_E`` and ``k_f`` are ignored).
    lo, hi : float
        The range of barrier stiffness (N/m), ``0 < lo < hi``; a range narrower than a factor
        2 is widened to ``(lo, 2 lo)`` for the fit.

    Raises
    ------
    ValueError
        If the loop's polynomials are not affine in ``k_E`` (a part whose matrices depend on
        ``k_E`` other than through the plant's row).
    """
    # two well-separated barriers define the form (a narrow range would cancel digits)
    if hi < 2.0 * lo:
        hi = 2.0 * lo if 2.0 * lo <= ENVELOPE["k_E"].hi else 0.5 * lo
    ks = (lo, hi, math.sqrt(lo * hi), 0.5 * (lo + hi))
    Ps, Ms = [], []
    for k in ks:
        poly = replace(loop, k_E=k, k_f=0.0).polynomials()
        Ps.append(np.asarray(poly.P, dtype=float)[::-1])
        Ms.append(k * np.asarray(poly.N, dtype=float)[::-1])
    n = max(len(x) for x in Ps + Ms)
    Ps = [np.pad(x, (0, n - len(x))) for x in Ps]
    Ms = [np.pad(x, (0, n - len(x))) for x in Ms]
    forms = []
    for name, X in (("P", Ps), ("M = k_E N", Ms)):
        slope = (X[1] - X[0]) / (hi - lo)
        base = X[0] - lo * slope
        size = np.max(np.abs(np.stack(X)), axis=0)
        for k, x in zip(ks[2:], X[2:], strict=True):
            err = np.abs(base + k * slope - x)
            if np.any(err > _AFFINE_RTOL * size + 1e-300):
                i = int(np.argmax(err / (size + 1e-300)))
                raise ValueError(
                    f"the loop's contact polynomial {name} is not affine in k_E (coefficient of "
                    f"s^{i} off by {err[i]:.3g} at k_E = {k:.6g} N/m, relative "
                    f"{err[i] / size[i]:.2g}): the exact robust bound needs k_E to enter the "
                    "loop in the plant's row only; use the sampled method (give T) or a grid"
                )
        forms.append((base, slope))
    (A, B), (C, D) = forms
    # frequency scale: the geometric mean of the root sizes of P at the middle of the range
    mid = A + math.sqrt(lo * hi) * B
    nz = np.flatnonzero(mid)
    deg, low = nz[-1], nz[0]
    scale = (abs(mid[low] / mid[deg])) ** (1.0 / (deg - low)) if deg > low else 1.0
    powers = scale ** np.arange(n)
    A, B, C, D = (x * powers for x in (A, B, C, D))
    lead = A[deg] if A[deg] != 0 else 1.0
    return AffineLoop(A / lead, B / lead, C / lead, D / lead, scale)


def _jw_parts(c: np.ndarray):
    """Real and imaginary parts of ``c(jw)`` as polynomials in ``w`` (lowest power first)."""
    i = np.arange(len(c))
    re = np.where(i % 4 == 0, c, np.where(i % 4 == 2, -c, 0.0))
    im = np.where(i % 4 == 1, c, np.where(i % 4 == 3, -c, 0.0))
    return re, im


def _im_product(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``Im(x(jw) conj y(jw)) / w`` as a polynomial in ``w**2`` (lowest power first).

    For real ``x``, ``y`` the product's imaginary part is odd in ``w``; divided by ``w`` it is
    even, a polynomial in ``u = w**2``.
    """
    xr, xi = _jw_parts(x)
    yr, yi = _jw_parts(y)
    odd = npoly.polysub(npoly.polymul(xi, yr), npoly.polymul(xr, yi))
    return _even_in_u(odd[1:])


def _even_in_u(even: np.ndarray) -> np.ndarray:
    """An even polynomial in ``w`` (lowest power first) as a polynomial in ``u = w**2``."""
    even = np.asarray(even, dtype=float)
    out = even[::2].copy()
    return out if out.size else np.zeros(1)


def _positive_real_roots(c: np.ndarray) -> np.ndarray:
    """The real roots ``u > 0`` of a polynomial in ``u`` (lowest power first), polished.

    Roots whose imaginary part is below 1e-4 of their size are kept (a near-double real root
    splits into a complex pair by rounding) and polished by Newton's method on the real
    polynomial; spurious ones are harmless here, as every candidate is checked afterwards.
    """
    c = np.trim_zeros(np.asarray(c, dtype=float), "b")
    if c.size < 2 or not np.any(c):
        return np.zeros(0)
    c = c / np.max(np.abs(c))
    nz = np.flatnonzero(c)
    c = c[nz[0] :]  # roots at u = 0 are the w = 0 line, handled on its own
    if c.size < 2:
        return np.zeros(0)
    r = poly_roots(c[::-1])  # the one root finder (highest power first)
    r = r[(np.abs(r.imag) <= 1e-4 * np.abs(r)) & (r.real > 0)].real
    dc = npoly.polyder(c)
    out = []
    for u in r:
        for _ in range(6):
            d = npoly.polyval(u, dc)
            if d == 0:
                break
            step = npoly.polyval(u, c) / d
            if not math.isfinite(step) or abs(step) > 0.5 * u:
                break
            u -= step
            if abs(step) <= 1e-15 * u:
                break
        out.append(u)
    return np.asarray(out)


def _at_jw(c: np.ndarray, w):
    """``c(jw)`` (complex) for scaled frequencies ``w``."""
    return npoly.polyval(1j * np.asarray(w, dtype=float), c)


# ----------------------------------------------------------------------------- continuous
class _Curve:
    """The boundary ``p(jw; k_E, k_f) = 0`` of the continuous loop's stable region."""

    def __init__(self, aff: AffineLoop):
        self.aff = aff
        A, B, C, D = aff.A, aff.B, aff.C, aff.D
        # Im[(a + b k)(conj c + conj d k)] = q0 + q1 k + q2 k^2 (each divided by w, in u = w^2)
        self.q0 = _im_product(A, C)
        self.q1 = npoly.polyadd(_im_product(A, D), _im_product(B, C))
        self.q2 = _im_product(B, D)
        self.disc = npoly.polysub(
            npoly.polymul(self.q1, self.q1), 4 * npoly.polymul(self.q0, self.q2)
        )

    def quadratic(self, w):
        u = np.asarray(w, dtype=float) ** 2
        return (npoly.polyval(u, self.q0), npoly.polyval(u, self.q1), npoly.polyval(u, self.q2))

    def k_f(self, w, k):
        """``k_f = -Re[(a + b k) conj(c + d k)] / |c + d k|^2`` at scaled ``w``, and the
        relative residual of ``p(jw) = 0`` there."""
        aff = self.aff
        a, b, c, d = (_at_jw(x, w) for x in (aff.A, aff.B, aff.C, aff.D))
        num = a + b * k
        den = c + d * k
        with np.errstate(divide="ignore", invalid="ignore"):
            f = -(num * np.conj(den)).real / np.abs(den) ** 2
            size = (
                np.abs(a) + np.abs(b) * np.abs(k) + np.abs(f) * (np.abs(c) + np.abs(d) * np.abs(k))
            )
            residual = np.abs(num + f * den) / size
        return f, residual

    def branch(self, w, sign: int):
        """The root ``k_E`` of the quadratic at scaled ``w`` on branch ``sign`` (``+1``:
        ``(-q1 + sqrt D)/(2 q2)``, ``-1``: ``(-q1 - sqrt D)/(2 q2)``), formed without
        cancellation; ``nan`` where the roots are complex."""
        q0, q1, q2 = self.quadratic(w)
        disc = q1 * q1 - 4 * q0 * q2
        with np.errstate(divide="ignore", invalid="ignore"):
            root = np.sqrt(np.where(disc >= 0, disc, np.nan))
            t = -q1 + sign * root
            # -q1 + sign*root cancels when sign*root ~ q1: then use 2 q0 / (-q1 - sign*root)
            other = -q1 - sign * root
            k = np.where(np.abs(t) >= np.abs(other), t / (2 * q2), 2 * q0 / other)
            linear = q2 == 0.0
            k = np.where(linear & (sign == 1), -q0 / q1, np.where(linear, np.nan, k))
        return k


def _fujiwara(coeffs: np.ndarray) -> float:
    """Fujiwara's bound ``2 max |c_(n-i)/c_n|^(1/i)`` on the roots' size (lowest power first)."""
    c = np.trim_zeros(coeffs, "b")
    n = len(c) - 1
    if n < 1:
        return 0.0
    i = np.arange(1, n + 1)
    ratios = np.abs(c[n - i] / c[n]) ** (1.0 / i)
    ratios[-1] = (abs(c[0] / c[n]) / 2) ** (1.0 / n)
    return 2.0 * float(np.max(ratios))


def _w_max(aff: AffineLoop, lo: float, hi: float, f_up: float) -> float:
    """A scaled frequency above every root of ``p`` for ``k_E`` in ``[lo, hi]`` and
    ``0 <= k_f <= f_up`` (Fujiwara's bound; each coefficient is bilinear in ``(k_E, k_f)``, so
    its largest size is at a corner)."""
    corners = [aff.A + k * aff.B + f * (aff.C + k * aff.D) for k in (lo, hi) for f in (0.0, f_up)]
    size = np.max(np.abs(np.stack(corners)), axis=0)
    lead = min(abs(c[np.flatnonzero(c)[-1]]) for c in corners)
    deg = max(np.flatnonzero(c)[-1] for c in corners)
    size[deg] = lead
    return _fujiwara(size[: deg + 1]) * 1.01


def _line_crossings(aff: AffineLoop, f: float, lo: float, hi: float) -> list:
    """The ``k_E`` in ``[lo, hi]`` where the loop at fixed ``k_f = f`` has a root on the
    imaginary axis: ``p(s; k_E) = alpha(s) + k_E beta(s)``, crossings at the real roots ``w`` of
    the polynomial ``Im(alpha(jw) conj beta(jw)) / w`` with ``k_E = -Re(alpha conj beta)/|beta|^2``,
    and at ``s = 0`` with ``k_E = -alpha(0)/beta(0)``. Returns ``(k_E, w)`` pairs, ``w`` in rad/s."""
    alpha = aff.A + f * aff.C
    beta = aff.B + f * aff.D
    out = []
    if beta[0] != 0.0:
        k = -alpha[0] / beta[0]
        if lo <= k <= hi:
            out.append((k, 0.0))
    for u in _positive_real_roots(_im_product(alpha, beta)):
        w = math.sqrt(u)
        a, b = _at_jw(alpha, w), _at_jw(beta, w)
        if b == 0:
            continue
        k = -(a * np.conj(b)).real / abs(b) ** 2
        if lo <= k <= hi:
            out.append((float(k), w * aff.scale))
    return out


def _go_crossings(aff: AffineLoop, lo: float, hi: float) -> list:
    """The ``k_E`` in ``(lo, hi]`` where ``P(s; k_E) = A + k_E B`` (the loop at ``k_f = 0``)
    has a root on the imaginary axis (the same test as :func:`_line_crossings` at ``k_f = 0``)."""
    return sorted(k for k, _ in _line_crossings(aff, 0.0, lo, hi) if k > lo)


def _continuous(loop, lo: float, hi: float, rtol: float):
    """The exact robust bound of the continuous loop; returns the fields of :class:`RobustBound`."""
    aff = affine_polynomials(loop, lo, hi)
    bound = _single_bounds(loop)

    # Go over the range: stable at lo, and between the k_E where P(jw; k_E) has an axis root
    ks = [lo, *_go_crossings(aff, lo, hi), hi]
    unstable, probes = [], []
    for a, b in zip(ks[:-1], ks[1:], strict=True):
        # the middle of each stretch (the crossings themselves are marginal), and the ends
        ends = ([lo] if a == lo else []) + ([hi] if b == hi else [])
        for probe in (math.sqrt(a * b), *ends):
            if not bound(probe).stable_at_zero:
                unstable.append((a, b))
                probes.append(probe)
                break
    if unstable:
        out = _unstable_result(unstable, probes[0])
        out["method"] = (
            "exact (continuous): Go's verdict between the k_E where P(jw; k_E) has an "
            "imaginary-axis root (the real roots of Im(A(jw) conj B(jw)), and s = 0)"
        )
        return out

    # candidates: (k_f, k_E, w rad/s, what)
    cands = []
    for k in (lo, hi):
        b = bound(k)
        cands.append((b.k_f_max, k, b.omega, "edge"))
    # the boundary points that matter have k_f below the edges' bounds (or the envelope's k_f)
    f_up = min(min(c[0] for c in cands), ENVELOPE["k_f"].hi)
    curve = _Curve(aff)
    w_max = _w_max(aff, lo, hi, f_up)
    w = np.geomspace(w_max * 10.0**-_OMEGA_DECADES, w_max, _OMEGA_POINTS)
    for sign in (1, -1):
        k = curve.branch(w, sign)
        f, res = curve.k_f(w, k)
        ok = np.isfinite(k) & (k >= lo) & (k <= hi) & np.isfinite(f) & (f > 0) & (res < 1e-6)
        if not ok.any():
            continue
        j = np.flatnonzero(ok)
        i = j[np.argmin(f[j])]
        cands.append((float(f[i]), float(k[i]), float(w[i] * aff.scale), "grid"))
        # interior local minima along the branch, refined by bounded Brent in w
        for i in np.flatnonzero(ok[1:-1] & ok[:-2] & ok[2:]) + 1:
            if f[i] <= f[i - 1] and f[i] <= f[i + 1]:
                cands.append(_refine_branch(curve, sign, w[i - 1], w[i + 1], lo, hi))
    # folds: where the quadratic in k_E has a double root (the discriminant's real roots)
    for u in _positive_real_roots(curve.disc):
        wf = math.sqrt(u)
        q0, q1, q2 = curve.quadratic(wf)
        if q2 == 0:
            continue
        k = -q1 / (2 * q2)
        if lo <= k <= hi:
            f, res = curve.k_f(wf, k)
            if f > 0 and res < 1e-6:
                cands.append((float(f), float(k), wf * aff.scale, "fold"))
    cands = [c for c in cands if np.isfinite(c[0])]
    if not cands:
        return dict(
            k_f=math.inf,
            k_E_worst=lo,
            omega=math.nan,
            reason="stable for every k_f >= 0 on the whole range",
            stable_at_zero=True,
            unstable_k_E=None,
            method="exact (continuous): no boundary point with k_f > 0 in the range",
        )
    # certify: at k_f (1 - rtol) no k_E of [lo, hi] has a root on the axis (exact line test);
    # a crossing found there is a barrier with a lower single bound: take it and search again
    for _ in range(20):
        f_star, k_w, w_w, what = min(cands)
        crossings = _line_crossings(aff, f_star * (1 - rtol), lo, hi)
        lower = [(bound(k).k_f_max, k) for k, _ in crossings if bound(k).k_f_max < f_star]
        if not lower:
            break
        for _, k in lower:
            cands.append(_refine_in_k(bound, k, lo, hi))
    else:
        raise ValueError("robust_gain_bound: the certification did not settle in 20 rounds")
    b = bound(k_w)
    if b.k_f_max < f_star:  # the worst barrier's own single bound, when rounding differs
        f_star, w_w = b.k_f_max, b.omega
    folds = sum(1 for c in cands if c[3] == "fold")
    method = (
        f"exact (continuous): least k_f on the boundary p(jw) = 0 over k_E in [{lo:g}, {hi:g}] "
        f"N/m (edges, {folds} fold(s), branch minima of a {_OMEGA_POINTS}-point w grid refined "
        f"by bounded Brent); certified by the exact k_f (1 - {rtol:g}) line test and edge bounds"
    )
    return dict(
        k_f=f_star,
        k_E_worst=k_w,
        omega=w_w,
        reason=_mode_text(w_w, None),
        stable_at_zero=True,
        unstable_k_E=None,
        method=method,
    )


@dataclass(frozen=True)
class _Single:
    """What the robust search reads of a single bound (or of ``Go``'s own poles)."""

    k_f_max: float
    stable_at_zero: bool
    omega: float


def _single_bounds(loop, lo: float | None = None, hi: float | None = None):
    """``bound(k)``: the single bound of ``loop`` at ``k_E = k`` (cached); ``bound.many(ks)``
    the same for an array of ``k_E`` at once; ``bound.refused`` lists the ``k_E`` where it was
    found from the loop's own poles instead.

    ``bound.many`` of a forward-rectangle sampled loop over ``[lo, hi]`` (``hi >= 2 lo``) is one
    stack: the contact flow and jump (:meth:`forcepos.Loop.terms_in_g`) are fitted as
    ``A + k_E B + C / k_E`` entry by entry from three barriers and checked at a fourth (1e-10
    relative; otherwise every ``k_E`` goes one by one), every sample matrix ``M0`` and slope
    ``dM`` formed from one stacked exponential, and the bounds found and certified by
    :func:`~forcepos.analysis.stacked.sampled_bounds`. A row it cannot settle goes to the single
    bound.

    Where the single bound refuses a point (:class:`BoundPrecisionError`: its certification
    judges a margin within rounding, e.g. a slow pole within 1e-5 of the unit circle), the
    first ``k_f`` where the loop's own poles leave the stable region is found instead: ``Go``
    by its poles at ``k_f = 0``, then a doubling search from the last bound found and Brent's
    method on the margin (largest real part, or spectral radius - 1) to 1e-10 relative. A
    stable window between doublings could be missed there.
    """
    at = {}
    hint = [1e-3]

    def single(k):
        b = replace(loop, k_E=k, k_f=0.0).gain_bound()
        return _Single(b.k_f_max if b.stable_at_zero else 0.0, b.stable_at_zero, b.omega)

    def bound(k):
        k = float(k)
        if k in at:
            return at[k]
        try:
            at[k] = single(k)
        except BoundPrecisionError:
            at[k] = _from_poles(replace(loop, k_E=k, k_f=0.0), hint[0])
            bound.refused.append(k)
        if at[k].stable_at_zero and math.isfinite(at[k].k_f_max):
            hint[0] = at[k].k_f_max
        return at[k]

    stack = _sample_stack(loop, lo, hi) if lo is not None else None

    def many(ks):
        ks = [float(k) for k in np.atleast_1d(ks)]
        new = sorted({k for k in ks if k not in at})
        if stack is not None and new:
            g_max, theta, settled = sampled_bounds(*stack(np.array(new)), loop.T)
            for k, g, th, ok in zip(new, g_max, theta, settled):
                if ok and math.isfinite(g):
                    at[k] = _Single(g / k, bool(g > 0.0), abs(th) / loop.T if g > 0.0 else math.nan)
        return [bound(k) for k in ks]

    bound.many = many
    bound.refused = []
    bound.maps = stack
    return bound


#: Relative accuracy to which the fitted ``A + k_E B + C / k_E`` must reproduce a fourth barrier.
_FIT_RTOL = 1e-10


def _sample_stack(loop, lo: float, hi: float):
    """``maps(ks) -> (M0, dM)`` for a stack of ``k_E`` (forward-rectangle sampled loops over a
    range at least a factor 2 wide), or ``None`` when the batch does not apply."""
    if loop.T is None or loop.integrator != "forward" or not hi >= 2.0 * lo:
        return None
    mid = math.sqrt(lo * hi)
    fit_k = np.array([lo, mid, hi])
    check_k = math.sqrt(mid * hi)
    terms = [replace(loop, k_E=float(k), k_f=0.0).terms_in_g() for k in (*fit_k, check_k)]
    if any(np.any(t[1]) for t in terms):  # g in the flow: not the forward loop's structure
        return None
    u = fit_k / mid
    basis = np.column_stack([np.ones(3), u, 1.0 / u])
    fitted = []
    for i in (0, 2, 3):  # G0, J0, dJ
        values = np.stack([t[i] for t in terms[:3]])
        coef = np.linalg.solve(basis, values.reshape(3, -1)).reshape(values.shape)
        uc = check_k / mid
        predicted = coef[0] + uc * coef[1] + coef[2] / uc
        scale = np.abs(terms[3][i]).max()
        if not np.all(np.abs(predicted - terms[3][i]) <= _FIT_RTOL * max(scale, 1e-300)):
            return None
        fitted.append(coef)
    keep = replace(loop, k_E=lo, k_f=0.0).state_indices()
    active = np.flatnonzero(np.any(fitted[0] != 0.0, axis=(0, 2)))
    if active.size:
        active = np.union1d(
            active, np.flatnonzero(np.any(fitted[0][:, active] != 0.0, axis=(0, 1)))
        )
    T = loop.T

    def at(coef, ks):
        u = (ks / mid)[:, None, None]
        return coef[0] + u * coef[1] + coef[2] / u

    scales = {}

    def scale_of(k, x):
        # any powers of 2 give the same exponential; those of the nearest 1/8 decade serve
        key = round(8.0 * math.log10(k))
        if key not in scales:
            scales[key] = balance(x)[1]
        return scales[key]

    def maps(ks):
        ks = np.asarray(ks, dtype=float)
        G, J0, dJ = (at(c, ks) for c in fitted)
        d = G.shape[-1]
        E = np.broadcast_to(np.eye(d), G.shape).copy()
        if active.size:
            X = G[:, active][:, :, active] * T
            scale = np.stack([scale_of(k, x) for k, x in zip(ks, X)])
            E[np.ix_(np.arange(len(ks)), active, active)] = expm_stack(X, scale)
        M0 = E + E @ (J0 - np.eye(d))
        dM = E @ dJ
        ix = np.ix_(np.arange(len(ks)), keep, keep)
        return M0[ix], dM[ix]

    return maps


def _margin(loop) -> float:
    """Largest real part of the loop's poles (1/s), or their spectral radius - 1 (sampled)."""
    poles = loop.poles()
    if loop.T is None:
        return float(np.max(poles.real))
    return float(np.max(np.abs(poles))) - 1.0


def _from_poles(loop0, hint: float) -> _Single:
    """The first unstable ``k_f`` of ``loop0`` (at ``k_f = 0``) from its own poles."""
    if not _margin(loop0) < 0.0:
        return _Single(0.0, False, math.nan)

    def m(f):
        return _margin(loop0.with_gain(f))

    lo_f, hi_f = hint, hint
    if m(hint) < 0.0:
        while m(hi_f) < 0.0:
            lo_f, hi_f = hi_f, 2.0 * hi_f
            if hi_f > 1e12:
                return _Single(math.inf, True, math.nan)
    else:
        while m(lo_f) >= 0.0:
            hi_f, lo_f = lo_f, 0.5 * lo_f
            if lo_f < 1e-300:
                return _Single(0.0, True, math.nan)
    f = brentq(m, lo_f, hi_f, xtol=1e-14, rtol=1e-10)
    poles = loop0.with_gain(f).poles()
    if loop0.T is None:
        omega = float(abs(poles[np.argmax(poles.real)].imag))
    else:
        omega = float(abs(np.angle(poles[np.argmax(np.abs(poles))])) / loop0.T)
    return _Single(f, True, omega)


def _refine_branch(curve: _Curve, sign: int, wa: float, wb: float, lo: float, hi: float):
    """The least ``k_f`` on one branch of the boundary between scaled ``wa`` and ``wb``
    (bounded Brent in ``log w`` to 1e-12 relative)."""

    def f_of(x):  # off the branch's valid part: a large finite value (Brent's arithmetic)
        w = math.exp(x)
        k = float(curve.branch(w, sign))
        if not (math.isfinite(k) and lo <= k <= hi):
            return _OFF
        f, _ = curve.k_f(w, k)
        return float(f) if f > 0 and math.isfinite(f) else _OFF

    r = minimize_scalar(
        f_of, bounds=(math.log(wa), math.log(wb)), method="bounded", options={"xatol": 1e-12}
    )
    w = math.exp(r.x)
    f = float(r.fun) if r.fun < _OFF else math.inf
    return (f, float(curve.branch(w, sign)), w * curve.aff.scale, "branch")


def _refine_in_k(bound, k: float, lo: float, hi: float, width: float = 0.05):
    """The least single bound near ``k`` (bounded Brent in ``log k_E`` over ``k e^(+-width)``)."""
    a, b = math.log(max(lo, k * math.exp(-width))), math.log(min(hi, k * math.exp(width)))
    if a >= b:
        bk = bound(k)
        return (bk.k_f_max, k, bk.omega, "refined")
    r = minimize_scalar(
        lambda x: bound(math.exp(x)).k_f_max,
        bounds=(a, b),
        method="bounded",
        options={"xatol": 1e-10},
    )
    best = min((bound(k).k_f_max, k), (float(r.fun), math.exp(r.x)))
    return (best[0], best[1], bound(best[1]).omega, "refined")


def _unstable_result(pieces, worst=None):
    """The result when ``Go`` is unstable somewhere in the range: ``k_f = 0``.

    ``pieces``: the ``(a, b)`` stretches (N/m) where it is, in order; adjacent ones are merged.
    """
    merged = []
    for a, b in pieces:
        if merged and a <= merged[-1][1]:
            merged[-1] = (merged[-1][0], max(b, merged[-1][1]))
        else:
            merged.append((a, b))
    a, b = merged[0][0], merged[-1][1]
    if worst is None:
        worst = math.sqrt(merged[0][0] * merged[0][1])
    where = " and ".join(f"[{x:.6g}, {y:.6g}]" for x, y in merged)
    return dict(
        k_f=0.0,
        k_E_worst=worst,
        omega=math.nan,
        reason=f"unstable at k_f = 0 for k_E in {where} N/m",
        stable_at_zero=False,
        unstable_k_E=(a, b),
        method="",
    )


def _mode_text(omega: float, T: float | None) -> str:
    """Which mode crosses, with its frequency (rad/s)."""
    if not math.isfinite(omega):
        return "no crossing"
    if T is None:
        if omega == 0.0:
            return "a real pole crosses s = 0"
        return f"a complex pair crosses the imaginary axis at +-j {omega:.6g} rad/s"
    theta = omega * T
    if theta == 0.0:
        return "a real pole crosses z = 1"
    if abs(theta - math.pi) <= 1e-9 * math.pi:
        return f"a real pole crosses z = -1 (w = pi/T = {omega:.6g} rad/s)"
    return (
        f"a complex pair crosses the unit circle at angle {theta:.4g} rad (w = {omega:.6g} rad/s)"
    )


# ----------------------------------------------------------------------------- sampled
def _log_grid(lo: float, hi: float) -> np.ndarray:
    """The log grid of ``k_E`` over ``[lo, hi]``: :data:`SAMPLED_GRID_PER_DECADE` a decade, at
    least 16 points, the ends exact (one point when ``lo == hi``)."""
    if lo == hi:
        return np.array([lo])
    n = max(16, math.ceil(SAMPLED_GRID_PER_DECADE * math.log10(hi / lo)) + 1)
    grid = np.geomspace(lo, hi, n)
    grid[0], grid[-1] = lo, hi
    return grid


def _least_over(bound, grid, values, extra, rtol: float):
    """``(k_f, k_E, minima)``: the least of ``bound`` (see :func:`_single_bounds`) over the
    grid: its local minima and the ``extra`` brackets (evaluated at their centres) zoomed when
    within :data:`_ZOOM_REACH` of the least so far (a smooth minimum's refinement lowers a
    bracket's value by far less), then a 25-point check over the two grid steps around the least
    (a value lower by more than ``rtol`` there is zoomed again); ``minima`` counts the grid's."""
    n = len(grid)
    cands = list(zip(values, grid))
    minima = [
        i for i in range(1, n - 1) if values[i] <= values[i - 1] and values[i] <= values[i + 1]
    ]
    centres = [math.sqrt(a * b) for a, b in extra]
    at_centres = [b.k_f_max for b in bound.many(centres)] if centres else []
    cands += list(zip(at_centres, centres))
    least = min(cands)[0]
    brackets = [(grid[i - 1], grid[i + 1]) for i in minima] + list(extra)
    values_of = [values[i] for i in minima] + at_centres
    chosen = [br for br, v in zip(brackets, values_of) if v <= _ZOOM_REACH * least]
    cands += _zoom(bound, chosen)
    f_star, k_w = min(cands)
    if n > 1:  # finer check: 8 times the grid's density over the two grid steps around the least
        j = int(np.clip(np.searchsorted(grid, k_w), 1, n - 1))
        fine = np.geomspace(grid[max(j - 2, 0)], grid[min(j + 1, n - 1)], 25)
        fine_values = np.array([b.k_f_max for b in bound.many(fine)])
        if fine_values.min() < f_star * (1 - rtol):
            i = int(np.argmin(fine_values))
            f_star, k_w = min(
                [(fine_values[i], fine[i])]
                + _zoom(bound, [(fine[max(i - 1, 0)], fine[min(i + 1, 24)])])
            )
    return f_star, k_w, len(minima)


def _sampled(loop, lo: float, hi: float, rtol: float):
    """The robust bound of the sampled loop on a logarithmic grid of single bounds."""
    bound = _single_bounds(loop, lo, hi)
    grid = _log_grid(lo, hi)
    n = len(grid)
    singles = bound.many(grid)
    values = np.array([b.k_f_max for b in singles])
    stable = np.array([b.stable_at_zero for b in singles])
    if not stable.all():
        return _sampled_unstable(grid, stable, bound)
    aliased = _aliasing_brackets(loop, bound, lo, hi)
    f_star, k_w, minima = _least_over(bound, grid, values, aliased, rtol)
    b = bound(k_w)
    method = (
        f"sampled: single bounds on a {n}-point log grid of k_E over [{lo:g}, {hi:g}] N/m "
        f"({SAMPLED_GRID_PER_DECADE} a decade), {minima} local minim(a) and "
        f"{len(aliased)} narrow dip(s) where the contact mode aliases to z = -1 or +1 (those "
        f"within {_ZOOM_REACH:g}x of the least) refined by two "
        f"rounds of 9-point zooms and a parabola's vertex in ln k_E, checked on a 25-point grid around the least (each single "
        f"bound certified to {BOUND_RTOL:g}); a dip narrower than the grid step "
        f"({math.log10(grid[1] / grid[0]):.3g} decades) away from the minima could be missed"
    )
    if bound.refused:
        method += (
            f"; at {len(bound.refused)} k_E the single bound was refused by its certification "
            "and found from the loop's own poles (Brent, 1e-10)"
        )
    return dict(
        k_f=f_star,
        k_E_worst=k_w,
        omega=b.omega,
        reason=_mode_text(b.omega, loop.T),
        stable_at_zero=True,
        unstable_k_E=None,
        method=method,
    )


#: Half-width (relative) and points of the windows of ``k_E`` searched around each barrier where
#: the contact mode ``sqrt((k_s + k_E)/m_e)`` is a multiple of ``pi/T``.
_ALIAS_WIDTH, _ALIAS_POINTS = 0.1, 81


def _aliasing_brackets(loop, bound, lo: float, hi: float) -> list:
    """Brackets ``(a, b)`` of ``k_E`` around the narrow dips of the sampled bound where the
    contact mode aliases onto the real axis.

    The contact mode ``sqrt((k_s + k_E)/m_e)`` is lightly damped (its sample-map eigenvalues
    near radius ``exp(-c_s T / (2 m_e))``); where ``w T`` is a multiple ``m pi`` its conjugate
    pair meets at ``z = -1`` (odd ``m``) or ``z = +1`` (even ``m``), the eigenvalues' sensitivity
    to ``g`` is large, and the bound dips over a few per cent of ``k_E``, narrower than the
    grid's step. Around each such ``k_m = m_e (m pi/T)^2 - k_s`` in the range, the real-axis
    crossings ``g = -det(I -+ M0) / (det(I -+ M(1)) - det(I -+ M0))`` (``M(g)`` is affine in
    ``g``, so these determinants are) on :data:`_ALIAS_POINTS` log-spaced ``k_E`` within
    ``(1 -+ _ALIAS_WIDTH) k_m``; each local minimum of ``g / k_E`` gives a bracket of two of its
    steps for :func:`_zoom`. Only for the stacked forward-rectangle loop (``bound.maps``)."""
    maps = bound.maps
    if maps is None:
        return []
    plant = loop.plant
    top = math.sqrt((plant.k_s + hi * (1 + _ALIAS_WIDTH)) / plant.m_e) * loop.T / math.pi
    out = []
    for m in range(1, int(top) + 1):
        k_m = plant.m_e * (m * math.pi / loop.T) ** 2 - plant.k_s
        a, b = max(lo, k_m * (1 - _ALIAS_WIDTH)), min(hi, k_m * (1 + _ALIAS_WIDTH))
        if not a < b:
            continue
        ks = np.geomspace(a, b, _ALIAS_POINTS)
        M0, dM = maps(ks)
        eye = np.eye(M0.shape[-1])
        sign = 1.0 if m % 2 else -1.0  # z = -1: det(I + M); z = +1: det(I - M)
        d0 = np.linalg.det(eye + sign * M0)
        d1 = np.linalg.det(eye + sign * (M0 + dM))
        with np.errstate(divide="ignore", invalid="ignore"):
            g = -d0 / (d1 - d0)
        f = np.where(np.isfinite(g) & (g > 0.0), g / ks, np.inf)
        for i in range(len(ks)):
            if not math.isfinite(f[i]):
                continue
            left = f[i - 1] if i > 0 else math.inf
            right = f[i + 1] if i < len(ks) - 1 else math.inf
            if f[i] <= left and f[i] <= right:
                out.append((ks[max(i - 1, 0)], ks[min(i + 1, len(ks) - 1)]))
    return out


#: Points of each bracket in a zoom round, and the rounds: each round keeps the two steps around
#: its least point, so the bracket shrinks 4-fold a round (to 1/16 of the grid's two steps in
#: two rounds, about 5e-3 of a decade), then one point at the vertex of the parabola through
#: the least three (in ``ln k_E``).
_ZOOM_POINTS, _ZOOM_ROUNDS = 9, 2

#: A bracket is zoomed only if its value is within this factor of the least value found.
_ZOOM_REACH = 1.2


def _zoom(bound, brackets):
    """``[(k_f, k_E), ...]``: the least single bound found in each ``(a, b)`` bracket of ``k_E``
    by rounds of :data:`_ZOOM_POINTS` log-spaced points, then the vertex of the parabola through
    the last round's least three, every bracket's points of a round in one stack
    (``bound.many``). At a smooth minimum the vertex is within about 1e-4 of a decade of the
    least, so ``k_f`` is above it by parts in 1e8 of the curvature, below the stated rtol."""
    out = []
    live = [(math.log(a), math.log(b)) for a, b in brackets]
    last = []
    for _ in range(_ZOOM_ROUNDS):
        grids = [np.linspace(a, b, _ZOOM_POINTS) for a, b in live]
        singles = bound.many(np.exp(np.concatenate(grids))) if grids else []
        values = np.array([b.k_f_max for b in singles]).reshape(len(live), _ZOOM_POINTS)
        live, last = [], []
        for xs, vs in zip(grids, values):
            i = int(np.argmin(vs))
            out.append((float(vs[i]), float(math.exp(xs[i]))))
            j = min(max(i, 1), _ZOOM_POINTS - 2)
            live.append((xs[j - 1], xs[j + 1]))
            last.append((xs[j - 1 : j + 2], vs[j - 1 : j + 2]))
    vertices = []
    for xs, vs in last:
        h = xs[1] - xs[0]
        curve = vs[0] - 2.0 * vs[1] + vs[2]
        if np.all(np.isfinite(vs)) and curve > 0.0:  # the vertex, kept inside the bracket
            vertices.append(min(max(xs[1] + 0.5 * h * (vs[0] - vs[2]) / curve, xs[0]), xs[2]))
    if vertices:
        ks = np.exp(np.array(vertices))
        out += [(b.k_f_max, float(k)) for b, k in zip(bound.many(ks), ks)]
    return out


def _margin_bounds(loop, pm: float, gm: float):
    """``bound`` for :func:`_zoom`: :func:`margin_gain_bound` of ``loop`` at ``k_E = k``
    (cached), as a :class:`_Single` (``k_f_max`` the margin-limited ``k_f``); ``bound.limits``
    maps each ``k_E`` to what limits it there."""
    at, limits = {}, {}

    def one(k):
        k = float(k)
        if k not in at:
            m = margin_gain_bound(replace(loop, k_E=k, k_f=0.0), phase_margin=pm, gain_margin=gm)
            at[k] = _Single(m.k_f, bool(m.bound.stable_at_zero), m.omega)
            limits[k] = m.limit
        return at[k]

    one.many = lambda ks: [one(k) for k in np.atleast_1d(ks)]
    one.limits = limits
    one.maps = None
    return one


def _with_margins(loop, lo: float, hi: float, pm: float, gm: float) -> dict:
    """The least margin-limited ``k_f`` over ``[lo, hi]`` (see :func:`loop_robust_bound`)."""
    bound = _margin_bounds(loop, pm, gm)
    grid = _log_grid(lo, hi)
    n = len(grid)
    singles = bound.many(grid)
    values = np.array([b.k_f_max for b in singles])
    stable = np.array([b.stable_at_zero for b in singles])
    stability = _single_bounds(loop, lo, hi) if n > 1 else _single_bounds(loop)
    if not stable.all():
        out = _sampled_unstable(grid, stable, stability)
        out["method"] += f" (margins asked for: phase {pm:g} deg, gain x{gm:g})"
        return out
    aliased = []
    if loop.T is not None and n > 1:  # where the stability bound dips, a window of +-3 %
        for a, b in _aliasing_brackets(loop, stability, lo, hi):
            mid = math.sqrt(a * b)
            aliased.append((max(lo, 0.97 * mid), min(hi, 1.03 * mid)))
    f_star, k_w, minima = _least_over(bound, grid, values, aliased, 0.0)
    b = bound(k_w)
    limit = bound.limits[float(k_w)]
    reason = f"limited by the {limit} at k_E_worst (w = {b.omega:.6g} rad/s)"
    method = (
        f"margin_gain_bound on a {n}-point log grid of k_E over [{lo:g}, {hi:g}] N/m "
        f"({SAMPLED_GRID_PER_DECADE} a decade), {minima} local minim(a) and "
        f"{len(aliased)} window(s) where the contact mode aliases (those within "
        f"{_ZOOM_REACH:g}x of the least) zoomed (two rounds of 9 "
        "points and a parabola's vertex in ln k_E), checked on a 25-point grid around the least; "
        "a dip narrower than the grid step away from those could be missed"
    )
    return dict(
        k_f=f_star,
        k_E_worst=k_w,
        omega=b.omega,
        reason=reason,
        stable_at_zero=True,
        unstable_k_E=None,
        method=method,
    )


def _sampled_unstable(grid, stable, bound):
    """``Go`` unstable on part of the grid: each unstable stretch of grid points, its ends
    refined by bisection on ``Go``'s verdict (to 1e-9 relative)."""

    def edge(k_good, k_bad):
        for _ in range(80):
            mid = math.sqrt(k_good * k_bad)
            if bound(mid).stable_at_zero:
                k_good = mid
            else:
                k_bad = mid
            if abs(k_bad / k_good - 1) < 1e-9:
                break
        return k_bad

    n = len(grid)
    bad = ~stable
    pieces = []
    i = 0
    while i < n:
        if not bad[i]:
            i += 1
            continue
        j = i
        while j + 1 < n and bad[j + 1]:
            j += 1
        a = grid[i] if i == 0 else edge(grid[i - 1], grid[i])
        b = grid[j] if j == n - 1 else edge(grid[j + 1], grid[j])
        pieces.append((a, b))
        i = j + 1
    worst = grid[int(np.flatnonzero(bad)[0])]
    out = _unstable_result(pieces, worst)
    out["method"] = (
        f"sampled: Go's verdict on a {n}-point log grid of k_E, each unstable stretch's ends "
        "refined by bisection to 1e-9 relative (a stable or unstable stretch narrower than the "
        "grid step could be missed)"
    )
    return out


def _contact_mode_k_E(loop) -> float:
    """The ``k_E`` (N/m) where the contact mode ``sqrt((k_s + k_E)/m_e)`` reaches ``pi/T``."""
    plant = loop.plant
    return plant.m_e * (math.pi / loop.T) ** 2 - plant.k_s


# ----------------------------------------------------------------------------- public
def loop_robust_bound(
    loop, k_E, *, rtol: float = ROBUST_RTOL, phase_margin: float = 0.0, gain_margin: float = 1.0
) -> RobustBound:
    """The largest ``k_f`` (m/N) for which ``loop`` in contact is stable for every ``k_E`` in ``[lo, hi]``.

    The loop's own ``k_E`` and ``k_f`` are ignored; everything else (controller, sensor,
    ``k_i``, observer, parts, ``T``, integrator, delay) is kept. The answer is the least single
    bound ``min k_f_max(k_E)`` (:meth:`forcepos.Loop.gain_bound`) over the range, with the
    ``k_E`` where it is reached.

    Continuous time (``T=None``), exact:

    1. ``P(s; k_E)`` and ``M(s; k_E) = k_E N(s; k_E)`` of the contact polynomial
       ``p = P + k_f M`` are found affine in ``k_E`` (checked at two further ``k_E``; otherwise
       ``ValueError``).
    2. ``Go`` over the range: stable at ``lo`` (its exact single bound's verdict), and it can
       change only at the ``k_E`` where ``P(jw; k_E)`` has an axis root: the real roots of the
       polynomial ``Im(A(jw) conj B(jw))`` (and ``s = 0``). If it is unstable anywhere,
       ``k_f = 0.0`` and the reason says where.
    3. The boundary of the stable region is ``p(jw) = 0``; for each ``w`` the imaginary part
       gives a real quadratic in ``k_E`` and the real part then ``k_f``. Candidates for the least
       ``k_f > 0`` with ``k_E`` in the range: the exact single bounds at ``lo`` and ``hi``; the
       curve's folds (the quadratic's discriminant, a polynomial in ``w``, at its real roots);
       and the interior minima of ``k_f(w)`` along each branch on a 4000-point log grid of
       ``w`` up to a root bound (Fujiwara), refined by bounded Brent (1e-12 in ``log w``). (The
       ``w = 0`` line ``k_f = -P(0)/M(0)`` is monotone in ``k_E``: its least value is at an
       edge.)
    4. Certified: at ``k_f (1 - rtol)`` the loop is stable for every ``k_E`` of the range. The
       fixed-``k_f`` line ``p = alpha + k_E beta`` crosses the boundary only at the real roots
       ``w`` of ``Im(alpha(jw) conj beta(jw))``; a crossing found is a barrier with a lower
       single bound, which joins the candidates (refined by Brent in ``k_E``) and the test is
       repeated. The edges ``k_E = lo, hi`` are the exact single bounds; a closed island of
       instability inside the rectangle would contain a fold, which is a candidate. At
       ``k_f (1 + rtol)`` the loop is unstable at ``k_E_worst`` (its single bound there).

    Sampled (``T`` given): ``k_E`` enters a matrix exponential, so nothing is affine. The
    single bounds on a log grid (:data:`SAMPLED_GRID_PER_DECADE` a decade, at least 16 points,
    both ends included); each local minimum refined by two rounds of 9-point zooming grids
    and the vertex of a parabola (:func:`_zoom`; the bracket 4 times narrower a round);
    checked on a 25-point grid over the two grid steps around the least (a lower value there is
    refined again). What is checked: the single bound (itself certified to
    :data:`~forcepos.envelope.BOUND_RTOL`) at every grid point and the finer points; between
    grid points away from the minima a dip narrower than the grid step could be missed
    (:attr:`RobustBound.method` says the step). ``Go``'s stability is read at the grid points,
    an unstable stretch's ends refined by bisection. The contact mode
    ``sqrt((k_s + k_E)/m_e)`` reaching ``pi/T`` at or below ``hi`` is flagged in the reason.
    With the forward-rectangle integrator over a range at least a factor 2 wide, each grid or
    zoom round is one stack (:func:`_single_bounds`: every sample matrix from one stacked
    exponential, the bounds by :func:`~forcepos.analysis.stacked.sampled_bounds`), about 10 ms
    for three decades; with ``integrator="analog"`` each single bound is itself a scan
    (seconds), so the search takes minutes.

    Parameters
    ----------
    loop : Loop
        The loop (:class:`forcepos.Loop`).
    k_E : tuple of float
        ``(lo, hi)``: the range of barrier stiffness (N/m), ``0 < lo <= hi <= 1e10``;
        ``lo == hi`` gives the single bound.
    rtol : float
        The relative tolerance to certify to (dimensionless), default :data:`ROBUST_RTOL`.
    phase_margin : float
        Phase margin (degrees, ``0 <= phase_margin < 90``) to keep on every barrier of the
        range: the answer is then the least over the range of
        :func:`~forcepos.analysis.margins.margin_gain_bound`, found on a log grid of ``k_E``
        (:data:`SAMPLED_GRID_PER_DECADE` a decade), each local minimum and (sampled) each dip
        where the contact mode aliases zoomed (two rounds of 9 points and a parabola's vertex),
        checked on a 25-point grid around the least; between grid points a dip narrower than the
        grid step could be missed (:attr:`RobustBound.method`).
    gain_margin : float
        Gain margin (a factor >= 1 on the loop gain) to keep likewise.

    Returns
    -------
    RobustBound

    Raises
    ------
    ValueError
        For a bad range (naming the argument, the value and what is allowed), or a continuous
        loop whose polynomials are not affine in ``k_E``.
    """
    lo, hi = check_k_E_range(k_E)
    rtol = check_real("rtol", rtol)
    if not 0.0 < rtol < 0.1:
        raise ValueError(f"rtol must lie in (0, 0.1); got {rtol!r}")
    pm, gm = check_margins(phase_margin, gain_margin)
    T = loop.T
    if pm or gm != 1.0:
        fields = _with_margins(loop, lo, hi, pm, gm)
    elif lo == hi:
        b = replace(loop, k_E=lo, k_f=0.0).gain_bound()
        if b.stable_at_zero:
            fields = dict(
                k_f=b.k_f_max,
                k_E_worst=lo,
                omega=b.omega,
                reason=_mode_text(b.omega, T),
                stable_at_zero=True,
                unstable_k_E=None,
                method=f"one barrier: the single bound ({b.method})",
            )
        else:
            fields = _unstable_result([(lo, lo)], lo)
            fields["method"] = "one barrier: the single bound"
        rtol = b.rtol
    elif T is None:
        fields = _continuous(loop, lo, hi, rtol)
    else:
        fields = _sampled(loop, lo, hi, rtol)
    mode_k = None
    if T is not None:
        k_pi = _contact_mode_k_E(loop)
        if k_pi <= hi:
            mode_k = max(k_pi, 0.0)
            where = (
                f"reaches pi/T = {math.pi / T:.6g} rad/s at k_E = {k_pi:.6g} N/m, inside the range"
                if k_pi >= lo
                else f"is above pi/T = {math.pi / T:.6g} rad/s on the whole range"
            )
            fields["reason"] += f"; the contact mode sqrt((k_s + k_E)/m_e) {where}"
    for name in ("k_f", "k_E_worst", "omega"):
        fields[name] = float(fields[name])
    if fields["unstable_k_E"] is not None:
        fields["unstable_k_E"] = tuple(float(x) for x in fields["unstable_k_E"])
    return RobustBound(
        k_E_range=(lo, hi),
        T=T,
        contact_mode_k_E=mode_k,
        rtol=float(rtol),
        phase_margin=pm,
        gain_margin=gm,
        **fields,
    )


def loop_stable_region(loop, k_E, *, points: int = 200) -> StableRegion:
    """The stable force gains of ``loop`` in contact for each ``k_E`` of a log grid over ``[lo, hi]``.

    Each ``k_E`` gets its exact stable intervals in ``g = k_f k_E``
    (:attr:`forcepos.ForceGainBound.intervals`), so the curves are exact at the grid points
    (lines drawn between them are not). A point whose single bound rounding cannot certify
    (:class:`~forcepos.analysis.bounds.BoundPrecisionError`) is left ``nan``.

    Parameters
    ----------
    loop : Loop
        The loop (its ``k_E`` and ``k_f`` are ignored).
    k_E : tuple of float
        ``(lo, hi)``: the range of barrier stiffness (N/m), ``0 < lo <= hi``.
    points : int
        Number of ``k_E`` (log-spaced, both ends included), >= 2 (1 when ``lo == hi``).

    Returns
    -------
    StableRegion
    """
    lo, hi = check_k_E_range(k_E)
    points = check_integer("points", points, minimum=1 if lo == hi else 2)
    grid = np.geomspace(lo, hi, points) if lo < hi else np.array([lo])
    grid[0], grid[-1] = lo, hi
    intervals = []
    for k in grid:
        try:
            intervals.append(replace(loop, k_E=k, k_f=0.0).gain_bound().intervals)
        except BoundPrecisionError:  # a point rounding cannot certify: left out (nan)
            intervals.append(None)
    m = max([1] + [len(iv) for iv in intervals if iv is not None])
    g_lower = np.full((len(grid), m), np.nan)
    g_upper = np.full((len(grid), m), np.nan)
    for i, iv in enumerate(intervals):
        for j, (a, b) in enumerate(iv or ()):
            g_lower[i, j], g_upper[i, j] = float(a), float(b)
    return StableRegion(
        k_E=grid,
        lower=g_lower / grid[:, None],
        upper=g_upper / grid[:, None],
        g_lower=g_lower,
        g_upper=g_upper,
        certified=np.array([iv is not None for iv in intervals]),
        T=loop.T,
    )

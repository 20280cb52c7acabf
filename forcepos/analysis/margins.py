"""Gain and phase margins of the force loop ``k_f k_E Go``: its open-loop frequency response, continuous and sampled."""

from __future__ import annotations

import cmath
import math
from dataclasses import dataclass, replace

import numpy as np

from .._checks import check_array_finite, check_real
from .._poly import padd, pmul, psub, strip
from ..options import check_loop
from .bounds import ForceGainBound, loop_gain_bound
from .crossings import tustin_polynomial
from .roots import jw_poly, poly_roots
from .verdict import period_text

__all__ = [
    "OpenLoop",
    "open_loop",
    "LoopMargins",
    "loop_margins",
    "FrequencyResponse",
    "loop_frequency_response",
    "rank_one_factors",
    "default_frequencies",
    "sampling_phase_lag",
    "MarginBound",
    "check_margins",
    "margin_gain_bound",
]


def rank_one_factors(M0: np.ndarray, M1: np.ndarray):
    """``(b, c)`` with ``M0 - M1 = b c^T``, for the sampled loop's ``M(g) = M0 - g b c^T``.

    ``k_f`` enters the forward-rectangle controller's jump once (the integral's update), so
    ``M1 - M0`` has rank one (:meth:`forcepos.loop.Loop.sample_matrices_in_g`). ``b`` is the
    column of ``M0 - M1`` through its largest entry, ``c`` that entry's row divided by it;
    a difference that is not rank one to rounding is refused (ValueError).

    Parameters
    ----------
    M0 : array_like, shape (n, n)
        The sample-to-sample matrix at ``g = 0``.
    M1 : array_like, shape (n, n)
        The one at ``g = 1``.
    """
    D = np.asarray(M0, dtype=float) - np.asarray(M1, dtype=float)
    i, j = np.unravel_index(np.argmax(np.abs(D)), D.shape)
    if D[i, j] == 0.0:
        raise ValueError("M1 = M0: g does not enter the sample-to-sample matrix")
    b, c = D[:, j].copy(), D[i, :] / D[i, j]
    if np.max(np.abs(D - np.outer(b, c))) > 1e-12 * np.max(np.abs(D)):
        raise ValueError("M1 - M0 is not rank one: the loop cannot be cut at k_f into L(z)")
    return b, c


@dataclass(frozen=True, eq=False)
class OpenLoop:
    """The force loop cut at ``k_f``: ``1 + g G(.)`` is the characteristic equation, ``g = k_f k_E``.

    Continuous time (``T is None``): ``G(s) = N(s)/P(s)``, the exact polynomials of the loop in
    contact (:meth:`forcepos.loop.Loop.polynomials`; ``Go`` itself for the report's ``H = k_f``).
    Sampled, forward-rectangle controller: ``M(g) = M0 - g b c^T`` (:func:`rank_one_factors`) and
    ``det(zI - M(g)) = det(zI - M0) (1 + g c^T (zI - M0)^-1 b)``, so
    ``G(z) = c^T (zI - M0)^-1 b``: the zero-order hold, the sampled state feedback and the
    forward sum are all in it.

    Attributes
    ----------
    g : float
        ``k_f k_E`` of the loop (dimensionless).
    T : float or None
        Sampling period (s), ``None`` for the continuous-time loop.
    P, N : ndarray or None
        Continuous time: the polynomials (highest power first).
    M0, b, c : ndarray or None
        Sampled: the matrix at ``g = 0`` and the rank-one factors.
    M1 : ndarray or None
        Sampled: ``M(1)`` (for the exact crossings).
    """

    g: float
    T: float | None
    P: np.ndarray | None = None
    N: np.ndarray | None = None
    M0: np.ndarray | None = None
    M1: np.ndarray | None = None
    b: np.ndarray | None = None
    c: np.ndarray | None = None

    def describe(self) -> str:
        """One line: the loop cut at ``k_f``, ``g = k_f k_E``, continuous (the degrees of
        ``P`` and ``N``) or sampled (the order of ``M0``, ``T`` in ms)."""
        if self.T is None:
            form = f"G(s) = N(s)/P(s), degrees {len(self.N) - 1}/{len(self.P) - 1}"
        else:
            form = f"G(z) = c^T (zI - M0)^-1 b, {len(self.M0)} states, T = {self.T * 1e3:.3g} ms"
        return f"force loop 1 + g G cut at k_f, g = k_f k_E = {self.g:.6g}: {form}"

    def per_unit_gain(self, omega) -> np.ndarray:
        """``G`` at ``s = j omega`` or ``z = exp(j omega T)`` (``omega`` in rad/s): ``L / g``.

        Parameters
        ----------
        omega : array_like
            Frequencies (rad/s).
        """
        w = np.asarray(omega, dtype=float)
        if self.T is None:
            s = 1j * w
            return np.polyval(self.N, s) / np.polyval(self.P, s)
        z = np.exp(1j * w * self.T)
        n = len(self.M0)
        A = z.reshape(-1, 1, 1) * np.eye(n) - self.M0  # zI - M0, one per frequency
        x = np.linalg.solve(A, np.broadcast_to(self.b, (z.size, n))[..., None])[..., 0]
        return (x @ self.c).reshape(w.shape)

    def __call__(self, omega) -> np.ndarray:
        """``L = g G`` at the frequencies ``omega`` (rad/s).

        Parameters
        ----------
        omega : array_like
            Frequencies (rad/s).
        """
        return self.g * self.per_unit_gain(omega)

    def _log_slope(self, w: float) -> float:
        """``d log|L| / d omega`` at ``omega = w`` (for Newton's method on ``|L| = 1``)."""
        return float(self._log_derivative(w).real)

    def _log_derivative(self, w: float) -> complex:
        """``d log G / d omega`` at ``omega = w`` (rad/s): real part the slope of ``log|G|``,
        imaginary part that of the phase of ``G`` (rad per rad/s)."""
        if self.T is None:
            s = 1j * w
            dN, dP = np.polyder(self.N), np.polyder(self.P)
            r = np.polyval(dN, s) / np.polyval(self.N, s) - np.polyval(dP, s) / np.polyval(
                self.P, s
            )
            return complex(1j * r)
        z = np.exp(1j * w * self.T)
        A = z * np.eye(len(self.M0)) - self.M0
        x = np.linalg.solve(A, self.b)
        G, dG = x @ self.c, -(np.linalg.solve(A, x) @ self.c)  # dG/dz = -c^T (zI - M0)^-2 b
        return complex(dG * 1j * self.T * z / G)

    def gain_crossovers(self) -> np.ndarray:
        """Every frequency ``omega > 0`` (rad/s; below ``pi/T`` sampled) where ``|L| = 1``, exact.

        ``|P(jw)|^2 - g^2 |N(jw)|^2`` is a real polynomial in ``w`` (in the Tustin variable
        ``nu = (2/T) tan(wT/2)`` for the sampled loop, from :func:`tustin_polynomial`); its
        positive real roots are refined by Newton's method on ``log|L(w)| = 0`` evaluated
        directly (rounding-level residual).
        """
        if self.g == 0.0:
            return np.empty(0)
        if self.T is None:
            Pw, Nw = jw_poly(self.P), jw_poly(self.N)
        else:
            Q0 = tustin_polynomial(self.M0, self.T)
            Pw, Nw = jw_poly(Q0), jw_poly(strip(tustin_polynomial(self.M1, self.T) - Q0))
        mag = padd(
            np.convolve(Pw, np.conj(Pw)).real, -(self.g**2) * np.convolve(Nw, np.conj(Nw)).real
        )
        mag = strip(np.where(np.abs(mag) <= 1e-15 * np.max(np.abs(mag)), 0.0, mag))
        out = []
        for r in poly_roots(mag) if mag.size > 1 else ():
            if abs(r.imag) > 1e-6 * max(1.0, abs(r)) or r.real <= 0:
                continue
            w = r.real if self.T is None else 2.0 / self.T * math.atan(r.real * self.T / 2.0)
            w = self._polish(w)
            if w is not None and not any(abs(w - v) <= 1e-9 * w for v in out):
                out.append(w)
        return np.array(sorted(out))

    def _polish(self, w: float, steps: int = 20):
        for _ in range(steps):
            f = math.log(abs(complex(self(w))))
            slope = self._log_slope(w)
            if slope == 0.0 or not math.isfinite(slope):
                break
            step = f / slope
            w -= step
            if abs(step) <= 1e-15 * abs(w):
                break
        top = math.inf if self.T is None else math.pi / self.T
        if not (math.isfinite(w) and 0 < w <= top) or abs(abs(complex(self(w))) - 1.0) > 1e-9:
            return None
        return float(w)


def open_loop(loop) -> OpenLoop:
    """The :class:`OpenLoop` of a :class:`~forcepos.loop.Loop` in contact, at its own ``g = k_f k_E``.

    Sampled loops need the forward-rectangle controller: with an analog integrator ``g`` enters
    the matrix exponential and the loop is not ``1 + g G(z)`` (ValueError).

    Parameters
    ----------
    loop : Loop
        The loop in contact: continuous, or sampled with ``integrator="forward"``.
    """
    check_loop(loop)
    g = loop.k_f * loop.k_E
    if loop.T is None:
        poly = loop.polynomials()
        return OpenLoop(g=g, T=None, P=poly.P, N=poly.N)
    if loop.integrator != "forward":
        raise ValueError(
            f"the open loop of the sampled loop needs integrator='forward' (M(g) affine in g); "
            f"got integrator={loop.integrator!r}"
        )
    M0, M1 = loop.sample_matrices_in_g()
    b, c = rank_one_factors(M0, M1)
    return OpenLoop(g=g, T=loop.T, M0=M0, M1=M1, b=b, c=c)


@dataclass(frozen=True)
class LoopMargins:
    """Gain and phase margins of the force loop at ``g = k_f k_E``, continuous or sampled.

    Attributes
    ----------
    g : float
        ``k_f k_E`` (dimensionless).
    gain_margin : float
        Factor by which ``k_f`` may grow before the loop in contact goes unstable:
        ``bound.g_max / g``, exact (the phase crossover is where the locus crosses the stability
        boundary). Below 1: the loop is unstable and ``k_f`` must shrink by that factor. ``inf``
        for ``g = 0`` or an unbounded loop; 0 when ``Go`` is unstable already at ``g = 0``.
    phase_crossover : float
        Frequency (rad/s) where ``L`` crosses the negative real axis at the bound: the crossing
        frequency of ``bound`` (``nan`` when there is none).
    phase_margin : float
        ``angle(-L)`` (degrees, in (-180, 180]) at the gain crossover with the smallest margin:
        how much phase lag the loop tolerates (negative: unstable). ``inf`` without a crossover.
    gain_crossover : float
        That crossover's frequency (rad/s), ``nan`` without one.
    crossovers : tuple of (float, float)
        Every gain crossover ``(omega, phase margin)``, by frequency.
    bound : ForceGainBound
        The exact bound of this loop (continuous or sampled).
    T : float or None
        Sampling period (s), ``None`` for the continuous-time loop.
    """

    g: float
    gain_margin: float
    phase_crossover: float
    phase_margin: float
    gain_crossover: float
    crossovers: tuple
    bound: ForceGainBound
    T: float | None

    @property
    def gain_margin_db(self) -> float:
        """The gain margin in dB, ``20 log10(gain_margin)``."""
        if self.gain_margin == 0.0:
            return -math.inf
        return 20.0 * math.log10(self.gain_margin)

    def describe(self) -> str:
        """One line, e.g. ``gain margin 1.021 (0.18 dB) at 12.06 rad/s, phase margin 0.20 deg at 11.94 rad/s``."""
        where = period_text(self.T)
        gm = f"gain margin {self.gain_margin:.4g} ({self.gain_margin_db:+.2f} dB)"
        if math.isfinite(self.phase_crossover):
            gm += f" at {self.phase_crossover:.4g} rad/s"
        pm = "no gain crossover"
        if math.isfinite(self.phase_margin):
            pm = f"phase margin {self.phase_margin:.3g} deg at {self.gain_crossover:.4g} rad/s"
        return f"k_f k_E = {self.g:.6g} ({where}): {gm}, {pm}"


def loop_margins(loop, *, bound: ForceGainBound | None = None) -> LoopMargins:
    """The :class:`LoopMargins` of a :class:`~forcepos.loop.Loop` in contact at its ``k_f``.

    Parameters
    ----------
    loop : Loop
        Continuous time, or sampled with ``integrator="forward"`` (see :func:`open_loop`).
    bound : ForceGainBound, optional
        :func:`forcepos.analysis.loop_gain_bound` of the loop, if already computed.
    """
    check_loop(loop)
    ol = open_loop(loop)
    if bound is None:
        bound = loop_gain_bound(loop)
    g = ol.g
    if g == 0.0:
        gm = math.inf
    else:
        gm = bound.g_max / g if bound.stable_at_zero else 0.0
    omegas = ol.gain_crossovers()
    pms = [float(np.angle(-complex(ol(w)), deg=True)) for w in omegas]
    crossovers = tuple(zip(map(float, omegas), pms))
    if crossovers:
        wc, pm = min(crossovers, key=lambda c: abs(c[1]))
    else:
        wc, pm = math.nan, math.inf
    return LoopMargins(
        g=float(g),
        gain_margin=float(gm),
        phase_crossover=float(bound.omega),
        phase_margin=float(pm),
        gain_crossover=float(wc),
        crossovers=crossovers,
        bound=bound,
        T=loop.T,
    )


def default_frequencies(T: float | None = None, n: int = 2000) -> np.ndarray:
    """Frequencies (rad/s) for a Bode plot of the force loop: 1e-3 to 1e4 rad/s, or to ``pi/T``.

    Parameters
    ----------
    T : float or None
        Sampling period (s): the frequencies end at ``pi/T``; ``None``: at 1e4 rad/s.
    n : int
        Number of frequencies, log-spaced from 1e-3 rad/s.
    """
    top = 1e4 if T is None else math.pi / T
    return np.geomspace(1e-3, top, n)


@dataclass(frozen=True, eq=False)
class FrequencyResponse:
    """The open-loop frequency response ``L = k_f k_E G`` of the force loop, with its margins.

    Attributes
    ----------
    omega : ndarray
        Frequencies (rad/s), increasing (to ``pi/T`` for a sampled loop).
    response : ndarray of complex
        ``L(j omega)`` or ``L(exp(j omega T))``.
    margins : LoopMargins
    T : float or None
        Sampling period (s) or ``None``.
    """

    omega: np.ndarray
    response: np.ndarray
    margins: LoopMargins
    T: float | None

    @property
    def magnitude_db(self) -> np.ndarray:
        """``20 log10 |L|`` (dB)."""
        return 20.0 * np.log10(np.abs(self.response))

    @property
    def phase_deg(self) -> np.ndarray:
        """The phase of ``L`` (degrees), unwrapped from its low-frequency value near 0 deg."""
        return np.degrees(np.unwrap(np.angle(self.response)))

    def describe(self) -> str:
        """Two lines: the frequencies (rad/s) and the range of ``|L|`` (dB), then the margins
        (:meth:`LoopMargins.describe`)."""
        db = self.magnitude_db
        return (
            f"open loop k_f k_E G at {len(self.omega)} frequencies from {self.omega[0]:.4g} to "
            f"{self.omega[-1]:.4g} rad/s: |L| from {np.max(db):.4g} dB down to "
            f"{np.min(db):.4g} dB\n{self.margins.describe()}"
        )


def loop_frequency_response(loop, omega=None) -> FrequencyResponse:
    """The open-loop response of a loop's force loop on ``omega`` (rad/s), with its margins.

    ``omega`` defaults to :func:`default_frequencies`; the gain and phase crossovers are
    inserted, so the curves pass through the margins' points.

    Parameters
    ----------
    loop : Loop
        The loop in contact at its ``k_f``: continuous, or sampled with ``integrator="forward"``.
    omega : array_like, optional
        Frequencies (rad/s); default :func:`default_frequencies`.
    """
    check_loop(loop)
    m = loop_margins(loop)
    omega = _frequencies(omega, loop.T)
    special = [w for w in (m.phase_crossover, *[c[0] for c in m.crossovers]) if math.isfinite(w)]
    omega = np.unique(np.concatenate([omega, special]))
    return FrequencyResponse(omega=omega, response=open_loop(loop)(omega), margins=m, T=loop.T)


def _frequencies(omega, T) -> np.ndarray:
    """``omega`` as a 1-D float array of frequencies > 0 (rad/s), or :func:`default_frequencies`
    of ``T`` when None; else a ValueError naming ``omega``."""
    if omega is None:
        return default_frequencies(T)
    w = np.atleast_1d(check_array_finite("omega", omega, what="finite frequencies (rad/s)"))
    if w.ndim != 1 or not np.all(w > 0.0):
        raise ValueError(
            f"omega must be a 1-D array of frequencies > 0 rad/s; got shape {w.shape}"
            + (f", holding {float(w[w <= 0.0].flat[0])!r}" if np.any(w <= 0.0) else "")
        )
    return w


def sampling_phase_lag(loop, omega=None):
    """The phase the sampling costs the force loop: ``angle(L_sampled / L_continuous)`` (degrees).

    ``loop`` is a sampled loop (forward-rectangle controller); the continuous one is the same
    loop with ``T=None``. Both open loops are evaluated at the same frequencies (rad/s, default
    :func:`default_frequencies` to ``pi/T``); negative values are a lag. The zero-order hold
    alone would lag by ``omega T / 2`` (rad); the forward sum and the sampled state feedback add
    to it.

    Parameters
    ----------
    loop : Loop
        A sampled loop with the forward-rectangle controller.
    omega : array_like, optional
        Frequencies (rad/s); default :func:`default_frequencies` to ``pi/T``.

    Returns
    -------
    omega : ndarray
        Frequencies (rad/s).
    lag : ndarray
        ``angle(L_sampled / L_continuous)`` (degrees).
    """
    check_loop(loop)
    if loop.T is None:
        raise ValueError("sampling_phase_lag needs a sampled loop: give a sampling period T")
    omega = _frequencies(omega, loop.T)
    sampled = open_loop(loop).per_unit_gain(omega)
    continuous = open_loop(replace(loop, T=None, delay=0)).per_unit_gain(omega)
    return omega, np.degrees(np.angle(sampled / continuous))


# ----------------------------------------------------------------------------- margin bound
@dataclass(frozen=True)
class MarginBound:
    """The largest ``k_f`` of the loop in contact that keeps a phase and a gain margin.

    See :func:`margin_gain_bound` for the definition.

    Attributes
    ----------
    k_f : float
        The largest force-feedback gain (m/N) that keeps both margins: ``g / k_E`` (``inf``
        when nothing limits it, 0 when the loop is unstable already at ``k_f = 0``).
    g : float
        ``k_f k_E`` (dimensionless): ``min(g_phase, bound.g_max / gain_margin)``.
    omega : float
        The frequency (rad/s) where the limit is reached: for the phase margin, where the
        rotated loop ``g exp(j psi) G`` reaches ``-1``; for the gain margin and the stability
        bound, the crossing frequency of :attr:`bound` (``nan`` when there is none, ``inf`` for
        a limit reached as ``omega -> inf``).
    limit : str
        What limits ``k_f``: ``"phase margin"``, ``"gain margin"``
        (``bound.g_max / gain_margin`` is the smaller) or ``"stability"`` (no margin asked for
        binds: the exact bound itself, or a loop unstable at ``k_f = 0``).
    phase_margin : float
        The phase margin asked for (degrees, ``0 <= phase_margin < 90``).
    gain_margin : float
        The gain margin asked for (a factor >= 1 on the loop gain).
    T : float or None
        Sampling period (s), ``None`` for the continuous-time loop.
    g_phase : float
        The phase-margin limit alone (dimensionless): the least ``|1/G(j omega)|`` over the
        frequencies whose rotation ``|psi(omega)| <= phase_margin`` (``inf`` if there is none);
        ``bound.g_max`` at ``phase_margin = 0``.
    bound : ForceGainBound
        The exact stability bound of the loop (:func:`forcepos.analysis.loop_gain_bound`).
    """

    k_f: float
    g: float
    omega: float
    limit: str
    phase_margin: float
    gain_margin: float
    T: float | None
    g_phase: float
    bound: ForceGainBound

    @property
    def gain_margin_db(self) -> float:
        """The gain margin asked for in dB, ``20 log10(gain_margin)``."""
        return 20.0 * math.log10(self.gain_margin)

    def describe(self) -> str:
        """One line, e.g. ``k_f <= 0.0123 m/N (g = 1230) for phase margin >= 45 deg and gain
        margin >= 2 (x2, 6.02 dB): limited by the phase margin at 8.12 rad/s (sampled, T = 10
        ms)``."""
        where = period_text(self.T)
        asked = (
            f"for phase margin >= {self.phase_margin:.3g} deg and gain margin >= "
            f"{self.gain_margin:.3g} (x{self.gain_margin:.3g}, {self.gain_margin_db:.3g} dB)"
        )
        if not self.bound.stable_at_zero:
            return (
                f"k_f = 0 m/N (g = 0) {asked}: the loop in contact is unstable already at "
                f"k_f = 0 ({where})"
            )
        if math.isinf(self.k_f):
            return f"k_f unbounded (g = inf) {asked}: no margin limits it ({where})"
        by = "stability (the exact bound)" if self.limit == "stability" else f"the {self.limit}"
        at = f" at {self.omega:.4g} rad/s" if not math.isnan(self.omega) else ""
        return (
            f"k_f <= {self.k_f:.4g} m/N (g = {self.g:.4g}) {asked}: limited by {by}{at} ({where})"
        )


def check_margins(phase_margin, gain_margin) -> tuple:
    """``(phase_margin, gain_margin)`` as floats, or ``ValueError`` naming the one outside its
    range: degrees with ``0 <= phase_margin < 90``, a finite factor ``gain_margin >= 1``.

    Parameters
    ----------
    phase_margin : float
        Degrees.
    gain_margin : float
        A factor on the loop gain (2 is 6.02 dB).
    """
    pm = _margin_argument(
        "phase_margin",
        phase_margin,
        lambda v: 0.0 <= v < 90.0,
        "in degrees, 0 <= phase_margin < 90",
    )
    gm = _margin_argument(
        "gain_margin", gain_margin, lambda v: v >= 1.0, "a finite factor >= 1 (2 is 6.02 dB)"
    )
    return pm, gm


def margin_gain_bound(loop, *, phase_margin: float = 0.0, gain_margin: float = 1.0) -> MarginBound:
    """The largest ``k_f`` (m/N) that keeps a phase margin and a gain margin, exactly.

    The largest ``k_f`` such that for every gain ``g' = k_f' k_E`` with ``0 < k_f' <= k_f``
    the loop in contact is stable, stays stable when its loop gain is multiplied by any factor
    up to ``gain_margin``, and stays stable under any rotation ``exp(j psi)`` of its loop gain
    with ``|psi| <= phase_margin``. With the open loop ``G`` of :class:`OpenLoop` (the
    characteristic equation ``1 + g G = 0``, ``g = k_f k_E``; continuous ``G(j omega) =
    N(j omega)/P(j omega)``, sampled the forward-rectangle ``G(exp(j omega T))``):

    - the gain-margin limit is ``g_max / gain_margin``, ``g_max`` the exact stability bound
      (:func:`~forcepos.analysis.loop_gain_bound`);
    - the phase-margin limit is ``g_phase``, the least ``|1/G(j omega)|`` over the
      frequencies ``omega >= 0`` (rad/s) whose rotation ``psi(omega) = arg(-1/G(j omega))`` (the
      one that puts the loop's crossing at ``-1``) has ``|psi| <= phase_margin``: a rotated
      loop ``g' exp(j psi) G`` reaches the stability boundary first there;
    - ``k_f = min(g_phase, g_max / gain_margin) / k_E`` (``g_phase <= g_max``: the crossings of
      the bound have ``psi = 0``).

    ``g_phase`` is computed from polynomials, not on a frequency grid. In the frequency
    variable ``x`` (``omega`` itself, or for the sampled loop the Tustin variable
    ``nu = (2/T) tan(omega T / 2)`` (rad/s), in which ``G`` is ``N(j nu)/P(j nu)`` with real
    ``P``, ``N`` from :func:`~forcepos.analysis.crossings.tustin_polynomial`, as in
    :meth:`OpenLoop.gain_crossovers`), the least is reached (a) at a stationary point of
    ``|P|^2 / |N|^2`` inside the band ``|psi| <= phase_margin`` (the positive real roots of
    ``(|P|^2)' |N|^2 - |P|^2 (|N|^2)'``, a real polynomial in ``x^2``), (b) on an edge of the
    band, ``psi = +-phase_margin`` (the positive real roots of
    ``Im(exp(-j psi0) (-P conj N)) = 0`` with ``Re(exp(-j psi0) (-P conj N)) > 0``), or (c) at
    ``omega = 0`` or ``omega -> inf`` (sampled: ``z = -1``, ``omega = pi/T``) if they are in
    the band. Each root is polished by Newton's method on ``G`` evaluated directly
    (:meth:`OpenLoop.per_unit_gain`) and the band is checked there; ``nu`` maps back to
    ``omega = (2/T) atan(nu T/2)``. With ``phase_margin = 0`` and ``gain_margin = 1`` the
    result is the stability bound ``g_max`` itself.

    Parameters
    ----------
    loop : Loop
        The loop in contact (its own ``k_f`` is ignored): continuous, or sampled with
        ``integrator="forward"`` (any delay, sensor, ``k_i`` or observer); with
        ``integrator="analog"`` ``G`` is not rational (ValueError).
    phase_margin : float
        The phase margin to keep (degrees), ``0 <= phase_margin < 90``.
    gain_margin : float
        The gain margin to keep: a finite factor >= 1 on the loop gain (2 is 6.02 dB).

    Returns
    -------
    MarginBound
        ``k_f`` (m/N), ``g = k_f k_E``, the frequency (rad/s) and the name of the limit. A loop
        unstable already at ``k_f = 0`` gives ``k_f = 0``, limit ``"stability"``.

    Raises
    ------
    ValueError
        For a ``phase_margin`` or ``gain_margin`` outside its range, or a sampled loop with
        ``integrator="analog"``.
    """
    check_loop(loop)
    pm, gm = check_margins(phase_margin, gain_margin)
    if loop.T is not None and loop.integrator != "forward":
        raise ValueError(
            "margin_gain_bound needs a continuous loop or a sampled one with "
            "integrator='forward' (with an analog integrator g enters the matrix exponential "
            f"and G(z) is not rational); got integrator={loop.integrator!r}"
        )
    bound = loop_gain_bound(loop)

    def result(g, omega, limit, g_phase):
        if loop.k_E == 0.0:
            k_f = math.inf if g > 0.0 else 0.0
        else:
            k_f = g / loop.k_E
        return MarginBound(
            k_f=float(k_f),
            g=float(g),
            omega=float(omega),
            limit=limit,
            phase_margin=pm,
            gain_margin=gm,
            T=loop.T,
            g_phase=float(g_phase),
            bound=bound,
        )

    if loop.k_E == 0.0 or not bound.stable_at_zero:  # no force loop, or nothing is stable
        g = bound.g_max if bound.stable_at_zero else 0.0
        return result(g, math.nan, "stability", g)
    ol = open_loop(loop)
    scale = 0.5 * bound.g_max if math.isfinite(bound.g_max) else 1.0
    g_phase, w_phase = _phase_limit(ol, math.radians(pm), scale)
    g_gain = bound.g_max / gm
    g = min(g_phase, g_gain)
    # the phase margin binds if its limit is below the other; a tie to rounding (a crossing of
    # the bound, psi = 0, reached as the band's least) is the bound's
    if pm > 0.0 and g_phase < g_gain * (1.0 - 1e-12):
        return result(g, w_phase, "phase margin", g_phase)
    if math.isinf(g):
        return result(g, math.nan, "stability", g_phase)
    return result(g, bound.omega, "gain margin" if gm > 1.0 else "stability", g_phase)


def _margin_argument(name: str, value, ok, allowed: str) -> float:
    """``value`` as a float if it is a finite real number with ``ok(value)``, else a ValueError
    naming ``name``, the value and what is ``allowed``."""
    try:
        v = check_real(name, value)
    except ValueError:
        v = None
    if v is None or not ok(v):
        text = repr(value)
        text = text if len(text) <= 60 else text[:57] + "..."
        raise ValueError(f"{name} must be {allowed}; got {text}")
    return float(v)


_EPS = float(np.finfo(float).eps)


def _jw_real_parts(p: np.ndarray):
    """``(re, im)``: the real polynomials (highest power first, in ``x``) with
    ``p(j x) = re(x) + j im(x)`` for real ``p``, exactly (no rounding of ``j^k``)."""
    p = np.asarray(p, dtype=float)
    k = np.arange(len(p) - 1, -1, -1) % 4
    return np.array([1.0, 0.0, -1.0, 0.0])[k] * p, np.array([0.0, 1.0, 0.0, -1.0])[k] * p


def _cleaned(poly: np.ndarray, size: np.ndarray) -> np.ndarray:
    """``poly`` with the coefficients below the rounding of the products that formed them
    (``size``: the same products of absolute values) set to 0, leading zeros dropped."""
    return strip(np.where(np.abs(poly) <= 16.0 * _EPS * size, 0.0, poly))


def _positive_real_roots(poly: np.ndarray) -> list:
    """The roots ``x > 0`` of a real polynomial (highest power first) that are real to
    ``1e-5`` relative (near-real pairs of a double root kept; each is checked afterwards)."""
    poly = strip(poly)
    if poly.size < 2 or not np.any(poly):
        return []
    r = poly_roots(poly)
    keep = (np.abs(r.imag) <= 1e-5 * np.abs(r)) & (r.real > 0.0)
    return sorted(float(x) for x in r.real[keep])


def _wrap(a: float) -> float:
    """An angle (rad) wrapped to ``(-pi, pi]``."""
    return math.pi - (math.pi - a) % (2.0 * math.pi)


def _phase_limit(ol: OpenLoop, psi0: float, scale: float):
    """``(g_phase, omega)``: the least ``|1/G|`` over the band ``|arg(-1/G)| <= psi0`` (rad)
    and where (rad/s); ``(inf, nan)`` when the band is empty. See :func:`margin_gain_bound`.

    ``scale``: the gain at which the sampled loop's ``N`` is formed,
    ``(Q(M0 - scale b c^T) - Q(M0)) / scale``, so that the difference keeps its digits near
    the bound (``Q`` the Tustin polynomial).
    """
    T = ol.T
    if T is None:
        P, N = strip(ol.P), strip(ol.N)
        top = math.inf

        def to_omega(x):
            return x

    else:
        Q0 = tustin_polynomial(ol.M0, T)
        Qs = tustin_polynomial(ol.M0 - scale * np.outer(ol.b, ol.c), T)
        P = strip(Q0)
        N = psub(Qs, Q0) / scale
        N = _cleaned(N, padd(np.abs(Qs), np.abs(Q0)) / scale)
        top = math.pi / T

        def to_omega(x):
            return 2.0 / T * math.atan(x * T / 2.0)

    def inverse(w: float) -> complex:  # -1/G at omega = w (inf at a zero of G)
        G = complex(ol.per_unit_gain(w))
        return -1.0 / G if G != 0.0 else complex(math.inf)

    tol = 1e-12
    best = [math.inf, math.nan]

    def consider(w: float, value: float | None = None):
        if value is None:
            if not (math.isfinite(w) and 0.0 < w < top):
                return
            with np.errstate(all="ignore"):
                inv = inverse(w)
            if not (cmath.isfinite(inv) and abs(cmath.phase(inv)) <= psi0 + tol):
                return
            value = abs(inv)
        if value < best[0]:
            best[0], best[1] = value, w

    Pr, Pi = _jw_real_parts(P)
    Nr, Ni = _jw_real_parts(N)
    aPr, aPi, aNr, aNi = map(np.abs, (Pr, Pi, Nr, Ni))
    # -P conj(N) = R + j I, R even and I odd in x
    R = -padd(pmul(Pr, Nr), pmul(Pi, Ni))
    R_size = padd(pmul(aPr, aNr), pmul(aPi, aNi))
    Im = psub(pmul(Pr, Ni), pmul(Pi, Nr))
    I_size = padd(pmul(aPr, aNi), pmul(aPi, aNr))

    # (a) stationary points of |P|^2/|N|^2 = a(v)/b(v), v = x^2: a'(v) b(v) - a(v) b'(v) = 0
    a = padd(pmul(Pr, Pr), pmul(Pi, Pi))[::2]
    b = padd(pmul(Nr, Nr), pmul(Ni, Ni))[::2]
    da, db = np.polyder(a), np.polyder(b)
    S = psub(pmul(da, b), pmul(a, db))
    S = _cleaned(S, padd(pmul(np.abs(da), np.abs(b)), pmul(np.abs(a), np.abs(db))))
    for v in _positive_real_roots(S):
        consider(_polish_stationary(ol, to_omega(math.sqrt(v)), top))

    # (b) the band's edges psi = +-psi0: Im(exp(-j t) (R + j I)) = cos(t) I - sin(t) R = 0
    for t in (psi0, -psi0) if psi0 > 0.0 else (0.0,):
        E = padd(math.cos(t) * Im, -math.sin(t) * R)
        E = _cleaned(E, padd(math.cos(t) * I_size, abs(math.sin(t)) * R_size))
        for x in _positive_real_roots(E):
            w = to_omega(x)
            with np.errstate(all="ignore"):
                inv = inverse(w)
            if not cmath.isfinite(inv) or abs(_wrap(cmath.phase(inv) - t)) > 0.5:
                continue  # the other branch, psi = t + pi: -1/G points away from the band
            consider(_polish_edge(ol, w, t, top))

    # (c) the ends: omega = 0, and omega -> inf (sampled: z = -1, omega = pi/T)
    with np.errstate(all="ignore"):
        inv0 = inverse(0.0)
    if cmath.isfinite(inv0) and abs(cmath.phase(inv0)) <= psi0 + tol:
        consider(0.0, abs(inv0))
    if T is not None:
        with np.errstate(all="ignore"):
            inv_top = inverse(top)
        if cmath.isfinite(inv_top) and abs(cmath.phase(inv_top)) <= psi0 + tol:
            consider(top, abs(inv_top))
    elif len(N) >= len(P):  # continuous, |1/G| finite (or 0) as omega -> inf
        lead = -(complex(Pr[0], Pi[0]) / complex(Nr[0], Ni[0]))
        lead_value = abs(lead) if len(N) == len(P) else 0.0
        if abs(cmath.phase(lead)) <= psi0 + tol:
            consider(math.inf, lead_value)
    return best[0], best[1]


def _polish_edge(ol: OpenLoop, w: float, target: float, top: float, steps: int = 12) -> float:
    """Newton's method on ``arg(-1/G(omega)) = target`` (rad) from ``omega = w`` (rad/s), on
    ``G`` evaluated directly; the polished frequency, or ``nan`` if it does not get there."""
    with np.errstate(all="ignore"):
        for _ in range(steps):
            f = _wrap(-cmath.phase(-complex(ol.per_unit_gain(w))) - target)  # arg(-1/G)
            slope = -ol._log_derivative(w).imag  # d arg(-1/G) / d omega
            if slope == 0.0 or not math.isfinite(slope):
                break
            step = f / slope
            if not (0.0 < w - step < top):
                break
            w -= step
            if abs(step) <= 1e-15 * w:
                break
        f = _wrap(-cmath.phase(-complex(ol.per_unit_gain(w))) - target)  # arg(-1/G)
    return w if abs(f) <= 1e-9 else math.nan


def _polish_stationary(ol: OpenLoop, w: float, top: float, steps: int = 8) -> float:
    """Secant steps on ``d log|G| / d omega = 0`` from ``omega = w`` (rad/s), on ``G``
    evaluated directly; the start if they do not improve on it."""
    start, f_start = w, abs(ol._log_slope(w))
    with np.errstate(all="ignore"):
        w0, w1 = w, w * (1.0 + 1e-7)
        f0, f1 = ol._log_slope(w0), ol._log_slope(w1)
        for _ in range(steps):
            if f1 == f0 or not (math.isfinite(f0) and math.isfinite(f1)):
                break
            w2 = w1 - f1 * (w1 - w0) / (f1 - f0)
            if not (0.0 < w2 < top):
                break
            w0, f0, w1, f1 = w1, f1, w2, ol._log_slope(w2)
            if abs(w1 - w0) <= 1e-15 * w1:
                break
    return w1 if math.isfinite(f1) and abs(f1) <= f_start else start

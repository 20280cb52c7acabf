"""Gain and phase margins of the force loop ``k_f k_E Go``: its open-loop frequency response, continuous and sampled."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from .._checks import check_array_finite
from .._poly import padd, strip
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
        if self.T is None:
            s = 1j * w
            dN, dP = np.polyder(self.N), np.polyder(self.P)
            r = np.polyval(dN, s) / np.polyval(self.N, s) - np.polyval(dP, s) / np.polyval(
                self.P, s
            )
            return float((1j * r).real)
        z = np.exp(1j * w * self.T)
        A = z * np.eye(len(self.M0)) - self.M0
        x = np.linalg.solve(A, self.b)
        G, dG = x @ self.c, -(np.linalg.solve(A, x) @ self.c)  # dG/dz = -c^T (zI - M0)^-2 b
        return float((dG * 1j * self.T * z / G).real)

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

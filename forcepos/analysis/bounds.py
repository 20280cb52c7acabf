"""Exact stability bounds of the force loop in ``g = k_f k_E``: continuous time and sampled (eqs. 16-18, the tables' "max k_f k_E")."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import brentq

from .._poly import horner, padd, pmul, strip
from .loops import analysis_loop
from .roots import jw_poly
from .verdict import loop_verdict

__all__ = [
    "ForceGainBound",
    "force_gain_bound",
    "loop_gain_bound",
    "max_force_gain",
    "axis_crossings",
    "unit_circle_crossings",
    "tustin_polynomial",
    "SCAN_RTOL",
]

#: Relative tolerance on ``k_f k_E`` of the one bound that has no closed form (sampled loop with
#: an analog integrator): a scan on a logarithmic grid brackets the crossing, Brent's method
#: refines it to this tolerance.
SCAN_RTOL = 1e-10


def axis_crossings(P: np.ndarray, N: np.ndarray):
    """All ``(g, omega)``, ``omega >= 0``, where ``P(s) + g N(s)`` has a root at ``s = j omega``.

    ``g = -P(j w)/N(j w)`` must be real, i.e. ``Im(P(j w) conj(N(j w))) = 0``: a real polynomial
    in ``w`` whose non-negative real roots are the candidate crossing frequencies. Its
    coefficients span many decades, so its roots are only good to about 1e-7; each candidate is
    then refined by Newton's method on ``P(j w) + g N(j w) = 0`` itself (two real equations in
    ``w`` and ``g``), which converges to rounding level. ``s = 0`` gives ``g = -P(0)/N(0)``.
    """
    Pw, Nw = jw_poly(P), jw_poly(N)
    im = pmul(Pw, np.conj(Nw)).imag
    im = strip(np.where(np.abs(im) <= 1e-15 * np.max(np.abs(im), initial=0), 0.0, im))
    out = []
    if im.size > 1:
        dP, dN = np.polyder(P), np.polyder(N)
        for w in np.roots(im):
            if abs(w.imag) <= 1e-6 * max(1.0, abs(w)) and w.real > 0:
                crossing = _newton_crossing(P, N, dP, dN, w.real)
                if crossing is not None:
                    out.append(crossing)
    N0 = np.polyval(N, 0.0)
    if N0 != 0:
        out.append((float(-np.polyval(P, 0.0) / N0), 0.0))
    return out


def _newton_crossing(P, N, dP, dN, w, steps=10):
    """Refine a crossing ``(g, w)`` of ``P(jw) + g N(jw) = 0``; ``None`` if it does not converge."""
    P, N, dP, dN = (list(map(float, c)) for c in (P, N, dP, dN))
    s = 1j * w
    Ns = horner(N, s)
    if Ns == 0:
        return None
    g = -(horner(P, s) / Ns).real
    for _ in range(steps):
        s = 1j * w
        Ns = horner(N, s)
        F = horner(P, s) + g * Ns
        dFdw = 1j * (horner(dP, s) + g * horner(dN, s))
        det = dFdw.real * Ns.imag - Ns.real * dFdw.imag
        if det == 0:
            break
        # Newton step for [Re F, Im F] = 0 in (w, g): J = [[Re dF/dw, Re N], [Im dF/dw, Im N]].
        dw = (F.real * Ns.imag - Ns.real * F.imag) / det
        dg = (dFdw.real * F.imag - F.real * dFdw.imag) / det
        w, g = w - dw, g - dg
        if abs(dw) <= 1e-14 * max(1.0, abs(w)) and abs(dg) <= 1e-14 * max(1.0, abs(g)):
            break
    s = 1j * w
    residual = abs(horner(P, s) + g * horner(N, s))
    size = abs(horner([abs(c) for c in P], abs(w))) + abs(g) * abs(
        horner([abs(c) for c in N], abs(w))
    )
    if not (math.isfinite(w) and math.isfinite(g)) or w < 0 or residual > 1e-8 * size:
        return None
    return float(g), float(w)


def unit_circle_crossings(M0: np.ndarray, M1: np.ndarray, T: float):
    """All ``(g, theta)`` where ``M(g) = M0 + g (M1 - M0)`` has an eigenvalue ``exp(j theta)``.

    ``M(g)`` is affine in ``g`` with a rank-one term, so ``det(zI - M(g))`` is affine in ``g``. The
    Tustin map ``z = (1 + wT/2)/(1 - wT/2)`` takes the unit circle to the imaginary axis of ``w``
    and gives ``det(zI - M) ~ Q(w) = det(I + M) det(wI - W)``, ``W = (2/T)(I + M)^-1 (M - I)``:
    again ``Q_0(w) + g (Q_1(w) - Q_0(w))``. The polynomials are built from the eigenvalues of
    ``W`` (close to the s-plane poles) rather than from those of ``M`` (clustered near ``z = 1``
    for small ``T``, where the z-domain coefficients lose every digit). ``z = -1`` (``w = inf``)
    is where ``det(I + M(g)) = 0``.
    """
    eye = np.eye(len(M0))
    Q0 = tustin_polynomial(M0, T)
    dQ = tustin_polynomial(M1, T) - Q0
    crossings = [(g, 2.0 * math.atan(nu * T / 2.0)) for g, nu in axis_crossings(Q0, dQ)]
    d0, d1 = np.linalg.det(eye + M0), np.linalg.det(eye + M1)
    if d1 != d0:
        crossings.append((float(-d0 / (d1 - d0)), math.pi))
    return crossings


def tustin_polynomial(M: np.ndarray, T: float) -> np.ndarray:
    """``Q(w) = det(I + M) det(wI - W)``, ``W = (2/T)(I + M)^-1 (M - I)``: ``det(zI - M)`` in ``w``.

    Under the Tustin map ``z = (1 + wT/2)/(1 - wT/2)``,
    ``det(zI - M) = (T/2)^n Q(w) / (1 - wT/2)^n``: the unit circle of ``z`` is the imaginary axis
    of ``w``. Built from the eigenvalues of ``W`` (see :func:`unit_circle_crossings`); highest
    power first.
    """
    eye = np.eye(len(M))
    W = np.linalg.solve(eye + M, M - eye) * (2.0 / T)
    return np.linalg.det(eye + M) * np.poly(W).real


@dataclass(frozen=True)
class ForceGainBound:
    """Stability bound of the force loop in ``g = k_f k_E`` (dimensionless), for one ``k_E``.

    Attributes
    ----------
    g_max : float
        The report's "max k_f k_E": the supremum of the stable interval that starts at
        ``g = 0``. ``inf`` if the loop is stable for every ``g >= 0``. **0.0 if the loop is
        already unstable at** ``g = 0`` (``Go`` itself unstable: a design that is fine in free
        motion can be unstable in contact); ``intervals`` then lists any stable windows away from
        zero.
    omega : float
        Crossing frequency at ``g_max`` (rad/s): where the critical poles cross the imaginary
        axis (continuous), or ``theta / T`` for the sampled loop's crossing of the unit circle at
        ``z = exp(j theta)``. ``nan`` when ``g_max`` is 0 or inf.
    stable_at_zero : bool
        Whether the loop is stable at ``g = 0`` (i.e. whether ``Go`` is).
    intervals : tuple of (float, float)
        All open intervals of ``g >= 0`` on which the loop is stable.
    k_E : float
        Barrier stiffness (N/m).
    T : float or None
        Sampling period (s), or ``None`` for the continuous-time loop.
    integrator : str or None
        The sampled controller's integrator (see :data:`INTEGRATORS`).
    method : str
        How the bound was found (exact crossing, or scan with :data:`SCAN_RTOL`).
    """

    g_max: float
    omega: float
    stable_at_zero: bool
    intervals: tuple
    k_E: float
    T: float | None = None
    integrator: str | None = None
    method: str = ""

    @property
    def k_f_max(self) -> float:
        """Largest stable ``k_f`` (m/N): ``g_max / k_E`` (inf for ``k_E = 0``)."""
        return self.g_max / self.k_E if self.k_E > 0 else math.inf

    def describe(self) -> str:
        """One line for a readout, e.g. ``max k_f k_E = 2041.34 (crossing at 12.06 rad/s)``."""
        where = "continuous" if self.T is None else f"sampled, T = {self.T * 1e3:.3g} ms"
        if not self.stable_at_zero:
            extra = ""
            if self.intervals:
                lo, hi = self.intervals[0]
                extra = f"; stable only for {lo:.4g} < k_f k_E < {hi:.4g}"
            return f"max k_f k_E = 0 ({where}): Go is unstable in contact already at k_f = 0{extra}"
        if math.isinf(self.g_max):
            return f"max k_f k_E = inf ({where}): stable for every k_f >= 0"
        return f"max k_f k_E = {self.g_max:.6g} ({where}; crossing at {self.omega:.4g} rad/s)"


def _intervals(cands, margin_fn):
    """Stable open intervals of ``g >= 0`` between sorted candidate crossings.

    ``margin_fn(g) < 0`` means stable. Neighbouring stable intervals are merged when the loop is
    clearly stable at the candidate between them (a spurious candidate, not a crossing).
    """
    pts = sorted({0.0, *[g for g in cands if g > 0 and math.isfinite(g)]})
    intervals = []
    for lo, hi in zip(pts, pts[1:] + [math.inf]):
        mid = 2.0 * lo + 1.0 if math.isinf(hi) else 0.5 * (lo + hi)
        if margin_fn(mid) < 0:
            if intervals and intervals[-1][1] == lo and margin_fn(lo) < -_CLEAR_MARGIN:
                intervals[-1] = (intervals[-1][0], hi)
            else:
                intervals.append((lo, hi))
    return tuple(intervals)


#: Margin (relative, on the largest real part or on 1 - spectral radius) below which a candidate
#: crossing is judged a real one rather than rounding noise.
_CLEAR_MARGIN = 1e-9


def _bound_from_crossings(crossings, margin_fn, k_E, T, integrator, method, to_omega):
    stable0 = margin_fn(0.0) < 0
    intervals = _intervals([g for g, _ in crossings], margin_fn)
    g_max, omega = 0.0, math.nan
    if stable0 and intervals and intervals[0][0] == 0.0:
        g_max = intervals[0][1]
        if math.isfinite(g_max):
            omega = to_omega(min(crossings, key=lambda c: abs(c[0] - g_max))[1])
    return ForceGainBound(
        g_max=float(g_max),
        omega=float(omega),
        stable_at_zero=bool(stable0),
        intervals=intervals,
        k_E=k_E,
        T=T,
        integrator=integrator,
        method=method,
    )


def force_gain_bound(
    ctl,
    k_E: float,
    *,
    T: float | None = None,
    integrator: str = "forward",
    **options,
) -> ForceGainBound:
    """Stability bound of the force loop ``H(s) = k_f`` in ``g = k_f k_E``, with its crossing frequency.

    - ``T=None`` (the report's tables): exact. The characteristic polynomial is
      ``P(s) + g N(s)``; the loop changes stability only where a root crosses the imaginary axis,
      at the real roots ``w`` of ``Im(P(jw) conj N(jw)) = 0`` with ``g = -P(jw)/N(jw)`` (and at
      ``s = 0``, ``g = -P(0)/N(0)``). Stability between crossings is checked from the roots.
    - ``T`` given, ``integrator="forward"``: exact. The sample-to-sample matrix is affine in
      ``g`` with a rank-one term, so its characteristic polynomial is again ``P(z) + g N(z)``; the
      bilinear map ``z = (1 + w)/(1 - w)`` takes the unit circle to the imaginary axis (plus
      ``z = -1``).
    - ``T`` given, ``integrator="analog"``: ``g`` enters the matrix exponential, so there is
      no closed form; a logarithmic scan of the spectral radius brackets the crossing and Brent's
      method refines it to ``SCAN_RTOL`` relative. A stable window narrower than the scan's step
      (0.5 % of ``g``) could be missed.

    Parameters
    ----------
    ctl : PositionController
    k_E : float
        Barrier stiffness (N/m), >= 0.
    T : float or None
        Sampling period (s), ``None`` for the continuous-time controller.
    integrator : {"forward", "analog"}
        Only with ``T``: how the controller integrates ``x_i - x_e`` (``"continuous"`` is
        accepted for ``"analog"``).
    **options
        The loop's further parts, :data:`forcepos.loop.LOOP_OPTIONS`: ``k_i`` (integral force
        gain, m/(N s)), ``actuator_lag`` (s), ``delay`` (whole samples); see
        :class:`forcepos.Loop`.

    Returns
    -------
    ForceGainBound
    """
    return loop_gain_bound(analysis_loop(ctl, k_E, T=T, integrator=integrator, **options))


def loop_gain_bound(loop) -> ForceGainBound:
    """:func:`force_gain_bound` of a :class:`~forcepos.loop.Loop` (its own ``k_f`` is ignored)."""
    k_E, T = loop.k_E, loop.T
    integrator = None if T is None else loop.integrator
    if k_E == 0.0:
        # No barrier, no contact force: the force loop is open whatever k_f (g = 0 always).
        v = loop_verdict(loop.with_gain(0.0))
        return ForceGainBound(
            g_max=math.inf if v.stable else 0.0,
            omega=math.nan,
            stable_at_zero=v.stable,
            intervals=((0.0, math.inf),) if v.stable else (),
            k_E=k_E,
            T=T,
            integrator=integrator,
            method="k_E = 0: no barrier, the force loop is open",
        )
    if T is None:
        poly = loop.polynomials()
        P, N = poly.P, poly.N

        def margin(g):
            r = np.roots(padd(P, g * N))
            return float(np.max(r.real)) / max(1.0, float(np.max(np.abs(r))))

        return _bound_from_crossings(
            axis_crossings(P, N),
            margin,
            k_E,
            None,
            None,
            "exact: imaginary-axis crossings of P(s) + g N(s)",
            lambda w: w,
        )

    def rho(g):
        return float(np.max(np.abs(np.linalg.eigvals(loop.sample_matrix_at(g)))))

    if loop.integrator == "forward":
        # M(g) = M0 + g (M1 - M0): affine in g with a rank-one term (g enters the jump once)
        M0, M1 = loop.sample_matrices_in_g()
        return _bound_from_crossings(
            unit_circle_crossings(M0, M1, T),
            lambda g: rho(g) - 1.0,
            k_E,
            T,
            integrator,
            "exact: unit-circle crossings of det(zI - M0 + g T e5 c^T) (Tustin map)",
            lambda theta: theta / T,
        )
    return _scan_bound(rho, loop)


def _scan_bound(rho, loop):
    """Bound of the sampled loop with an analog integrator: scan, then Brent to SCAN_RTOL."""
    T = loop.T
    g_cont = loop_gain_bound(replace(loop, T=None, integrator="forward", delay=0)).g_max
    hi = 10.0 * g_cont if math.isfinite(g_cont) and g_cont > 0 else 1e6
    grid = np.concatenate([[0.0], np.geomspace(hi * 1e-9, hi, int(np.log(1e9) / np.log1p(0.005)))])
    unstable = np.array([rho(g) >= 1.0 for g in grid])
    crossings = []
    for i in np.nonzero(unstable[1:] != unstable[:-1])[0]:
        a, b = grid[i], grid[i + 1]
        g = float(brentq(lambda x: rho(x) - 1.0, a, b, xtol=SCAN_RTOL * b, rtol=1e-15))
        crossings.append((g, g))  # the crossing's angle is needed at the bound only

    def omega_at(g):  # the angle of the critical eigenvalue at the crossing g, over T
        z = np.linalg.eigvals(loop.sample_matrix_at(g))
        return float(abs(np.angle(z[np.argmax(np.abs(z))])) / T)

    return _bound_from_crossings(
        crossings,
        lambda g: rho(g) - 1.0,
        loop.k_E,
        T,
        loop.integrator,
        f"scan of the spectral radius + Brent, relative tolerance {SCAN_RTOL:g}",
        omega_at,
    )


def max_force_gain(
    ctl,
    k_E: float,
    *,
    T: float | None = None,
    integrator: str = "forward",
    **options,
) -> float:
    """The report's "max k_f k_E": largest ``k_f k_E`` for which the force loop is stable.

    See :func:`force_gain_bound` for the method and the crossing frequency. Returns ``0.0`` when
    the loop is unstable already at ``k_f = 0`` (``Go`` unstable in contact), ``inf`` when it is
    stable for every ``k_f``. ``options``: the loop's further parts, as for
    :func:`force_gain_bound`.
    """
    return force_gain_bound(ctl, k_E, T=T, integrator=integrator, **options).g_max

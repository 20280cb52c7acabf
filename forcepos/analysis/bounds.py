"""Exact stability bounds of the force loop in ``g = k_f k_E``: continuous time and sampled (eqs. 16-18, the tables' "max k_f k_E")."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from scipy.linalg.lapack import dgebal
from scipy.optimize import brentq

from .._poly import horner, padd
from ..envelope import BOUND_RTOL
from ..options import check_loop
from .crossings import (
    axis_crossings,
    polish_crossings,
    root_margin,
    spectral_radius,
    unit_circle_crossings,
)
from .roots import eigentriple, eigenvalues, poly_roots
from .verdict import loop_verdict, period_text

__all__ = [
    "ForceGainBound",
    "loop_gain_bound",
    "stable_intervals",
    "affine_crossings",
    "first_stable_interval",
    "SCAN_RTOL",
    "BoundPrecisionError",
    "CERTIFY_RTOLS",
    "ANALOG_METHODS",
    "first_unit_circle_crossing",
]

#: Relative tolerance on ``k_f k_E`` of the one bound that has no closed form (sampled loop with
#: an analog integrator): a scan on a logarithmic grid brackets the crossing, Brent's method
#: refines it to this tolerance.
SCAN_RTOL = 1e-10


#: How the bound of the sampled loop with an analog integrator is found: ``"step"`` (default),
#: guarded steps on the eigenvalues' moduli and Newton's method
#: (:func:`first_unit_circle_crossing`); ``"scan"``, a scan of the spectral radius on a
#: logarithmic grid of about 4,000 gains (their sample maps in stacks) refined by Brent's
#: method (the reference, about 10 times slower).
ANALOG_METHODS = ("step", "scan")


class BoundPrecisionError(ValueError):
    """A bound that could not be certified: the loop's own eigenvalues do not change stability
    within :data:`~forcepos.envelope.BOUND_RTOL` of it, so rounding has taken the digits it needs.

    Inside the validity envelope (:mod:`forcepos.envelope`) this does not happen; it is raised
    rather than a bound that may be wrong.
    """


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
        How the bound was found (exact crossing, or, with an analog integrator, guarded steps or
        a scan refined to :data:`SCAN_RTOL`).
    rtol : float
        The relative accuracy the bound is certified to: the loop is stable at
        ``g_max (1 - rtol)`` and unstable at ``g_max (1 + rtol)`` by its own eigenvalues (the
        same for the other ends of ``intervals``). :data:`~forcepos.envelope.BOUND_RTOL` unless
        rounding leaves fewer digits (then one of :data:`CERTIFY_RTOLS`, and :meth:`describe`
        says so); a bound that cannot be certified to the largest is refused
        (:class:`BoundPrecisionError`).
    """

    g_max: float
    omega: float
    stable_at_zero: bool
    intervals: tuple
    k_E: float
    T: float | None = None
    integrator: str | None = None
    method: str = ""
    rtol: float = BOUND_RTOL

    @property
    def k_f_max(self) -> float:
        """Largest stable ``k_f`` (m/N): ``g_max / k_E`` (inf for ``k_E = 0``)."""
        return self.g_max / self.k_E if self.k_E > 0 else math.inf

    def describe(self) -> str:
        """One line for a readout, e.g. ``max k_f k_E = 2041.34 (crossing at 12.06 rad/s)``.

        Without a barrier (``k_E = 0``) there is no force loop: the line says whether the
        position loop is stable in free motion. A bound certified to less than
        :data:`~forcepos.envelope.BOUND_RTOL` says to what (:attr:`rtol`).
        """
        where = period_text(self.T)
        if self.k_E == 0.0:
            state = "stable" if self.stable_at_zero else "unstable"
            return (
                f"no force loop (k_E = 0 N/m, {where}): the position loop is {state} in free "
                "motion, whatever k_f"
            )
        if not self.stable_at_zero:
            extra = ""
            if self.intervals:
                lo, hi = self.intervals[0]
                extra = f"; stable only for {lo:.4g} < k_f k_E < {hi:.4g}"
            return f"max k_f k_E = 0 ({where}): Go is unstable in contact already at k_f = 0{extra}"
        if math.isinf(self.g_max):
            return f"max k_f k_E = inf ({where}): stable for every k_f >= 0"
        certified = f"; certified to {self.rtol:g} relative" if self.rtol > BOUND_RTOL else ""
        return (
            f"max k_f k_E = {self.g_max:.6g} ({where}; crossing at {self.omega:.4g} rad/s"
            f"{certified})"
        )


def stable_intervals(cands, margin_fn, clear=None):
    """Stable open intervals of ``g >= 0`` between sorted candidate crossings.

    ``margin_fn(g) < 0`` means stable. Neighbouring stable intervals are merged when the loop is
    clearly stable at the candidate between them (a spurious candidate, not a crossing): its
    margin below ``-clear(g)``.

    Parameters
    ----------
    cands : iterable of float
        Candidate crossing gains (dimensionless, any order; non-positive and non-finite ones
        are ignored).
    margin_fn : callable
        ``margin_fn(g)``: the loop's stability margin at gain ``g``, negative when stable.
    clear : callable, optional
        ``clear(g)``: the margin's rounding error at ``g`` (default: 1e-9 everywhere). A loop
        sampled fast sits within 1e-11 of the unit circle at small ``g``, yet clear of rounding.

    Returns
    -------
    tuple of (float, float)
        The stable open intervals ``(lo, hi)``, increasing; ``hi`` may be ``inf``.
    """
    pts = sorted({0.0, *[g for g in cands if g > 0 and math.isfinite(g)]})
    intervals = []
    for lo, hi in zip(pts, pts[1:] + [math.inf]):
        mid = 2.0 * lo + 1.0 if math.isinf(hi) else 0.5 * (lo + hi)
        if margin_fn(mid) < 0:
            level = _CLEAR_MARGIN if clear is None else clear(lo)
            if intervals and intervals[-1][1] == lo and margin_fn(lo) < -level:
                intervals[-1] = (intervals[-1][0], hi)
            else:
                intervals.append((lo, hi))
    return tuple(intervals)


#: The relative distances from a bound at which its certification looks for the change of
#: stability, finest first (see :attr:`ForceGainBound.rtol`).
CERTIFY_RTOLS = (BOUND_RTOL, 1e-4, 1e-3)

#: Margin (relative, on the largest real part or on 1 - spectral radius) below which a candidate
#: crossing is judged a real one rather than rounding noise.
_CLEAR_MARGIN = 1e-9


def affine_crossings(a, b, T: float | None = None):
    """Where a loop affine in one gain ``p >= 0`` can change stability, and its stability margin.

    Continuous (``T=None``): ``a``, ``b`` are polynomials and the characteristic polynomial is
    ``a + p b`` (:func:`axis_crossings`). Sampled: ``a``, ``b`` are the sample matrices at
    ``p = 0`` and ``p = 1``, ``M(p) = a + p (b - a)`` with a rank-one change
    (:func:`unit_circle_crossings`). The bound in ``k_f k_E`` (:func:`loop_gain_bound`) polishes
    and certifies on top of this; the other gains' bounds (``k_i``, the wrist sensor's ``k_f``
    in free motion) use it as is.

    Parameters
    ----------
    a : ndarray
        Continuous: the characteristic polynomial at ``p = 0`` (highest power first). Sampled:
        the sample matrix at ``p = 0``, shape (n, n).
    b : ndarray
        Continuous: the polynomial multiplying ``p``. Sampled: the sample matrix at ``p = 1``.
    T : float or None
        The sampling period (s); ``None`` for the continuous loop.

    Returns
    -------
    crossings : list of (float, float)
        ``(p, angle)``: ``omega`` (rad/s) or ``theta`` (rad) of the crossing.
    margin : callable
        ``margin(p) < 0`` means stable: the largest real part relative to the largest root, or
        the spectral radius minus 1.
    to_omega : callable
        The crossing frequency (rad/s) from its angle.
    """
    if T is None:

        def margin(p):
            return root_margin(poly_roots(padd(a, p * b)))

        return axis_crossings(a, b), margin, lambda w: w
    step = b - a

    def margin(p):
        return spectral_radius(a + p * step) - 1.0

    return unit_circle_crossings(a, b, T), margin, lambda theta: theta / T


def first_stable_interval(crossings, margin_fn, to_omega, clear=None):
    """``(sup, omega, intervals)``: the stable interval of the gain that starts at 0.

    ``intervals`` are all stable open intervals (:func:`stable_intervals`); ``sup`` is the upper
    end of the one starting at 0 (0 if none does, ``inf`` if unbounded) and ``omega`` the
    frequency of the crossing there (``nan`` if none).

    Parameters
    ----------
    crossings : list of (float, float)
        ``(p, angle)`` of each candidate crossing, as :func:`affine_crossings` returns them.
    margin_fn : callable
        ``margin_fn(p)``: the stability margin at gain ``p``, negative when stable.
    to_omega : callable
        The crossing frequency (rad/s) from a crossing's angle.
    clear : callable, optional
        The margin's rounding error, as :func:`stable_intervals`.
    """
    intervals = stable_intervals([p for p, _ in crossings], margin_fn, clear)
    sup, omega = 0.0, math.nan
    if intervals and intervals[0][0] == 0.0:
        sup = intervals[0][1]
        if math.isfinite(sup):
            omega = to_omega(min(crossings, key=lambda c: abs(c[0] - sup))[1])
    return float(sup), float(omega), intervals


def _bound_from_crossings(crossings, margin_fn, k_E, T, integrator, method, to_omega, clear=None):
    stable0 = margin_fn(0.0) < 0
    g_max, omega, intervals = first_stable_interval(crossings, margin_fn, to_omega, clear)
    if not stable0:
        g_max, omega = 0.0, math.nan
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


def loop_gain_bound(loop, *, method: str = "step") -> ForceGainBound:
    """:func:`~forcepos.force_gain_bound` of a :class:`~forcepos.loop.Loop` (its own ``k_f`` is
    ignored): the exact bound in ``g = k_f k_E`` (eqs. 16-18, the tables' "max k_f k_E").

    Continuous time: the imaginary-axis crossings of ``P(s) + g N(s)``
    (:func:`axis_crossings`). Sampled with the forward-rectangle integrator: the unit-circle
    crossings of ``M(g) = M0 + g dM`` (:func:`unit_circle_crossings`, any ``delay``), each
    polished on the eigenvalue that crosses (:func:`polish_crossings`). With an analog
    integrator (``g`` inside the exponential): a scan of the spectral radius refined by Brent's
    method to :data:`SCAN_RTOL` (:data:`ANALOG_METHODS`: guarded steps on the eigenvalues by
    default, :func:`first_unit_circle_crossing`). Every bound is certified on the loop's own eigenvalues
    (:attr:`ForceGainBound.rtol`). These are the functions
    :func:`forcepos.designs.force_gain_bounds` runs on many designs at once.

    Parameters
    ----------
    loop : Loop
        The closed loop: its plant, controller and parts, ``k_E`` (N/m), ``T`` (s, or ``None``
        for continuous time), integrator and ``delay`` (samples).
    method : {"step", "scan"}
        With an analog integrator, how the crossing is found (:data:`ANALOG_METHODS`; the two
        agree to :data:`SCAN_RTOL`); ignored otherwise.

    Returns
    -------
    ForceGainBound

    Raises
    ------
    BoundPrecisionError
        If the bound cannot be certified (outside the validity envelope).
    ValueError
        For ``k_E = 0`` with the wrist sensor (no ``g`` parameterizes that loop).
    """
    check_loop(loop)
    if method not in ANALOG_METHODS:
        raise ValueError(f"method must be one of {ANALOG_METHODS}; got {method!r}")
    k_E, T = loop.k_E, loop.T
    integrator = None if T is None else loop.integrator
    if k_E == 0.0 and loop.sensor == "wrist":
        raise ValueError(
            "k_E = 0 with sensor = 'wrist': the wrist sensor measures the end effector's inertia "
            "force m_e d^2x_e/dt^2, so the force loop stays closed in free motion and "
            "g = k_f k_E = 0 does not parameterize it; its bound in k_f is "
            "forcepos.free_motion_force_bound"
        )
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

        last = {}  # the roots of the last margin, which the noise floor reuses

        def margin(g):
            Q = padd(P, g * N)
            r = poly_roots(Q)
            last.update(g=g, Q=Q, r=r)
            return root_margin(r)

        bound = _bound_from_crossings(
            axis_crossings(P, N),
            margin,
            k_E,
            None,
            None,
            "exact: imaginary-axis crossings of P(s) + g N(s)",
            lambda w: w,
        )
        return _certified(
            bound,
            margin,
            _continuous_noise(P, N, last),
            "largest real part of the roots of P(s) + g N(s)",
        )

    if loop.integrator == "forward":
        # M(g) = M0 + g dM: affine in g with a rank-one term (g enters the jump once)
        M0, dM = loop.sample_matrix_at(0.0), loop.sample_matrix_slope()

        def matrix_at(g):
            return M0 + g * dM

        def rho(g):
            return spectral_radius(matrix_at(g))

        crossings = unit_circle_crossings(M0, M0 + dM, T)
        noise = _sampled_noise(matrix_at, _flow_size(loop))
        bound = _bound_from_crossings(
            crossings,
            lambda g: rho(g) - 1.0,
            k_E,
            T,
            integrator,
            "exact: unit-circle crossings of det(zI - M0 + g T e5 c^T) (Tustin map), each "
            "polished by Newton's method on the eigenvalue of M(g) that crosses",
            lambda theta: theta / T,
            lambda g: min(_CLEAR_MARGIN, noise(g)),  # spurious candidates of a fast-sampled loop
        )
        bound = _polished(bound, crossings, matrix_at, dM, rho)
        return _certified(bound, lambda g: rho(g) - 1.0, noise, "spectral radius of M(g)")

    def rho(g):
        return spectral_radius(loop.sample_matrix_at(g))

    bound = _step_bound(rho, loop) if method == "step" else None
    if bound is None:
        bound = _scan_bound(rho, loop)
    noise = _sampled_noise(loop.sample_matrix_at, _flow_size(loop))
    return _certified(bound, lambda g: rho(g) - 1.0, noise, "spectral radius of M(g)")


def _flow_size(loop) -> float:
    """``max |lambda| T`` over the eigenvalues of the loop's contact flow: how far the matrix
    exponential of one sample reaches (its rounding error grows with it)."""
    G = loop.flow_matrix(contact=True)
    return float(np.max(np.abs(eigenvalues(G[:-1, :-1])), initial=0.0)) * loop.T


def _polished(bound: ForceGainBound, crossings, matrix_at, dM, rho) -> ForceGainBound:
    """``bound`` with every finite end of its stable intervals polished on the eigenvalue of
    ``M(g)`` that crosses the unit circle there (:func:`polish_crossings`).

    The forward-rectangle loop cannot stay stable as ``g -> inf`` (``M(g)`` is affine in ``g``
    with a rank-one term, so one eigenvalue grows like ``g``): an unbounded last interval means
    the polynomial missed its crossing, which is then bracketed on the spectral radius itself.
    """
    wanted = {end for interval in bound.intervals for end in interval}
    chosen = [(g, t) for g, t in crossings if g in wanted and g > 0 and math.isfinite(g)]
    M0 = matrix_at(0.0)
    ends = {}
    if chosen:
        g, theta = np.array(chosen).T
        ends = dict(zip(g.tolist(), polish_crossings(M0, dM, g, np.exp(1j * theta)).tolist()))
    intervals = [(ends.get(lo, lo), ends.get(hi, hi)) for lo, hi in bound.intervals]
    if intervals and math.isinf(intervals[-1][1]) and np.any(dM):
        lo = intervals[-1][0]
        a = b = 2.0 * lo + 1.0  # where stable_intervals found the loop stable
        while rho(b) <= 1.0 and b < 1e300:
            a, b = b, 10.0 * b
        if rho(b) > 1.0 and rho(a) < 1.0:
            hi = float(brentq(lambda x: rho(x) - 1.0, a, b, xtol=1e-14 * b, rtol=1e-15))
            z = eigenvalues(matrix_at(hi))
            top = z[np.argmax(np.abs(z))]
            intervals[-1] = (lo, float(polish_crossings(M0, dM, [hi], [top])[0]))
    intervals = tuple(intervals)
    g_max, omega = bound.g_max, bound.omega
    if bound.stable_at_zero and intervals and intervals[0][0] == 0.0:
        g_max = intervals[0][1]
        if math.isfinite(g_max):
            z = eigenvalues(matrix_at(g_max))
            omega = float(abs(np.angle(z[np.argmax(np.abs(z))])) / bound.T)
    return replace(bound, g_max=float(g_max), omega=float(omega), intervals=intervals)


def _certified(bound: ForceGainBound, margin_fn, noise_fn, what: str) -> ForceGainBound:
    """``bound`` with its certified accuracy: the smallest of :data:`CERTIFY_RTOLS` within
    which the loop's margin (``margin_fn(g) < 0``: stable) changes sign at each finite end of
    its stable intervals by more than its rounding error there (``noise_fn(g)``), or
    :class:`BoundPrecisionError` if none does.

    The margin is computed from the same matrices as the verdicts (:func:`stability`), so the
    bound agrees with them; the noise floor makes sure that agreement is not an accident of
    rounding (a slow loop sampled fast, whose eigenvalues sit within 1e-12 of the unit circle).
    """
    if bound.stable_at_zero and not (bound.intervals and bound.intervals[0][0] == 0.0):
        raise BoundPrecisionError(
            f"the stability of the loop at k_f = 0 (k_E = {bound.k_E:g} N/m) cannot be decided: "
            f"its {what} is within rounding of the stability limit there (margin "
            f"{margin_fn(0.0):+.3g}), a marginally stable position loop (see forcepos.envelope)"
        )
    ends = [
        (end, side)
        for interval in bound.intervals
        for end, side in zip(interval, (1.0, -1.0))  # +1: stable above the end, -1: below
        if end > 0.0 and math.isfinite(end)
    ]
    for r in CERTIFY_RTOLS:
        failed = None
        for end, side in ends:
            m_in, m_out = margin_fn(end * (1.0 + side * r)), margin_fn(end * (1.0 - side * r))
            noise = noise_fn(end * (1.0 - side * r))  # where margin_fn was evaluated last
            if not m_in < -noise < noise < m_out:
                failed = (end, m_in, m_out, noise)
                break
        if failed is None:
            return replace(bound, rtol=r)
    end, m_in, m_out, noise = failed
    where = "continuous" if bound.T is None else f"sampled, T = {bound.T:g} s"
    raise BoundPrecisionError(
        f"the stability bound k_f k_E = {end:.9g} ({where}, k_E = {bound.k_E:g} N/m) cannot be "
        f"certified: within {r:g} (relative) of it the {what} changes by less than its "
        f"rounding error (margin {m_in:+.3g} inside, {m_out:+.3g} outside, rounding "
        f"{noise:.2g}): the loop is too slow or too stiff for its sampling period in floating "
        "point (see forcepos.envelope)"
    )


#: Safety factor on the first-order rounding estimates of the certification's noise floor.
_NOISE_SAFETY = 16.0
_EPS = float(np.finfo(float).eps)


def _sampled_noise(matrix_at, flow_norm: float):
    """Rounding error of ``spectral_radius(matrix_at(g)) - 1`` at the eigenvalue on the circle.

    The eigenvalue solver moves the eigenvalue by about ``eps ||M_b|| kappa`` (``M_b`` the
    balanced matrix the solver works on, ``kappa`` the eigenvalue's condition number from its
    left and right eigenvectors); the entries of ``M`` carry the matrix exponential's error,
    which grows with the fast modes' ``|lambda| T`` (``flow_norm``). The factor
    ``sqrt(flow_norm)`` on the first is calibrated against an extended-precision exponential
    (``tests/reference.py``): with it, 1 of 1032 bounds certified over 9000 random draws from
    the envelope disagreed with the extended-precision matrix's spectral radius at 1e-6 (at
    that matrix's own rounding), none at 1e-5; without it, 2 of 330 did.
    """

    def noise(g):
        Mb = dgebal(matrix_at(g), permute=0, scale=1)[0]
        lam, u, v = eigentriple(Mb, None)
        kappa = np.linalg.norm(u) * np.linalg.norm(v) / max(abs(np.vdot(u, v)), 1e-300)
        return _NOISE_SAFETY * _EPS * kappa * np.linalg.norm(Mb) * math.sqrt(max(1.0, flow_norm))

    return noise


def _continuous_noise(P, N, last=None):
    """Rounding error of the continuous margin (largest real part over the largest root) at
    the root with the largest real part: ``eps sum|c_i||s|^i / |Q'(s)|`` for ``Q = P + g N``.
    ``last`` may hold the roots the margin computed at the same ``g`` (``g``, ``Q``, ``r``)."""

    def noise(g):
        if last and last.get("g") == g:
            Q, r = last["Q"], last["r"]
        else:
            Q = padd(P, g * N)
            r = poly_roots(Q)
        s = r[np.argmax(r.real)]
        dQ = abs(horner(list(map(float, np.polyder(Q))), s))
        size = horner([abs(float(c)) for c in Q], abs(s))
        err = _EPS * size / dQ if dQ > 0 else math.inf
        return _NOISE_SAFETY * err / max(1.0, float(np.max(np.abs(r))))

    return noise


def _scan_range(loop) -> tuple:
    """``(g_cont, hi)``: the continuous-time bound of the loop and the end of the analog scan."""
    g_cont = loop_gain_bound(replace(loop, T=None, integrator="forward", delay=0)).g_max
    hi = 10.0 * g_cont if math.isfinite(g_cont) and g_cont > 0 else 1e6
    return g_cont, hi


#: Gains past the analog bound (up to the scan's end) at which :func:`_step_bound` checks that
#: the loop does not become stable again (if it does, the scan finds every stable interval).
_PAST_POINTS = 48


def _step_bound(rho, loop):
    """Bound of the sampled loop with an analog integrator by :func:`first_unit_circle_crossing`
    (``None`` where the scan must answer: unstable at ``g = 0``, a crossing the steps do not
    settle, or a loop that is stable again past its bound)."""
    T = loop.T
    if not rho(0.0) < 1.0:
        return None
    g_cont, hi = _scan_range(loop)
    scale = g_cont if math.isfinite(g_cont) and g_cont > 0 else hi / 10.0

    def maps(g, rows):
        return loop.sample_matrices_at(g)

    g, lam = first_unit_circle_crossing(maps, np.array([scale]), np.array([hi]))
    g, lam = float(g[0]), complex(lam[0])
    if math.isnan(g):
        return None
    if math.isfinite(g):
        past = np.geomspace(g * (1.0 + 1e-3), max(hi, 2.0 * g), _PAST_POINTS)
        M, _ = loop.sample_matrices_at(past)
        if np.any(spectral_radius(M) < 1.0):
            return None
    crossings = [(g, abs(np.angle(lam)))] if math.isfinite(g) else []
    return _bound_from_crossings(
        crossings,
        lambda x: rho(x) - 1.0,
        loop.k_E,
        T,
        loop.integrator,
        "guarded steps on the eigenvalues' moduli + Newton's method, relative tolerance "
        f"{SCAN_RTOL:g}",
        lambda theta: theta / T,
    )


#: Gains per stack of sample maps in the scan.
_SCAN_CHUNK = 512


def _scan_bound(rho, loop):
    """Bound of the sampled loop with an analog integrator: scan, then Brent to SCAN_RTOL."""
    T = loop.T
    g_cont, hi = _scan_range(loop)
    grid = np.concatenate([[0.0], np.geomspace(hi * 1e-9, hi, int(np.log(1e9) / np.log1p(0.005)))])
    # the grid's spectral radii from stacks of sample maps (Loop.sample_matrices_at), in chunks
    unstable = np.concatenate(
        [
            spectral_radius(loop.sample_matrices_at(chunk)[0]) >= 1.0
            for chunk in np.array_split(grid, max(1, len(grid) // _SCAN_CHUNK))
        ]
    )
    crossings = []
    for i in np.nonzero(unstable[1:] != unstable[:-1])[0]:
        a, b = grid[i], grid[i + 1]
        g = float(brentq(lambda x: rho(x) - 1.0, a, b, xtol=SCAN_RTOL * b, rtol=1e-15))
        crossings.append((g, g))  # the crossing's angle is needed at the bound only

    def omega_at(g):  # the angle of the critical eigenvalue at the crossing g, over T
        z = eigenvalues(loop.sample_matrix_at(g))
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


# ----------------------------------------------------------------------------- analog integrator
#: Largest step of :func:`first_unit_circle_crossing`, as a fraction of the first-order distance
#: to the unit circle from the step's start; a step aimed at the crossing goes this far past.
_STEP_SAFETY, _STEP_AIM = 0.9, 1.2
#: Largest step in ``g`` as a fraction of ``g`` (away from 0): the steps grow by at most 10 %.
_STEP_GROWTH = 0.1
#: Where the stepping aims at the crossing: its first-order distance below this fraction of g;
#: a bracket is taken when a step this short (half of it) ends unstable.
_AIM_BELOW = 0.01


def _moduli_and_rates(M, dM):
    """``(|lam|, d|lam|/dg, lam)`` of every eigenvalue of each matrix of the stack ``M`` (R, k, k),
    ``d lam/dg = u^H dM v / (u^H v)`` (the left eigenvectors the rows of ``V^-1``)."""
    lam, V = np.linalg.eig(M)
    with np.errstate(all="ignore"):
        U = np.linalg.inv(V)
        rate = np.einsum("rki,rij,rjk->rk", U, dM, V)
        mod = np.abs(lam)
        radial = np.where(mod > 0.0, (np.conj(lam) * rate).real / mod, np.abs(rate))
    radial = np.where(np.isfinite(radial), radial, np.inf)  # a defective eigenvalue: no step
    return mod, radial, lam


def _reach(mod, radial):
    """First-order distance in ``g`` to the unit circle of each row's eigenvalues (the smallest
    over those whose modulus moves outwards at ``radial``; ``inf`` if none does)."""
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        d = np.where(radial > 0.0, (1.0 - mod) / radial, np.inf)
    return np.min(d, axis=1, initial=np.inf)


def first_unit_circle_crossing(maps, scale, upper, *, rtol: float = SCAN_RTOL, max_steps=400):
    """The first ``g > 0`` at which the spectral radius of ``M(g)`` reaches 1, for a stack of
    loops stable at ``g = 0``, with ``M`` any smooth function of ``g`` (the sampled loop with an
    analog integrator, where ``g`` enters a matrix exponential: :func:`sample_maps_at`).

    Guarded steps from ``g = 0``: at each step's start ``a`` every eigenvalue's modulus and its
    rate ``d|lam|/dg = Re(conj(lam) lam') / |lam|`` (``lam' = u^H M' v / (u^H v)``) give the
    first-order distance ``d_a`` in ``g`` to the unit circle (the least over the eigenvalues
    moving out); the step is ``h <= 0.9 d_a`` (at most 10 % of ``g``, at least ``scale / 8``
    from 0). At the step's end ``b`` the same from the other side: every eigenvalue's tangent
    followed back to ``a`` must stay inside the circle (``h <= d_b``), else the step is halved.

    **What guarantees that no earlier crossing is skipped**: every accepted step is inside the
    circle on every eigenvalue's tangent from both of its ends, so an eigenvalue could leave the
    disk and come back inside one step only if its modulus curved away from both tangents by
    more than their 10 % margin within the step; the steps shrink where the eigenvalues move
    fast or sit near the circle (a crossing that the tangents see is never stepped over). Once
    the first-order distance is below 1 % of ``g`` the step aims 20 % past it: the bracket
    found holds the crossing in its last sliver (below 0.5 % of ``g``, the old scan's grid
    spacing) and is refined by Newton's method on ``log rho``, kept inside the bracket by
    bisection, to ``rtol``. A row whose steps stall (``max_steps``) is reported unsettled.

    **What it does not guarantee**: an unstable window whose eigenvalue is flat on both ends
    of one step (a hump of the modulus narrower than the step, away from both ends) is not
    seen, as no sampling of ``g`` sees it; the steps grow by at most 10 % of ``g``, and on a
    synthetic pair whose modulus has a Gaussian hump above 1 (``tests/analysis/test_bounds.py``)
    windows of width (1/e) down to about 2 % of their ``g`` are found, 1 % are not. The scan
    (:data:`ANALOG_METHODS`, ``"scan"``) resolves 0.5 %. The loops of the study have no such
    window (their analog bounds from both methods agree to 1.3e-11 over both paper sets, four
    barriers, three periods and two delays).

    Parameters
    ----------
    maps : callable
        ``maps(g, rows) -> (M, dM)``: the matrices of loops ``rows`` (int array) at gains ``g``
        (their shape) and their derivatives in ``g``, stacks (R, k, k).
    scale : ndarray, shape (N,)
        A gain of the size of each loop's bound (e.g. its continuous-time bound), > 0: the
        first steps.
    upper : ndarray, shape (N,)
        Where the search ends: no crossing below it gives ``inf``.
    rtol : float
        Relative accuracy of the crossings.
    max_steps : int
        Most steps (the refinement's included) per loop.

    Returns
    -------
    g : ndarray, shape (N,)
        The first crossing (``inf``: none below ``upper``; ``nan``: unsettled, or unstable at
        ``g = 0``).
    lam : ndarray of complex, shape (N,)
        The eigenvalue of largest modulus at ``g`` (``nan`` where ``g`` is not finite).
    """
    scale = np.asarray(scale, dtype=float)
    upper = np.asarray(upper, dtype=float)
    n = len(scale)
    rows = np.arange(n)
    out, top = np.full(n, np.nan), np.full(n, np.nan, dtype=complex)
    a = np.zeros(n)
    mod, radial, _ = _moduli_and_rates(*maps(a, rows))
    live = np.max(mod, axis=1) < 1.0
    d_a = _reach(mod, radial)
    shrink = np.ones(n)
    lo, hi = np.full(n, np.nan), np.full(n, np.nan)  # the brackets found
    for _ in range(max_steps):
        idx = np.flatnonzero(live & np.isnan(hi))
        if not idx.size:
            break
        ga = a[idx]
        aim = d_a[idx] < _AIM_BELOW * ga
        cap = np.maximum(_STEP_GROWTH * ga, scale[idx] / 8.0)
        h = np.where(aim, _STEP_AIM * d_a[idx], np.minimum(_STEP_SAFETY * d_a[idx], cap))
        h = h * shrink[idx]
        gb = np.minimum(ga + h, upper[idx])
        h = gb - ga
        mod, radial, _ = _moduli_and_rates(*maps(gb, idx))
        unstable = np.max(mod, axis=1) >= 1.0
        bracket = unstable & ((aim & (shrink[idx] == 1.0)) | (h <= 0.5 * _AIM_BELOW * ga))
        lo[idx[bracket]], hi[idx[bracket]] = ga[bracket], gb[bracket]
        back = _reach(mod, -radial)  # following each tangent back towards a
        accept = ~unstable & (back >= h)
        new = idx[accept]
        a[new], d_a[new], shrink[new] = gb[accept], _reach(mod, radial)[accept], 1.0
        retry = ~bracket & ~accept
        shrink[idx[retry]] *= np.where(unstable[retry], 0.25, 0.5)
        done = accept & (gb >= upper[idx])
        out[idx[done]] = np.inf
        live[idx[done]] = False
        stalled = retry & (h < 1e-12 * np.maximum(ga, scale[idx]))
        live[idx[stalled]] = False
    # Newton's method on log rho inside each bracket, bisection when a step leaves it
    idx = np.flatnonzero(live & np.isfinite(hi))
    g = lo + d_a  # where the tangent from the bracket's stable end crosses
    g = np.where((g > lo) & (g < hi), g, 0.5 * (lo + hi))
    for _ in range(60):
        if not idx.size:
            break
        mod, radial, lam = _moduli_and_rates(*maps(g[idx], idx))
        k = np.argmax(mod, axis=1)
        r = np.arange(len(idx))
        rho, slope = mod[r, k], radial[r, k]
        below = rho < 1.0
        lo[idx[below]] = g[idx[below]]
        hi[idx[~below]] = g[idx[~below]]
        with np.errstate(all="ignore"):
            step = np.log(rho) * rho / slope
        new = g[idx] - step
        inside = np.isfinite(new) & (new > lo[idx]) & (new < hi[idx])
        new = np.where(inside, new, 0.5 * (lo[idx] + hi[idx]))
        converged = (np.abs(new - g[idx]) <= 0.1 * rtol * g[idx]) | (
            hi[idx] - lo[idx] <= rtol * hi[idx]
        )
        g[idx] = new
        fin = idx[converged]
        out[fin], top[fin] = g[fin], lam[r[converged], k[converged]]
        idx = idx[~converged]
    return out, top

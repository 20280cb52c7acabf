"""Constrained motion and the force loop: transfer functions, poles, exact stability bounds, root loci and steady states (eqs. 10-24)."""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import control
import numpy as np
from scipy.linalg import expm
from scipy.optimize import brentq

from ._checks import check_choice, check_controller, check_nonnegative, check_positive, check_real
from ._poly import horner, padd, pmul, psub
from .design import PositionController, closed_loop_polynomial

__all__ = [
    "Gp",
    "Go",
    "G_E",
    "Gl",
    "open_loop_poles",
    "force_loop_polynomials",
    "force_loop_poles",
    "sampled_loop_matrix",
    "ForceGainBound",
    "force_gain_bound",
    "max_force_gain",
    "Verdict",
    "stability",
    "RootLocus",
    "root_locus",
    "SteadyState",
    "steady_state",
    "gp_step_response",
    "INTEGRATORS",
    "SCAN_RTOL",
]

#: How the sampled controller forms the integral of ``x_i - x_e`` (see SPEC, sampled-data
#: semantics): ``"forward"`` is the forward-rectangle sum of the samples (the default);
#: ``"continuous"`` an ideal analog integrator inside the sampled loop.
INTEGRATORS = ("forward", "continuous")

#: Relative tolerance on ``k_f k_E`` of the one bound that has no closed form (sampled loop with
#: an analog integrator): a scan on a logarithmic grid brackets the crossing, Brent's method
#: refines it to this tolerance.
SCAN_RTOL = 1e-10

_ONE = np.array([1.0])


# ----------------------------------------------------------------------------- checks
_check_ctl = check_controller


def _check_T(T, integrator="forward"):
    """``T`` as a float or None; ``integrator`` must be one of INTEGRATORS and, without a
    sampling period, the default (it only says how a *sampled* controller integrates)."""
    check_choice("integrator", integrator, INTEGRATORS)
    if T is None:
        if integrator != "forward":
            raise ValueError(
                f"integrator = {integrator!r} applies to a sampled controller only; give a "
                "sampling period T or leave integrator at its default"
            )
        return None
    return check_positive("T", T, "s")


# ----------------------------------------------------------------------------- polynomials
def _go_numerator(ctl: PositionController) -> np.ndarray:
    """Numerator of ``Go(s)`` after the cancellation of ``1/s``: ``k5 (c_s s + k_s) / (m_r m_e)``."""
    plant = ctl.plant
    return ctl.k5 * plant.polynomials(0.0).n / (plant.m_r * plant.m_e)


def _ge_numerator(ctl: PositionController, k_E: float) -> np.ndarray:
    """Numerator of ``G_E(s)`` and ``Gl(s)``: ``k_E s (a_r + k1 + k2 s) / (m_r m_e)``.

    From ``X_e/F = s (a_r + k1 + k2 s) / (m_r m_e P(s))`` for a force ``F = k_E x_E`` on the end
    effector with the controller (9) in the loop.
    """
    plant = ctl.plant
    k1, k2 = ctl.gains[0], ctl.gains[1]
    robot_side = padd(plant.polynomials(0.0).a_r, [k2, k1])
    return k_E * pmul([1.0, 0.0], robot_side) / (plant.m_r * plant.m_e)


def _tf(num, den) -> control.TransferFunction:
    return control.tf(_strip(np.asarray(num, float)), den)


def Gp(ctl: PositionController) -> control.TransferFunction:
    """Position loop in unconstrained motion ``Gp(s) = Y(s)/X_i(s)``, eq. (10), with ``1/s`` cancelled.

    ``Gp(s) = k5 (c_s s + k_s) / (m_r m_e prod(s - p_i))``; ``Gp(0) = 1`` exactly.
    """
    return Go(ctl, 0.0)


def Go(ctl: PositionController, k_E: float) -> control.TransferFunction:
    """Position loop in contact with a barrier of stiffness ``k_E`` (N/m), eq. (14), ``1/s`` cancelled.

    ``Go(s) = k5 C_z^T [sI - (A_cz - B_z k^T)]^{-1} B_z / s = k5 (c_s s + k_s) / (m_r m_e P_c(s))``
    with ``P_c`` the characteristic polynomial of ``A_cz - B_z k^T``. ``Go(0) = 1`` exactly.
    """
    _check_ctl(ctl)
    k_E = check_nonnegative("k_E", k_E, "N/m")
    return _tf(_go_numerator(ctl), closed_loop_polynomial(ctl.plant, ctl.gains, k_E))


def G_E(ctl: PositionController, k_E: float) -> control.TransferFunction:
    """Response of ``y`` to the barrier location ``x_E`` in contact, eq. (15): ``C_z^T [sI - (A_cz - B_z k^T)]^{-1} D_z k_E``.

    ``G_E(0) = 0`` exactly (integral action).
    """
    _check_ctl(ctl)
    k_E = check_nonnegative("k_E", k_E, "N/m")
    return _tf(_ge_numerator(ctl, k_E), closed_loop_polynomial(ctl.plant, ctl.gains, k_E))


def Gl(ctl: PositionController, k_E: float) -> control.TransferFunction:
    """Barrier path of the loop of Fig. 4b, eq. (18): ``C_z^T [sI - (A_uz - B_z k^T)]^{-1} D_z k_E``.

    With it ``Y = Gp X_i + Gl (X_E - Y)`` (eq. 17), hence ``Go = Gp/(1 + Gl)`` and
    ``G_E = Gl/(1 + Gl)``.
    """
    _check_ctl(ctl)
    k_E = check_nonnegative("k_E", k_E, "N/m")
    return _tf(_ge_numerator(ctl, k_E), closed_loop_polynomial(ctl.plant, ctl.gains, 0.0))


def _strip(poly) -> np.ndarray:
    """``poly`` without leading zero coefficients."""
    poly = np.asarray(poly)
    nz = np.flatnonzero(poly)
    return poly[nz[0] :] if nz.size else poly[-1:]


def _roots(poly: np.ndarray) -> np.ndarray:
    """Roots of a real polynomial, polished by one Newton step, sorted by real then imaginary part.

    ``numpy.roots`` takes the eigenvalues of the balanced companion matrix; the Newton step on
    the polynomial itself recovers the last digits of the small roots (here down to -0.003 1/s
    beside +-j226 1/s).
    """
    poly = _strip(np.asarray(poly, float))
    return _polished(poly, np.roots(poly))


def _polished(poly: np.ndarray, r: np.ndarray) -> np.ndarray:
    """The roots ``r = numpy.roots(poly)`` polished and sorted as :func:`_roots` returns them."""
    if r.size:
        d = np.polyval(np.polyder(poly), r)
        f = np.polyval(poly, r)
        with np.errstate(divide="ignore", invalid="ignore"):
            cand = r - f / d
        better = np.isfinite(cand) & (np.abs(np.polyval(poly, cand)) < np.abs(f))
        r = np.where(better, cand, r)
        r = np.where(np.abs(r.imag) <= 1e-14 * np.abs(r), r.real + 0j, r)
    return r[np.lexsort((r.imag, r.real))]


def open_loop_poles(ctl: PositionController, k_E: float) -> np.ndarray:
    """Poles of ``Go(s)`` (1/s): the eigenvalues of ``A_cz - B_z k^T`` (eqs. 13-15, tables of section 5).

    For ``k_E = 0`` these are the designed poles of ``Gp(s)``.

    Parameters
    ----------
    ctl : PositionController
    k_E : float
        Barrier stiffness (N/m), >= 0.

    Returns
    -------
    ndarray of complex, shape (5,)
        Sorted by real part, then imaginary part.
    """
    _check_ctl(ctl)
    k_E = check_nonnegative("k_E", k_E, "N/m")
    return _roots(closed_loop_polynomial(ctl.plant, ctl.gains, k_E))


def force_loop_polynomials(ctl: PositionController, k_E: float):
    """``(P, N)`` with the force loop's characteristic polynomial ``P(s) + k_f k_E N(s)``.

    With ``H(s) = k_f`` the loop ``x_i = x_d + k_f (f_d - f_e)`` closes through ``k_f k_E Go(s)``;
    ``P`` is the (monic) denominator of ``Go`` and ``N`` its numerator ``k5 (c_s s + k_s)/(m_r m_e)``.
    """
    _check_ctl(ctl)
    k_E = check_nonnegative("k_E", k_E, "N/m")
    return closed_loop_polynomial(ctl.plant, ctl.gains, k_E), _go_numerator(ctl)


def _check_gains(k_E, k_f):
    k_E = check_nonnegative("k_E", k_E, "N/m")
    k_f = check_nonnegative("k_f", k_f, "m/N")
    return k_E, k_f


# ----------------------------------------------------------------------------- sampled loop
def sampled_loop_matrix(
    ctl: PositionController, k_E: float, k_f: float, T: float, integrator: str = "forward"
) -> np.ndarray:
    """Sample-to-sample matrix of the sampled force loop in permanent contact, state ``[x; q]``.

    ``q`` is the controller's integral of ``x_i - x_e`` (m s). With ``g = k_f k_E``:

    - ``"forward"`` (SPEC's sampled-data semantics)::

          u[k] = k5 q[k] - k_{1..4} x[k],   x[k+1] = Phi x[k] + Gamma u[k],
          q[k+1] = q[k] - T (1 + g) x_e[k]                           (+ constant inputs)

    - ``"continuous"``: ``q' = -(1 + g) x_e`` integrated exactly with the plant over the sample.

    Returns
    -------
    ndarray, shape (5, 5)
        Its eigenvalues are the z-plane poles of the sampled force loop.
    """
    _check_ctl(ctl)
    k_E, k_f = _check_gains(k_E, k_f)
    T = check_positive("T", T, "s")
    check_choice("integrator", integrator, INTEGRATORS)
    return _sampled_loop_matrices(ctl, k_E, [k_f * k_E], T, integrator)[0]


def _sampled_loop_matrices(ctl, k_E, gs, T, integrator) -> np.ndarray:
    """:func:`sampled_loop_matrix` for each ``g = k_f k_E`` in ``gs`` (arguments unchecked).

    Shape ``(len(gs), 5, 5)``. With ``"forward"`` the plant is discretized once for all of them.
    """
    gs = np.asarray(gs, dtype=float)
    plant = ctl.plant
    K4, k5 = ctl.gains[:4], ctl.k5
    if integrator == "forward":
        Phi, Gamma, _ = plant.zoh(k_E, T)
        M = np.zeros((len(gs), 5, 5))
        M[:, :4, :4] = Phi - Gamma @ K4[None, :]
        M[:, :4, 4] = Gamma[:, 0] * k5
        M[:, 4, 2] = -T * (1.0 + gs)
        M[:, 4, 4] = 1.0
        return M
    feedback = np.concatenate([-K4, [k5]])
    out = np.empty((len(gs), 5, 5))
    for i, g in enumerate(gs):
        F = np.zeros((6, 6))
        F[:4, :4] = plant.A(k_E)
        F[:4, 5:6] = plant.B
        F[4, 2] = -(1.0 + g)
        E = expm(F * T)
        out[i] = E[:5, :5] + E[:5, 5:6] @ feedback[None, :]
    return out


def force_loop_poles(
    ctl: PositionController,
    k_E: float,
    k_f: float,
    *,
    T: float | None = None,
    integrator: str = "forward",
) -> np.ndarray:
    """Closed-loop poles of the force loop with ``H(s) = k_f`` in contact.

    Parameters
    ----------
    ctl : PositionController
    k_E : float
        Barrier stiffness (N/m), >= 0.
    k_f : float
        Force-feedback gain (m/N), >= 0.
    T : float or None
        ``None``: the continuous-time loop of the report's analysis; s-plane poles (1/s), the roots
        of ``P(s) + k_f k_E N(s)``. A sampling period (s): z-plane poles (dimensionless) of the
        sampled loop, the eigenvalues of :func:`sampled_loop_matrix`.
    integrator : {"forward", "continuous"}
        Only with ``T``: how the controller integrates ``x_i - x_e``.

    Returns
    -------
    ndarray of complex, shape (5,)
    """
    _check_ctl(ctl)
    k_E, k_f = _check_gains(k_E, k_f)
    T = _check_T(T, integrator)
    if T is None:
        P, N = force_loop_polynomials(ctl, k_E)
        return _roots(padd(P, k_f * k_E * N))
    z = np.linalg.eigvals(sampled_loop_matrix(ctl, k_E, k_f, T, integrator))
    return z[np.lexsort((z.imag, z.real))]


# ----------------------------------------------------------------------------- exact bounds
def _jw_poly(poly: np.ndarray) -> np.ndarray:
    """Coefficients (in omega, highest first) of ``poly(j omega)``."""
    n = len(poly) - 1
    return np.asarray(poly, complex) * (1j ** np.arange(n, -1, -1))


def _axis_crossings(P: np.ndarray, N: np.ndarray):
    """All ``(g, omega)``, ``omega >= 0``, where ``P(s) + g N(s)`` has a root at ``s = j omega``.

    ``g = -P(j w)/N(j w)`` must be real, i.e. ``Im(P(j w) conj(N(j w))) = 0``: a real polynomial
    in ``w`` whose non-negative real roots are the candidate crossing frequencies. Its
    coefficients span many decades, so its roots are only good to about 1e-7; each candidate is
    then refined by Newton's method on ``P(j w) + g N(j w) = 0`` itself (two real equations in
    ``w`` and ``g``), which converges to rounding level. ``s = 0`` gives ``g = -P(0)/N(0)``.
    """
    Pw, Nw = _jw_poly(P), _jw_poly(N)
    im = pmul(Pw, np.conj(Nw)).imag
    im = _strip(np.where(np.abs(im) <= 1e-15 * np.max(np.abs(im), initial=0), 0.0, im))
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


def _unit_circle_crossings(M0: np.ndarray, M1: np.ndarray, T: float):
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

    def q(M):
        W = np.linalg.solve(eye + M, M - eye) * (2.0 / T)
        return np.linalg.det(eye + M) * np.poly(W).real

    Q0 = q(M0)
    dQ = q(M1) - Q0
    crossings = [(g, 2.0 * math.atan(nu * T / 2.0)) for g, nu in _axis_crossings(Q0, dQ)]
    d0, d1 = np.linalg.det(eye + M0), np.linalg.det(eye + M1)
    if d1 != d0:
        crossings.append((float(-d0 / (d1 - d0)), math.pi))
    return crossings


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
    ctl: PositionController,
    k_E: float,
    *,
    T: float | None = None,
    integrator: str = "forward",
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
    - ``T`` given, ``integrator="continuous"``: ``g`` enters the matrix exponential, so there is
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
    integrator : {"forward", "continuous"}

    Returns
    -------
    ForceGainBound
    """
    _check_ctl(ctl)
    k_E = check_nonnegative("k_E", k_E, "N/m")
    T = _check_T(T, integrator)
    if k_E == 0.0:
        # No barrier, no contact force: the force loop is open whatever k_f (g = 0 always).
        v = stability(ctl, 0.0, 0.0, T=T, integrator=integrator)
        return ForceGainBound(
            g_max=math.inf if v.stable else 0.0,
            omega=math.nan,
            stable_at_zero=v.stable,
            intervals=((0.0, math.inf),) if v.stable else (),
            k_E=k_E,
            T=T,
            integrator=None if T is None else integrator,
            method="k_E = 0: no barrier, the force loop is open",
        )
    P, N = force_loop_polynomials(ctl, k_E)
    if T is None:

        def margin(g):
            r = np.roots(padd(P, g * N))
            return float(np.max(r.real)) / max(1.0, float(np.max(np.abs(r))))

        return _bound_from_crossings(
            _axis_crossings(P, N),
            margin,
            k_E,
            None,
            None,
            "exact: imaginary-axis crossings of P(s) + g N(s)",
            lambda w: w,
        )

    def rho(g):
        M = sampled_loop_matrix(ctl, k_E, g / k_E, T, integrator)
        return float(np.max(np.abs(np.linalg.eigvals(M))))

    if integrator == "forward":
        # M(g) = M0 + g (M1 - M0): affine in g with a rank-one term (exactly, in floating point:
        # g enters one entry, -T (1 + g))
        M0, M1 = _sampled_loop_matrices(ctl, k_E, [0.0, 1.0], T, "forward")
        crossings = _unit_circle_crossings(M0, M1, T)
        return _bound_from_crossings(
            crossings,
            lambda g: rho(g) - 1.0,
            k_E,
            T,
            integrator,
            "exact: unit-circle crossings of det(zI - M0 + g T e5 c^T) (Tustin map)",
            lambda theta: theta / T,
        )

    return _scan_bound(rho, ctl, k_E, T, integrator)


def _scan_bound(rho, ctl, k_E, T, integrator):
    """Bound of the sampled loop with an analog integrator: scan, then Brent to SCAN_RTOL."""
    g_cont = force_gain_bound(ctl, k_E).g_max
    hi = 10.0 * g_cont if math.isfinite(g_cont) and g_cont > 0 else 1e6
    grid = np.concatenate([[0.0], np.geomspace(hi * 1e-9, hi, int(np.log(1e9) / np.log1p(0.005)))])
    unstable = np.array([rho(g) >= 1.0 for g in grid])
    crossings = []
    for i in np.nonzero(unstable[1:] != unstable[:-1])[0]:
        a, b = grid[i], grid[i + 1]
        g = float(brentq(lambda x: rho(x) - 1.0, a, b, xtol=SCAN_RTOL * b, rtol=1e-15))
        crossings.append((g, g))  # the crossing's angle is needed at the bound only

    def omega_at(g):  # the angle of the critical eigenvalue at the crossing g, over T
        z = np.linalg.eigvals(sampled_loop_matrix(ctl, k_E, g / k_E, T, integrator))
        return float(abs(np.angle(z[np.argmax(np.abs(z))])) / T)

    return _bound_from_crossings(
        crossings,
        lambda g: rho(g) - 1.0,
        k_E,
        T,
        integrator,
        f"scan of the spectral radius + Brent, relative tolerance {SCAN_RTOL:g}",
        omega_at,
    )


def max_force_gain(
    ctl: PositionController,
    k_E: float,
    *,
    T: float | None = None,
    integrator: str = "forward",
) -> float:
    """The report's "max k_f k_E": largest ``k_f k_E`` for which the force loop is stable.

    See :func:`force_gain_bound` for the method and the crossing frequency. Returns ``0.0`` when
    the loop is unstable already at ``k_f = 0`` (``Go`` unstable in contact), ``inf`` when it is
    stable for every ``k_f``.
    """
    return force_gain_bound(ctl, k_E, T=T, integrator=integrator).g_max


# ----------------------------------------------------------------------------- verdict
@dataclass(frozen=True)
class Verdict:
    """Stability verdict of the force loop at one setting, for readouts.

    Attributes
    ----------
    stable : bool
    growth_rate : float
        Largest real part of the poles (1/s); for the sampled loop ``ln(rho)/T`` with ``rho``
        the spectral radius, its s-plane equivalent.
    spectral_radius : float or None
        Largest ``|z|`` of the sampled loop (``None`` in continuous time).
    poles : ndarray
        s-plane (continuous) or z-plane (sampled) poles.
    """

    stable: bool
    growth_rate: float
    spectral_radius: float | None
    poles: np.ndarray = field(repr=False)

    @property
    def message(self) -> str:
        """E.g. ``"stable: largest real part -0.0207 1/s"`` or ``"unstable: ... +0.3 1/s"``."""
        word = "stable" if self.stable else "unstable"
        if self.spectral_radius is None:
            return f"{word}: largest real part {self.growth_rate:+.3g} 1/s"
        return (
            f"{word}: spectral radius {self.spectral_radius:.6f} "
            f"(growth rate {self.growth_rate:+.3g} 1/s)"
        )

    def __str__(self) -> str:
        return self.message


def stability(
    ctl: PositionController,
    k_E: float,
    k_f: float,
    *,
    T: float | None = None,
    integrator: str = "forward",
) -> Verdict:
    """Stability verdict of the force loop in contact for one ``(k_E, k_f)``; never raises for a reachable unstable design."""
    poles = force_loop_poles(ctl, k_E, k_f, T=T, integrator=integrator)
    if T is None:
        rate = float(np.max(poles.real))
        return Verdict(stable=rate < 0, growth_rate=rate, spectral_radius=None, poles=poles)
    rho = float(np.max(np.abs(poles)))
    rate = math.log(rho) / T if rho > 0 else -math.inf
    return Verdict(stable=rho < 1.0, growth_rate=rate, spectral_radius=rho, poles=poles)


# ----------------------------------------------------------------------------- root locus
_PERMS = np.array(list(itertools.permutations(range(5))))


@dataclass(frozen=True)
class RootLocus:
    """Root locus of the force loop in ``g = k_f k_E`` for one ``k_E`` (Figs. 6, 7).

    Attributes
    ----------
    gains : ndarray, shape (n,)
        Values of ``k_f k_E``, increasing from 0.
    roots : ndarray of complex, shape (n, 5)
        ``roots[:, j]`` is branch ``j``, continuous in ``g``.
    poles : ndarray, shape (5,)
        Open-loop poles (``g = 0``): the poles of ``Go``.
    zeros : ndarray
        Finite zero of ``Go`` (``-k_s/c_s``), where one branch ends.
    bound : ForceGainBound
        The continuous-time bound; its ``g_max`` is among ``gains`` when in range.
    breakaway : ndarray
        Real-axis break-in/breakaway points inside the range (1/s).
    k_E : float
    """

    gains: np.ndarray
    roots: np.ndarray
    poles: np.ndarray
    zeros: np.ndarray
    bound: ForceGainBound
    breakaway: np.ndarray
    k_E: float


def _batched_roots(P, N, gains):
    """Roots of ``P + g N`` for many ``g`` at once, from balanced companion matrices."""
    n = len(P) - 1
    Nf = np.concatenate([np.zeros(len(P) - len(N)), N])
    coeffs = P[None, :] + gains[:, None] * Nf[None, :]
    comp = np.zeros((len(gains), n, n))
    comp[:, 0, :] = -coeffs[:, 1:] / coeffs[:, :1]
    comp[:, np.arange(1, n), np.arange(n - 1)] = 1.0
    return np.linalg.eigvals(comp)


def _match_pairs(A, B):
    """Best permutation (by total distance) from each row of ``A`` to the same row of ``B``.

    Returns ``best`` (``best[k, i] = j``: root ``i`` of ``A[k]`` continues as root ``j`` of
    ``B[k]``) and how far each root moved.
    """
    D = np.abs(B[:, None, :] - A[:, :, None])  # D[k, i, j] = |B[k, j] - A[k, i]|
    cost = D[:, np.arange(5)[None, :], _PERMS].sum(axis=2)  # (n, 120)
    best = _PERMS[np.argmin(cost, axis=1)]
    moved = np.take_along_axis(D, best[:, :, None], axis=2)[:, :, 0]  # (n, 5)
    return best, moved


def root_locus(
    ctl: PositionController,
    k_E: float,
    g_max: float | None = None,
    *,
    rel_step: float = 0.03,
    max_points: int = 3000,
    bound: ForceGainBound | None = None,
) -> RootLocus:
    """Root locus of ``P(s) + g N(s)`` for ``0 <= g <= g_max`` with smooth branches.

    The gain grid is built here rather than by ``control.root_locus_map``: its automatic gains
    are refined against an *absolute* tolerance of 5 % of the plot extent, so with poles spanning
    -0.003 to +-j226 (pole set #2, ``k_E = 1e5``) the near-origin branches get almost no points,
    and it finds roots from ``ss2tf``-style coefficients which here carry rounding residues where
    the cancelled ``1/s`` used to be. Instead, a logarithmic plus linear grid is refined until
    every root moves by at most ``rel_step`` of its own magnitude per step (so fast and
    near-origin poles are resolved alike), with the exact stability crossing and the real-axis
    breakaway points inserted.

    Parameters
    ----------
    ctl : PositionController
    k_E : float
        Barrier stiffness (N/m), >= 0.
    g_max : float, optional
        Upper end of ``k_f k_E``; default 1.05 times the stability bound (the report's figures
        run a little past it), or 1e4 when the bound is 0 or infinite.
    rel_step : float
        Largest relative move of a root between consecutive gains.
    max_points : int
        Cap on the number of gains.
    bound : ForceGainBound, optional
        The continuous-time bound of this ``ctl`` and ``k_E`` if already computed (it is not
        computed again).

    Returns
    -------
    RootLocus
    """
    _check_ctl(ctl)
    k_E = check_positive("k_E", k_E, "N/m (at k_E = 0 there is no force loop, hence no locus)")
    if (
        isinstance(max_points, bool)
        or not isinstance(max_points, (int, np.integer))
        or max_points < 2
    ):
        raise ValueError(f"max_points must be an integer >= 2; got {max_points!r}")
    if bound is None:
        bound = force_gain_bound(ctl, k_E)
    elif not isinstance(bound, ForceGainBound) or bound.T is not None or bound.k_E != k_E:
        raise ValueError(
            "bound must be the continuous-time ForceGainBound of this k_E (from "
            f"force_gain_bound(ctl, k_E)); got {bound!r}"
        )
    if g_max is None:
        g_max = 1.05 * bound.g_max if 0 < bound.g_max < math.inf else 1e4
    g_max = check_positive("g_max", g_max)
    rel_step = check_positive("rel_step", rel_step)
    P, N = force_loop_polynomials(ctl, k_E)

    # Breakaway points: real roots of P'N - PN' = 0 with a real gain in range.
    dP, dN = np.polyder(P), np.polyder(N)
    cand = np.roots(psub(pmul(dP, N), pmul(P, dN)))
    brk, brk_g = [], []
    for s in cand:
        if abs(s.imag) <= 1e-9 * max(1.0, abs(s)):
            g = -np.polyval(P, s.real) / np.polyval(N, s.real)
            if 0 < g <= g_max:
                brk.append(s.real)
                brk_g.append(g)
    special = [g for g in [bound.g_max, *brk_g] if 0 < g <= g_max]
    gains = np.unique(
        np.concatenate(
            [[0.0], np.geomspace(g_max * 1e-7, g_max, 80), np.linspace(0, g_max, 41), special]
        )
    )
    raw_poles = np.roots(P)  # P = closed_loop_polynomial(...), whose roots open_loop_poles gives
    scale_floor = 1e-9 * max(1.0, float(np.max(np.abs(raw_poles))))

    def too_coarse(A, B):  # a step is too coarse if a root moved more than rel_step of itself
        _, moved = _match_pairs(A, B)
        return np.any(moved > rel_step * np.maximum(np.abs(A), scale_floor), axis=1)

    raw = _batched_roots(P, N, gains)
    coarse = too_coarse(raw[:-1], raw[1:])
    for _ in range(40):  # halve the coarse steps; only new gains are solved
        idx = np.flatnonzero(coarse)[: max(0, max_points - len(gains))]
        if len(idx) == 0:
            break
        mids = 0.5 * (gains[idx] + gains[idx + 1])
        new = _batched_roots(P, N, mids)
        left, right = too_coarse(raw[idx], new), too_coarse(new, raw[idx + 1])
        coarse[idx] = left
        coarse = np.insert(coarse, idx + 1, right)
        gains = np.insert(gains, idx + 1, mids)
        raw = np.insert(raw, idx + 1, new, axis=0)
    best, _ = _match_pairs(raw[:-1], raw[1:])
    idx = np.empty((len(gains), 5), dtype=int)
    idx[0] = np.arange(5)
    for k in range(len(gains) - 1):
        idx[k + 1] = best[k][idx[k]]
    roots = np.take_along_axis(raw, idx, axis=1)
    zeros = np.roots(_strip(N))
    return RootLocus(
        gains=gains,
        roots=roots,
        poles=_polished(P, raw_poles),  # open_loop_poles(ctl, k_E), without solving P again
        zeros=zeros,
        bound=bound,
        breakaway=np.array(brk),
        k_E=k_E,
    )


# ----------------------------------------------------------------------------- steady state
@dataclass(frozen=True)
class SteadyState:
    """Equilibrium of the combined position/force loop (eqs. 19-24), when the loop is stable.

    Attributes
    ----------
    y : float
        End-effector position (m), eq. (19) in contact, ``x_d + k_f f_d`` off the barrier.
    f_e : float
        Contact force (N), eqs. (20)/(24).
    in_contact : bool
        Whether the equilibrium lies on the barrier. The contact is unilateral: when
        ``x_d + k_f f_d < x_E`` the end effector rests off the barrier with ``f_e = 0`` and
        eq. (19) does not apply.
    e_y : float
        Position error ``y - x_E`` (m), eq. (23).
    e_f : float
        Force error ``f_d - f_e`` (N), eq. (21).
    """

    y: float
    f_e: float
    in_contact: bool
    e_y: float
    e_f: float


def steady_state(*, x_d: float, f_d: float, x_E: float, k_E: float, k_f: float) -> SteadyState:
    """Steady state of the stable loop with ``H = k_f`` from the integral action (``Go(0) = 1``, ``G_E(0) = 0``).

    ``y = (x_d + k_f f_d + k_E k_f x_E)/(1 + k_E k_f)`` (19); pure force control (``x_d = x_E``):
    ``f_e = k_E k_f f_d/(1 + k_E k_f)`` (20), ``e_f = f_d/(1 + k_E k_f)`` (21); a position error
    ``x_d = x_E + delta`` with ``f_d = 0``: ``e_y = delta/(1 + k_E k_f)`` (23),
    ``f_e = k_E delta/(1 + k_E k_f)`` (24).

    Parameters
    ----------
    x_d : float
        Desired position (m).
    f_d : float
        Desired contact force (N).
    x_E : float
        Barrier location (m).
    k_E : float
        Barrier stiffness (N/m), >= 0.
    k_f : float
        Force-feedback gain (m/N), >= 0.
    """
    x_d = check_real("x_d", x_d)
    f_d = check_real("f_d", f_d)
    x_E = check_real("x_E", x_E)
    k_E, k_f = _check_gains(k_E, k_f)
    free = x_d + k_f * f_d  # x_i with f_e = 0: where the loop rests off the barrier
    if free < x_E or k_E == 0.0:
        return SteadyState(y=free, f_e=0.0, in_contact=False, e_y=free - x_E, e_f=f_d)
    g = k_E * k_f
    y = (x_d + k_f * f_d + g * x_E) / (1.0 + g)  # eq. (19)
    f_e = k_E * (y - x_E)  # eqs. (20), (24)
    return SteadyState(y=y, f_e=f_e, in_contact=True, e_y=y - x_E, e_f=f_d - f_e)


# ----------------------------------------------------------------------------- step response
def gp_step_response(ctl: PositionController, t_end: float | None = None, n: int = 501):
    """Exact unit-step response of the free-motion position loop ``Gp(s)`` (eq. 10).

    Realisation of Fig. 3 with ``q = integral of (x_i - x_e) dt``: ``u = k5 q - k1 x_r - k2 dx_r/dt
    - k3 x_e - k4 dx_e/dt`` (eq. 9), ``dq/dt = x_i - x_e``; for a unit step of ``x_i`` the state
    ``w = [x; q; 1]`` obeys ``dw/dt = M w`` and is stepped exactly on a uniform grid by
    ``w_{k+1} = expm(M dt) w_k``.

    Parameters
    ----------
    ctl : PositionController
    t_end : float, optional
        Duration (s); default ``10 / min|Re p_i|`` (settled to 0.03 % for the report's pole
        sets; repeated poles settle more slowly: 3 % for five poles at -5 1/s).
    n : int
        Number of instants, >= 2.

    Returns
    -------
    t : ndarray, shape (n,)
        Times (s), uniform from 0.
    y : ndarray, shape (n,)
        ``x_e`` per unit of ``x_i`` (m/m); tends to ``Gp(0) = 1``.
    """
    if not isinstance(ctl, PositionController):
        raise ValueError(f"ctl must be a PositionController; got {type(ctl).__name__}")
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 2:
        raise ValueError(f"n must be an integer >= 2; got {n!r}")
    if t_end is None:
        t_end = 10.0 / float(np.min(np.abs(np.real(ctl.poles))))
    t_end = check_positive("t_end", t_end, "s")
    plant = ctl.plant
    K4, k5 = ctl.gains[:4], ctl.k5
    M = np.zeros((6, 6))
    M[:4, :4] = plant.A(0.0) - plant.B @ K4[None, :]  # u = k5 q - K4 x, eq. (9)
    M[:4, 4] = plant.B[:, 0] * k5
    M[4, 2] = -1.0  # dq/dt = x_i - x_e, x_i = 1
    M[4, 5] = 1.0
    t = np.linspace(0.0, t_end, int(n))
    E = expm(M * (t[1] - t[0]))
    w = np.zeros(6)
    w[5] = 1.0
    y = np.empty(len(t))
    for k in range(len(t)):
        y[k] = w[2]
        w = E @ w
    return t, y

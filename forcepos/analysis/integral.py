"""Integral force control ``H = k_f + k_i/s`` (section IV): the exact (k_f, k_i) stability region and the largest stable k_i."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.optimize import brentq, minimize_scalar

from .._checks import check_choice, check_integer
from .._poly import horner, padd
from ..options import check_loop
from .bounds import affine_crossings, first_stable_interval, loop_gain_bound
from .crossings import tustin_polynomial
from .verdict import period_text

__all__ = [
    "gain_plane_polynomials",
    "gain_plane_matrices",
    "GainPlane",
    "gain_plane",
    "IntegralBound",
    "loop_integral_bound",
    "IntegralRegion",
    "loop_integral_region",
    "REGION_POINTS",
    "MAX_REGION_POINTS",
    "EDGE_RTOL",
]

#: Boundary points of an :class:`IntegralRegion` (each on the boundary to rounding level; the
#: spacing is refined where the boundary turns).
REGION_POINTS = 240

#: Most edge points :func:`loop_integral_region` computes (each costs a bound with
#: ``method="bounds"``).
MAX_REGION_POINTS = 100_000


# ----------------------------------------------------------------------------- the gain plane
def _check_plane_loop(loop):
    if loop.k_E <= 0.0:
        raise ValueError(
            f"k_E must be > 0 N/m for the (k_f, k_i) plane (g = k_f k_E, h = k_i k_E); got "
            f"{loop.k_E!r}"
        )
    if loop.T is not None and loop.integrator != "forward":
        raise ValueError(
            "the (k_f, k_i) plane is exact for the continuous loop and the forward-rectangle "
            f"sampled loop; with integrator = {loop.integrator!r} the gains enter the matrix "
            "exponential and there is no closed form"
        )
    return loop


def gain_plane_polynomials(loop):
    """``(P0, N_g, N_h)``: the continuous loop's characteristic polynomial ``P0 + g N_g + h N_h``.

    ``g = k_f k_E`` and ``h = k_i k_E`` (1/s). The integral is a factor ``1/s`` of ``H``, so
    ``H = (k_f s + k_i)/s`` turns the loop's ``P(s) + g N(s)`` at ``k_i = 0``
    (:meth:`forcepos.loop.Loop.polynomials`) into ``s P(s) + g s N(s) + h N(s)``: affine in
    ``g`` and ``h`` jointly, exactly (the polynomials of the loop without ``w``, times ``s``).
    The loop's own ``k_f`` and ``k_i`` are ignored. Highest power first.

    Parameters
    ----------
    loop : Loop
        A continuous-time loop with ``k_E > 0``; its ``k_f``, ``k_i`` are not used.
    """
    check_loop(loop)
    _check_plane_loop(loop)
    if loop.k_f or loop.k_i:  # the loop without w (its polynomials are cached on it)
        loop = replace(loop, k_f=0.0, k_i=0.0)
    base = loop.polynomials()
    return np.append(base.P, 0.0), np.append(base.N, 0.0), np.asarray(base.N, float)


def gain_plane_matrices(loop):
    """``(M0, M_g, M_h)``: the sampled loop's contact sample matrix ``M0 + g M_g + h M_h``.

    Forward-rectangle controller, states including ``w``: ``x_i[k] = x_d + k_f e_f[k] + k_i
    w[k]`` enters only ``q[k+1] = q[k] + T (x_i[k] - x_e[k])``, so ``g`` and ``h`` change one row
    of the jump and ``M`` by a rank-one term, affine in both. Built from the loop at
    ``k_i = 1/k_E`` and ``2/k_E`` (:meth:`~forcepos.loop.Loop.sample_matrix_at`); its own
    ``k_f``, ``k_i`` are ignored.

    Parameters
    ----------
    loop : Loop
        A sampled loop (forward-rectangle controller) with ``k_E > 0``; its ``k_f``, ``k_i`` are not
        used.
    """
    check_loop(loop)
    _check_plane_loop(loop)
    if loop.T is None:
        raise ValueError("gain_plane_matrices is the sampled loop's: give a sampling period T")
    one = replace(loop, k_f=0.0, k_i=1.0 / loop.k_E)
    two = replace(loop, k_f=0.0, k_i=2.0 / loop.k_E)
    A1, A2 = one.sample_matrix_at(0.0), two.sample_matrix_at(0.0)
    M_h = A2 - A1
    return A1 - M_h, one.sample_matrix_at(1.0) - A1, M_h


# ----------------------------------------------------------------------------- k_i at one k_f
@dataclass(frozen=True)
class IntegralBound:
    """The largest stable integral gain ``k_i`` at one ``k_f`` (the loop in contact).

    Attributes
    ----------
    k_i_max : float
        Supremum (m/(N s)) of the stable interval of ``k_i`` that starts at ``0+``; 0 if the loop
        is unstable for every small ``k_i > 0`` (its ``k_i = 0`` loop is), ``inf`` if stable for
        every ``k_i > 0``.
    omega : float
        Crossing frequency at ``k_i_max`` (rad/s; sampled: ``theta / T``); ``nan`` if none.
    intervals : tuple of (float, float)
        Every open interval of ``k_i > 0`` (m/(N s)) on which the loop is stable.
    k_f, k_E : float
        The force gain (m/N) and the barrier stiffness (N/m).
    T : float or None
    method : str
    """

    k_i_max: float
    omega: float
    intervals: tuple
    k_f: float
    k_E: float
    T: float | None = None
    method: str = ""

    @property
    def h_max(self) -> float:
        """``k_i_max k_E`` (1/s)."""
        return self.k_i_max * self.k_E

    def describe(self) -> str:
        """One line, e.g. ``max k_i = 0.0107 m/(N s) at k_f = 0.01 m/N (continuous; ...)``."""
        where = period_text(self.T)
        head = f"max k_i = {self.k_i_max:.6g} m/(N s) at k_f = {self.k_f:.4g} m/N ({where}"
        if math.isfinite(self.omega):
            return f"{head}; crossing at {self.omega:.4g} rad/s)"
        return head + ")"


def loop_integral_bound(loop) -> IntegralBound:
    """:func:`integral_gain_bound` of a :class:`~forcepos.loop.Loop` at its ``k_f`` (its ``k_i`` ignored).

    Parameters
    ----------
    loop : Loop
        The loop at its ``k_f``, continuous or sampled (forward-rectangle), ``k_E > 0``.
    """
    check_loop(loop)
    return gain_plane(loop).bound_at(loop.k_f)


@dataclass(frozen=True, eq=False)
class GainPlane:
    """The loop in contact as an affine function of ``g = k_f k_E`` and ``h = k_i k_E``.

    ``parts`` is :func:`gain_plane_polynomials`' ``(P0, N_g, N_h)`` (continuous) or
    :func:`gain_plane_matrices`' ``(M0, M_g, M_h)`` (sampled); built once by
    :func:`gain_plane`, it answers every question in the plane without building the loop again.

    Attributes
    ----------
    k_E : float
        Barrier stiffness (N/m), > 0.
    T : float or None
        Sampling period (s), ``None`` for the continuous-time loop.
    parts : tuple of ndarray
        ``(P0, N_g, N_h)`` (continuous, highest power first) or ``(M0, M_g, M_h)`` (sampled).
    """

    k_E: float
    T: float | None
    parts: tuple

    def describe(self) -> str:
        """One line: the loop in contact at ``k_E`` (N/m), continuous or sampled, as an affine
        function of ``g`` and ``h``."""
        form = "s P(s) + g s N(s) + h N(s)" if self.T is None else "M0 + g M_g + h M_h"
        return (
            f"loop in contact at k_E = {self.k_E:.6g} N/m ({period_text(self.T)}) in the gain "
            f"plane: {form}, g = k_f k_E, h = k_i k_E (1/s)"
        )

    def bound_at(self, k_f: float) -> IntegralBound:
        """The largest stable ``k_i`` at ``k_f`` (m/N): the first crossing in ``h``, exactly.

        Parameters
        ----------
        k_f : float
            Force-feedback gain (m/N), >= 0.
        """
        g, k_E, T = k_f * self.k_E, self.k_E, self.T
        if T is None:
            P0, N_g, N_h = self.parts
            base = padd(P0, g * N_g)
            found = affine_crossings(base, N_h)
            method = "exact: imaginary-axis crossings of s P(s) + g s N(s) + h N(s) in h"
        else:
            M0, M_g, M_h = self.parts
            base = M0 + g * M_g
            found = affine_crossings(base, base + M_h, T)
            method = "exact: unit-circle crossings of M0 + g M_g + h M_h in h (Tustin map)"
        h_max, omega, intervals = first_stable_interval(*found)
        return IntegralBound(
            k_i_max=float(h_max / k_E),
            omega=float(omega),
            intervals=tuple((lo / k_E, hi / k_E) for lo, hi in intervals),
            k_f=float(k_f),
            k_E=float(k_E),
            T=T,
            method=method,
        )


def gain_plane(loop) -> GainPlane:
    """The :class:`GainPlane` of a loop (its ``k_f``, ``k_i`` ignored).

    Parameters
    ----------
    loop : Loop
        The loop, continuous or sampled (forward-rectangle), ``k_E > 0``.
    """
    check_loop(loop)
    _check_plane_loop(loop)
    if loop.T is None:
        return GainPlane(loop.k_E, None, gain_plane_polynomials(loop))
    return GainPlane(loop.k_E, loop.T, gain_plane_matrices(loop))


# ----------------------------------------------------------------------------- the region
@dataclass(frozen=True)
class IntegralRegion:
    """The stability region of the loop in contact in the ``(k_f, k_i)`` plane, for one ``k_E``.

    The region is ``0 < k_i < k_i_max(k_f)`` for ``0 <= k_f < k_f_end``: at ``k_i = 0+`` the
    integral adds a pole at ``s = 0-`` (``z = 1-``), so the region starts from the ``k_i = 0``
    loop's stable interval ``[0, k_f_end)``; its upper edge is where a pair of poles crosses the
    imaginary axis (continuous) or the unit circle (sampled). That edge is drawn exactly: each
    point solves the characteristic equation at ``s = j omega`` (``z = exp(j omega T)``), which
    is affine in ``g = k_f k_E`` and ``h = k_i k_E``, for both gains (the D-decomposition of the
    gain plane); see :func:`loop_integral_region` for the check and the fallback.

    Attributes
    ----------
    k_f, k_i : ndarray
        The upper edge, from ``k_f = 0`` to ``(k_f_end, 0)`` (m/N, m/(N s)).
    omega : ndarray
        Crossing frequency at each edge point (rad/s; sampled ``theta / T``).
    k_f_end : float
        Where the edge meets ``k_i = 0``: the ``k_i = 0`` loop's bound ``max k_f k_E / k_E``.
    k_i_top, k_f_top : float
        The highest point of the region: the largest stable ``k_i`` over all ``k_f`` and the
        ``k_f`` where it is reached.
    k_E : float
    T : float or None
    method : str
    loop : Loop
        The loop the region is of (its ``k_f``, ``k_i`` ignored).
    plane : GainPlane
        The loop in the gain plane; :meth:`bound_at` uses it.
    """

    k_f: np.ndarray
    k_i: np.ndarray
    omega: np.ndarray
    k_f_end: float
    k_i_top: float
    k_f_top: float
    k_E: float
    T: float | None
    method: str
    loop: object = field(repr=False, default=None)
    plane: GainPlane = field(repr=False, default=None)

    def bound_at(self, k_f: float) -> IntegralBound:
        """The exact largest stable ``k_i`` at ``k_f`` (m/N) (:meth:`GainPlane.bound_at`).

        Parameters
        ----------
        k_f : float
            Force-feedback gain (m/N), >= 0.
        """
        return self.plane.bound_at(k_f)

    def outline(self):
        """``(k_f, k_i)`` of the whole boundary, closed along ``k_i = 0`` (for drawing)."""
        if not len(self.k_f):
            return np.zeros(0), np.zeros(0)
        return np.r_[self.k_f, 0.0, self.k_f[0]], np.r_[self.k_i, 0.0, self.k_i[0]]

    def describe(self) -> str:
        """One line: the largest stable ``k_i`` and where, and the ``k_f`` range."""
        where = period_text(self.T)
        if not len(self.k_f):
            return f"no stable (k_f, k_i > 0) at k_E = {self.k_E:,.0f} N/m ({where})"
        return (
            f"stable for 0 < k_i < k_i_max(k_f), 0 <= k_f < {self.k_f_end:.4g} m/N; largest "
            f"k_i = {self.k_i_top:.4g} m/(N s) at k_f = {self.k_f_top:.4g} m/N ({where})"
        )


def loop_integral_region(
    loop, *, points: int = REGION_POINTS, method: str = "curve"
) -> IntegralRegion:
    """:func:`integral_region` of a :class:`~forcepos.loop.Loop` (its ``k_f``, ``k_i`` ignored).

    ``method="curve"`` (default): the edge from the D-decomposition curve, checked at its
    highest point against :func:`loop_integral_bound` (the largest stable
    ``k_i`` at that ``k_f``, found independently); should they differ by more than
    :data:`EDGE_RTOL` (an edge of another shape, e.g. one the sampled loop's ``z = -1`` line
    cuts), the edge is computed as ``method="bounds"`` does: :func:`loop_integral_bound` at
    each of ``points`` values of ``k_f`` (exact too, about 100 times slower).

    Parameters
    ----------
    loop : Loop
        The loop, continuous or sampled (forward-rectangle), ``k_E > 0``.
    points : int
        Number of edge points: an integer from 16 to 100,000
        (:data:`forcepos.analysis.integral.MAX_REGION_POINTS`).
    method : {"curve", "bounds"}
        The edge from the D-decomposition curve (checked at its top), or from the bound at each of
        ``points`` values of ``k_f``.
    """
    check_loop(loop)
    _check_plane_loop(loop)
    check_choice("method", method, ("curve", "bounds"))
    points = check_integer("points", points, minimum=16, maximum=MAX_REGION_POINTS)
    loop = replace(loop, k_f=0.0, k_i=0.0)
    k_E, T = loop.k_E, loop.T
    start = loop_gain_bound(loop)  # the k_i = 0 loop: where the edge meets k_i = 0
    where = "continuous" if T is None else "sampled"
    plane = gain_plane(loop)
    if not start.stable_at_zero or not (0.0 < start.g_max < math.inf):
        return IntegralRegion(
            np.zeros(0), np.zeros(0), np.zeros(0), 0.0, 0.0, 0.0, k_E, T, "empty", loop, plane
        )
    edge = None
    if method == "curve":
        edge = _edge_by_curve(plane, start, points)
        if edge is not None and not _edge_agrees(plane, edge):
            edge = None
    how = (
        f"exact edge ({where}): D-decomposition of the characteristic equation, affine in "
        "k_f k_E and k_i k_E"
    )
    if edge is None:
        edge = _edge_by_bounds(plane, start, points)
        how = f"exact edge ({where}): the largest stable k_i at each k_f"
    g, h, omega, top = edge
    return IntegralRegion(
        k_f=g / k_E,
        k_i=h / k_E,
        omega=omega,
        k_f_end=start.g_max / k_E,
        k_i_top=top[1] / k_E,
        k_f_top=top[0] / k_E,
        k_E=k_E,
        T=T,
        method=how,
        loop=loop,
        plane=plane,
    )


#: Relative agreement the D-decomposition edge must show with the largest stable ``k_i``
#: found independently at the same ``k_f`` (:func:`loop_integral_bound`).
EDGE_RTOL = 1e-5


def _edge_agrees(plane, edge) -> bool:
    """Whether the independent bound at the edge's highest point is that point."""
    top = edge[3]
    return math.isclose(plane.bound_at(top[0] / plane.k_E).h_max, top[1], rel_tol=EDGE_RTOL)


def _edge_by_curve(plane, start, points):
    """``(g, h, omega, top)`` from the D-decomposition curve, or ``None``."""
    curve, nu_c = _plane_curve(plane, start)
    nu = _edge_parameters(curve, nu_c, points)
    if nu is None:
        return None
    g, h = curve(nu)
    omega = _to_omega(nu, plane.T)
    g[0] = 0.0  # where g = 0 (Brent's method)
    g[-1], h[-1] = start.g_max, 0.0  # the end is the k_i = 0 bound itself
    h = np.maximum(h, 0.0)
    return g, h, omega, _top(curve, nu, h)


def _edge_by_bounds(plane, start, points):
    """``(g, h, omega, top)`` from the largest stable ``k_i`` at each of ``points`` gains."""
    k_E = plane.k_E
    u = np.linspace(0.0, 1.0, points)
    g = start.g_max * (1.0 - (1.0 - u) ** 2)  # denser towards the end, where the edge drops

    def at(g_i):
        return plane.bound_at(g_i / k_E)

    bounds = [at(g_i) for g_i in g[:-1]]
    h = np.r_[[b.h_max for b in bounds], 0.0]
    omega = np.r_[[b.omega for b in bounds], start.omega]
    i = int(np.argmax(h))
    lo, hi = g[max(i - 1, 0)], g[min(i + 1, len(g) - 1)]
    res = minimize_scalar(
        lambda x: -at(x).h_max, bounds=(lo, hi), method="bounded", options={"xatol": 1e-9 * hi}
    )
    top = (float(res.x), -float(res.fun)) if -res.fun >= h[i] else (float(g[i]), float(h[i]))
    return g, h, omega, top


def _plane_curve(plane, start):
    """``curve(nu) -> (g, h)``: the D-decomposition curve and its parameter at the ``k_i = 0`` end.

    Continuous: ``nu = omega`` and the characteristic polynomial at ``s = j omega``. Sampled: the
    Tustin variable, ``z = (1 + j nu T/2)/(1 - j nu T/2)``, on the Tustin polynomials of
    ``M0``, ``M0 + M_g``, ``M0 + M_h`` (:func:`~forcepos.analysis.crossings.tustin_polynomial`).
    """
    T = plane.T
    if T is None:
        Q0, Qg, Qh = plane.parts
        nu_c = start.omega
    else:
        M0, M_g, M_h = plane.parts
        q0 = tustin_polynomial(M0, T)
        Q0, Qg, Qh = q0, tustin_polynomial(M0 + M_g, T) - q0, tustin_polynomial(M0 + M_h, T) - q0
        nu_c = 2.0 / T * math.tan(0.5 * start.omega * T)

    lists = [list(map(float, q)) for q in (Qg, Qh, Q0)]

    def curve(nu):
        if np.ndim(nu) == 0:  # a scalar (the searches): Horner's rule on Python floats
            s = 1j * float(nu)
            a, b, c = (horner(q, s) for q in lists)
            c = -c
            det = a.real * b.imag - a.imag * b.real
            if det == 0.0:
                return math.nan, math.nan
            return (
                (c.real * b.imag - c.imag * b.real) / det,
                (a.real * c.imag - a.imag * c.real) / det,
            )
        s = 1j * np.asarray(nu, dtype=float)
        a, b, c = np.polyval(Qg, s), np.polyval(Qh, s), -np.polyval(Q0, s)
        # g a + h b = c, real and imaginary parts
        with np.errstate(divide="ignore", invalid="ignore"):
            det = a.real * b.imag - a.imag * b.real
            g = (c.real * b.imag - c.imag * b.real) / det
            h = (a.real * c.imag - a.imag * c.real) / det
        return g, h

    return curve, float(nu_c)


def _to_omega(nu, T):
    return np.asarray(nu, float) if T is None else 2.0 / T * np.arctan(0.5 * np.asarray(nu) * T)


def _edge_parameters(curve, nu_c, points):
    """Parameters of the edge: from where ``g = 0`` up to ``nu_c`` (``h = 0``), refined so that
    consecutive points are close in the plane; ``None`` if the curve does not reach ``g = 0``
    with ``h > 0`` on the way (an edge of another shape)."""
    grid = nu_c * np.geomspace(1e-6, 1.0, 4 * points)
    g, h = curve(grid)
    inside = np.isfinite(g) & np.isfinite(h) & (g >= 0.0)
    if not inside[-1]:
        return None
    i = len(grid) - 1
    while i > 0 and inside[i - 1]:
        i -= 1
    if i == 0:
        return None
    nu0 = brentq(lambda v: curve(v)[0], grid[i - 1], grid[i], xtol=1e-14 * grid[i], rtol=1e-15)
    t = np.linspace(math.log(nu0), math.log(nu_c), points)
    for _ in range(6):  # insert midpoints where the edge turns or jumps in the plane
        g, h = curve(np.exp(t))
        scale_g = max(float(np.max(np.abs(g))), 1e-300)
        scale_h = max(float(np.max(np.abs(h))), 1e-300)
        step = np.hypot(np.diff(g) / scale_g, np.diff(h) / scale_h)
        wide = np.flatnonzero(step > 2.0 / points)
        if not wide.size or len(t) > 4 * points:
            break
        t = np.sort(np.r_[t, 0.5 * (t[wide] + t[wide + 1])])
    g, h = curve(np.exp(t))
    if not (np.all(np.isfinite(g)) and np.all(h[1:-1] > 0.0)):
        return None
    return np.exp(t)


def _top(curve, nu, h):
    """``(g, h)`` of the highest edge point: the grid's highest, refined by a bounded search."""
    i = int(np.argmax(h))
    g_i, h_i = (float(v) for v in curve(nu[i]))
    if 0 < i < len(nu) - 1:
        lo, hi = math.log(nu[i - 1]), math.log(nu[i + 1])
        res = minimize_scalar(
            lambda t: -curve(math.exp(t))[1],
            bounds=(lo, hi),
            method="bounded",
            options={"xatol": 1e-12 * max(1.0, abs(lo))},
        )
        g_top, h_top = (float(v) for v in curve(math.exp(res.x)))
        if h_top >= h_i:
            return g_top, h_top
    return g_i, h_i

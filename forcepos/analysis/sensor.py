"""The force sensor at the wrist (section IV): it measures the end effector's inertia force too, so the force loop stays closed in free motion; its bound there in k_f."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from .._poly import psub
from ..options import check_loop
from .bounds import affine_crossings, first_stable_interval
from .verdict import period_text

__all__ = [
    "FreeMotionBound",
    "loop_free_motion_bound",
]

#: The force gain (m/N) at which the loop's dependence on ``k_f`` is sampled: the polynomial and
#: the sample matrix are affine in ``k_f``, so any nonzero value gives the same line.
_K_F_REF = 0.01


@dataclass(frozen=True)
class FreeMotionBound:
    """Stability bound of the loop in free motion in the force gain ``k_f`` itself.

    With the wrist sensor the loop reads ``f_s = f_e + m_e d^2x_e/dt^2``; off the barrier
    ``f_e = 0`` but the inertia force remains, so the force loop closes through the end
    effector's acceleration and ``k_f`` moves the free-motion poles away from the designed ones
    (the tip sensor reads 0 there: its free-motion loop does not depend on ``k_f``,
    ``k_f_max = inf``). ``g = k_f k_E`` is 0 off the barrier whatever ``k_f``, so this bound is
    in ``k_f`` (m/N).

    Attributes
    ----------
    k_f_max : float
        Supremum of the stable interval of ``k_f >= 0`` that starts at 0 (m/N); ``inf`` if
        stable for every ``k_f``; 0 if unstable already at ``k_f = 0``.
    omega : float
        Crossing frequency at ``k_f_max`` (rad/s; sampled ``theta / T``); ``nan`` if none.
    intervals : tuple of (float, float)
        Every open interval of ``k_f >= 0`` (m/N) on which the free-motion loop is stable.
    sensor : str
    T : float or None
    method : str
    """

    k_f_max: float
    omega: float
    intervals: tuple
    sensor: str
    T: float | None = None
    method: str = ""

    def describe(self) -> str:
        """One line, e.g. ``free motion, wrist sensor: max k_f = 0.0931 m/N (...)``."""
        where = period_text(self.T)
        head = f"free motion, {self.sensor} sensor: max k_f = {self.k_f_max:.6g} m/N ({where}"
        if math.isinf(self.k_f_max):
            return head + "; the free-motion loop does not depend on k_f)"
        if math.isfinite(self.omega):
            return f"{head}; crossing at {self.omega:.4g} rad/s)"
        return head + ")"


def loop_free_motion_bound(loop) -> FreeMotionBound:
    """:func:`free_motion_force_bound` of a :class:`~forcepos.loop.Loop` (its ``k_E``, ``k_f`` ignored).

    Parameters
    ----------
    loop : Loop
        The loop; its ``k_E`` and ``k_f`` are not used (continuous, or sampled with
        ``integrator="forward"``).
    """
    check_loop(loop)
    T = loop.T
    if T is not None and loop.integrator != "forward":
        raise ValueError(
            "the free-motion bound in k_f is exact for the continuous loop and the "
            f"forward-rectangle sampled loop; got integrator = {loop.integrator!r}"
        )
    zero = replace(loop.free_motion(), k_f=0.0)
    ref = zero.with_gain(_K_F_REF)
    if T is None:
        P0 = zero.polynomials().P
        N = psub(ref.polynomials().P, P0) / _K_F_REF
        found = affine_crossings(P0, N)  # k_f itself is the gain
        method = "exact: imaginary-axis crossings of P(s) + k_f N(s), free motion"
    else:
        M0 = zero.sample_matrix(contact=False)
        M1 = M0 + (ref.sample_matrix(contact=False) - M0) / _K_F_REF  # at k_f = 1 m/N
        found = affine_crossings(M0, M1, T)
        method = "exact: unit-circle crossings of M0 + k_f dM, free motion (Tustin map)"
    k_max, omega, intervals = first_stable_interval(*found)  # inf if k_f does not enter (tip)
    return FreeMotionBound(
        k_f_max=float(k_max),
        omega=float(omega),
        intervals=intervals,
        sensor=loop.sensor,
        T=T,
        method=method,
    )

"""Steady states of the stable loop, eqs. (19)-(24): the report's closed form."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..envelope import check_envelope

__all__ = ["SteadyState", "steady_state", "steady_force", "check_gains"]


def check_gains(k_E, k_f):
    """``(k_E, k_f)`` as floats: barrier stiffness (N/m) and force gain (m/N), both >= 0 and
    inside the validity envelope (:data:`forcepos.envelope.ENVELOPE`).

    Parameters
    ----------
    k_E : float
        Barrier stiffness (N/m), >= 0.
    k_f : float
        Force-feedback gain (m/N), >= 0.
    """
    k_E = check_envelope("k_E", k_E)
    k_f = check_envelope("k_f", k_f)
    return k_E, k_f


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

    def describe(self) -> str:
        """One line, e.g. ``in contact: y = 0.2000196 m (e_y = 1.96e-05 m), f_e = 1.96 N
        (e_f = -1.96 N)``; off the barrier the force is 0 and ``e_y`` is the gap's opposite.

        A steady state of the stable loop only: whether the loop is stable is the verdict's
        (:meth:`forcepos.Loop.verdict`).
        """
        where = "in contact" if self.in_contact else "off the barrier"
        return (
            f"{where}: y = {self.y:.7g} m (e_y = {self.e_y:.3g} m), f_e = {self.f_e:.6g} N "
            f"(e_f = {self.e_f:.3g} N)"
        )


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

    Each argument must lie in the validity envelope (:data:`forcepos.envelope.ENVELOPE`);
    inside it the results are exact to rounding.
    """
    x_d = check_envelope("position", x_d, name="x_d")
    f_d = check_envelope("f_d", f_d)
    x_E = check_envelope("position", x_E, name="x_E")
    k_E, k_f = check_gains(k_E, k_f)
    # The set-point offset first: x_i - x_E with f_e = 0 (where the loop would rest off the
    # barrier). Every quantity below is this offset or f_d over (1 + g), with no difference of
    # nearly equal numbers: f_e keeps its digits at any k_E (forming y first and then
    # k_E (y - x_E) lost them all at k_E >= 1e16 N/m).
    offset, e_y = _rest(x_d, f_d, x_E, k_E, k_f)
    if offset < 0.0 or k_E == 0.0:
        return SteadyState(y=x_E + offset, f_e=0.0, in_contact=False, e_y=offset, e_f=f_d)
    g = k_E * k_f
    f_e = k_E * e_y  # eqs. (20), (24)
    e_f = (f_d - k_E * (x_d - x_E)) / (1.0 + g)  # eq. (21): f_d - f_e, formed without f_d - f_e
    return SteadyState(y=x_E + e_y, f_e=f_e, in_contact=True, e_y=e_y, e_f=e_f)


def _rest(x_d, f_d, x_E, k_E, k_f):
    """The set-point offset ``x_d - x_E + k_f f_d`` (m) and the contact's ``y - x_E`` (m),
    eqs. (19), (23); numbers or arrays."""
    offset = (x_d - x_E) + k_f * f_d
    return offset, offset / (1.0 + k_E * k_f)


def steady_force(*, x_d, f_d, x_E, k_E, k_f) -> np.ndarray:
    """The steady contact force ``f_e`` (N) of :func:`steady_state` for arrays of parameters
    (one value per loop, the same arithmetic, eqs. (20)/(24)): 0 where the loop rests off the
    barrier.

    The arguments are numbers or arrays of one shape, in the units of :func:`steady_state`,
    each inside the validity envelope (checked on its extremes: the envelope's ranges are
    intervals).

    Parameters
    ----------
    x_d : float or array_like
        Desired positions (m).
    f_d : float or array_like
        Desired contact forces (N).
    x_E : float or array_like
        Barrier locations (m).
    k_E : float or array_like
        Barrier stiffness (N/m), >= 0.
    k_f : float or array_like
        Force-feedback gain (m/N), >= 0.
    """
    values = {}
    for name, kind, value in (
        ("x_d", "position", x_d),
        ("f_d", "f_d", f_d),
        ("x_E", "position", x_E),
        ("k_E", "k_E", k_E),
        ("k_f", "k_f", k_f),
    ):
        arr = np.asarray(value, dtype=float)
        if arr.size:
            check_envelope(kind, float(np.min(arr)), name=name)
            check_envelope(kind, float(np.max(arr)), name=name)
        values[name] = arr
    k_E = values["k_E"]
    offset, e_y = _rest(values["x_d"], values["f_d"], values["x_E"], k_E, values["k_f"])
    return np.where((offset < 0.0) | (k_E == 0.0), 0.0, k_E * e_y)

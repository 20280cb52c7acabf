"""Equilibria beyond eqs. (19)-(24) (section IV): in contact with integral force action and a residual force, off the barrier, and the free-space drift a residual force causes."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..linalg import flow_map
from ..options import check_loop

__all__ = [
    "Equilibrium",
    "contact_equilibrium",
    "free_equilibrium",
    "FreeDrift",
    "free_drift",
    "EQUILIBRIUM_RTOL",
]

#: Relative residual (on the size of the map and of the solution) below which the equations of
#: an equilibrium count as satisfied; above it the mode has no equilibrium.
EQUILIBRIUM_RTOL = 1e-9

_W = "w"  # the integral force state (N s)


@dataclass(frozen=True)
class Equilibrium:
    """A rest state of the loop in one contact mode (the controller's states included).

    Attributes
    ----------
    in_contact : bool
        The mode the equilibrium was computed in (``x_e >= x_E``: the barrier pushes back).
    consistent : bool
        Whether it lies in that mode: ``x_e >= x_E`` in contact, ``x_e < x_E`` off the barrier.
        An equilibrium that is not consistent is not a rest state of the unilateral contact.
    states : dict
        Every state of the loop (the simulation's, :attr:`forcepos.SimulationResult.state_names`)
        by name, positions absolute (m, m/s, m s, N s, N).
    x_e, x_r : float
        End-effector and actuator positions (m).
    f_e : float
        Contact force at the tip (N), ``k_E (x_e - x_E)`` in contact, else 0.
    f_m : float
        The force the loop measures (N): ``f_e`` (tip sensor) or the wrist's ``f_s`` (equal to
        ``f_e`` at rest: no inertia force).
    w : float
        The integral force state (N s); 0 without integral action.
    gap : float
        ``x_E - x_e`` (m): how far from the barrier (negative: pressed into it).
    """

    in_contact: bool
    consistent: bool
    states: dict = field(repr=False)
    x_e: float
    x_r: float
    f_e: float
    f_m: float
    w: float
    gap: float

    def describe(self) -> str:
        """One line, e.g. ``rest in contact: x_e = 0.2000196 m (gap -1.96e-05 m), x_r = ...
        m, f_e = 1.96 N, f_m = 1.96 N, w = 0 N s``; an equilibrium that is not
        :attr:`consistent` says it is no rest state of the unilateral contact."""
        mode = "in contact" if self.in_contact else "off the barrier"
        values = (
            f"x_e = {self.x_e:.7g} m (gap {self.gap:.3g} m), x_r = {self.x_r:.7g} m, "
            f"f_e = {self.f_e:.6g} N, f_m = {self.f_m:.6g} N, w = {self.w:.6g} N s"
        )
        if self.consistent:
            return f"rest {mode}: {values}"
        side = "off the barrier" if self.in_contact else "on the barrier"
        return f"no rest state {mode} (the fixed point lies {side}): {values}"


def _sample_map(loop, contact: bool) -> np.ndarray:
    """The loop's map over ``z`` (constant 1 last) in one mode: ``G`` (continuous: ``dz/dt = G z``)
    or ``expm(G T) J`` (sampled: ``z[k+1] = M z[k]``), from :meth:`forcepos.loop.Loop.hybrid`."""
    hybrid = loop.hybrid()
    s = int(bool(contact))
    if loop.T is None:
        return hybrid.flow[s]
    return flow_map(hybrid.flow[s], loop.T) @ hybrid.jump[s]


def _operator(loop, contact: bool):
    """``(K, c)`` with the rest condition ``K z_h + c = 0`` (``z_h``: ``z`` without the constant)."""
    M = _sample_map(loop, contact)
    K = M[:-1, :-1] if loop.T is None else M[:-1, :-1] - np.eye(len(M) - 1)
    return K, M[:-1, -1]


def _equilibrium(loop, contact: bool, z_h: np.ndarray) -> Equilibrium:
    hybrid = loop.hybrid()
    z = np.r_[z_h, 1.0]
    absolute = z + hybrid.offsets
    names = hybrid.names
    states = {n: float(v) for n, v in zip(names[:-1], absolute[:-1])}
    signals = {k: float(rows[int(contact)] @ z) for k, rows in hybrid.signals.items()}
    x_e = states["x_e"]
    f_e = signals.get("f_e", loop.k_E * max(x_e - loop.x_E, 0.0) if contact else 0.0)
    consistent = x_e >= loop.x_E if contact else x_e < loop.x_E
    return Equilibrium(
        in_contact=bool(contact),
        consistent=bool(consistent),
        states=states,
        x_e=x_e,
        x_r=states["x_r"],
        f_e=float(f_e),
        f_m=signals[loop.measured_force],
        w=states.get(_W, 0.0),
        gap=float(loop.x_E - x_e),
    )


def _solve(K, c, what):
    z, *_ = np.linalg.lstsq(K, -c, rcond=None)
    residual = np.linalg.norm(K @ z + c)
    size = np.linalg.norm(K) * max(np.linalg.norm(z), 1e-300) + np.linalg.norm(c)
    if not np.all(np.isfinite(z)) or residual > EQUILIBRIUM_RTOL * size:
        raise ValueError(f"{what}: no equilibrium (residual {residual:.3g} of {size:.3g})")
    return z


def contact_equilibrium(loop) -> Equilibrium:
    """The loop's rest state in permanent contact, from its own matrices.

    With ``k_i > 0`` the integral forces the measured force to the set point:
    ``f_m = max(f_d, f_res)`` exactly, ``x_e = x_E + f_m/k_E`` (tip); with ``k_i = 0`` it is
    eq. (19) with ``f_d`` replaced by the set point. Computed as the fixed point of the contact
    mode (``G z = 0``, or ``M z = z`` for the sampled loop), whatever the loop's parts; it is the
    run's limit when the loop in contact is stable and the end effector stays on the barrier.
    ``consistent`` says whether it lies on the barrier.

    Parameters
    ----------
    loop : Loop
        The loop (any parts, continuous or sampled) at its own gains and set points.
    """
    check_loop(loop)
    K, c = _operator(loop, True)
    return _equilibrium(loop, True, _solve(K, c, "in contact"))


def free_equilibrium(loop, *, w: float = 0.0) -> Equilibrium:
    """A rest state off the barrier, with the integral force state held at ``w`` (N s).

    Off the barrier the tip force is 0, so with ``k_i > 0`` and ``f_d = f_res = 0`` nothing
    drives ``w``: every ``w`` is an equilibrium, at ``x_e = x_d + k_i w`` (``x_i`` with no force
    error, ``Gp(0) = 1``). A run that leaves the barrier for good keeps the ``w`` it had then:
    ``w = integral of (f_d - f_m) dt`` (the sampled controller's sum ``T sum_k (f_d - f_m[k])``),
    so that a contact impulse larger than ``(x_E - x_d)/k_i`` leaves it resting off the barrier
    (``consistent``), the report's undesired equilibrium. Without integral action ``w`` is
    ignored and ``x_e = x_d + k_f f_d``. A set point ``max(f_d, f_res) > 0`` with ``k_i > 0``
    keeps ``w`` growing: there is no equilibrium off the barrier (ValueError; see
    :func:`free_drift`).

    Parameters
    ----------
    loop : Loop
        The loop at its own gains and set points.
    w : float
        The integral force state held (N s); ignored without integral action.
    """
    check_loop(loop)
    K, c = _operator(loop, False)
    names = loop.hybrid().names
    if _W in names:
        i = names.index(_W)
        if loop.force_set_point > 0.0:
            raise ValueError(
                f"no equilibrium off the barrier: with k_i = {loop.k_i:g} m/(N s) and the force "
                f"set point {loop.force_set_point:g} N the command x_i ramps at "
                f"{loop.k_i * loop.force_set_point:.4g} m/s (free_drift)"
            )
        K, c = K.copy(), c.copy()
        K[i] = 0.0
        K[i, i] = 1.0  # the w row holds w
        c[i] = -float(w)
    return _equilibrium(loop, False, _solve(K, c, "off the barrier"))


@dataclass(frozen=True)
class FreeDrift:
    """The end effector's motion in free space long after the transient: ``x_e(t) -> x_d + offset + rate t``.

    A residual force used as the set point in free space (no contact force) moves the command
    ``x_i = x_d + k_f f_set + k_i w`` with ``w = f_set t``: an offset ``k_f f_set`` and, with
    integral action, a ramp at ``k_i f_set`` (m/s) that the position loop follows with a lag.
    That is the cost of the remedy: the positioning error in free space before contact.

    Attributes
    ----------
    rate : float
        ``dx_e/dt`` (m/s) on the asymptote: ``k_i f_set`` (0 without integral action).
    offset : float
        ``x_e - x_d - rate t`` on the asymptote (m), with ``w(0) = 0``: ``k_f f_set - lag``.
    lag : float
        How far ``x_e`` trails the command ``x_i`` on the asymptote (m); for the report's
        controller ``rate (k1 + k3)/k5`` (eq. 9 at constant velocity).
    x_d : float
        The desired position (m).
    """

    rate: float
    offset: float
    lag: float
    x_d: float

    def describe(self) -> str:
        """One line, e.g. ``free-space drift at 0.001 m/s: x_e = x_d + offset + rate t with
        x_d = 0.202 m, offset 0.0002 m, lag 1e-05 m``; without a ramp the rest position."""
        if self.rate == 0.0:
            return (
                f"no drift in free space: x_e rests at x_d + {self.offset:.3g} m = "
                f"{self.x_d + self.offset:.7g} m (x_d = {self.x_d:.7g} m)"
            )
        return (
            f"free-space drift at {self.rate:.4g} m/s: x_e = x_d + offset + rate t with "
            f"x_d = {self.x_d:.7g} m, offset {self.offset:.4g} m, lag {self.lag:.4g} m"
        )

    def x_e(self, t):
        """The asymptote ``x_d + offset + rate t`` (m) at times ``t`` (s).

        Parameters
        ----------
        t : float or array_like
            Times (s) from the start, ``w(0) = 0``.
        """
        return self.x_d + self.offset + self.rate * np.asarray(t, dtype=float)

    def error(self, t):
        """The free-space positioning error ``x_e - x_d`` (m) on the asymptote at ``t`` (s).

        Parameters
        ----------
        t : float or array_like
            Times (s) from the start, ``w(0) = 0``.
        """
        return self.x_e(t) - self.x_d


def free_drift(loop) -> FreeDrift:
    """The free-space asymptote of ``x_e`` for the loop's set points (see :class:`FreeDrift`).

    Solved on the free mode's map (continuous: ``dz/dt = G z``; sampled: ``z[k+1] = M z[k]``)
    for a solution affine in time, ``z = a + b t``: ``K b = 0`` and ``K a + c = b`` with ``K``
    singular along the integral force state; ``a`` is fixed by ``w(0) = 0`` (``w = f_set t``).

    Parameters
    ----------
    loop : Loop
        The loop at its own gains and set points; its force set point ``max(f_d, f_res)``
        (N) drives the drift.
    """
    check_loop(loop)
    K, c = _operator(loop, False)
    hybrid = loop.hybrid()
    names = hybrid.names
    i_xe = names.index("x_e")
    step = 1.0 if loop.T is None else loop.T
    x_d = loop.x_d
    if _W not in names or loop.force_set_point == 0.0:
        eq = free_equilibrium(loop)
        return FreeDrift(rate=0.0, offset=eq.x_e - x_d, lag=0.0, x_d=x_d)
    i_w = names.index(_W)
    # null vectors of K (right and left): the direction the state drifts along, and the
    # condition that makes K a = b - c solvable
    U, S, Vt = np.linalg.svd(K)
    v, ell = Vt[-1], U[:, -1]
    if S[-1] > EQUILIBRIUM_RTOL * S[0] or abs(v[i_w]) < EQUILIBRIUM_RTOL * np.abs(v).max():
        raise ValueError("free_drift: the free mode has no drift along the integral force state")
    beta = float(ell @ c / (ell @ v))
    b = beta * v
    a, *_ = np.linalg.lstsq(K, b - c, rcond=None)
    a = a - (a[i_w] / v[i_w]) * v  # w(0) = 0
    z = np.r_[a, 1.0] + hybrid.offsets
    rate = float(b[i_xe] / step)
    # the command on the asymptote: x_i = x_d + k_f f_set + k_i w, w = rate_w t
    rate_w = float(b[i_w] / step)
    x_i0 = float(hybrid.signals["x_i"][0] @ np.r_[a, 1.0])
    # lag: x_i(t) - x_e(t) (sampled: at the samples, where x_i[k] is computed)
    lag = x_i0 - float(z[i_xe])
    if not (math.isfinite(rate) and math.isfinite(lag) and math.isfinite(rate_w)):
        raise ValueError("free_drift: no affine asymptote")
    return FreeDrift(rate=rate, offset=float(z[i_xe]) - x_d, lag=lag, x_d=x_d)

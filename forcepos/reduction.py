"""The exact polynomials of a loop: its parts reduced to transfer polynomials around the plant's physical two-mass form (``Go``, ``G_E``, the force-loop polynomial ``P(s) + g N(s)``), with no matrix inversion."""

from __future__ import annotations

import functools
from dataclasses import dataclass, replace

import numpy as np

from ._checks import check_array_finite, check_nonnegative
from ._poly import pad_to, padd, pmul, psub, strip
from .options import check_loop
from .parts import COMMAND, FORCE_CONTROLLER, N_GAINS, ONE, Part, plant_part, position_part
from .plant import check_plant
from .wiring import interconnect, transfer_polynomials

__all__ = [
    "LoopPolynomials",
    "PositionSide",
    "loop_polynomials",
    "position_side",
    "unit_sides",
    "combine_sides",
    "closed_loop_polynomial",
]


@dataclass(frozen=True)
class LoopPolynomials:
    """Exact polynomials of the continuous-time loop in contact, monic denominators, highest power first.

    Attributes
    ----------
    P_position : ndarray
        Characteristic polynomial of the position loop with the force loop open (``g = 0``), the
        denominator of ``Go`` (eqs. 13-15).
    go_num : ndarray
        Numerator of ``Go = Y/X_i`` (eq. 14).
    ge_num : ndarray
        Numerator of ``X_e/F`` for a force ``F`` on the end effector; ``G_E = k_E X_e/F``.
    P, N : ndarray
        The force loop's characteristic polynomial ``P(s) + g N(s)``, ``g = k_f k_E``.
    """

    P_position: np.ndarray
    go_num: np.ndarray
    ge_num: np.ndarray
    P: np.ndarray
    N: np.ndarray

    def describe(self) -> str:
        """One line: the degrees of ``Go``'s numerator and denominator and of ``P`` and ``N``,
        and ``Go(0)`` (1 for the report's loop, eq. 14)."""
        go0 = self.go_num[-1] / self.P_position[-1] if self.P_position[-1] else float("nan")
        return (
            f"loop in contact: Go = {len(self.go_num) - 1}/{len(self.P_position) - 1} degrees "
            f"(Go(0) = {go0:.6g}), force loop P(s) + g N(s) of degrees {len(self.P) - 1} and "
            f"{len(self.N) - 1}"
        )


# ----------------------------------------------------------------------------- polynomials
def loop_polynomials(loop) -> LoopPolynomials:
    """The exact polynomials of ``loop`` in contact, continuous time (see :class:`LoopPolynomials`).

    The loop is cut at the plant's input and at the command ``x_i``. The plant is taken in its
    physical two-mass form (eqs. 1-6): ``a_r X_r - n X_e = U``, ``-n X_r + a_e X_e = F``
    (:meth:`forcepos.Plant.polynomials`); each measured signal is ``l_r(s) X_r + l_e(s) X_e``,
    read off the plant part's output rows (a velocity is ``s`` times its position). The parts
    between the measurements and the plant's input (the position controller with ``x_i`` as an
    input, an observer, filters; then the hardware, e.g. an actuator) and the parts from the
    measurements to ``x_i`` (the force controller ``H``) are each reduced to transfer
    polynomials (:func:`transfer_polynomials`); Cramer's rule on the resulting 2x2 polynomial
    system gives every transfer function. Nothing is inverted numerically.

    A sampled loop's observer is taken in its continuous-time form (the polynomials are the
    continuous-time loop's). Without a barrier (``k_E = 0``) a measured force that does not
    vanish with it (the wrist sensor's, ``f_s = m_e d^2x_e/dt^2`` in free motion) keeps the
    force loop closed, and ``g = k_f k_E = 0`` does not parameterize it: ``P`` is then the
    loop's own characteristic polynomial at its ``k_f`` and ``N`` is zero.

    Parameters
    ----------
    loop : Loop
        The loop (:class:`forcepos.Loop`); a sampled loop's polynomials are its continuous-time
        loop's.
    """
    check_loop(loop)
    if loop.T is not None and loop.observer is not None:
        loop = replace(loop, T=None, integrator="forward", delay=0)
    plant_p, *others = loop.parts(contact=True)
    upstream = _ancestors(others, COMMAND, stop=set(plant_p.outputs))
    force = [p for p in others if any(p is q for q in upstream)]
    position = [p for p in others if not any(p is q for q in upstream)]
    side = position_side(loop.plant, loop.k_E, plant_p, position)
    pp, ell = side.plant, side.ell
    # H: measurements -> x_i, affine in k_f (k_f enters the force controller's feedthrough only)
    fmeas = tuple(s for s in plant_p.outputs if any(s in p.inputs for p in force))
    den_H, num_H0, num_H1 = _force_controller(tuple(force), fmeas)
    unit = _per_unit_k_E(loop.plant, loop.k_E, plant_p)
    closed_without_barrier = any(np.isnan(q).any() for s in fmeas for q in unit[s])
    if closed_without_barrier:  # k_E = 0, the wrist: k_f's own term goes into P
        num_H0 = [padd(a, loop.k_f * b) for a, b in zip(num_H0, num_H1)]
        unit = {s: (np.zeros(1), np.zeros(1)) for s in fmeas}
    h0_r, h0_e = _combine(num_H0, [ell[s] for s in fmeas])
    h1_r, h1_e = _combine(num_H1, [unit[s] for s in fmeas])
    # x_i = sum_j H_j y_j closes the loop: P_cl = P_pos den_H - N_a num_xi (h_r a_e + h_e n)
    P = psub(pmul(side.P, den_H), pmul(side.xi_path, padd(pmul(h0_r, pp.a_e), pmul(h0_e, pp.n))))
    N = -pmul(side.xi_path, padd(pmul(h1_r, pp.a_e), pmul(h1_e, pp.n)))
    m = side.lead
    return LoopPolynomials(
        P_position=strip(side.P) / m,
        go_num=strip(pmul(side.xi_path, pp.n)) / m,
        ge_num=strip(side.robot_row) / m,
        P=strip(P) / (m * den_H[0]),
        N=strip(N) / (m * den_H[0]),
    )


@dataclass(frozen=True, eq=False)
class PositionSide:
    """The position loop (force loop open) reduced to polynomials; see :func:`position_side`.

    ``P = base - feedback`` is its characteristic polynomial times ``lead``; ``xi_path`` the
    numerator of ``U/X_i`` (through the controller and the hardware); ``robot_base -
    robot_feedback`` the first row's ``X_r`` coefficient (``X_e/F`` is it over ``P``); ``ell``
    the measured signals as ``(l_r, l_e)``; ``plant`` the plant's polynomials. ``feedback``,
    ``xi_path`` and ``robot_feedback`` are linear in the controller's numerators, the rest is the
    plant's and the hardware's.

    Attributes
    ----------
    base : ndarray
        The plant's and the hardware's part, ``D_a den_R (a_r a_e - n^2)``.
    feedback : ndarray
        The controller's part, ``N_a (c_r a_e + c_e n)``: ``P = base - feedback`` is the
        characteristic polynomial times ``lead``.
    xi_path : ndarray
        Numerator of ``U/X_i`` through the controller and the hardware, ``N_a num_xi``.
    robot_base : ndarray
        ``D_a den_R a_r``: the plant's and the hardware's part of the first row's ``X_r``
        coefficient.
    robot_feedback : ndarray
        ``N_a c_r``, the controller's part of it (``robot_row = robot_base - robot_feedback``).
    lead : float
        ``m_r m_e`` times the leading coefficients of ``D_a`` and ``den_R``: ``P / lead`` is
        monic.
    ell : dict
        Each measured signal as ``(l_r, l_e)``: ``l_r(s) X_r + l_e(s) X_e``.
    plant : PlantPolynomials
        The plant's polynomials at the barrier (eqs. 1-6).
    """

    base: np.ndarray
    feedback: np.ndarray
    xi_path: np.ndarray
    robot_base: np.ndarray
    robot_feedback: np.ndarray
    lead: float
    ell: dict
    plant: object

    @property
    def P(self) -> np.ndarray:
        """The characteristic polynomial times ``lead``."""
        return psub(self.base, self.feedback)

    @property
    def robot_row(self) -> np.ndarray:
        """The first row's ``X_r`` coefficient: ``X_e/F = robot_row / P``."""
        return psub(self.robot_base, self.robot_feedback)


def position_side(plant, k_E: float, plant_p: Part, parts) -> PositionSide:
    """The position side of the loop: ``parts`` (controller and hardware) closed around the plant.

    ``parts`` compute the plant's input from its measured signals and the command ``x_i``. With
    the controller's ``U_cmd = sum_j R_j Y_j + R_xi X_i`` (``R = num_R / den_R``) and hardware
    ``U = (N_a/D_a) U_cmd``, the first row of the plant times ``D_a den_R`` reads
    ``(D_a den_R a_r - N_a c_r) X_r + (-D_a den_R n - N_a c_e) X_e = N_a num_xi X_i`` with
    ``c_r = sum_j num_R,j l_r,j`` (likewise ``c_e``), so that the characteristic polynomial is
    ``D_a den_R (a_r a_e - n^2) - N_a (c_r a_e + c_e n)`` (times ``m_r m_e``).

    A controller that is one part linear in its parameters (``Part.family``, e.g. the state
    feedback of eq. 9 in its gains) makes every numerator linear in them: the sides of the unit
    parameter vectors are computed once per plant and barrier and combined. The design
    (:func:`forcepos.design_position_controller`) matches coefficients on those same sides.

    Parameters
    ----------
    plant : Plant
        The plant (eqs. 1-6).
    k_E : float
        Barrier stiffness (N/m).
    plant_p : Part
        The plant's part in contact (:func:`forcepos.parts.plant_part`).
    parts : sequence of Part
        The parts from the measured signals and ``x_i`` to the plant's input: the position
        controller, an observer, hardware.
    """
    controller = [p for p in parts if not p.physical]
    hardware = tuple(p for p in parts if p.physical)
    if len(controller) == 1 and controller[0].family is not None:
        family, params = controller[0].family, np.asarray(controller[0].params)
        units = unit_sides(plant, k_E, plant_p, family, len(params), hardware)
        return combine_sides(units, params)
    return _position_side(plant, k_E, plant_p, controller, hardware)


@functools.lru_cache(maxsize=128)
def unit_sides(plant, k_E: float, plant_p: Part, family, n: int, hardware: tuple = ()) -> tuple:
    """:func:`position_side` of ``family(e_i)`` for each unit parameter vector ``e_i`` (cached).

    Parameters
    ----------
    plant : Plant
        The plant (eqs. 1-6).
    k_E : float
        Barrier stiffness (N/m).
    plant_p : Part
        The plant's part in contact (:func:`forcepos.parts.plant_part`).
    family : callable
        ``family(params) -> Part``: the controller linear in its parameters (``Part.family``).
    n : int
        The number of parameters.
    hardware : tuple of Part
        The physical parts between the command and the plant's input.
    """
    eye = np.eye(n)
    return tuple(_position_side(plant, k_E, plant_p, [family(e)], hardware) for e in eye)


@functools.lru_cache(maxsize=128)
def _stacked(units: tuple) -> dict:
    """The linear parts of the unit sides as matrices, one row per parameter (zero-padded)."""
    out = {}
    for name in ("feedback", "xi_path", "robot_feedback"):
        polys = [getattr(u, name) for u in units]
        width = max(len(q) for q in polys)
        out[name] = np.array([pad_to(q, width) for q in polys])
    return out


def combine_sides(units, params) -> PositionSide:
    """The side of ``family(params)`` from the sides of the unit parameter vectors.

    Parameters
    ----------
    units : sequence of PositionSide
        The sides of the unit parameter vectors (:func:`unit_sides`).
    params : ndarray, shape (n,)
        The parameters (the controller's gains).
    """
    stacked = _stacked(tuple(units))
    first = units[0]
    return PositionSide(
        base=first.base,
        feedback=strip(params @ stacked["feedback"]),
        xi_path=strip(params @ stacked["xi_path"]),
        robot_base=first.robot_base,
        robot_feedback=strip(params @ stacked["robot_feedback"]),
        lead=first.lead,
        ell=first.ell,
        plant=first.plant,
    )


def _position_side(plant, k_E, plant_p, controller, hardware) -> PositionSide:
    """:func:`position_side` by the reduction of the parts to transfer polynomials."""
    pp = plant.polynomials(k_E)
    ell = _output_polynomials(plant_p)
    plant_input = plant_p.inputs[0]
    cmd = plant_input
    if hardware:
        (cmd,) = {p.inputs[0] for p in hardware} - {s for p in hardware for s in p.outputs}
    N_a, D_a = _siso(list(hardware), cmd, plant_input)
    meas = [s for s in plant_p.outputs if any(s in p.inputs for p in controller)]
    den_R, num_R = _miso(controller, [*meas, COMMAND], cmd)
    c_r, c_e = _combine(num_R[:-1], [ell[s] for s in meas])
    return PositionSide(
        base=pmul(D_a, pmul(den_R, pp.det)),
        feedback=pmul(N_a, padd(pmul(c_r, pp.a_e), pmul(c_e, pp.n))),
        xi_path=pmul(N_a, num_R[-1]),
        robot_base=pmul(D_a, pmul(den_R, pp.a_r)),
        robot_feedback=pmul(N_a, c_r),
        lead=plant.m_r * plant.m_e * float(D_a[0] * den_R[0]),
        ell=ell,
        plant=pp,
    )


@functools.lru_cache(maxsize=256)
def _output_polynomials(plant_p: Part) -> dict:
    """Each plant output as ``(l_r, l_e)``: ``y = l_r(s) X_r + l_e(s) X_e`` (positions and
    velocities of the two masses), from the output rows over ``x_r, v_r, x_e, v_e``."""
    return {
        name: (strip(np.array([row[1], row[0]])), strip(np.array([row[3], row[2]])))
        for name, row in zip(plant_p.outputs, plant_p.C)
    }


@functools.lru_cache(maxsize=256)
def _per_unit_k_E(plant, k_E: float, plant_p: Part) -> dict:
    """The measured signals' polynomials per unit ``k_E`` (the force loop's gain is ``k_f k_E``).

    Outputs proportional to the barrier stiffness (the tip force ``f_e``: zero at ``k_E = 0``)
    are read off the plant at unit stiffness, exactly; any other is divided by ``k_E``.
    """
    at = {k: _output_polynomials(plant_part(plant, k, contact=True)) for k in (0.0, 1.0)}
    ell = _output_polynomials(plant_p)
    out = {}
    for name, pair in ell.items():
        if all(not np.any(p) for p in at[0.0][name]):
            out[name] = at[1.0][name]
        elif k_E > 0:
            out[name] = tuple(p / k_E for p in pair)
        else:
            out[name] = tuple(np.full(1, np.nan) for _ in pair)
    return out


def _combine(nums, ells):
    """``(sum_j num_j l_r,j, sum_j num_j l_e,j)``."""
    c_r, c_e = np.zeros(1), np.zeros(1)
    for num, (l_r, l_e) in zip(nums, ells):
        c_r = padd(c_r, pmul(num, l_r))
        c_e = padd(c_e, pmul(num, l_e))
    return c_r, c_e


def _ancestors(parts, signal, stop) -> list:
    """The parts ``signal`` depends on (through their inputs), not looking past ``stop``."""
    defined = {s: p for p in parts for s in p.outputs}
    seen, todo = [], [signal]
    while todo:
        s = todo.pop()
        p = defined.get(s)
        if p is None or s in stop or any(p is q for q in seen):
            continue
        seen.append(p)
        todo += [w for w in p.inputs if w != ONE]
    return seen


@functools.lru_cache(maxsize=256)
def _force_controller(force: tuple, measured: tuple):
    """``(den_H, num_H0, num_H1)``: the force controller from the measured signals to ``x_i``,
    numerators ``num_H0 + k_f num_H1`` (``k_f`` enters the force controller's feedthrough only)."""
    den_H, num_H0 = _miso(_with_force_gain(force, 0.0), list(measured), COMMAND)
    _, num_H1 = _miso(_with_force_gain(force, None), list(measured), COMMAND)
    return den_H, num_H0, num_H1


def _with_force_gain(parts, k_f):
    """The force parts with the force controller's gain set to ``k_f``; ``None`` gives its
    derivative in ``k_f`` (the feedthrough on the force error 1, the rest of ``C``, ``D`` 0)."""
    out = []
    for p in parts:
        if p.name == FORCE_CONTROLLER:
            j = len(p.inputs) - 1  # the force error (the constant, x_d, comes first)
            D = np.zeros_like(p.D) if k_f is None else p.D.copy()
            D[0, j] = 1.0 if k_f is None else k_f
            p = replace(p, C=np.zeros_like(p.C) if k_f is None else p.C, D=D)
        out.append(p)
    return out


def _miso(parts, inputs, output):
    """Transfer polynomials of ``parts`` from the signals ``inputs`` to ``output``.

    Returns ``den`` and a list of numerators, one per input (constant inputs left out).
    """
    states = [s for p in parts for s in p.states]
    columns = [*states, *inputs, ONE]
    state_rows, rows = interconnect(parts, columns) if parts else ({}, None)
    n, m = len(states), len(inputs)
    if rows is None or output not in rows:
        if output in inputs:
            den = np.ones(1)
            return den, [np.ones(1) if s == output else np.zeros(1) for s in inputs]
        raise ValueError(f"no part defines {output!r}")
    A = np.array([state_rows[s][:n] for s in states]).reshape(n, n)
    B = np.array([state_rows[s][n : n + m] for s in states]).reshape(n, m)
    C = rows[output][:n].reshape(1, n)
    D = rows[output][n : n + m].reshape(1, m)
    den, num = transfer_polynomials(A, B, C, D)
    return den, [strip(num[0, j]) for j in range(m)]


def _siso(parts, signal, output):
    """``(num, den)`` of ``parts`` from ``signal`` to ``output``; ``(1, 1)`` with no parts."""
    if not parts:
        return np.ones(1), np.ones(1)
    den, (num,) = _miso(parts, [signal], output)
    return num, den


def closed_loop_polynomial(plant, gains, k_E: float = 0.0) -> np.ndarray:
    """Characteristic polynomial ``det(sI - (A_z(k_E) - B_z k^T))``, monic, highest power first.

    Its roots are the poles of ``Gp(s)`` for ``k_E = 0`` (eq. 10) and of ``Go(s)``, ``G_E(s)``
    for ``k_E > 0`` (eqs. 14, 15). The constant term is exactly ``k5 k_s / (m_r m_e)``, so that
    ``Go(0) = 1`` holds exactly in floating point. It is the loop's position-side polynomial
    (:func:`forcepos.loop.position_side`).

    Parameters
    ----------
    plant : Plant
    gains : array_like, shape (5,)
        ``k = [k1, ..., k5]`` of eq. (9) (N/m, N s/m, N/m, N s/m, N/(m s)).
    k_E : float
        Barrier stiffness (N/m); 0 for unconstrained motion.
    """
    check_plant(plant)
    gains = check_array_finite("gains", gains, shape=(N_GAINS,))
    k_E = check_nonnegative("k_E", k_E, "N/m")
    plant_p = plant_part(plant, k_E, contact=True)
    side = position_side(plant, k_E, plant_p, [position_part(gains)])
    return pad_to(side.P, N_GAINS + 1) / side.lead

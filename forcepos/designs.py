"""Exact bounds of many position designs at once: batched design, polynomials and eigenvalues over ``(N, 5)`` pole sets."""

from __future__ import annotations

import functools
import math
import warnings

import numpy as np

from ._assign import match_roots
from ._checks import check_integer
from .analysis.bounds import first_unit_circle_crossing
from .analysis.crossings import axis_crossings_batch, root_margin, spectral_radius
from .analysis.roots import companion_roots, eigenvalues
from .analysis.stacked import first_positive, sampled_bounds, settle_bounds, unsettled_rows
from .controller import N_GAINS, ControllerPeriodWarning, PositionController, check_design_period
from .design import check_pole_sets, design_gains, design_position_controller, poly_rows
from .envelope import ENVELOPE, check_envelope
from .loop import Loop, sample_maps_at
from .options import check_period
from .plant import check_plant
from .shortcuts import force_gain_bound

__all__ = ["force_gain_bounds", "analog_gain_bound", "UNSTABLE_AT_ZERO"]

#: The reason given for a design whose loop is unstable in contact already at ``k_f = 0``.
UNSTABLE_AT_ZERO = "unstable in contact at k_f = 0 (Go is unstable): max k_f k_E = 0"

# Poles closer than this (relative) are near-repeated: their placement is verified one by one.
_NEAR_REPEATED = 1e-3
# The batch's placement check (relative, as the design's): the batch forms the closed-loop
# matrices as affine combinations, whose rounding close poles amplify; a design placed worse
# than this is verified one by one (the design's own check is the statistical one of
# forcepos.design.PLACEMENT_RTOL).
_BATCH_PLACEMENT_RTOL = 1e-6


def force_gain_bounds(
    plant,
    poles,
    k_E: float,
    *,
    T: float | None = None,
    delay: int = 0,
    integrator="forward",
    design_period: float | None = None,
    reasons: bool = False,
):
    """The exact bound ``g_max = max k_f k_E`` of many position designs, vectorized.

    Row ``i`` is ``force_gain_bound(design_position_controller(plant, poles[i],
    T=design_period), k_E, T=T, delay=delay, integrator=integrator).g_max`` (to rounding:
    ``tests/test_designs.py`` checks 1e-9 relative), computed for all rows at once from the
    loop's structure, by the single bound's own functions on stacks
    (:mod:`forcepos.analysis.bounds`; the single bound is a batch of one):

    - the gains by the design's coefficient matching, one factorization for every row
      (:func:`forcepos.design.design_gains`), verified on the free-motion closed-loop matrix
      (the loop's, affine in the gains: :meth:`forcepos.Loop.closed_loop_matrix` at the unit
      gain vectors) to 1e-6 relative (the rest one by one by the design's own check,
      :data:`~forcepos.design.PLACEMENT_RTOL`);
    - continuous time (``T=None``): the force loop's ``P(s) + g N(s)``, affine in the gains
      (:meth:`forcepos.Loop.polynomials` at the unit gain vectors), its imaginary-axis crossings
      refined by Newton's method
      (:func:`~forcepos.analysis.crossings.axis_crossings_batch`);
    - sampled, forward rectangle: ``M(g) = M0 + g dM`` with ``M0`` and ``dM`` affine in the
      gains (:meth:`forcepos.Loop.sample_matrix_at`, :meth:`~forcepos.Loop.sample_matrix_slope`
      at the unit gain vectors, any ``delay``); the unit-circle crossings by the Tustin
      polynomials (:func:`~forcepos.analysis.crossings.unit_circle_crossings_batch`), each polished
      by Newton's method on the eigenvalue that crosses
      (:func:`~forcepos.analysis.crossings.polish_crossings`);
    - sampled, analog integrator: ``M(g) = expm((G0 + g dG) T) (J0 + g dJ)`` with the terms
      affine in the gains (:meth:`forcepos.Loop.terms_in_g` at the unit gain vectors), every
      design's first crossing of the unit circle by the guarded steps of
      :func:`~forcepos.analysis.bounds.first_unit_circle_crossing`, all designs' matrix
      exponentials at each step in one stack (:func:`forcepos.loop.sample_maps_at`), from the
      designs' continuous-time bounds (batched as above) as the scale;
    - each bound certified: stable at ``g_max (1 - BOUND_RTOL)``, unstable at
      ``g_max (1 + BOUND_RTOL)`` by the loop's eigenvalues, clear of rounding.

    Designs the batch cannot verify (invalid or near-repeated poles, a placement it cannot
    confirm) are designed one by one by :func:`~forcepos.design_position_controller` (a
    ``ValueError`` there becomes that row's reason and its bound 0), their bounds still batched;
    bounds it cannot settle (a loop stable for every ``g``, a crossing it cannot certify, or
    ``k_E = 0``) are computed one by one
    by :func:`~forcepos.analysis.force_gain_bound`.

    Parameters
    ----------
    plant : Plant
        The plant the designs are for.
    poles : array_like, shape (N, 5)
        One pole set per row (1/s): real, or complex dtype with conjugate pairs.
    k_E : float
        Barrier stiffness (N/m).
    T : float or None
        Sampling period (s); ``None`` for the continuous-time controller.
    delay : int
        Whole samples of computation delay (needs ``T``), as :class:`forcepos.Loop`.
    integrator : {"forward", "analog"}
        As :func:`~forcepos.analysis.force_gain_bound`.
    design_period : float or None
        ``None`` (default): the report's continuous-time design; a period (s): the
        discrete-time design for it (:func:`~forcepos.design_position_controller` with ``T``,
        verified on the free-motion sample matrix). A period other than ``T`` warns once
        (:class:`~forcepos.design.ControllerPeriodWarning`).
    reasons : bool
        Also return why each row's bound is what it is.

    Returns
    -------
    g_max : ndarray, shape (N,)
        ``max k_f k_E`` (dimensionless), never NaN: 0.0 for a design that fails or whose loop is
        unstable in contact at ``k_f = 0``; ``inf`` for a loop stable for every ``k_f``.
    reason : ndarray of str, shape (N,)
        Only with ``reasons=True``: ``""`` for a bound, :data:`UNSTABLE_AT_ZERO`, or the
        message of the design's or the bound's ``ValueError``.
    """
    check_plant(plant)
    poles = check_pole_sets(poles)
    k_E = check_envelope("k_E", k_E)
    T, integrator = check_period(T, integrator)
    delay = check_integer("delay", delay)
    check_envelope("delay", delay)
    if delay and T is None:
        raise ValueError(f"delay = {delay} samples applies to a sampled controller only; give T")
    if design_period is not None:
        design_period = check_envelope("T", design_period, name="design_period")
        zero = np.zeros(N_GAINS)
        check_design_period(PositionController(plant, zero, zero, T=design_period), T)
    n = len(poles)
    g_max = np.zeros(n)
    why = np.full(n, "", dtype=object)
    single = np.ones(n, dtype=bool)
    if n and k_E > 0 and (integrator == "forward" or T is not None):
        gains, ok = _designs(plant, poles, k_E, design_period)
        for i in np.flatnonzero(~ok):  # the design's own checks; its bound still batched
            try:
                gains[i] = design_position_controller(plant, poles[i], T=design_period).gains
                ok[i] = True
            except ValueError as err:
                why[i], single[i] = str(err), False
        rows = np.flatnonzero(ok)
        if rows.size:
            batch = _continuous if T is None else _sampled if integrator == "forward" else _analog
            bound, settled = batch(plant, gains[rows], k_E, T, delay)
            g_max[rows] = bound
            why[rows[settled & (bound == 0.0)]] = UNSTABLE_AT_ZERO
            single[rows[settled]] = False
    for i in np.flatnonzero(single):
        g_max[i], why[i] = _one(plant, poles[i], k_E, T, delay, integrator, design_period)
    return (g_max, why.astype(str)) if reasons else g_max


def analog_gain_bound(plant, poles, k_E: float, *, reasons: bool = False):
    """:func:`force_gain_bounds` of the continuous-time controller (``T=None``): the tables'
    "max k_f k_E" of many designs.

    Parameters
    ----------
    plant, poles, k_E, reasons
        As :func:`force_gain_bounds`: the plant, the pole sets (shape ``(N, 5)``, 1/s), the
        barrier stiffness (N/m), and whether to return the reasons too.

    Returns
    -------
    g_max : ndarray, shape (N,)
        ``max k_f k_E`` (dimensionless) of each design, as :func:`force_gain_bounds`.
    reason : ndarray of str, shape (N,)
        Only with ``reasons=True``, as :func:`force_gain_bounds`.
    """
    return force_gain_bounds(plant, poles, k_E, reasons=reasons)


def _one(plant, poles, k_E, T, delay, integrator, design_period):
    """``(g_max, reason)`` of one row by the single-design functions."""
    try:
        ctl = design_position_controller(plant, poles, T=design_period)
        with warnings.catch_warnings():  # warned once for the batch
            warnings.simplefilter("ignore", ControllerPeriodWarning)
            b = force_gain_bound(ctl, k_E, T=T, integrator=integrator, delay=delay)
    except ValueError as err:
        return 0.0, str(err)
    return b.g_max, ("" if b.stable_at_zero else UNSTABLE_AT_ZERO)


# ----------------------------------------------------------------------------- the loop's terms
# The gain vectors the affine views are read at: _GAIN_STEP times the unit vectors, of the
# size of the designs' gains, so that the differences of the views keep their digits (a view at
# a unit gain differs from the one at zero by a few parts in 1e4 of its entries).
_GAIN_STEP = 1e3


def _unit_loops(plant, k_E, T=None, delay=0, integrator="forward"):
    """The report's loop at the zero gains and at ``_GAIN_STEP`` times each unit gain vector
    (the poles are irrelevant)."""
    zero = np.zeros(N_GAINS)
    return [
        Loop(PositionController(plant, zero, g), k_E=k_E, T=T, delay=delay, integrator=integrator)
        for g in (zero, *(_GAIN_STEP * np.eye(N_GAINS)))
    ]


def _affine(views):
    """``(value at 0, change per unit gain)`` of a view affine in the gains: ``views[0]`` at the
    zero gains, ``views[1:]`` at the gain vectors of :func:`_unit_loops` (arrays of one shape)."""
    base = np.asarray(views[0])
    return base, np.array([(np.asarray(v) - base) / _GAIN_STEP for v in views[1:]])


def _combine(terms, gains):
    """The view at each row of ``gains`` from :func:`_affine`'s terms: ``base + gains @ per``."""
    base, per = terms
    return base + np.tensordot(gains, per, axes=1)


def _padded(polys):
    width = max(len(p) for p in polys)
    return [np.concatenate([np.zeros(width - len(p)), p]) for p in polys]


@functools.lru_cache(maxsize=32)
def _free_terms(plant, k_E):
    """The free-motion closed-loop matrix, affine in the gains (its eigenvalues: the design's)."""
    return _affine([lp.closed_loop_matrix(contact=False) for lp in _unit_loops(plant, k_E)])


@functools.lru_cache(maxsize=32)
def _free_sample_terms(plant, T):
    """The free-motion sample matrix (:func:`forcepos.design.free_motion_sample_matrix`), affine
    in the gains (its eigenvalues: the discrete-time design's ``exp(p T)``)."""
    return _affine([lp.sample_matrix(contact=False) for lp in _unit_loops(plant, 0.0, T)])


@functools.lru_cache(maxsize=32)
def _polynomial_terms(plant, k_E):
    """``P`` and ``N`` of ``P(s) + g N(s)`` (:meth:`forcepos.Loop.polynomials`), affine in the
    gains (``P`` through the position loop, ``N`` through the command path ``k5``)."""
    polys = [lp.polynomials() for lp in _unit_loops(plant, k_E)]
    both = _padded([p.P for p in polys] + [p.N for p in polys])  # one width for P and N
    return _affine(both[: len(polys)]), _affine(both[len(polys) :])


@functools.lru_cache(maxsize=32)
def _sample_terms(plant, k_E, T, delay):
    """``M0`` and ``dM`` of ``M(g) = M0 + g dM``, each affine in the gains."""
    loops = _unit_loops(plant, k_E, T, delay)
    return (
        _affine([lp.sample_matrix_at(0.0) for lp in loops]),
        _affine([lp.sample_matrix_slope() for lp in loops]),
    )


@functools.lru_cache(maxsize=32)
def _analog_terms(plant, k_E, T, delay):
    """:meth:`forcepos.Loop.terms_in_g` of the analog-integrator loop, each affine in the gains,
    and the states kept."""
    loops = _unit_loops(plant, k_E, T, delay, "analog")
    terms = [lp.terms_in_g() for lp in loops]
    return tuple(_affine([t[i] for t in terms]) for i in range(4)), loops[0].state_indices()


# ----------------------------------------------------------------------------- the designs
def _designs(plant, poles, k_E, design_period=None):
    """Gains of every row and which rows the batch verified (valid poles, placed to
    ``_BATCH_PLACEMENT_RTOL``, not near-repeated); the others go one by one. With
    ``design_period``: the discrete-time designs, verified on the delta form ``(M - I)/T`` of
    the free-motion sample matrix against ``(exp(p T) - 1)/T``, as the design does."""
    p = poles.astype(complex)
    mag = np.abs(p)
    envelope = ENVELOPE["pole"]
    coeffs = poly_rows(p)
    real_coeffs = np.all(np.abs(coeffs.imag) <= 1e-9 * np.abs(coeffs).max(axis=1)[:, None], axis=1)
    ok = (
        np.all(p.real < 0.0, axis=1)
        & np.all((mag >= envelope.lo) & (mag <= envelope.hi), axis=1)
        & real_coeffs
        & (plant.k_s > 0.0)
    )
    gap = np.where(np.eye(N_GAINS, dtype=bool), np.inf, np.abs(p[:, :, None] - p[:, None, :]))
    scale = np.maximum(mag[:, :, None], mag[:, None, :])
    ok &= np.all(gap > _NEAR_REPEATED * scale, axis=(1, 2))
    Tp = design_period
    if Tp is not None:  # inside the Nyquist band, exp(p T) resolved inside the unit circle
        ok &= np.all((np.abs(p.imag) * Tp < math.pi) & (np.exp(p.real * Tp) < 1.0), axis=1)
    gains = np.zeros((len(p), N_GAINS))
    if not ok.any():
        return gains, ok
    gains[ok] = design_gains(plant, p[ok], T=Tp)
    if Tp is None:
        target = p[ok]
        matrices = _combine(_free_terms(plant, k_E), gains[ok])
    else:
        target = np.expm1(p[ok] * Tp) / Tp
        matrices = (_combine(_free_sample_terms(plant, Tp), gains[ok]) - np.eye(N_GAINS)) / Tp
    eig = eigenvalues(matrices)
    best, _ = match_roots(target, eig)
    eig = np.take_along_axis(eig, best, axis=1)
    deviation = np.max(np.abs(eig - target) / np.maximum(1.0, np.abs(target)), axis=1)
    ok[np.flatnonzero(ok)[~(deviation <= _BATCH_PLACEMENT_RTOL)]] = False
    return gains, ok


# ----------------------------------------------------------------------------- the bounds
def _continuous(plant, gains, k_E, T, delay):
    """Bounds of the continuous-time loops: ``(g_max, settled)``."""
    P_terms, N_terms = _polynomial_terms(plant, k_E)
    P, N = _combine(P_terms, gains), _combine(N_terms, gains)
    lead = np.flatnonzero(np.any(P != 0.0, axis=0))[0]
    P = P[:, lead:]
    N = N[:, lead:]

    def margin(g, rows=slice(None)):
        return root_margin(companion_roots(P[rows] + g[:, None] * N[rows]))

    margin0 = margin(np.zeros(len(P)))
    first, unsure, live = unsettled_rows(margin0)
    if live.size:  # the crossings of the loops stable at g = 0 only
        cand, _, unsure[live] = axis_crossings_batch(P[live], N[live])
        first[live] = first_positive(cand)[1]
    return settle_bounds(first, margin0, unsure, margin)


def _sampled(plant, gains, k_E, T, delay):
    """Bounds of the forward-rectangle sampled loops: ``(g_max, settled)``."""
    M0_terms, dM_terms = _sample_terms(plant, k_E, T, delay)
    g_max, _, settled = sampled_bounds(_combine(M0_terms, gains), _combine(dM_terms, gains), T)
    return g_max, settled


def _analog(plant, gains, k_E, T, delay):
    """Bounds of the sampled loops with an analog integrator: ``(g_max, settled)``."""
    terms, keep = _analog_terms(plant, k_E, T, delay)
    G0, dG, J0, dJ = (_combine(t, gains) for t in terms)

    def maps(g, rows):
        return sample_maps_at(G0[rows], dG[rows], J0[rows], dJ[rows], T, keep, g)

    def margin(g, rows=slice(None)):
        rows = np.arange(len(G0))[rows]
        return spectral_radius(maps(g, rows)[0]) - 1.0

    margin0 = margin(np.zeros(len(G0)))
    first, unsure, live = unsettled_rows(margin0)
    if live.size:  # as the single bound: scaled by the continuous-time bound, to 10 times it
        g_cont, _ = _continuous(plant, gains[live], k_E, None, 0)
        upper = np.where(np.isfinite(g_cont) & (g_cont > 0.0), 10.0 * g_cont, 1e6)
        g, _ = first_unit_circle_crossing(lambda g, rows: maps(g, live[rows]), upper / 10, upper)
        first[live] = np.where(np.isfinite(g), g, np.inf)  # none or unsettled: one by one
    return settle_bounds(first, margin0, unsure, margin)

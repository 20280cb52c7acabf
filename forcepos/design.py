"""Position controller: state feedback with integral action by pole placement (eqs. 7-10)."""

from __future__ import annotations

import functools
import math
from dataclasses import replace

import numpy as np

from ._assign import match_roots
from ._checks import check_array_finite
from ._poly import pad_to
from .analysis.roots import poly_rows
from .controller import N_GAINS, PositionController, complex_text
from .envelope import ENVELOPE, check_envelope
from .loop import Loop
from .parts import plant_part, position_part
from .plant import Plant, check_plant
from .reduction import unit_sides
from .wiring import transfer_polynomials

__all__ = [
    "design_position_controller",
    "design_gains",
    "check_pole_sets",
    "poly_rows",
    "free_motion_sample_matrix",
    "free_motion_matrix",
    "PLACEMENT_RTOL",
    "MAX_VERIFIABLE_RTOL",
    "MAX_MEMBER_RTOL",
]


#: Floor of the placement check's tolerances, relative to each requested pole's own magnitude
#: ``|p|`` (never absolute: a pole at -1e-3 1/s is checked to 1e-11 1/s, not to 1e-8). The check
#: is on the state matrix ``A_cl = A_uz - B_z k^T``, independent of the polynomial algebra of the
#: design: each eigenvalue must lie within ``|p| max(PLACEMENT_RTOL, 10 * spread / |p|)`` of its
#: requested pole, and the mean of each cluster of close poles (within 10 % of each other) within
#: the same bound for the cluster mean; and every eigenvalue must be stable by more than 10 times
#: its own spread (left of the imaginary axis; inside the unit circle for a discrete design). ``spread`` is how far the eigenvalues (or the cluster mean) move when
#: ``A_cl`` is perturbed at its rounding level, ``16 eps ||A_cl||_F``, measured on a few random
#: perturbations (statistical condition estimation, Kenney and Laub 1994). A pole of
#: multiplicity ``m`` moves like the ``m``-th root of a perturbation (five repeated poles are only
#: determined to about 1 %), but the mean of a cluster is well conditioned.
PLACEMENT_RTOL = 1e-8

#: A design in which rounding alone could move a simple pole, or the mean of a cluster, by more
#: than this (relative) cannot be verified and is refused as ill-conditioned.
MAX_VERIFIABLE_RTOL = 1e-3

#: A design in which one of a cluster of close poles lands further than this (relative) from
#: where it was asked for is refused too, even though the cluster's mean is right: the
#: poles would be placed only to within some tens of per cent (a five-fold pole of a stiff sensor).
MAX_MEMBER_RTOL = 0.1

_CLUSTER_RTOL = 0.1  # poles within 10 % of each other (in a chain) form a cluster
_PROBES = 4  # random perturbations of the statistical condition estimate
_SAFETY = 10.0  # factor on the observed spread

# Imaginary parts below this (relative to |p|) are rounding noise: the pole is taken as real.
_REAL_RTOL = 1e-12
# Complex poles are taken as a conjugate pair when they match to this relative tolerance.
_CONJ_RTOL = 1e-9


@functools.lru_cache(maxsize=64)
def _feedback_terms(plant: Plant, k_E: float):
    """Polynomials of ``m_r m_e det(sI - A_cl)`` as ``base + sum_i k_i cols[i]`` (free motion: k_E = 0).

    From the loop's own reduction of the position side (:func:`forcepos.loop.position_side`),
    evaluated for each unit gain vector: the control law (9) is linear in the gains, so the
    characteristic polynomial ``s det + s(k1 + k2 s) a_e + (k3 s + k4 s^2 + k5) n`` is affine
    in them. Cached per plant and ``k_E`` (the columns do not depend on the gains).

    Returns
    -------
    base : ndarray, shape (6,)
        ``s * det`` (degree 5, leading coefficient ``m_r m_e``).
    cols : ndarray, shape (5, 6)
        ``cols[i]`` multiplies ``k_{i+1}``, zero-padded to degree 5.
    """
    plant_p = plant_part(plant, k_E, contact=True)
    sides = unit_sides(plant, k_E, plant_p, position_part, N_GAINS)
    base = sides[0].base
    cols = np.array([pad_to(-side.feedback, len(base)) for side in sides])
    for arr in (base, cols):
        arr.setflags(write=False)
    return base, cols


def _validate_poles(poles) -> np.ndarray:
    """Return the requested poles as a 1-D array with exact conjugate pairs, or raise ValueError."""
    what = f"{N_GAINS} real or complex numbers"
    arr = check_array_finite("poles", poles, complex_ok=True, what=what)
    arr = np.atleast_1d(arr).astype(complex)
    if arr.ndim != 1 or arr.size != N_GAINS:
        raise ValueError(
            f"poles must hold exactly {N_GAINS} poles (one per state of the integral-augmented system, "
            f"eq. 7); got {arr.size} ({np.asarray(poles).tolist()!r})"
        )
    for p in arr:
        if p.real >= 0.0:
            where = "on the imaginary axis" if p.real == 0.0 else "in the right half-plane"
            raise ValueError(
                f"poles must lie in the open left half-plane (real part < 0); got {complex_text(p)} "
                f"{where}"
            )
    pole_range = ENVELOPE["pole"]
    magnitudes = np.abs(arr)
    outside = (magnitudes < pole_range.lo) | (magnitudes > pole_range.hi)
    if np.any(outside):
        raise ValueError(
            f"poles: |{complex_text(arr[outside][0])}| 1/s is outside the validity envelope (pole "
            f"magnitudes {pole_range.text()}): {pole_range.why} (see forcepos.envelope)"
        )
    # Rounding noise in the imaginary part of a real pole is dropped.
    arr = np.where(np.abs(arr.imag) <= _REAL_RTOL * np.abs(arr), arr.real + 0j, arr)
    upper = sorted((p for p in arr if p.imag > 0), key=lambda p: (p.real, p.imag))
    lower = sorted((p.conjugate() for p in arr if p.imag < 0), key=lambda p: (p.real, p.imag))
    unmatched = []
    remaining = list(lower)
    for p in upper:
        match = next((q for q in remaining if abs(q - p) <= _CONJ_RTOL * abs(p)), None)
        if match is None:
            unmatched.append(p)
        else:
            remaining.remove(match)
    unmatched += [q.conjugate() for q in remaining]
    if unmatched:
        raise ValueError(
            "poles: complex poles must come in complex-conjugate pairs (the gains are real); "
            f"{', '.join(complex_text(p) for p in unmatched)} has no conjugate partner"
        )
    # Make the pairs exactly conjugate.
    arr = np.array([p if p.imag >= 0 else _nearest(upper, p.conjugate()).conjugate() for p in arr])
    return arr


def _nearest(candidates, p):
    return min(candidates, key=lambda q: abs(q - p))


def free_motion_matrix(controller) -> np.ndarray:
    """The report's free-motion closed-loop matrix ``A_uz - B_z k^T`` of eq. (10), shape (5, 5),
    state ``[x_r, v_r, x_e, v_e, z5]`` with ``z5 = integral of x_e dt``.

    It is the loop's (:meth:`forcepos.Loop.closed_loop_matrix`, whose integral state is
    ``q = integral of (x_i - x_e) dt``: ``-z5`` with the command ``x_i = 0``) with the sign of
    the last state flipped; its eigenvalues are the designed poles.

    Parameters
    ----------
    controller : PositionController
        The position controller (eq. 9).
    """
    A = Loop(controller, k_E=0.0).closed_loop_matrix(contact=True)
    flip = np.ones(len(A))
    flip[-1] = -1.0
    return flip[:, None] * A * flip[None, :]


def free_motion_sample_matrix(controller, T: float) -> np.ndarray:
    """The free-motion sample-to-sample matrix of ``controller`` sampled every ``T`` s, state
    ``[x_r, v_r, x_e, v_e, q]``: the loop's (:meth:`forcepos.Loop.sample_matrix`, ``k_E = 0``).

    SPEC's sampled-data semantics: the zero-order hold of the plant,
    ``x[k+1] = Phi x[k] + Gamma u[k]``, the forward-rectangle integral
    ``q[k+1] = q[k] + T (x_i[k] - x_e[k])`` and the law (9) ``u[k] = k5 q[k] - k.x[k]``. Its
    eigenvalues are the discrete-time design's ``exp(p_i T)``.

    Parameters
    ----------
    controller : PositionController
        The position controller (eq. 9).
    T : float
        Sampling period (s).
    """
    return Loop(controller, k_E=0.0, T=T).sample_matrix(contact=False)


def _solve_equilibrated(M: np.ndarray, rhs: np.ndarray):
    """``solve(M, rhs)`` with rows and columns equilibrated (the coefficients of the gain
    equations span many orders of magnitude); also the equilibrated matrix."""
    row = 1.0 / np.max(np.abs(M), axis=1)
    col = 1.0 / np.max(np.abs(M * row[:, None]), axis=0)
    Ms = M * row[:, None] * col[None, :]
    scale_rhs = row if rhs.ndim == 1 else row[:, None]
    scale_x = col if rhs.ndim == 1 else col[:, None]
    return np.linalg.solve(Ms, rhs * scale_rhs) * scale_x, Ms


@functools.lru_cache(maxsize=64)
def _sampled_terms(plant: Plant, T: float):
    """``det(wI - (M(k) - I)/T) = base + sum_i k_i cols[i]``, ``M(k)`` the free-motion sample
    matrix of the gains ``k`` (:func:`free_motion_sample_matrix`), monic, highest power first.

    ``M(k)`` is affine in the gains with a rank-one change (the gains enter only the held
    command): ``M(k) = M(0) + sum_i k_i b r_i^T``, read off the loop's matrices at the unit gain
    vectors. In the delta form ``A_d = (M - I)/T`` (eigenvalues ``(z - 1)/T``, close to the
    s-plane poles for small ``T``) ``det(wI - A_d0 - b r^T) = det(wI - A_d0) - r^T adj(wI - A_d0)
    b``: the Faddeev-LeVerrier polynomials of :func:`forcepos.loop.transfer_polynomials`, exact
    in structure (Ackermann's coefficient matching, as the continuous design).
    """
    zero = np.zeros(N_GAINS)
    M0 = free_motion_sample_matrix(PositionController(plant, zero, zero), T)
    changes = [
        free_motion_sample_matrix(PositionController(plant, zero, e), T) - M0
        for e in np.eye(N_GAINS)
    ]
    U, sv, Vt = np.linalg.svd(np.hstack(changes) / T)
    if sv[1] > 1e-9 * sv[0]:  # the law (9) enters through the held command only
        raise ValueError(
            "the free-motion sample matrix is not affine in the gains with a rank-one change; "
            "the discrete design needs the report's loop"
        )
    b, R = U[:, :1] * sv[0], Vt[0].reshape(N_GAINS, -1)  # changes[i] / T = b R[i]
    A_d0 = (M0 - np.eye(len(M0))) / T
    den, num = transfer_polynomials(A_d0, b, R, np.zeros((N_GAINS, 1)))
    base, cols = den, -num[:, 0, :]
    for arr in (base, cols):
        arr.setflags(write=False)
    return base, cols


def design_position_controller(plant: Plant, poles, T: float | None = None) -> PositionController:
    """Place the five closed-loop poles of ``Gp(s)`` by state feedback with integral action.

    ``T=None`` (the report's design): solves ``det(sI - (A_uz - B_z k^T)) = prod_i (s - p_i)``
    for ``k`` (eqs. 7-10), "equating the desired closed-loop polynomial to the characteristic
    polynomial" as the report does. Unlike ``control.place`` this accepts repeated poles. The
    result is verified on the matrix: the eigenvalues of ``A_uz - B_z k^T`` must match the
    requested poles to the tolerance stated at :data:`PLACEMENT_RTOL` (at least 1e-8 relative;
    wider where rounding alone moves them more, as it does repeated poles).

    ``T`` given (discrete-time design): places the eigenvalues of the free-motion *sampled*
    loop (:func:`free_motion_sample_matrix`: zero-order hold of the plant, forward-rectangle
    integral, the law of eq. 9 at the samples) at ``z_i = exp(p_i T)``, by the same exact
    coefficient matching on the loop's sample matrix in the delta form ``(M - I)/T`` (whose
    eigenvalues ``(z_i - 1)/T`` tend to ``p_i`` as ``T -> 0``, so that the gains tend to the
    continuous design's). Verified on ``(M - I)/T`` against ``(exp(p_i T) - 1)/T`` with the
    tolerance of :data:`PLACEMENT_RTOL`: each ``z_i`` is placed to within
    ``T max(1, |(z_i - 1)/T|) PLACEMENT_RTOL`` (1e-10 at 10 ms for the report's poles). The
    controller records ``T`` (:attr:`PositionController.T`); run at another period it warns
    (:class:`ControllerPeriodWarning`).

    Parameters
    ----------
    plant : Plant
        The manipulator; needs ``k_s > 0`` (otherwise the end effector is not controllable).
    poles : array_like, shape (5,)
        Desired poles (1/s): real, complex-conjugate pairs or repeated, all with real part < 0.
    T : float or None
        Sampling period (s) of a discrete-time design, inside the validity envelope (1e-5 to
        1 s); ``None`` for the continuous-time design.

    Returns
    -------
    PositionController
        With ``.plant``, ``.poles`` (the requested s-plane poles), ``.gains`` (k1..k5 in the
        report's order), ``.placement_error`` and ``.T``.

    Raises
    ------
    ValueError
        For a pole count other than 5, non-finite poles, poles with real part >= 0, complex poles
        without a conjugate, pole magnitudes outside the validity envelope (1e-3 to 1e5 1/s,
        :data:`forcepos.envelope.ENVELOPE`), a plant with ``k_s = 0``, or a placement that
        rounding makes impossible to verify (the message gives the deviation and the tolerance);
        with ``T``: ``T`` outside the envelope (``T <= 0`` included), a pole at or beyond the
        Nyquist frequency (``|Im p| T >= pi``: ``exp(p T)`` aliases) or one whose ``exp(p T)``
        rounds onto or outside the unit circle.

    Examples
    --------
    >>> import forcepos
    >>> ctl = forcepos.design_position_controller(forcepos.Plant(), [-5, -9, -14, -18, -20])
    >>> [round(k, 1) for k in ctl.gains]   # report, section 5, pole set #1
    [-356.1, 765.0, 1827.1, -1002.5, 3024.0]
    """
    check_plant(plant)
    poles = _validate_poles(poles)
    if T is not None:
        T = check_envelope("T", T)
    if plant.k_s == 0.0:
        raise ValueError(
            "plant.k_s must be > 0 to design a position controller: with k_s = 0 N/m the end "
            "effector is not coupled to the actuator and x_e cannot be controlled"
        )
    requested = poles if T is None else _delta_targets(poles, T)
    gains, Ms = _gains_of(plant, requested[None, :], T)
    gains = gains[0]

    if not np.all(np.isfinite(gains)):
        raise ValueError(f"poles: the gain equations have no finite solution for {poles.tolist()}")
    if np.all(poles.imag == 0):
        poles = poles.real
    ctl = PositionController(plant=plant, poles=poles, gains=gains, T=T)
    rounding = 0.0
    if T is None:
        A_cl = free_motion_matrix(ctl)
    else:  # the delta form of the sample matrix: M's rounding over T
        M = free_motion_sample_matrix(ctl, T)
        A_cl = (M - np.eye(N_GAINS)) / T
        rounding = 16 * np.finfo(float).eps * np.linalg.norm(M) / T
    error = _verify_placement(
        A_cl, np.asarray(requested, complex), lambda: np.linalg.cond(Ms), rounding, T
    )
    return replace(ctl, placement_error=error)


def _gains_of(plant: Plant, requested: np.ndarray, T):
    """Gains ``(N, 5)`` placing each row of ``requested`` (continuous poles, or the delta-form
    targets ``(exp(p T) - 1)/T`` with ``T``), and the equilibrated gain equations."""
    if T is None:
        base, cols = _feedback_terms(plant, 0.0)
        desired = poly_rows(requested).real * (plant.m_r * plant.m_e)
    else:
        base, cols = _sampled_terms(plant, T)
        desired = poly_rows(requested).real
    # Coefficients of s^4 ... s^0 (the s^5 coefficients agree on both sides).
    gains, Ms = _solve_equilibrated(cols[:, 1:].T, (desired[:, 1:] - base[1:]).T)
    return gains.T, Ms


def check_pole_sets(poles) -> np.ndarray:
    """``poles`` as an array of shape ``(N, 5)``, one pole set per row, finite (real or complex),
    else a ValueError giving the shape received.

    Parameters
    ----------
    poles : array_like, shape (N, 5)
        Pole sets (1/s), one per row, real or complex.
    """
    poles = check_array_finite("poles", poles, complex_ok=True, what="finite real or complex poles")
    if poles.ndim != 2 or poles.shape[1] != N_GAINS:
        raise ValueError(
            f"poles must have shape (N, {N_GAINS}), one pole set per row; got {poles.shape}"
        )
    return poles


def design_gains(plant: Plant, poles, T: float | None = None) -> np.ndarray:
    """The gains of :func:`design_position_controller` for many pole sets at once, unverified.

    The same coefficient matching (the gain equations depend on the plant and ``T`` only, so
    they are equilibrated and factored once for all rows), without the checks of each design:
    the poles' validity and the placement's verification are the caller's
    (:func:`forcepos.analysis.batch.force_gain_bounds` checks both and falls back to
    :func:`design_position_controller` where they fail).

    Parameters
    ----------
    plant : Plant
    poles : array_like, shape (N, 5)
        One pole set per row (1/s), real or complex dtype (conjugate pairs).
    T : float or None
        As for :func:`design_position_controller`; with ``T`` each row must lie strictly inside
        the Nyquist band (``|Im p| T < pi``).

    Returns
    -------
    ndarray, shape (N, 5)
        ``k1 .. k5`` of each row (N/m, N s/m, N/m, N s/m, N/(m s)).
    """
    check_plant(plant)
    poles = check_pole_sets(poles).astype(complex)
    if T is not None:
        T = check_envelope("T", T)
        poles = np.expm1(poles * T) / T
    return _gains_of(plant, poles, T)[0]


def _delta_targets(poles: np.ndarray, T: float) -> np.ndarray:
    """``(exp(p T) - 1)/T`` for the requested poles, after refusing those a sampled loop cannot
    have: at or beyond the Nyquist frequency, or with ``exp(p T)`` not inside the unit circle."""
    beyond = np.abs(poles.imag) * T >= math.pi
    if np.any(beyond):
        p = poles[beyond][0]
        raise ValueError(
            f"poles: {complex_text(p)} 1/s is at or beyond the Nyquist frequency of T = {T:g} s "
            f"(|Im p| T = {abs(p.imag) * T:.4g} >= pi): exp(p T) aliases onto a slower pole; "
            "choose |Im p| < pi/T"
        )
    outside = np.exp(poles.real * T) >= 1.0  # |z| = exp(Re p T) rounds to 1
    if np.any(outside):
        p = poles[outside][0]
        raise ValueError(
            f"poles: exp(p T) for p = {complex_text(p)} 1/s and T = {T:g} s is "
            f"{complex_text(np.exp(p * T))}, |z| = {abs(np.exp(p * T)):.17g}: not inside the "
            "unit circle (Re p T too small to be resolved); choose a faster pole or a longer T"
        )
    return np.expm1(poles * T) / T  # exp(p T) - 1 without the cancellation near z = 1


def _clusters(poles: np.ndarray, reach: np.ndarray) -> np.ndarray:
    """Cluster label of each pole: chains of poles closer than ``reach`` (pairwise) to each other."""
    n = len(poles)
    close = np.abs(poles[:, None] - poles[None, :]) <= reach
    label = np.arange(n)
    if np.count_nonzero(close) == n:  # only the diagonal: no two poles close
        return label
    for _ in range(n):  # propagate the smallest label along chains
        label = np.min(np.where(close, label[None, :], n), axis=1)
    return label


@functools.lru_cache(maxsize=8)
def _probe_directions(shape):
    """The random perturbation directions of the condition estimate (fixed seed) and their norms."""
    E = np.random.default_rng(0).standard_normal((_PROBES, *shape))
    E.setflags(write=False)
    return E, np.linalg.norm(E, axis=(1, 2), keepdims=True)


def _refuse_ill_conditioned(why: str):
    raise ValueError(
        f"poles: the placement is too ill-conditioned to verify: {why}; choose poles of less "
        "extreme magnitude or spread"
    )


def _certify_stable(eig: np.ndarray, spread: np.ndarray, T: float | None) -> None:
    """Refuse a placement whose eigenvalues ``eig`` (of ``A_cl``, or of its delta form with
    ``T``) are not stable by more than :data:`_SAFETY` times how far rounding moves them."""
    reach = _SAFETY * spread
    if T is None:
        margin = eig.real + reach  # must be < 0: left of the imaginary axis
        where = "real part not below 0 by more than rounding moves it"
    else:
        margin = np.abs(1.0 + T * eig) + T * reach - 1.0  # |z| < 1 with z = 1 + T w
        where = "|z| not below 1 by more than rounding moves it"
    if np.all(margin < 0.0):
        return
    bad = int(np.argmax(margin))
    z = "" if T is None else f" (z = {complex_text(1.0 + T * eig[bad])})"
    raise ValueError(
        f"poles: the placement cannot be verified stable: the closed-loop eigenvalue "
        f"{complex_text(eig[bad])} 1/s{z} of the gains found has its {where} ({reach[bad]:.3g} "
        "1/s); choose poles of less extreme magnitude or spread"
    )


def _verify_placement(
    A_cl: np.ndarray, poles: np.ndarray, cond, rounding: float = 0.0, T: float | None = None
) -> float:
    """Check the free-motion closed-loop matrix against the requested poles; return the largest
    eigenvalue error (relative to each pole). See :data:`PLACEMENT_RTOL` for the tolerance.
    ``cond()`` gives the condition number of the gain equations, for the message of a failed
    placement. ``rounding``: the rounding level of ``A_cl``'s entries when it exceeds
    ``16 eps ||A_cl||`` (the delta form ``(M - I)/T`` of a sample matrix carries ``M``'s rounding
    over ``T``). ``T``: ``A_cl`` is that delta form, stable where ``|1 + T w| < 1``.
    """
    eig = np.linalg.eigvals(A_cl)
    best, _ = match_roots(poles, eig)
    requested, eig = poles, eig[best]
    scale = np.abs(requested)  # each pole's own size: >= 1e-3 1/s inside the envelope
    deviation = np.abs(requested - eig) / scale
    # Statistical condition estimate: perturb at the rounding level, see how far things move.
    level = max(16 * np.finfo(float).eps * np.linalg.norm(A_cl), rounding)
    E, norms = _probe_directions(A_cl.shape)
    moved_all = np.linalg.eigvals(A_cl[None] + E * (level / norms))
    best, _ = match_roots(np.broadcast_to(eig, moved_all.shape), moved_all)
    probes = np.take_along_axis(moved_all, best, axis=1)
    spread = np.max(np.abs(probes - eig[None, :]), axis=0)
    tolerance = np.maximum(PLACEMENT_RTOL, _SAFETY * spread / scale)
    # Close poles form clusters whose mean is well conditioned even where the members are not.
    label = _clusters(requested, _CLUSTER_RTOL * np.maximum(scale[:, None], scale[None, :]))
    if len(np.unique(label)) == len(label):  # no close poles: each is its own cluster
        mean_req, mean_eig, mean_probe = requested, eig, probes
    else:  # the members of each cluster summed in order, over their number (numpy's mean)
        order = np.argsort(label, kind="stable")
        starts = np.flatnonzero(np.r_[True, np.diff(label[order]) != 0])
        counts = np.diff(np.r_[starts, len(label)])
        mean_req = np.add.reduceat(requested[order], starts) / counts
        mean_eig = np.add.reduceat(eig[order], starts) / counts
        mean_probe = np.add.reduceat(probes[:, order], starts, axis=1) / counts
    mean_scale = np.abs(mean_req)
    mean_deviation = np.abs(mean_req - mean_eig) / mean_scale
    mean_spread = np.max(np.abs(mean_probe - mean_eig[None, :]), axis=0)
    mean_tolerance = np.maximum(PLACEMENT_RTOL, _SAFETY * mean_spread / mean_scale)
    if np.max(mean_tolerance) > MAX_VERIFIABLE_RTOL:
        bad = int(np.argmax(mean_tolerance))
        _refuse_ill_conditioned(
            f"rounding alone (perturbations of {16 * np.finfo(float).eps:.1e} relative) moves the "
            f"closed-loop poles near {complex_text(mean_req[bad])} by up to "
            f"{mean_tolerance[bad]:.3g} (relative), more than the {MAX_VERIFIABLE_RTOL:g} that can "
            "be verified"
        )
    if np.max(deviation) > MAX_MEMBER_RTOL:
        bad = int(np.argmax(deviation))
        _refuse_ill_conditioned(
            f"the closed-loop eigenvalue {complex_text(eig[bad])} lands {deviation[bad]:.3g} "
            f"(relative) from the requested {complex_text(requested[bad])}, more than the "
            f"{MAX_MEMBER_RTOL:g} a member of a cluster of close poles may (rounding moves such "
            "poles like a root of its perturbation)"
        )
    _certify_stable(eig, spread, T)
    worst = int(np.argmax(deviation / tolerance))
    worst_mean = int(np.argmax(mean_deviation / mean_tolerance))
    if (
        deviation[worst] > tolerance[worst]
        or mean_deviation[worst_mean] > mean_tolerance[worst_mean]
    ):
        raise ValueError(
            f"poles: the placement failed: the closed-loop eigenvalue {complex_text(eig[worst])} "
            f"deviates from the requested pole {complex_text(requested[worst])} by "
            f"{deviation[worst]:.3g} (relative; tolerance {tolerance[worst]:.3g}), gain equations "
            f"of condition number {cond():.3g}; choose poles of less extreme magnitude or spread"
        )
    return float(np.max(deviation))

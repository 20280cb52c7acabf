"""The report's questions as functions of a position controller: each builds the :class:`~forcepos.loop.Loop` it means and asks it.

``force_gain_bound(controller, k_E, T=T)`` is ``Loop(controller, k_E=k_E, T=T).gain_bound()``,
``stability(...)`` is ``Loop(...).verdict()``, ``simulate(...)`` is ``Loop(...).simulate(t_end)``,
and so on: one spelling per question for the report's loop, the loop's own methods for any
other. The arguments are checked in the order of the signatures, so that every function refuses
bad input with the same words, and a discrete-time design run at another period warns
(:class:`~forcepos.controller.ControllerPeriodWarning`).
"""

from __future__ import annotations

import control
import numpy as np

from ._checks import check_integer, check_positive
from .analysis.bounds import ForceGainBound
from .analysis.integral import REGION_POINTS, IntegralBound, IntegralRegion
from .analysis.locus import RootLocus
from .analysis.margins import FrequencyResponse, LoopMargins
from .analysis.response import StepPerformance
from .analysis.robust import RobustBound, StableRegion, check_k_E_range
from .analysis.sensor import FreeMotionBound
from .analysis.steady import check_gains
from .analysis.verdict import Verdict
from .controller import check_controller, check_design_period
from .loop import Loop
from .options import check_loop_options, check_period
from .simulation.batch import BatchResult, simulate_batch_loop
from .simulation.result import SimulationResult

__all__ = [
    "Gp",
    "Go",
    "G_E",
    "Gl",
    "open_loop_poles",
    "force_loop_polynomials",
    "force_loop_poles",
    "sampled_loop_matrix",
    "force_gain_bound",
    "max_force_gain",
    "robust_gain_bound",
    "stable_region",
    "stability",
    "root_locus",
    "force_loop_margins",
    "force_loop_frequency_response",
    "integral_gain_bound",
    "integral_region",
    "free_motion_force_bound",
    "gp_step_response",
    "step_performance",
    "step_response",
    "simulate",
    "simulate_batch",
]


def Gp(controller, **options) -> control.TransferFunction:
    """Position loop in unconstrained motion ``Gp(s) = Y(s)/X_i(s)``, eq. (10), with ``1/s`` cancelled.

    ``Gp(s) = k5 (c_s s + k_s) / (m_r m_e prod(s - p_i))``; ``Gp(0) = 1`` exactly.

    Parameters
    ----------
    controller : PositionController
        The position controller (eq. 9) with its plant.
    **options
        The loop's further parts, :data:`forcepos.options.LOOP_OPTIONS` (``k_i``, ``actuator_lag``,
        ``delay``, ``f_res``, ``sensor``, ``observer``); see :class:`forcepos.Loop`.
    """
    return _loop(controller, 0.0, period_check=False, **options).Gp()


def Go(controller, k_E: float, **options) -> control.TransferFunction:
    """Position loop in contact with a barrier of stiffness ``k_E`` (N/m), eq. (14), ``1/s`` cancelled.

    ``Go(s) = k5 C_z^T [sI - (A_cz - B_z k^T)]^{-1} B_z / s = k5 (c_s s + k_s) / (m_r m_e P_c(s))``
    with ``P_c`` the characteristic polynomial of ``A_cz - B_z k^T``. ``Go(0) = 1`` exactly.
    From the loop's exact polynomials (:meth:`forcepos.loop.Loop.polynomials`).

    Parameters
    ----------
    controller : PositionController
        The position controller (eq. 9) with its plant.
    k_E : float
        Barrier stiffness (N/m), >= 0.
    **options
        The loop's further parts, :data:`forcepos.options.LOOP_OPTIONS` (``k_i``, ``actuator_lag``,
        ``delay``, ``f_res``, ``sensor``, ``observer``); see :class:`forcepos.Loop`.
    """
    return _loop(controller, k_E, period_check=False, **options).Go()


def G_E(controller, k_E: float, **options) -> control.TransferFunction:
    """Response of ``y`` to the barrier location ``x_E`` in contact, eq. (15): ``C_z^T [sI - (A_cz - B_z k^T)]^{-1} D_z k_E``.

    ``G_E(0) = 0`` exactly (integral action).

    Parameters
    ----------
    controller : PositionController
        The position controller (eq. 9) with its plant.
    k_E : float
        Barrier stiffness (N/m), >= 0.
    **options
        The loop's further parts, :data:`forcepos.options.LOOP_OPTIONS` (``k_i``, ``actuator_lag``,
        ``delay``, ``f_res``, ``sensor``, ``observer``); see :class:`forcepos.Loop`.
    """
    return _loop(controller, k_E, period_check=False, **options).G_E()


def Gl(controller, k_E: float, **options) -> control.TransferFunction:
    """Barrier path of the loop of Fig. 4b, eq. (18): ``C_z^T [sI - (A_uz - B_z k^T)]^{-1} D_z k_E``.

    With it ``Y = Gp X_i + Gl (X_E - Y)`` (eq. 17), hence ``Go = Gp/(1 + Gl)`` and
    ``G_E = Gl/(1 + Gl)``.

    Parameters
    ----------
    controller : PositionController
        The position controller (eq. 9) with its plant.
    k_E : float
        Barrier stiffness (N/m), >= 0.
    **options
        The loop's further parts, :data:`forcepos.options.LOOP_OPTIONS` (``k_i``, ``actuator_lag``,
        ``delay``, ``f_res``, ``sensor``, ``observer``); see :class:`forcepos.Loop`.
    """
    return _loop(controller, k_E, period_check=False, **options).Gl()


def open_loop_poles(controller, k_E: float, **options) -> np.ndarray:
    """Poles of ``Go(s)`` (1/s): the eigenvalues of ``A_cz - B_z k^T`` (eqs. 13-15, tables of section 5).

    For ``k_E = 0`` these are the designed poles of ``Gp(s)``.

    Parameters
    ----------
    controller : PositionController
    k_E : float
        Barrier stiffness (N/m), >= 0.
    **options
        The loop's further parts, :data:`forcepos.options.LOOP_OPTIONS`: ``k_i`` (integral force
        gain, m/(N s)), ``actuator_lag`` (s), ``delay`` (whole samples), ``f_res`` (N),
        ``sensor`` (``"tip"``, ``"wrist"``), ``observer``; see :class:`forcepos.Loop`.
        ``delay=d`` (needs ``T``; refused with ``T=None``): the command computed from the
        samples at ``t_k`` is applied over ``[t_(k+d), t_(k+d+1))``, one state per sample.

    Returns
    -------
    ndarray of complex
        One per state of the position loop (5 for the report's controller), sorted by real
        part, then imaginary part.
    """
    return _loop(controller, k_E, period_check=False, **options).position_poles()


def force_loop_polynomials(controller, k_E: float, **options):
    """``(P, N)`` with the force loop's characteristic polynomial ``P(s) + k_f k_E N(s)``.

    With ``H(s) = k_f`` the loop ``x_i = x_d + k_f (f_d - f_e)`` closes through ``k_f k_E Go(s)``;
    ``P`` is the (monic) denominator of ``Go`` and ``N`` its numerator ``k5 (c_s s + k_s)/(m_r m_e)``.

    Parameters
    ----------
    controller : PositionController
        The position controller (eq. 9) with its plant.
    k_E : float
        Barrier stiffness (N/m), >= 0.
    **options
        The loop's further parts, :data:`forcepos.options.LOOP_OPTIONS` (``k_i``, ``actuator_lag``,
        ``delay``, ``f_res``, ``sensor``, ``observer``); see :class:`forcepos.Loop`.
    """
    poly = _loop(controller, k_E, period_check=False, **options).polynomials()
    return poly.P, poly.N


def force_loop_poles(
    controller,
    k_E: float,
    k_f: float,
    *,
    T: float | None = None,
    integrator: str = "forward",
    **options,
) -> np.ndarray:
    """Closed-loop poles of the force loop with ``H(s) = k_f`` in contact.

    Parameters
    ----------
    controller : PositionController
    k_E : float
        Barrier stiffness (N/m), >= 0.
    k_f : float
        Force-feedback gain (m/N), >= 0.
    T : float or None
        ``None``: the continuous-time loop of the report's analysis; s-plane poles (1/s), the roots
        of ``P(s) + k_f k_E N(s)``. A sampling period (s): z-plane poles (dimensionless) of the
        sampled loop, the eigenvalues of :func:`sampled_loop_matrix`.
    integrator : {"forward", "analog"}
        Only with ``T``: how the controller integrates ``x_i - x_e``.
    **options
        The loop's further parts, :data:`forcepos.options.LOOP_OPTIONS`: ``k_i`` (integral force
        gain, m/(N s)), ``actuator_lag`` (s), ``delay`` (whole samples), ``f_res`` (N),
        ``sensor`` (``"tip"``, ``"wrist"``), ``observer``; see :class:`forcepos.Loop`.
        ``delay=d`` (needs ``T``; refused with ``T=None``): the command computed from the
        samples at ``t_k`` is applied over ``[t_(k+d), t_(k+d+1))``, one state per sample.

    Returns
    -------
    ndarray of complex
        One per state of the loop (5 for the report's).
    """
    return _loop(controller, k_E, k_f, T=T, integrator=integrator, **options).poles()


def sampled_loop_matrix(
    controller, k_E: float, k_f: float, T: float, integrator: str = "forward", **options
):
    """Sample-to-sample matrix of the sampled force loop in permanent contact, state ``[x; q]``.

    ``q`` is the controller's integral of ``x_i - x_e`` (m s). With ``g = k_f k_E``:

    - ``"forward"`` (SPEC's sampled-data semantics)::

          u[k] = k5 q[k] - k_{1..4} x[k],   x[k+1] = Phi x[k] + Gamma u[k],
          q[k+1] = q[k] - T (1 + g) x_e[k]                           (+ constant inputs)

    - ``"analog"``: ``q' = -(1 + g) x_e`` integrated exactly with the
      plant over the sample.

    It is :meth:`forcepos.loop.Loop.sample_matrix`, the map the simulation steps.

    Parameters
    ----------
    controller : PositionController
        The position controller (eq. 9) with its plant.
    k_E : float
        Barrier stiffness (N/m), >= 0.
    k_f : float
        Force-feedback gain (m/N), >= 0.
    T : float
        Sampling period (s), > 0.
    integrator : {"forward", "analog"}
        How the sampled controller runs its integral (:data:`forcepos.INTEGRATORS`).
    **options
        The loop's further parts, :data:`forcepos.options.LOOP_OPTIONS` (``k_i``, ``actuator_lag``,
        ``delay``, ``f_res``, ``sensor``, ``observer``); see :class:`forcepos.Loop`.

    Returns
    -------
    ndarray, shape (n, n)
        ``n`` states of the loop (5 for the report's); its eigenvalues are the z-plane poles of
        the sampled force loop.
    """
    if T is None:
        raise ValueError(
            "T must be a sampling period (s) > 0: the sample matrix is the sampled loop's"
        )
    return _loop(controller, k_E, k_f, T=T, integrator=integrator, **options).sample_matrix()


def force_gain_bound(
    controller,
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
      no closed form; guarded steps on the eigenvalues' moduli bracket the first crossing and
      Newton's method refines it to ``SCAN_RTOL`` relative
      (:func:`forcepos.analysis.bounds.first_unit_circle_crossing`, which states what it
      guarantees); a loop unstable at ``g = 0`` or stable again past its bound is scanned
      (about 4,000 gains and Brent's method).

    Parameters
    ----------
    controller : PositionController
    k_E : float
        Barrier stiffness (N/m), >= 0.
    T : float or None
        Sampling period (s), ``None`` for the continuous-time controller.
    integrator : {"forward", "analog"}
        Only with ``T``: how the controller integrates ``x_i - x_e``.
    **options
        The loop's further parts, :data:`forcepos.options.LOOP_OPTIONS`: ``k_i`` (integral force
        gain, m/(N s)), ``actuator_lag`` (s), ``delay`` (whole samples), ``f_res`` (N),
        ``sensor`` (``"tip"``, ``"wrist"``), ``observer``; see :class:`forcepos.Loop`.
        ``delay=d`` (needs ``T``; refused with ``T=None``): the command computed from the
        samples at ``t_k`` is applied over ``[t_(k+d), t_(k+d+1))``, one state per sample.

    Returns
    -------
    ForceGainBound
        Certified to :attr:`ForceGainBound.rtol` against the loop's own eigenvalues (those of
        :func:`stability`).

    Raises
    ------
    ValueError
        For an argument outside the validity envelope (:mod:`forcepos.envelope`);
        :class:`BoundPrecisionError` (a ValueError) for a bound rounding cannot certify, at
        the envelope's corners (:data:`forcepos.envelope.CORNERS`).
    """
    return _loop(controller, k_E, T=T, integrator=integrator, **options).gain_bound()


def robust_gain_bound(
    controller,
    k_E,
    *,
    T: float | None = None,
    delay: int = 0,
    integrator: str = "forward",
    phase_margin: float = 0.0,
    gain_margin: float = 1.0,
    **options,
) -> RobustBound:
    """The largest force gain ``k_f`` (m/N) stable for **every** barrier stiffness in ``k_E = (lo, hi)``.

    Not only at grid points: continuous time (``T=None``) exactly, from the boundary of the
    stable region ``p(jw; k_E, k_f) = 0`` in ``(k_E, k_f)`` and certified by exact edge tests;
    sampled, from single bounds on a log grid of ``k_E`` refined at each local minimum and
    checked on a finer grid (the tolerance stated in :attr:`RobustBound.method` and
    :attr:`RobustBound.rtol`). See :func:`forcepos.analysis.robust.loop_robust_bound`.

    Parameters
    ----------
    controller : PositionController
        The position controller (eq. 9) with its plant.
    k_E : tuple of float
        ``(lo, hi)``: barrier stiffnesses (N/m), ``0 < lo <= hi <= 1e10``; ``lo == hi`` is the
        single bound :func:`force_gain_bound`.
    T : float or None
        Sampling period (s), ``None`` for the continuous-time controller.
    delay : int
        Whole samples between reading the plant and applying the command (needs ``T``).
    integrator : {"forward", "analog"}
        Only with ``T``: how the controller integrates ``x_i - x_e``.
    phase_margin : float
        Phase margin (degrees, ``0 <= phase_margin < 90``) to keep on every barrier: the
        answer is then the least margin-limited ``k_f``
        (:func:`~forcepos.analysis.margins.margin_gain_bound`) over the range, on a grid.
    gain_margin : float
        Gain margin (a factor >= 1 on the loop gain) to keep likewise.
    **options
        The loop's further parts, :data:`forcepos.options.LOOP_OPTIONS` (``k_i`` m/(N s),
        ``actuator_lag`` s, ``f_res`` N, ``sensor``, ``observer``); see :class:`forcepos.Loop`.

    Returns
    -------
    RobustBound
        ``k_f`` (m/N, 0.0 when ``Go`` is unstable somewhere in the range), ``k_E_worst``
        (N/m), ``reason``, ``method``, ``rtol`` and ``describe()``.

    Raises
    ------
    ValueError
        For a bad range (``lo > hi``, ``lo <= 0``, ``hi`` outside the validity envelope) or an
        argument outside the envelope, naming the argument, the value and what is allowed.
    """
    lo, hi = check_k_E_range(k_E)
    loop = _loop(controller, lo, T=T, integrator=integrator, delay=delay, **options)
    return loop.robust_gain_bound((lo, hi), phase_margin=phase_margin, gain_margin=gain_margin)


def stable_region(
    controller,
    k_E,
    *,
    T: float | None = None,
    delay: int = 0,
    integrator: str = "forward",
    points: int = 200,
    **options,
) -> StableRegion:
    """The stable ``k_f`` intervals (m/N) of the loop in contact for barrier stiffnesses over ``k_E = (lo, hi)``, as curves.

    ``points`` barrier stiffnesses log-spaced over the range, each with its exact stable
    intervals (:attr:`forcepos.ForceGainBound.intervals`) in ``k_f`` and in ``g = k_f k_E``, for
    drawing (:class:`~forcepos.analysis.robust.StableRegion`).

    Parameters
    ----------
    controller : PositionController
        The position controller (eq. 9) with its plant.
    k_E : tuple of float
        ``(lo, hi)``: barrier stiffnesses (N/m), ``0 < lo <= hi <= 1e10``.
    T : float or None
        Sampling period (s), ``None`` for the continuous-time controller.
    delay : int
        Whole samples between reading the plant and applying the command (needs ``T``).
    integrator : {"forward", "analog"}
        Only with ``T``: how the controller integrates ``x_i - x_e``.
    points : int
        Number of barrier stiffnesses, >= 2.
    **options
        The loop's further parts, :data:`forcepos.options.LOOP_OPTIONS`; see
        :class:`forcepos.Loop`.

    Returns
    -------
    StableRegion
    """
    lo, hi = check_k_E_range(k_E)
    loop = _loop(controller, lo, T=T, integrator=integrator, delay=delay, **options)
    return loop.stable_region((lo, hi), points=points)


def max_force_gain(
    controller,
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

    Parameters
    ----------
    controller : PositionController
        The position controller (eq. 9) with its plant.
    k_E : float
        Barrier stiffness (N/m), >= 0.
    T : float or None
        Sampling period (s); ``None`` for the continuous-time loop of the report's analysis.
    integrator : {"forward", "analog"}
        How a sampled controller runs its integral.
    **options
        The loop's further parts, :data:`forcepos.options.LOOP_OPTIONS` (``k_i``, ``actuator_lag``,
        ``delay``, ``f_res``, ``sensor``, ``observer``); see :class:`forcepos.Loop`.
    """
    return force_gain_bound(controller, k_E, T=T, integrator=integrator, **options).g_max


def stability(
    controller,
    k_E: float,
    k_f: float,
    *,
    T: float | None = None,
    integrator: str = "forward",
    **options,
) -> Verdict:
    """Stability verdict of the force loop in contact for one ``(k_E, k_f)``; never raises for a reachable unstable design.

    Parameters
    ----------
    controller : PositionController
    k_E : float
        Barrier stiffness (N/m), >= 0.
    k_f : float
        Force-feedback gain (m/N), >= 0.
    T : float or None
        Sampling period (s), ``None`` for the continuous-time controller.
    integrator : {"forward", "analog"}
        Only with ``T``: how the controller integrates ``x_i - x_e``.
    **options
        The loop's further parts, :data:`forcepos.options.LOOP_OPTIONS`: ``k_i`` (integral force
        gain, m/(N s)), ``actuator_lag`` (s), ``delay`` (whole samples), ``f_res`` (N),
        ``sensor`` (``"tip"``, ``"wrist"``), ``observer``; see :class:`forcepos.Loop`.
        ``delay=d`` (needs ``T``; refused with ``T=None``): the command computed from the
        samples at ``t_k`` is applied over ``[t_(k+d), t_(k+d+1))``, one state per sample.

    Every number must lie in the validity envelope (:mod:`forcepos.envelope`), else a
    ValueError names it, its range and why.
    """
    return _loop(controller, k_E, k_f, T=T, integrator=integrator, **options).verdict()


def root_locus(
    controller,
    k_E: float,
    g_max: float | None = None,
    *,
    T: float | None = None,
    integrator: str = "forward",
    rel_step: float = 0.03,
    max_points: int = 3000,
    bound: ForceGainBound | None = None,
    **options,
) -> RootLocus:
    """Root locus of ``P(s) + g N(s)`` for ``0 <= g <= g_max`` with smooth branches (z-plane with ``T``).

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
    controller : PositionController
    k_E : float
        Barrier stiffness (N/m), >= 0.
    g_max : float, optional
        Upper end of ``k_f k_E``; default 1.05 times the stability bound (the report's figures
        run a little past it), or 1e4 when the bound is 0 or infinite.
    T : float or None
        ``None``: the continuous-time loop (s-plane, Figs. 6, 7). A sampling period (s): the
        sampled loop's z-plane locus, the eigenvalues of the sample-to-sample matrix.
    integrator : {"forward", "analog"}
        Only with ``T``: how the controller integrates ``x_i - x_e``.
    rel_step : float
        Largest relative move of a root between consecutive gains.
    max_points : int
        Cap on the number of gains.
    bound : ForceGainBound, optional
        The bound of this ``controller``, ``k_E`` and ``T`` if already computed (it is not computed
        again).
    **options
        The loop's further parts, :data:`forcepos.options.LOOP_OPTIONS`: ``k_i`` (integral force
        gain, m/(N s)), ``actuator_lag`` (s), ``delay`` (whole samples), ``f_res`` (N),
        ``sensor`` (``"tip"``, ``"wrist"``), ``observer``; see :class:`forcepos.Loop`.
        ``delay=d`` (needs ``T``; refused with ``T=None``): the command computed from the
        samples at ``t_k`` is applied over ``[t_(k+d), t_(k+d+1))``, one state per sample.

    Returns
    -------
    RootLocus
    """
    check_controller(controller)
    k_E = check_positive("k_E", k_E, "N/m (at k_E = 0 there is no force loop, hence no locus)")
    loop = _loop(controller, k_E, T=T, integrator=integrator, **options)
    return loop.root_locus(g_max, rel_step=rel_step, max_points=max_points, bound=bound)


def force_loop_margins(
    controller, k_E: float, k_f: float, *, T: float | None = None, **options
) -> LoopMargins:
    """Gain and phase margins of the force loop ``H = k_f`` in contact with a barrier ``k_E``.

    Parameters
    ----------
    controller : PositionController
    k_E : float
        Barrier stiffness (N/m), > 0.
    k_f : float
        Force-feedback gain (m/N), >= 0.
    T : float or None
        Sampling period (s) of the forward-rectangle controller (SPEC's), ``None`` for the
        continuous-time loop of the report's analysis.
    **options
        The loop's further parts, :data:`forcepos.options.LOOP_OPTIONS`.
    """
    return _loop(controller, k_E, k_f, T=T, **options).margins()


def force_loop_frequency_response(
    controller, k_E: float, k_f: float, omega=None, *, T: float | None = None, **options
) -> FrequencyResponse:
    """The open-loop frequency response ``k_f k_E G`` of the force loop, with its margins.

    Parameters
    ----------
    controller : PositionController
    k_E : float
        Barrier stiffness (N/m), > 0.
    k_f : float
        Force-feedback gain (m/N), >= 0.
    omega : array_like, optional
        Frequencies (rad/s); default 1e-3 to 1e4 rad/s, or to ``pi/T``.
    T : float or None
        Sampling period (s), ``None`` for the continuous-time loop.
    **options
        The loop's further parts, :data:`forcepos.options.LOOP_OPTIONS`.

    Returns
    -------
    FrequencyResponse
    """
    return _loop(controller, k_E, k_f, T=T, **options).frequency_response(omega)


def integral_gain_bound(
    controller,
    k_E: float,
    k_f: float,
    *,
    T: float | None = None,
    integrator: str = "forward",
    **options,
) -> IntegralBound:
    """The largest stable ``k_i`` of ``H = k_f + k_i/s`` at ``k_f``, exactly.

    At a fixed ``g = k_f k_E`` the characteristic polynomial is affine in ``h = k_i k_E``
    (:func:`gain_plane_polynomials`), and the sampled loop's matrix affine in ``h`` with a
    rank-one term (:func:`gain_plane_matrices`): the bound is the first crossing of the
    imaginary axis (continuous) or of the unit circle (sampled), found as the k_f bound is
    (:func:`forcepos.analysis.crossings.axis_crossings`, :func:`~forcepos.analysis.crossings.unit_circle_crossings`).

    Parameters
    ----------
    controller : PositionController
    k_E : float
        Barrier stiffness (N/m), > 0.
    k_f : float
        Proportional force gain (m/N), >= 0.
    T : float or None
        Sampling period (s), ``None`` for the continuous-time controller.
    integrator : {"forward"}
        Only the forward-rectangle sampled loop has the closed form.
    **options
        The loop's further parts (:data:`forcepos.options.LOOP_OPTIONS`; ``k_i`` is ignored).

    Returns
    -------
    IntegralBound
    """
    options.pop("k_i", None)
    return _loop(controller, k_E, k_f, T=T, integrator=integrator, **options).integral_bound()


def integral_region(
    controller,
    k_E: float,
    *,
    T: float | None = None,
    integrator: str = "forward",
    points: int = REGION_POINTS,
    **options,
) -> IntegralRegion:
    """The exact stability region of ``H = k_f + k_i/s`` in the ``(k_f, k_i)`` plane (see :class:`IntegralRegion`).

    Parameters
    ----------
    controller : PositionController
    k_E : float
        Barrier stiffness (N/m), > 0.
    T : float or None
        Sampling period (s), ``None`` for the continuous-time controller.
    integrator : {"forward"}
        Only the forward-rectangle sampled loop has the closed form.
    points : int
        Number of edge points: an integer from 16 to 100,000
        (:data:`forcepos.analysis.integral.MAX_REGION_POINTS`).
    **options
        The loop's further parts (:data:`forcepos.options.LOOP_OPTIONS`; ``k_i`` is ignored).
    """
    options.pop("k_i", None)
    loop = _loop(controller, k_E, T=T, integrator=integrator, **options)
    return loop.integral_region(points=points)


def free_motion_force_bound(
    controller,
    *,
    T: float | None = None,
    integrator: str = "forward",
    sensor: str = "wrist",
    **options,
) -> FreeMotionBound:
    """The largest stable ``k_f`` of the loop in free motion (no barrier), exactly.

    The free-motion loop's characteristic polynomial is affine in ``k_f`` (``k_f`` enters once,
    through ``x_i``), and the sampled loop's matrix affine in ``k_f`` with a rank-one term: the
    bound is the first crossing of the imaginary axis or of the unit circle, found as the
    tables' bound in ``k_f k_E`` is (:func:`forcepos.analysis.crossings.axis_crossings`,
    :func:`~forcepos.analysis.crossings.unit_circle_crossings`).

    Parameters
    ----------
    controller : PositionController
    T : float or None
        Sampling period (s), ``None`` for the continuous-time controller.
    integrator : {"forward"}
        Only the forward-rectangle sampled loop has the closed form.
    sensor : {"wrist", "tip"}
        The force sensor (:data:`forcepos.options.SENSORS`).
    **options
        The loop's further parts (:data:`forcepos.options.LOOP_OPTIONS`).
    """
    loop = _loop(controller, 0.0, T=T, integrator=integrator, sensor=sensor, **options)
    return loop.free_motion_bound()


def gp_step_response(controller, t_end: float | None = None, n: int = 501):
    """Exact unit-step response of the free-motion position loop ``Gp(s)`` (eq. 10), at ``n``
    uniform instants.

    The loop of Fig. 3 (:class:`forcepos.Loop` with no barrier and a unit command
    ``x_i = x_d = 1``, the continuous-time controller), stepped exactly by the powers of its
    flow map (:meth:`forcepos.Loop.step_response`).

    Parameters
    ----------
    controller : PositionController
    t_end : float, optional
        Duration (s); default ``10 / min|Re p_i|`` (settled to 0.03 % for the report's pole
        sets; repeated poles settle more slowly: 3 % for five poles at -5 1/s).
    n : int
        Number of instants, 2 to :data:`forcepos.analysis.response.MAX_RESPONSE_POINTS`.

    Returns
    -------
    t : ndarray, shape (n,)
        Times (s), uniform from 0.
    y : ndarray, shape (n,)
        ``x_e`` per unit of ``x_i`` (m/m); tends to ``Gp(0) = 1``.
    """
    check_controller(controller)
    return Loop(controller, k_E=0.0).step_response(t_end, n=n)


def step_performance(
    controller, *, T: float | None = None, delay: int = 0, integrator: str = "forward"
) -> StepPerformance:
    """Free-motion step performance of ``controller`` as implemented: settling, overshoot, peak
    force (:meth:`forcepos.Loop.step_performance`).

    Parameters
    ----------
    controller : PositionController
    T : float or None
        Sampling period (s); ``None`` for the continuous-time controller.
    delay : int
        Whole samples between reading the state and applying the command (with ``T``).
    integrator : {"forward", "analog"}
        How the sampled controller forms the integral of eq. (9).

    Returns
    -------
    StepPerformance
    """
    check_controller(controller)
    T, integrator = check_period(T, integrator)
    delay = check_integer("delay", delay)
    return Loop(controller, k_E=0.0, T=T, delay=delay, integrator=integrator).step_performance()


def step_response(
    controller, *, T: float | None = None, delay: int = 0, integrator: str = "forward", t_end=None
):
    """The free-motion unit step of ``controller`` as it runs, on the grid of
    :func:`step_performance` (:meth:`forcepos.Loop.step_response`).

    Parameters
    ----------
    controller : PositionController
    T, delay, integrator
        How the controller runs (see :func:`step_performance`).
    t_end : float, optional
        Length (s); default 18 time constants of the slowest mode (at most 1000 s).

    Returns
    -------
    t : ndarray
        Times (s).
    x_e : ndarray
        End-effector position per unit of ``x_d`` (m/m); ``nan`` for a loop unstable in free
        motion.
    """
    check_controller(controller)
    T, integrator = check_period(T, integrator)
    delay = check_integer("delay", delay)
    loop = Loop(controller, k_E=0.0, T=T, delay=delay, integrator=integrator)
    return loop.step_response(t_end)


def _loop(
    controller, k_E, k_f=0.0, *, T=None, integrator="forward", period_check=True, **options
) -> Loop:
    """The loop of ``controller`` in contact with a barrier of stiffness ``k_E``, force gain ``k_f``.

    ``options`` are the loop's further parts (:data:`forcepos.options.LOOP_OPTIONS`: ``k_i``,
    ``actuator_lag``, ``delay``, ...). Set points are irrelevant to poles and bounds (they enter
    only the constant inputs), so the loop's are zero. The arguments are checked in the order of
    the public functions' signatures, so that every function refuses bad input with the same
    words. A discrete-time design run at another period warns
    (:func:`forcepos.controller.check_design_period`) unless ``period_check=False`` (the
    continuous-time transfer functions, ``Go`` and the like, which are continuous by definition).
    """
    check_controller(controller)
    k_E, k_f = check_gains(k_E, k_f)
    T, integrator = check_period(T, integrator)
    if period_check:
        check_design_period(controller, T)
    check_loop_options(options)
    return Loop(controller, k_E=k_E, k_f=k_f, T=T, integrator=integrator, **options)


def simulate(
    controller,
    *,
    k_E: float,
    k_f: float,
    x_E: float,
    x_d: float,
    f_d: float,
    T: float | None = None,
    t_end: float,
    integrator: str = "forward",
    x0=None,
    output_step: float | None = None,
    **options,
) -> SimulationResult:
    """Simulate the combined position/force loop with unilateral contact, exactly.

    The plant is piecewise linear, so it is stepped exactly: matrix exponentials of the
    augmented ``[state; held input; 1]`` system per contact mode; inside each sample the
    switching function ``x_e - x_E`` is certified on short sub-steps (a chord bound on its
    curvature, or its Taylor polynomial with a remainder bound) and every crossing is located on
    the local polynomial to rounding level. Several make/break events per sample, resting contact
    with zero force and grazing touches are handled; no fixed-step integration is used. While no
    event can occur, blocks of samples advance at once by powers of the sample map.

    Parameters
    ----------
    controller : PositionController
    k_E : float
        Barrier stiffness (N/m), >= 0.
    k_f : float
        Force-feedback gain ``H = k_f`` (m/N), >= 0.
    x_E : float
        Barrier location (m).
    x_d : float
        Desired position (m).
    f_d : float
        Desired contact force (N).
    T : float or None
        Sampling period (s) of the controller; ``None`` (default) for the continuous-time
        controller of the report's analysis. The report's scenarios carry their own
        (``**paper.FIG8`` gives ``T = 0.01``).
    t_end : float
        Duration (s), > 0; a whole number of periods (or of ``output_step`` with ``T=None``).
    integrator : {"forward", "analog"}
        How the sampled controller integrates ``x_i - x_e``: ``"forward"``, the
        forward-rectangle sum of the samples (SPEC's), or ``"analog"``, an analog integrator
        inside the sampled loop.
    x0 : array_like, shape (4,), optional
        Initial plant state ``[x_r, v_r, x_e, v_e]`` (m, m/s); default at rest at the origin.
    output_step : float, optional
        With ``T=None`` only: spacing of the reported instants (s), default 1 ms.
    **options
        The loop's further parts, :data:`forcepos.options.LOOP_OPTIONS`: ``k_i`` (integral force
        gain, m/(N s)), ``actuator_lag`` (s), ``delay`` (whole samples), ``f_res`` (N),
        ``sensor`` (``"tip"``, ``"wrist"``), ``observer``; see :class:`forcepos.Loop`.
        ``delay=d`` (needs ``T``; refused with ``T=None``): the command computed from the
        samples at ``t_k`` is applied over ``[t_(k+d), t_(k+d+1))``, one state per sample.

    Returns
    -------
    SimulationResult

    Examples
    --------
    >>> from forcepos import simulate
    >>> from forcepos.study import paper
    >>> run = simulate(paper.FIG14.controller(), **paper.FIG14)
    >>> round(float(run.f_e[-1]), 2)   # eq. (20): k_E k_f f_d / (1 + k_E k_f) = 99.95 N
    99.95
    """
    if T is not None and output_step is not None:
        raise ValueError(
            f"output_step applies to the continuous-time controller (T=None) only; with a "
            f"sampling period the run is reported at its samples; got T = {T!r} s and "
            f"output_step = {output_step!r} s"
        )
    step = 1e-3 if output_step is None else output_step
    setting = {"k_E": k_E, "k_f": k_f, "x_E": x_E, "x_d": x_d, "f_d": f_d, "T": T}
    check_loop_options(options)
    loop = Loop(controller, **setting, integrator=integrator, output_step=step, **options)
    check_design_period(controller, loop.T)
    return loop.simulate(t_end, x0=x0)


def simulate_batch(
    controller,
    *,
    k_E,
    k_f,
    x_E,
    x_d,
    f_d,
    T: float | None = None,
    t_end: float,
    integrator: str = "forward",
    x0=None,
    workers: int | None = None,
    **options,
) -> BatchResult:
    """Simulate N runs of the combined position/force loop exactly, one per set of parameters.

    Each run is :func:`simulate` with the i-th parameters, by the same code: the same
    loop maps, tables and stepper, so ``batch[i]`` equals ``simulate(...)`` (to the last bit
    here; the guarantee is 1e-12 m and 1e-12 s). No :class:`~forcepos.loop.Loop` is built per
    run: the runs' flow and jump matrices come from one loop at once
    (:meth:`forcepos.loop.Loop.hybrid_maps`, each run's its own loop's numbers), unless a loop
    option changes from run to run; a run's loop is built when asked for (``batch[i]``,
    :attr:`BatchResult.loops`, :attr:`BatchResult.verdicts`). Tables are built for groups of
    runs at once; the compiled kernel steps them on ``workers`` threads (it releases the GIL); a
    run's numbers do not depend on the batch it is in.

    Parameters
    ----------
    controller : PositionController
    k_E, k_f, x_E, x_d, f_d : float or array_like, shape (N,)
        Barrier stiffness (N/m), force gain (m/N), barrier location (m), desired position (m)
        and desired force (N); scalars apply to every run, arrays give one value per run (all
        arrays of the same length N >= 1).
    T : float or None
        Sampling period (s), the same for every run; ``None`` (default): the continuous-time
        controller, reported every 1 ms.
    t_end : float
        Duration (s), a whole number of periods, the same for every run.
    integrator : {"forward", "analog"}
    x0 : array_like, shape (4,) or (N, 4), optional
        Initial plant state(s) ``[x_r, v_r, x_e, v_e]``; default at rest at the origin.
    workers : int, optional
        Threads stepping the runs (default: the machine's cores, at most 4; on a machine whose
        cores other work keeps busy, one thread is as fast).
    **options
        The loop's further parts (:data:`forcepos.options.LOOP_OPTIONS`), scalars or arrays of
        shape (N,); every run must have the same states (e.g. ``actuator_lag`` all zero or all
        positive).

    Returns
    -------
    BatchResult

    Examples
    --------
    >>> import numpy as np
    >>> from forcepos import simulate_batch
    >>> from forcepos.study import paper
    >>> sc = paper.FIG9
    >>> batch = simulate_batch(sc.controller(), k_E=[3e4, 1e5, 3e5], k_f=0.02, x_E=0.2,
    ...                        x_d=0.202, f_d=0.0, T=0.01, t_end=5.0)
    >>> batch.contact_count.tolist(), bool(batch.diverged.any())
    ([8, 23, 70], False)
    """
    check_controller(controller)
    check_loop_options(options)
    template = Loop(controller, k_E=0.0, T=T, integrator=integrator)
    check_design_period(controller, template.T)
    return simulate_batch_loop(
        template,
        k_E=k_E,
        k_f=k_f,
        x_E=x_E,
        x_d=x_d,
        f_d=f_d,
        t_end=t_end,
        x0=x0,
        workers=workers,
        **options,
    )

"""Transfer functions of the loop in contact (eqs. 10-18) and the poles of the position and force loops."""

from __future__ import annotations

import control
import numpy as np

from .._checks import check_controller
from .._poly import padd, strip
from ..envelope import check_envelope
from .loops import analysis_loop
from .roots import roots

__all__ = [
    "Gp",
    "Go",
    "G_E",
    "Gl",
    "open_loop_poles",
    "force_loop_polynomials",
    "force_loop_poles",
    "sampled_loop_matrix",
    "loop_poles",
]


def _position_loop(ctl, k_E, options):
    check_controller(ctl)
    k_E = check_envelope("k_E", k_E)
    return analysis_loop(ctl, k_E, period_check=False, **options).polynomials(), k_E


def _tf(num, den) -> control.TransferFunction:
    return control.tf(strip(np.asarray(num, float)), den)


def Gp(ctl, **options) -> control.TransferFunction:
    """Position loop in unconstrained motion ``Gp(s) = Y(s)/X_i(s)``, eq. (10), with ``1/s`` cancelled.

    ``Gp(s) = k5 (c_s s + k_s) / (m_r m_e prod(s - p_i))``; ``Gp(0) = 1`` exactly.
    """
    return Go(ctl, 0.0, **options)


def Go(ctl, k_E: float, **options) -> control.TransferFunction:
    """Position loop in contact with a barrier of stiffness ``k_E`` (N/m), eq. (14), ``1/s`` cancelled.

    ``Go(s) = k5 C_z^T [sI - (A_cz - B_z k^T)]^{-1} B_z / s = k5 (c_s s + k_s) / (m_r m_e P_c(s))``
    with ``P_c`` the characteristic polynomial of ``A_cz - B_z k^T``. ``Go(0) = 1`` exactly.
    From the loop's exact polynomials (:meth:`forcepos.loop.Loop.polynomials`).
    """
    poly, _ = _position_loop(ctl, k_E, options)
    return _tf(poly.go_num, poly.P_position)


def G_E(ctl, k_E: float, **options) -> control.TransferFunction:
    """Response of ``y`` to the barrier location ``x_E`` in contact, eq. (15): ``C_z^T [sI - (A_cz - B_z k^T)]^{-1} D_z k_E``.

    ``G_E(0) = 0`` exactly (integral action).
    """
    poly, k_E = _position_loop(ctl, k_E, options)
    return _tf(k_E * poly.ge_num, poly.P_position)


def Gl(ctl, k_E: float, **options) -> control.TransferFunction:
    """Barrier path of the loop of Fig. 4b, eq. (18): ``C_z^T [sI - (A_uz - B_z k^T)]^{-1} D_z k_E``.

    With it ``Y = Gp X_i + Gl (X_E - Y)`` (eq. 17), hence ``Go = Gp/(1 + Gl)`` and
    ``G_E = Gl/(1 + Gl)``.
    """
    _, k_E = _position_loop(ctl, k_E, options)
    free, _ = _position_loop(ctl, 0.0, options)
    return _tf(k_E * free.ge_num, free.P_position)


def open_loop_poles(ctl, k_E: float, **options) -> np.ndarray:
    """Poles of ``Go(s)`` (1/s): the eigenvalues of ``A_cz - B_z k^T`` (eqs. 13-15, tables of section 5).

    For ``k_E = 0`` these are the designed poles of ``Gp(s)``.

    Parameters
    ----------
    ctl : PositionController
    k_E : float
        Barrier stiffness (N/m), >= 0.
    **options
        The loop's further parts, :data:`forcepos.loop.LOOP_OPTIONS`: ``k_i`` (integral force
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
    poly, _ = _position_loop(ctl, k_E, options)
    return roots(poly.P_position)


def force_loop_polynomials(ctl, k_E: float, **options):
    """``(P, N)`` with the force loop's characteristic polynomial ``P(s) + k_f k_E N(s)``.

    With ``H(s) = k_f`` the loop ``x_i = x_d + k_f (f_d - f_e)`` closes through ``k_f k_E Go(s)``;
    ``P`` is the (monic) denominator of ``Go`` and ``N`` its numerator ``k5 (c_s s + k_s)/(m_r m_e)``.
    """
    poly, _ = _position_loop(ctl, k_E, options)
    return poly.P, poly.N


def sampled_loop_matrix(
    ctl, k_E: float, k_f: float, T: float, integrator: str = "forward", **options
):
    """Sample-to-sample matrix of the sampled force loop in permanent contact, state ``[x; q]``.

    ``q`` is the controller's integral of ``x_i - x_e`` (m s). With ``g = k_f k_E``:

    - ``"forward"`` (SPEC's sampled-data semantics)::

          u[k] = k5 q[k] - k_{1..4} x[k],   x[k+1] = Phi x[k] + Gamma u[k],
          q[k+1] = q[k] - T (1 + g) x_e[k]                           (+ constant inputs)

    - ``"analog"`` (or ``"continuous"``): ``q' = -(1 + g) x_e`` integrated exactly with the
      plant over the sample.

    It is :meth:`forcepos.loop.Loop.sample_matrix`, the map the simulation steps.

    Returns
    -------
    ndarray, shape (n, n)
        ``n`` states of the loop (5 for the report's); its eigenvalues are the z-plane poles of
        the sampled force loop.
    """
    check_controller(ctl)
    k_E = check_envelope("k_E", k_E)
    k_f = check_envelope("k_f", k_f)
    T = check_envelope("T", T)
    return analysis_loop(ctl, k_E, k_f, T=T, integrator=integrator, **options).sample_matrix()


def force_loop_poles(
    ctl,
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
    ctl : PositionController
    k_E : float
        Barrier stiffness (N/m), >= 0.
    k_f : float
        Force-feedback gain (m/N), >= 0.
    T : float or None
        ``None``: the continuous-time loop of the report's analysis; s-plane poles (1/s), the roots
        of ``P(s) + k_f k_E N(s)``. A sampling period (s): z-plane poles (dimensionless) of the
        sampled loop, the eigenvalues of :func:`sampled_loop_matrix`.
    integrator : {"forward", "analog"}
        Only with ``T``: how the controller integrates ``x_i - x_e`` (``"continuous"`` is
        accepted for ``"analog"``).
    **options
        The loop's further parts, :data:`forcepos.loop.LOOP_OPTIONS`: ``k_i`` (integral force
        gain, m/(N s)), ``actuator_lag`` (s), ``delay`` (whole samples), ``f_res`` (N),
        ``sensor`` (``"tip"``, ``"wrist"``), ``observer``; see :class:`forcepos.Loop`.
        ``delay=d`` (needs ``T``; refused with ``T=None``): the command computed from the
        samples at ``t_k`` is applied over ``[t_(k+d), t_(k+d+1))``, one state per sample.

    Returns
    -------
    ndarray of complex
        One per state of the loop (5 for the report's).
    """
    loop = analysis_loop(ctl, k_E, k_f, T=T, integrator=integrator, **options)
    return loop_poles(loop)


def loop_poles(loop) -> np.ndarray:
    """Poles of a loop in contact: s-plane (continuous time) or z-plane (sampled), sorted."""
    if loop.T is None:
        poly = loop.polynomials()
        return roots(padd(poly.P, loop.k_f * loop.k_E * poly.N))
    z = np.linalg.eigvals(loop.sample_matrix())
    return z[np.lexsort((z.imag, z.real))]

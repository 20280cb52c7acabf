"""Transfer functions of a loop in contact (eqs. 10-18) and the poles of its position and force loops."""

from __future__ import annotations

from dataclasses import replace

import control
import numpy as np

from .._poly import padd, strip
from ..options import check_loop
from .roots import roots

__all__ = ["go", "g_e", "gl", "position_poles", "loop_poles"]


def _tf(num, den) -> control.TransferFunction:
    return control.tf(strip(np.asarray(num, float)), den)


def go(loop) -> control.TransferFunction:
    """``Go(s) = Y(s)/X_i(s)`` of a loop in contact with its barrier, eq. (14), ``1/s`` cancelled.

    ``Go(s) = k5 (c_s s + k_s) / (m_r m_e P_c(s))`` with ``P_c`` the characteristic polynomial
    of the position loop in contact (the report's ``A_cz - B_z k^T``); ``Go(0) = 1`` exactly.
    At ``k_E = 0`` it is ``Gp(s)``, eq. (10). From the loop's exact polynomials
    (:meth:`forcepos.Loop.polynomials`).

    Parameters
    ----------
    loop : Loop
        The loop in contact with its barrier (``k_E`` N/m); its ``k_f`` is not used.
    """
    check_loop(loop)
    poly = loop.polynomials()
    return _tf(poly.go_num, poly.P_position)


def g_e(loop) -> control.TransferFunction:
    """``G_E(s) = Y(s)/X_E(s)`` of a loop in contact, eq. (15); ``G_E(0) = 0`` exactly (integral
    action).

    Parameters
    ----------
    loop : Loop
        The loop in contact with its barrier (``k_E`` N/m).
    """
    check_loop(loop)
    poly = loop.polynomials()
    return _tf(loop.k_E * poly.ge_num, poly.P_position)


def gl(loop) -> control.TransferFunction:
    """The barrier path ``Gl(s)`` of the loop of Fig. 4b, eq. (18), for the loop's barrier.

    With it ``Y = Gp X_i + Gl (X_E - Y)`` (eq. 17), hence ``Go = Gp/(1 + Gl)`` and
    ``G_E = Gl/(1 + Gl)``: ``Gl = k_E X_e/F`` of the free-motion position loop.

    Parameters
    ----------
    loop : Loop
        The loop; its barrier stiffness ``k_E`` (N/m) scales the path.
    """
    check_loop(loop)
    free = replace(loop, k_E=0.0).polynomials()
    return _tf(loop.k_E * free.ge_num, free.P_position)


def position_poles(loop) -> np.ndarray:
    """Poles of ``Go(s)`` (1/s): the position loop in contact with the force loop open (the
    report's ``A_cz - B_z k^T``, eqs. 13-15, the tables of section 5), sorted by real, then
    imaginary part. At ``k_E = 0`` the designed poles of ``Gp(s)``.

    Parameters
    ----------
    loop : Loop
        The loop in contact (continuous-time polynomials); its ``k_f`` is not used.
    """
    check_loop(loop)
    return roots(loop.polynomials().P_position)


def loop_poles(loop) -> np.ndarray:
    """Poles of a loop in contact at its ``k_f``: s-plane (continuous time, the roots of
    ``P(s) + k_f k_E N(s)``) or z-plane (sampled, the eigenvalues of the sample-to-sample
    matrix), sorted by real, then imaginary part.

    Parameters
    ----------
    loop : Loop
        The loop in permanent contact, at its own ``k_f`` and ``T``.
    """
    check_loop(loop)
    if loop.T is None:
        poly = loop.polynomials()
        return roots(padd(poly.P, loop.k_f * loop.k_E * poly.N))
    z = np.linalg.eigvals(loop.sample_matrix())
    return z[np.lexsort((z.imag, z.real))]

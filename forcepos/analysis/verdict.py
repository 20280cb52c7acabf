"""Stability verdicts of the force loop at one setting, for readouts: stable or not, and by how much."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..options import check_loop
from .transfer import loop_poles

__all__ = [
    "Verdict",
    "loop_verdict",
    "rate_text",
    "radius_text",
    "period_text",
]


def rate_text(rate: float) -> str:
    """A growth rate (1/s) for a message: ``"+0.449 1/s"``, ``"-3e-07 1/s"``, ``"0 1/s, marginal"``.

    Parameters
    ----------
    rate : float
        Growth rate (1/s): the largest real part of the poles, or ``ln(rho)/T``.
    """
    if rate == 0.0:
        return "0 1/s, marginal"
    return f"{rate:+.3g} 1/s"


def radius_text(rho: float) -> str:
    """A spectral radius for a message: ``"1.004502"``; within 1e-6 of 1 as ``"1 + 2.3e-08"``
    (six decimals would print 1.000000); above 1e4 to six digits (never 150 of them).

    Parameters
    ----------
    rho : float
        Spectral radius (dimensionless): the largest ``|z|`` of the sampled loop's poles.
    """
    if rho != 1.0 and abs(rho - 1.0) < 1e-6:
        return f"1 {'+' if rho > 1.0 else '-'} {abs(rho - 1.0):.2g}"
    if rho >= 1e4:
        return f"{rho:.6g}"
    return f"{rho:.6f}"


def period_text(T: float | None) -> str:
    """How a loop's controller runs, for a readout: ``"continuous"`` or ``"sampled, T = 10 ms"``.

    Parameters
    ----------
    T : float or None
        Sampling period (s), ``None`` for the continuous-time controller.
    """
    return "continuous" if T is None else f"sampled, T = {T * 1e3:.3g} ms"


@dataclass(frozen=True)
class Verdict:
    """Stability verdict of the force loop at one setting, for readouts.

    Attributes
    ----------
    stable : bool
    growth_rate : float
        Largest real part of the poles (1/s); for the sampled loop ``ln(rho)/T`` with ``rho``
        the spectral radius, its s-plane equivalent.
    spectral_radius : float or None
        Largest ``|z|`` of the sampled loop (``None`` in continuous time).
    poles : ndarray
        s-plane (continuous) or z-plane (sampled) poles.
    """

    stable: bool
    growth_rate: float
    spectral_radius: float | None
    poles: np.ndarray = field(repr=False)

    @property
    def message(self) -> str:
        """E.g. ``"stable: largest real part -0.0207 1/s"`` or ``"unstable: spectral radius
        1.004502 (growth rate +0.449 1/s)"``; a spectral radius within 1e-6 of 1 as ``1 - 3e-09``,
        a large one to 6 digits (``1.23457e+150``), a rate of exactly 0 as ``0 1/s, marginal``."""
        word = "stable" if self.stable else "unstable"
        rate = rate_text(self.growth_rate)
        if self.spectral_radius is None:
            return f"{word}: largest real part {rate}"
        return f"{word}: spectral radius {radius_text(self.spectral_radius)} (growth rate {rate})"

    def __str__(self) -> str:
        return self.message

    def describe(self) -> str:
        """The :attr:`message`: stable or not, with the growth rate (1/s) and, sampled, the
        spectral radius."""
        return self.message


def loop_verdict(loop) -> Verdict:
    """The verdict of a :class:`~forcepos.loop.Loop` in permanent contact, at its own ``k_f``.

    Parameters
    ----------
    loop : Loop
        The loop in permanent contact, at its own ``k_f`` and ``T``.
    """
    check_loop(loop)
    poles = loop_poles(loop)
    if loop.T is None:
        rate = float(np.max(poles.real))
        return Verdict(stable=rate < 0, growth_rate=rate, spectral_radius=None, poles=poles)
    rho = float(np.max(np.abs(poles)))
    rate = math.log(rho) / loop.T if rho > 0 else -math.inf
    return Verdict(stable=rho < 1.0, growth_rate=rate, spectral_radius=rho, poles=poles)

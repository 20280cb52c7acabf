"""Stability verdicts of the force loop at one setting, for readouts: stable or not, and by how much."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .loops import analysis_loop
from .transfer import loop_poles

__all__ = ["Verdict", "stability", "loop_verdict", "rate_text", "radius_text"]


def rate_text(rate: float) -> str:
    """A growth rate (1/s) for a message: ``"+0.449 1/s"``, ``"-3e-07 1/s"``, ``"0 1/s, marginal"``."""
    if rate == 0.0:
        return "0 1/s, marginal"
    return f"{rate:+.3g} 1/s"


def radius_text(rho: float) -> str:
    """A spectral radius for a message: ``"1.004502"``; within 1e-6 of 1 as ``"1 + 2.3e-08"``
    (six decimals would print 1.000000); above 1e4 to six digits (never 150 of them)."""
    if rho != 1.0 and abs(rho - 1.0) < 1e-6:
        return f"1 {'+' if rho > 1.0 else '-'} {abs(rho - 1.0):.2g}"
    if rho >= 1e4:
        return f"{rho:.6g}"
    return f"{rho:.6f}"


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


def loop_verdict(loop) -> Verdict:
    """The verdict of a :class:`~forcepos.loop.Loop` in permanent contact, at its own ``k_f``."""
    poles = loop_poles(loop)
    if loop.T is None:
        rate = float(np.max(poles.real))
        return Verdict(stable=rate < 0, growth_rate=rate, spectral_radius=None, poles=poles)
    rho = float(np.max(np.abs(poles)))
    rate = math.log(rho) / loop.T if rho > 0 else -math.inf
    return Verdict(stable=rho < 1.0, growth_rate=rate, spectral_radius=rho, poles=poles)


def stability(
    ctl,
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
    ctl : PositionController
    k_E : float
        Barrier stiffness (N/m), >= 0.
    k_f : float
        Force-feedback gain (m/N), >= 0.
    T : float or None
        Sampling period (s), ``None`` for the continuous-time controller.
    integrator : {"forward", "analog"}
        Only with ``T``: how the controller integrates ``x_i - x_e``.
    **options
        The loop's further parts, :data:`forcepos.loop.LOOP_OPTIONS`: ``k_i`` (integral force
        gain, m/(N s)), ``actuator_lag`` (s), ``delay`` (whole samples), ``f_res`` (N),
        ``sensor`` (``"tip"``, ``"wrist"``), ``observer``; see :class:`forcepos.Loop`.
        ``delay=d`` (needs ``T``; refused with ``T=None``): the command computed from the
        samples at ``t_k`` is applied over ``[t_(k+d), t_(k+d+1))``, one state per sample.

    Every number must lie in the validity envelope (:mod:`forcepos.envelope`), else a
    ValueError names it, its range and why.
    """
    return loop_verdict(analysis_loop(ctl, k_E, k_f, T=T, integrator=integrator, **options))

"""Impact and bouncing in a simulated run: impact velocity, contact duration, peak force, the bounce period against the critical pair."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq

from ..options import check_loop
from .transfer import loop_poles
from .verdict import rate_text

__all__ = [
    "Impact",
    "first_impact",
    "ContactLoss",
    "first_contact_loss",
    "peak_force",
    "CriticalPair",
    "critical_pair",
    "Bouncing",
    "bouncing",
    "contact_rate",
    "contact_mode_half_period",
    "dominant_period",
]

#: Points per sample of the grid on which a force peak is bracketed before it is refined.
_PEAK_GRID = 40


def _events(run):
    kinds = np.asarray(run.contact_kinds, dtype=object)
    return np.asarray(run.contact_times, dtype=float), kinds


def _velocity(run, t: float) -> float:
    """``dx_e/dt`` (m/s) at ``t``, from the exact state."""
    return float(run.state_at([t])[0, 3])


def contact_mode_half_period(plant, k_E: float) -> float:
    """Half the period of the plant's contact mode, ``pi / omega_d`` (s), at barrier ``k_E`` (N/m).

    The end effector ringing on the sensor spring and the barrier (the oscillatory mode of
    ``A(k_E)``, eq. 5; 226.9 rad/s at ``k_E`` = 100,000 N/m): a free elastic impact lasts about
    this long.

    Parameters
    ----------
    plant : Plant
        The plant (eqs. 1-6).
    k_E : float
        Barrier stiffness (N/m), > 0.
    """
    return math.pi / max(m.eigenvalue.imag for m in plant.modes(k_E))


def peak_force(run, t0: float, t1: float) -> tuple[float, float]:
    """The largest contact force of ``run`` on ``[t0, t1]`` (s) and when it occurs: ``(f, t)``.

    Bracketed on a grid of :data:`_PEAK_GRID` points per sample and refined where the
    end-effector velocity changes sign (``f_e = k_E (x_e - x_E)`` peaks where ``dx_e/dt = 0``),
    by Brent's method on the exact state: the time to rounding level.

    Parameters
    ----------
    run : SimulationResult
        A simulated run (:func:`forcepos.simulate`).
    t0 : float
        Start of the interval (s).
    t1 : float
        Its end (s), within the run.
    """
    step = (run.T or run.loop.output_step) / _PEAK_GRID
    t = np.linspace(t0, t1, max(3, int(math.ceil((t1 - t0) / step)) + 1))
    f = run.f_e_at(t)
    i = int(np.argmax(f))
    best_t, best_f = float(t[i]), float(f[i])
    lo, hi = t[max(i - 1, 0)], t[min(i + 1, len(t) - 1)]
    v_lo, v_hi = _velocity(run, lo), _velocity(run, hi)
    if v_lo > 0 > v_hi:
        tp = brentq(lambda s: _velocity(run, s), lo, hi, xtol=1e-15, rtol=4 * np.finfo(float).eps)
        fp = float(run.f_e_at([tp])[0])
        if fp >= best_f:
            best_t, best_f = float(tp), fp
    return best_f, best_t


@dataclass(frozen=True)
class Impact:
    """The first impact of a run on the barrier (the first "make" event).

    Attributes
    ----------
    time : float
        When the end effector reaches the barrier (s).
    velocity : float
        Its velocity there (m/s).
    duration : float
        How long the first contact lasts (s), to the first break after it (``nan``: it stays).
    half_period : float
        Half the period of the contact mode (s), :func:`contact_mode_half_period`: how long a
        purely elastic impact of the end effector would last.
    samples : float
        ``duration / T``: how many controller samples the first contact spans (``nan`` for the
        continuous-time controller).
    peak_force : float
        The largest contact force during the first contact (N), at ``peak_time`` (s).
    peak_time : float
    elastic_force : float
        ``velocity * sqrt(m_e k_E)`` (N): the peak of a purely elastic impact of the end
        effector alone (its kinetic energy stored in the barrier spring).
    rebound_velocity : float
        The velocity at the first break (m/s, negative: leaving), ``nan`` if it stays.
    restitution : float
        ``-rebound_velocity / velocity``.
    steady_force : float
        The steady-state contact force of eqs. (20)/(24) (N), for scale.
    """

    time: float
    velocity: float
    duration: float
    half_period: float
    samples: float
    peak_force: float
    peak_time: float
    elastic_force: float
    rebound_velocity: float
    restitution: float
    steady_force: float

    def describe(self) -> str:
        """A few lines: when and how fast the first impact, how long the first contact (``nan``:
        it stays) against the contact mode's half period, its peak force against the elastic
        one, the rebound."""
        head = f"first impact at t = {self.time:.6g} s at {self.velocity:.4g} m/s"
        if math.isnan(self.duration):
            contact = "the end effector stays on the barrier"
            rebound = ""
        else:
            samples = "" if math.isnan(self.samples) else f", {self.samples:.3g} samples"
            ratio = self.duration / self.half_period
            contact = (
                f"first contact {self.duration * 1e3:.4g} ms ({ratio:.3g} times the contact "
                f"mode's half period {self.half_period * 1e3:.4g} ms{samples})"
            )
            rebound = (
                f"; leaves at {self.rebound_velocity:.4g} m/s (restitution {self.restitution:.3g})"
            )
        return (
            f"{head}; {contact}\npeak force {self.peak_force:.4g} N at t = {self.peak_time:.6g} s "
            f"(elastic impact {self.elastic_force:.4g} N, steady force {self.steady_force:.4g} N)"
            f"{rebound}"
        )


def first_impact(run) -> Impact | None:
    """The :class:`Impact` of a :class:`~forcepos.SimulationResult`; ``None`` if it never makes contact.

    Computed from the run's contact events and its exact state between samples.

    Parameters
    ----------
    run : SimulationResult
        A simulated run (:func:`forcepos.simulate`).
    """
    times, kinds = _events(run)
    makes = np.flatnonzero(kinds == "make")
    if not makes.size:
        return None
    k = int(makes[0])
    t0 = float(times[k])
    v = _velocity(run, t0)
    later = np.flatnonzero((kinds == "break") & (np.arange(len(kinds)) > k))
    t1 = float(times[later[0]]) if later.size else run.t_end
    f, tp = peak_force(run, t0, t1)
    v_out = _velocity(run, t1) if later.size else math.nan
    duration = t1 - t0 if later.size else math.nan
    plant = run.controller.plant
    return Impact(
        time=t0,
        velocity=v,
        duration=duration,
        half_period=contact_mode_half_period(plant, run.k_E),
        samples=duration / run.T if run.T else math.nan,
        peak_force=f,
        peak_time=tp,
        elastic_force=v * math.sqrt(plant.m_e * run.k_E),
        rebound_velocity=v_out,
        restitution=-v_out / v if later.size else math.nan,
        steady_force=run.expected.f_e,
    )


@dataclass(frozen=True)
class ContactLoss:
    """A run that starts on the barrier and leaves it (Fig. 13): when, and the force before.

    Attributes
    ----------
    time : float
        The first break of contact (s), ``nan`` if the end effector stays on the barrier.
    peak_force : float
        The largest contact force before it (N) (over the whole run if it stays), at
        ``peak_time`` (s).
    peak_time : float
    min_force_after_peak : float
        The smallest contact force from the peak to the break (to the end if it stays) (N): how
        close a run that stays came to leaving.
    desired_force : float
        ``f_d`` (N).
    """

    time: float
    peak_force: float
    peak_time: float
    min_force_after_peak: float
    desired_force: float

    @property
    def overshoot(self) -> float:
        """``peak_force / f_d - 1``."""
        return self.peak_force / self.desired_force - 1.0 if self.desired_force else math.nan

    def describe(self) -> str:
        """One line, e.g. ``leaves the barrier at t = 0.36 s after a peak of 152 N at t = 0.07 s
        (f_d = 100 N, overshoot 52 %); least force after the peak 0 N``."""
        over = "" if math.isnan(self.overshoot) else f", overshoot {100 * self.overshoot:.3g} %"
        peak = (
            f"a peak of {self.peak_force:.4g} N at t = {self.peak_time:.6g} s "
            f"(f_d = {self.desired_force:.4g} N{over}); least force after the peak "
            f"{self.min_force_after_peak:.4g} N"
        )
        if math.isnan(self.time):
            return f"stays on the barrier, with {peak}"
        return f"leaves the barrier at t = {self.time:.6g} s after {peak}"


def first_contact_loss(run) -> ContactLoss:
    """The :class:`ContactLoss` of a run: its first break and the force peak before it.

    Parameters
    ----------
    run : SimulationResult
        A simulated run (:func:`forcepos.simulate`).
    """
    times, kinds = _events(run)
    breaks = np.flatnonzero(kinds == "break")
    t1 = float(times[breaks[0]]) if breaks.size else run.t_end
    f, tp = peak_force(run, 0.0, t1)
    t, _, fe = run.dense()
    after = fe[(t >= tp) & (t <= t1)]
    return ContactLoss(
        time=t1 if breaks.size else math.nan,
        peak_force=f,
        peak_time=tp,
        min_force_after_peak=float(np.min(after)) if after.size else math.nan,
        desired_force=run.f_d,
    )


@dataclass(frozen=True)
class CriticalPair:
    """The pole of a loop in contact nearest its stability boundary, as a frequency and a rate.

    Attributes
    ----------
    pole : complex
        s-plane (1/s) or z-plane pole (upper half-plane of a pair).
    omega : float
        Its frequency (rad/s): ``|Im s|``, or ``|arg z| / T``.
    growth_rate : float
        ``Re s`` or ``ln|z| / T`` (1/s): positive for an unstable loop.
    T : float or None
        The sampling period (s) of a z-plane pole, ``None`` for an s-plane one (and when not
        given).
    """

    pole: complex
    omega: float
    growth_rate: float
    T: float | None = field(default=None, repr=False)

    @property
    def period(self) -> float:
        """``2 pi / omega`` (s); ``inf`` for a real pole."""
        return 2.0 * math.pi / self.omega if self.omega > 0 else math.inf

    def describe(self) -> str:
        """One line, e.g. ``critical pair z = 0.9884 +- 0.1183j (T = 10 ms): 11.85 rad/s
        (period 0.5304 s), growth rate +0.449 1/s, unstable``."""
        p = self.pole
        imag = "" if self.omega == 0.0 else f" +- {abs(p.imag):.4g}j"
        if self.T is None:
            pole = f"s = {p.real:.4g}{imag} 1/s"
        else:
            pole = f"z = {p.real:.4g}{imag} (T = {self.T * 1e3:.3g} ms)"
        name, what = "critical pair", f"{self.omega:.4g} rad/s (period {self.period:.4g} s)"
        if self.omega == 0.0:
            name, what = "critical pole", "real"
        state = (
            "" if self.growth_rate == 0.0 else ", unstable" if self.growth_rate > 0 else ", stable"
        )
        return f"{name} {pole}: {what}, growth rate {rate_text(self.growth_rate)}{state}"


def critical_pair(loop) -> CriticalPair:
    """The :class:`CriticalPair` of a :class:`~forcepos.loop.Loop` in permanent contact.

    The oscillatory pole with the largest growth rate (a real one only if there is none).

    Parameters
    ----------
    loop : Loop
        The loop in permanent contact, at its own ``k_f`` and ``T``.
    """
    check_loop(loop)
    p = loop_poles(loop)
    if loop.T is None:
        rate, omega = p.real, np.abs(p.imag)
    else:
        rate, omega = np.log(np.abs(p)) / loop.T, np.abs(np.angle(p)) / loop.T
    pair = omega > 1e-9 * max(1.0, float(np.max(omega)))
    pool = np.flatnonzero(pair) if np.any(pair) else np.arange(len(p))
    i = int(pool[np.argmax(rate[pool])])
    pole = complex(p[i].real, abs(p[i].imag))
    return CriticalPair(pole=pole, omega=float(omega[i]), growth_rate=float(rate[i]), T=loop.T)


def contact_rate(run, bin_width: float = 1.0):
    """Contact events per second of ``run`` in consecutive bins of ``bin_width`` (s).

    Parameters
    ----------
    run : SimulationResult
        A simulated run (:func:`forcepos.simulate`).
    bin_width : float
        Width of each bin (s), > 0.

    Returns
    -------
    edges : ndarray, shape (n+1,)
        Bin edges (s) from 0 to the end of the run.
    rate : ndarray, shape (n,)
        Events (makes and breaks) per second in each bin.
    """
    n = max(1, int(math.ceil(run.t_end / bin_width - 1e-9)))
    edges = np.linspace(0.0, n * bin_width, n + 1)
    counts, _ = np.histogram(run.contact_times, bins=edges)
    return edges, counts / bin_width


@dataclass(frozen=True)
class Bouncing:
    """Whether and how a run keeps bouncing, against the critical pair of its loop in contact.

    Attributes
    ----------
    events : int
        Contact events (makes and breaks) over the run.
    last_break : float
        The last break of contact (s), ``nan`` if there is none.
    settled : bool
        Whether the run ends on the barrier with no event over its last ``quiet`` seconds
        (:func:`bouncing`'s argument).
    horizon : float
        The run's length (s).
    rate : float
        Events per second over the last ``window`` seconds.
    period : float
        The period of the bouncing (s): :func:`dominant_period` of ``x_e`` over the last
        ``window`` seconds after the first contact event; ``nan`` for a run that settles.
    critical : CriticalPair
        The critical pair of the loop in permanent contact, as the run's controller samples it.
    """

    events: int
    last_break: float
    settled: bool
    horizon: float
    rate: float
    period: float
    critical: CriticalPair

    def describe(self) -> str:
        """Two lines: whether the run settled or keeps bouncing (events, rate in 1/s, period in
        s), then the critical pair of its loop in contact (:meth:`CriticalPair.describe`)."""
        if self.settled:
            last = (
                "no break of contact"
                if math.isnan(self.last_break)
                else f"the last break at t = {self.last_break:.6g} s"
            )
            head = (
                f"settled on the barrier within {self.horizon:g} s: {self.events} contact "
                f"events, {last}"
            )
        else:
            period = "" if math.isnan(self.period) else f", period {self.period:.4g} s"
            head = (
                f"not settled after {self.horizon:g} s: {self.events} contact events, "
                f"{self.rate:.3g} events/s at the end{period}"
            )
        return f"{head}\n{self.critical.describe()}"


def dominant_period(t, x) -> float:
    """The dominant period (s) of a uniformly sampled signal, from its autocorrelation.

    The lag of the largest autocorrelation beyond its first zero (and below half the record),
    refined by a parabola through its neighbours: good to a fraction of a sample step for a
    record of several periods. ``nan`` for a constant signal or when no such lag exists.

    Parameters
    ----------
    t : array_like, shape (n,)
        Uniform times (s).
    x : array_like, shape (n,)
        The signal.
    """
    t, x = np.asarray(t, dtype=float), np.asarray(x, dtype=float)
    x = x - np.mean(x)
    if not np.any(x):
        return math.nan
    n = len(x)
    spectrum = np.fft.rfft(x, 2 * n)
    acf = np.fft.irfft(spectrum * np.conj(spectrum))[:n]
    acf /= acf[0]
    below = np.flatnonzero(acf < 0)
    if not below.size:
        return math.nan
    lo, hi = int(below[0]), n // 2
    if hi <= lo + 1:
        return math.nan
    k = lo + int(np.argmax(acf[lo:hi]))
    dt = t[1] - t[0]
    a, b, c = acf[k - 1], acf[k], acf[min(k + 1, n - 1)]
    shift = 0.5 * (a - c) / (a - 2 * b + c) if (a - 2 * b + c) != 0 else 0.0
    return float((k + shift) * dt)


def bouncing(run, *, window: float = 20.0, quiet: float = 1.0) -> Bouncing:
    """The :class:`Bouncing` of a :class:`~forcepos.SimulationResult`.

    Parameters
    ----------
    run : SimulationResult
    window : float
        The last part of the run (s) the rate and the period are measured over (the whole run
        if it is shorter).
    quiet : float
        A run has settled if it ends on the barrier with no contact event in its last ``quiet``
        seconds.
    """
    times, kinds = _events(run)
    breaks = times[kinds == "break"]
    on = run.x_e[-1] >= run.x_E
    settled = bool(on and (not times.size or times[-1] <= run.t_end - quiet))
    start = max(0.0, run.t_end - window)
    span = run.t_end - start
    late = run.t >= max(start, times[0] if times.size else 0.0)  # the period: after the impact
    return Bouncing(
        events=int(times.size),
        last_break=float(breaks[-1]) if breaks.size else math.nan,
        settled=settled,
        horizon=run.t_end,
        rate=float(np.count_nonzero(times >= start) / span) if span > 0 else math.nan,
        period=math.nan if settled else dominant_period(run.t[late], run.x_e[late]),
        critical=critical_pair(run.loop),
    )

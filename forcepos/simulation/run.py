"""``simulate``: the combined position/force loop with unilateral contact and a sampled controller (section 5), exactly."""

from __future__ import annotations

import math
import weakref
from collections.abc import Mapping
from dataclasses import replace

import numpy as np

from .._checks import ArgumentTypeError, check_positive, check_real
from ..analysis.verdict import loop_verdict
from ..envelope import check_envelope
from ..options import check_loop, check_plant_state
from ..parts import ESTIMATES
from .result import SimulationResult
from .stepper import Stepper

__all__ = [
    "simulate_loop",
    "event_horizon",
    "HORIZON_REL",
    "HORIZON_TOL",
    "MAX_SAMPLES",
    "MEMORY_BUDGET",
    "DIVERGENCE_LIMIT",
    "bytes_per_sample",
    "max_samples",
    "max_events",
    "check_duration",
    "initial_state",
    "initial_states",
    "assemble",
]

#: Memory a run may use at its peak (bytes), whatever the stiffness: the stepper's tables take
#: a few MB (:class:`~forcepos.simulation.stepper.ModeTables`), the rest is proportional to the
#: samples and contact events returned.
MEMORY_BUDGET = 2 * 1024**3


def bytes_per_sample(d: int) -> int:
    """Peak bytes a run takes per sample (or per contact event) of a ``d``-component loop.

    The stepper's states before and after each jump, the dense output's segments while they are
    sorted, the result's states and signals: at most ``6 d + 8`` floats (measured by the memory
    test, tests/simulation/test_simulation.py).

    Parameters
    ----------
    d : int
        Components of the loop's state ``z`` (the constant 1 included).
    """
    return 8 * (6 * int(d) + 8)


def max_samples(d: int) -> int:
    """Most samples a run of a ``d``-component loop may have: three quarters of
    :data:`MEMORY_BUDGET`, the rest is for its contact events (:func:`max_events`).

    Parameters
    ----------
    d : int
        Components of the loop's state ``z`` (the constant 1 included).
    """
    return min(MAX_SAMPLES, int(0.75 * MEMORY_BUDGET) // bytes_per_sample(d))


def max_events(d: int) -> int:
    """Most contact events a run of a ``d``-component loop keeps: a quarter of
    :data:`MEMORY_BUDGET`. A run that reaches it stops there (``message`` says so).

    Parameters
    ----------
    d : int
        Components of the loop's state ``z`` (the constant 1 included).
    """
    return int(0.25 * MEMORY_BUDGET) // bytes_per_sample(d)


#: Largest number of samples (or output steps) a run may have: what fits in
#: :data:`MEMORY_BUDGET` for the report's loop (7 components: x_r, v_r, x_e, v_e, q, u, 1);
#: loops with more states get proportionally fewer (:func:`max_samples`).
MAX_SAMPLES = 4_000_000

#: A run stops, flagged as diverged, when ``|x_r - x_E|`` or ``|x_e - x_E|`` exceeds this many
#: times the problem's own scale: the largest of 1 mm, the set-point offset ``|x_d - x_E| +
#: k_f |f_d|`` and the initial distances ``|x_r(0) - x_E|``, ``|x_e(0) - x_E|``.
DIVERGENCE_LIMIT = 1e6


#: Relative change of k_E by which :func:`event_horizon` probes a run (1e-12: far below any
#: knowledge of a barrier, far above the last-bit differences between two CPUs' arithmetic).
HORIZON_REL = 1e-12

#: Contact instants that differ by more than this (s) count as different events.
HORIZON_TOL = 1e-6

_horizons: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def event_horizon(run: SimulationResult, *, rel: float = HORIZON_REL) -> float:
    """The instant (s) after which a run's contact events depend on the last digits of rounding.

    The run is simulated again with ``k_E (1 + rel)`` and ``k_E (1 - rel)``, from the same state;
    the horizon is the first contact instant at which either differs from the run's by more
    than :data:`HORIZON_TOL` (or one has an event the other lacks). A run whose bouncing is
    chaotic (the sampled, unstable Fig. 8 over 60 s) has a horizon of a few seconds: its later
    event count and last contact differ between two machines' arithmetic, and are quoted
    rounded (:mod:`forcepos.tables`). A run that settles or bounces periodically has none
    (``inf``). Cached per run.

    Parameters
    ----------
    run : SimulationResult
    rel : float
        The relative change of ``k_E``, in (0, 1e-6].

    Returns
    -------
    float
        The horizon (s), ``inf`` if the events agree over the whole run.
    """
    if not isinstance(run, SimulationResult):
        raise ValueError(f"run must be a forcepos.SimulationResult; got {type(run).__name__}")
    rel = check_positive("rel", rel)
    if rel > 1e-6:
        raise ValueError(f"rel must lie in (0, 1e-6]; got {rel!r}")
    cache = _horizons.setdefault(run, {})
    if rel not in cache:
        plant = run.loop.parts(contact=True)[0].states
        names = run.state_names
        initial = {n: float(v) for n, v in zip(names[len(plant) :], run.states[0, len(plant) :])}
        horizon = math.inf
        for sign in (1.0, -1.0):
            other = simulate_loop(
                replace(run.loop, k_E=run.k_E * (1.0 + sign * rel)),
                t_end=run.t_end,
                x0=run.x[0],
                initial=initial,
            )
            horizon = min(horizon, _first_difference(run, other))
        cache[rel] = horizon
    return cache[rel]


def _first_difference(a: SimulationResult, b: SimulationResult) -> float:
    """The first contact instant of ``a`` (s) that ``b`` does not share (``inf`` if none)."""
    n = min(len(a.contact_times), len(b.contact_times))
    apart = np.abs(a.contact_times[:n] - b.contact_times[:n]) > HORIZON_TOL
    apart |= np.array(a.contact_kinds[:n]) != np.array(b.contact_kinds[:n])
    if apart.any():
        return float(a.contact_times[int(np.argmax(apart))])
    if len(a.contact_times) != len(b.contact_times):
        longer = a if len(a.contact_times) > n else b
        return float(longer.contact_times[n])
    return math.inf


def simulate_loop(loop, *, t_end: float, x0=None, initial=None) -> SimulationResult:
    """Simulate any :class:`~forcepos.loop.Loop` exactly (see :func:`forcepos.simulate` for the method).

    Parameters
    ----------
    loop : Loop
        The loop: controller, barrier, force loop, parts, implementation and set points.
    t_end : float
        Duration (s), > 0; a whole number of periods (or of the output step with ``T=None``).
    x0 : array_like, shape (4,), optional
        Initial plant state ``[x_r, v_r, x_e, v_e]`` (m, m/s); default at rest at the origin.
    initial : mapping, optional
        Initial values of other states of the loop by name (e.g. ``{"q": 0.01}``, an actuator's
        state; positions absolute); the rest start at 0, an observer's estimates at ``x0``
        (the observer starts at the true state).

    Returns
    -------
    SimulationResult
    """
    hybrid = check_loop(loop).hybrid()
    n = check_duration(t_end, hybrid.period, len(hybrid.names))
    z, s, scale = initial_state(loop, x0, initial)
    stepper = Stepper(hybrid, scale)
    limit = DIVERGENCE_LIMIT * scale
    out = stepper.run(z, s, n, limit, max_events(len(z)))
    return assemble(loop, stepper, out, limit)


def check_duration(t_end, step: float, d: int) -> int:
    """The number of samples (steps of ``step`` s) in ``t_end`` for a ``d``-component loop, or a
    ValueError: not a whole number of steps, or more than fit in memory (:func:`max_samples`).

    Parameters
    ----------
    t_end : float
        Duration (s), > 0.
    step : float
        The sampling period or output step (s).
    d : int
        Components of the loop's state ``z`` (the constant 1 included).
    """
    t_end = check_envelope("t_end", t_end)
    n_float = t_end / step
    cap = max_samples(d)
    if n_float > cap + 0.5:  # more than the cap once rounded to whole samples
        needs = f"{round(n_float):,}" if n_float < 1e15 else f"{n_float:.3g}"
        raise ValueError(
            f"t_end = {t_end:.10g} s with a step of {step:g} s needs {needs} samples; at most "
            f"{cap:,} fit in memory ({MEMORY_BUDGET / 2**30:g} GiB for a loop of {d} "
            f"components): at most t_end = {cap * step:.10g} s at this step"
        )
    n = int(round(n_float))
    if n < 1 or abs(n * step - t_end) > 1e-9 * t_end:
        raise ValueError(
            f"t_end must be a whole number of steps of {step:g} s; got t_end = {t_end!r} s "
            f"({_fraction(n_float)} steps)"
        )
    return n


def _fraction(x: float) -> str:
    """``x`` with the digits that show it is not a whole number (``50.5``, ``50.000001``)."""
    for digits in range(6, 18):
        text = f"{x:.{digits}g}"
        if float(text) != round(x):
            return text
    return repr(x)  # pragma: no cover - a whole number is accepted before


def initial_state(loop, x0=None, initial=None) -> tuple:
    """``(z, mode, scale)``: the loop's state ``z`` at t = 0 (positions from the loop's origin,
    the constant 1 last), its contact mode and the problem's length scale (m).

    ``x0`` is the plant's ``[x_r, v_r, x_e, v_e]`` (default at rest at the origin), ``initial``
    other states by name. The scale is the largest of 1 mm, the set-point offset
    ``|x_d - x_E| + k_f |f_d|`` and the initial distances from the barrier.

    Parameters
    ----------
    loop : Loop
        The loop to simulate.
    x0 : array_like, shape (4,), optional
        The plant's ``[x_r, v_r, x_e, v_e]`` at t = 0 (m, m/s); default at rest at the origin.
    initial : mapping, optional
        Initial values of other states by name (e.g. ``{"q": 0.01}``, m s).
    """
    hybrid = loop.hybrid()
    plant_states = loop.parts(contact=True)[0].states
    x0 = np.zeros(len(plant_states)) if x0 is None else check_plant_state("x0", x0)
    z = np.zeros(len(hybrid.names))
    z[: len(x0)] = x0 - hybrid.offsets[: len(x0)]  # positions from the loop's origin
    if loop.observer is not None:  # the estimates start at the true state
        for name, value in zip(ESTIMATES, x0):
            z[hybrid.index(name)] = value - hybrid.offsets[hybrid.index(name)]
    if initial is not None and not isinstance(initial, Mapping):
        raise ArgumentTypeError(
            "initial must be None or a mapping {state name: value} of the loop's states besides "
            f"the plant's ({', '.join(hybrid.names[len(x0) : -1])}); got "
            f"{type(initial).__name__}"
        )
    for name, value in dict(initial or {}).items():
        if name not in hybrid.names[len(x0) : -1]:
            others = ", ".join(hybrid.names[len(x0) : -1])
            raise ValueError(
                f"initial: {name!r} is not a state of the loop besides the plant's ({others})"
            )
        i = hybrid.index(name)
        z[i] = check_real(f"initial[{name!r}]", value) - hybrid.offsets[i]
    z[-1] = 1.0
    x_E = loop.x_E
    distances = [abs(x0[plant_states.index(p)] - x_E) for p in ("x_r", "x_e")]
    # the force set point is max(f_d, f_res) (a residual force beyond f_d)
    scale = max(1e-3, abs(loop.x_d - x_E) + loop.k_f * abs(loop.force_set_point), *distances)
    # In contact if x_e >= x_E (SPEC); on the surface the stepper decides by where the motion
    # goes next.
    mode = 1 if z[hybrid.index("x_e")] >= hybrid.barrier else 0
    return z, mode, scale


def initial_states(names, offsets, barriers, x0, *, x_E, x_d, k_f, f_set, observer) -> tuple:
    """:func:`initial_state` of N loops of one structure (the same rules on arrays, each run's
    numbers its own loop's): ``(z, mode, scale)``, shapes (N, d), (N,), (N,).

    ``names`` are the components of ``z`` (the plant's ``x_r, v_r, x_e, v_e`` first),
    ``offsets`` (N, d) and ``barriers`` (N,) each loop's (:class:`~forcepos.loop.HybridLoop`),
    ``x0`` (N, 4) the plant's initial states; ``x_E``, ``x_d``, ``k_f`` and the force set
    points ``f_set`` (N,) give the scales; ``observer``: the estimates start at ``x0``.

    Parameters
    ----------
    names : tuple of str
        The components of ``z``, the plant's ``x_r, v_r, x_e, v_e`` first.
    offsets : ndarray, shape (N, d)
        Each loop's ``HybridLoop.offsets`` (m).
    barriers : ndarray, shape (N,)
        Each loop's ``HybridLoop.barrier`` (m).
    x0 : ndarray, shape (N, 4)
        The plant's initial states (m, m/s).
    x_E : ndarray, shape (N,)
        Barrier locations (m).
    x_d : ndarray, shape (N,)
        Desired positions (m).
    k_f : ndarray, shape (N,)
        Force-feedback gains (m/N).
    f_set : ndarray, shape (N,)
        Force set points ``max(f_d, f_res)`` (N).
    observer : bool
        Whether the loops have an observer (its estimates start at ``x0``).
    """
    N, d = np.shape(offsets)
    z = np.zeros((N, d))
    z[:, :4] = x0 - offsets[:, :4]  # positions from the loop's origin
    if observer:  # the estimates start at the true state
        for j, name in enumerate(ESTIMATES):
            i = names.index(name)
            z[:, i] = x0[:, j] - offsets[:, i]
    z[:, -1] = 1.0
    # the force set point is max(f_d, f_res) (a residual force beyond f_d)
    offset = np.maximum(1e-3, np.abs(x_d - x_E) + k_f * np.abs(f_set))
    scale = np.maximum(offset, np.maximum(np.abs(x0[:, 0] - x_E), np.abs(x0[:, 2] - x_E)))
    # In contact if x_e >= x_E (SPEC); on the surface the stepper decides by where the motion
    # goes next.
    mode = (z[:, names.index("x_e")] >= barriers).astype(np.int64)
    return z, mode, scale


def assemble(loop, stepper: Stepper, out: dict, limit: float) -> SimulationResult:
    """The :class:`SimulationResult` of a stepper's run (``out``, from :meth:`Stepper.run`).

    Parameters
    ----------
    loop : Loop
        The loop simulated.
    stepper : Stepper
        Its stepper (:class:`forcepos.simulation.stepper.Stepper`), whose tables give the dense
        output.
    out : dict
        The run's output (:meth:`Stepper.run`).
    limit : float
        The divergence limit the run had (m from the barrier), for the message.
    """
    hybrid = loop.hybrid()
    step, x_E = hybrid.period, loop.x_E
    d = len(hybrid.names)
    pre, post, diverged = out["pre"], out["post"], out["diverged"]
    t = np.arange(len(pre)) * step
    ev_t, ev_mode = out["event_t"], out["event_mode"]
    # Dense-output segments: every sample start and every event, in time order.
    seg_t = np.concatenate([t, ev_t])
    seg_z = np.concatenate([post, out["event_z"].reshape(-1, d)])
    seg_mode = np.concatenate([out["sample_mode"], ev_mode])
    order = np.argsort(seg_t, kind="stable")
    seg_t, seg_z, seg_mode = seg_t[order], seg_z[order], seg_mode[order]
    # an event at a sample instant (deciding the mode on the surface) supersedes the sample start
    keep = np.append(np.diff(seg_t) > 0, True)
    seg_t, seg_z, seg_mode = seg_t[keep], seg_z[keep], seg_mode[keep]
    del order, keep
    n_events = len(ev_t)
    if diverged:
        message = (
            f"diverged: stopped at t = {t[-1]:.6g} s, where x_r or x_e would leave the simulated "
            f"region ({limit:.3g} m from the barrier) within the next sample; "
            + _why(loop, out["mode"])
        )
    elif out["capped"]:
        message = (
            f"stopped at t = {t[-1]:.6g} s after {n_events} contact events, the most a run keeps "
            f"in memory ({MEMORY_BUDGET / 2**30:g} GiB for all its samples and events)"
        )
    else:
        message = f"completed: {t[-1]:g} s, {n_events} contact events"
    states = pre[:, :-1] + hybrid.offsets[:-1]
    if loop.held_signals:  # the command the hardware holds over each sample
        held = "u" if "u" in loop.held_signals else loop.held_signals[0]
        u = post[:, hybrid.index(held)].copy()
    else:  # the continuous-time controller's output, in the mode of each instant
        rows = np.stack(hybrid.signals["u"])  # (2, d)
        u = np.einsum("kd,kd->k", pre, rows[out["sample_mode"].astype(int)])
    i_h = hybrid.index("x_e")
    f_e = loop.k_E * np.maximum(pre[:, i_h] - hybrid.barrier, 0.0)
    del pre, post, out
    return SimulationResult(
        t=t,
        x=states[:, :4],
        x_e=states[:, i_h],
        f_e=f_e,
        u=u,
        q=states[:, hybrid.index("q")],
        states=states,
        contact_times=ev_t.copy(),
        contact_kinds=tuple("make" if m else "break" for m in ev_mode.tolist()),
        diverged=diverged,
        message=message,
        k_E=loop.k_E,
        k_f=loop.k_f,
        x_E=x_E,
        x_d=loop.x_d,
        f_d=loop.f_d,
        T=loop.T,
        integrator=loop.integrator,
        controller=loop.controller,
        loop=loop,
        _hybrid=hybrid,
        _tables=stepper.tables,
        _seg_t=seg_t,
        _seg_z=seg_z,
        _seg_mode=seg_mode,
    )


def _why(loop, mode: int) -> str:
    """The linear verdict of the loop the run was in when it stopped (free motion or contact)."""
    if mode == 0:
        v = loop_verdict(loop.free_motion())  # k_f stays: a wrist sensor closes the loop
        return f"it was in free motion, where the position loop is {v.message}"
    v = loop_verdict(loop)
    return f"it was in contact, where the loop is {v.message}"

"""``simulate``: the combined position/force loop with unilateral contact and a sampled controller (section 5), exactly."""

from __future__ import annotations

import numpy as np

from .._checks import check_array_finite, check_positive, check_real
from ..analysis.verdict import loop_verdict
from ..design import check_design_period
from ..loop import HybridLoop, Loop, check_loop_options
from ..parts import ESTIMATES
from .result import SimulationResult
from .stepper import Stepper

__all__ = [
    "build_loop",
    "simulate",
    "simulate_loop",
    "MAX_SAMPLES",
    "MEMORY_BUDGET",
    "DIVERGENCE_LIMIT",
    "bytes_per_sample",
    "max_samples",
    "max_events",
    "check_duration",
    "initial_state",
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
    test, tests/test_simulation.py).
    """
    return 8 * (6 * int(d) + 8)


def max_samples(d: int) -> int:
    """Most samples a run of a ``d``-component loop may have: three quarters of
    :data:`MEMORY_BUDGET`, the rest is for its contact events (:func:`max_events`)."""
    return min(MAX_SAMPLES, int(0.75 * MEMORY_BUDGET) // bytes_per_sample(d))


def max_events(d: int) -> int:
    """Most contact events a run of a ``d``-component loop keeps: a quarter of
    :data:`MEMORY_BUDGET`. A run that reaches it stops there (``message`` says so)."""
    return int(0.25 * MEMORY_BUDGET) // bytes_per_sample(d)


#: Largest number of samples (or output steps) a run may have: what fits in
#: :data:`MEMORY_BUDGET` for the report's loop (7 components: x_r, v_r, x_e, v_e, q, u, 1);
#: loops with more states get proportionally fewer (:func:`max_samples`).
MAX_SAMPLES = 4_000_000

#: A run stops, flagged as diverged, when ``|x_r - x_E|`` or ``|x_e - x_E|`` exceeds this many
#: times the problem's own scale: the largest of 1 mm, the set-point offset ``|x_d - x_E| +
#: k_f |f_d|`` and the initial distances ``|x_r(0) - x_E|``, ``|x_e(0) - x_E|``.
DIVERGENCE_LIMIT = 1e6


def build_loop(
    ctl,
    *,
    k_E: float,
    k_f: float,
    x_E: float,
    x_d: float,
    f_d: float,
    T: float | None,
    integrator: str = "forward",
    output_step: float = 1e-3,
    **options,
) -> HybridLoop:
    """The closed loop of Fig. 4 with ``H = k_f`` as a :class:`~forcepos.loop.HybridLoop` (SPEC's semantics).

    ``"forward"`` (default), at each sample ``t_k``::

        f_e[k] = k_E (x_e - x_E) if x_e >= x_E else 0
        x_i[k] = x_d + k_f (f_d - f_e[k])
        u[k]   = k5 q[k] - k1 x_r - k2 v_r - k3 x_e - k4 v_e          (eq. 9)
        q[k+1] = q[k] + T (x_i[k] - x_e)

    and ``u[k]`` is held while the plant (eqs. 1-6) switches modes in continuous time.
    ``"analog"`` (or ``"continuous"``): ``q' = x_i - x_e`` integrated in continuous time with
    ``x_i`` formed from the continuous ``f_e``; ``u[k] = k5 q(t_k) - k x(t_k)`` held. ``T=None``:
    the continuous-time controller of the report's analysis, ``u = k5 q - k x`` at all times,
    reported every ``output_step`` seconds. It is :meth:`forcepos.loop.Loop.hybrid`;
    ``options`` are the loop's further parts (:data:`forcepos.loop.LOOP_OPTIONS`).
    """
    setting = {"k_E": k_E, "k_f": k_f, "x_E": x_E, "x_d": x_d, "f_d": f_d, "T": T}
    check_loop_options(options)
    return Loop(ctl, **setting, integrator=integrator, output_step=output_step, **options).hybrid()


def simulate(
    ctl,
    *,
    k_E: float,
    k_f: float,
    x_E: float,
    x_d: float,
    f_d: float,
    T: float | None = 0.01,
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
    ctl : PositionController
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
        Sampling period (s), default the report's 10 ms; ``None`` for the continuous-time
        controller of the report's analysis.
    t_end : float
        Duration (s), > 0; a whole number of periods (or of ``output_step`` with ``T=None``).
    integrator : {"forward", "analog"}
        How the sampled controller integrates ``x_i - x_e`` (see :func:`build_loop`);
        ``"continuous"`` is accepted for ``"analog"``.
    x0 : array_like, shape (4,), optional
        Initial plant state ``[x_r, v_r, x_e, v_e]`` (m, m/s); default at rest at the origin.
    output_step : float, optional
        With ``T=None`` only: spacing of the reported instants (s), default 1 ms.
    **options
        The loop's further parts, :data:`forcepos.loop.LOOP_OPTIONS`: ``k_i`` (integral force
        gain, m/(N s)), ``actuator_lag`` (s), ``delay`` (whole samples), ``f_res`` (N),
        ``sensor`` (``"tip"``, ``"wrist"``), ``observer``; see :class:`forcepos.Loop`.
        ``delay=d`` (needs ``T``; refused with ``T=None``): the command computed from the
        samples at ``t_k`` is applied over ``[t_(k+d), t_(k+d+1))``, one state per sample.

    Returns
    -------
    SimulationResult

    Examples
    --------
    >>> from forcepos import paper, simulate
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
    loop = Loop(ctl, **setting, integrator=integrator, output_step=step, **options)
    check_design_period(ctl, loop.T)
    return simulate_loop(loop, t_end=t_end, x0=x0)


def simulate_loop(loop: Loop, *, t_end: float, x0=None, initial=None) -> SimulationResult:
    """Simulate any :class:`~forcepos.loop.Loop` exactly (see :func:`simulate` for the method).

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
    if not isinstance(loop, Loop):
        raise ValueError(f"loop must be a forcepos.Loop; got {type(loop).__name__}")
    hybrid = loop.hybrid()
    n = check_duration(t_end, hybrid.period, len(hybrid.names))
    z, s, scale = initial_state(loop, x0, initial)
    stepper = Stepper(hybrid, scale)
    limit = DIVERGENCE_LIMIT * scale
    out = stepper.run(z, s, n, limit, max_events(len(z)))
    return assemble(loop, stepper, out, limit)


def check_duration(t_end, step: float, d: int) -> int:
    """The number of samples (steps of ``step`` s) in ``t_end`` for a ``d``-component loop, or a
    ValueError: not a whole number of steps, or more than fit in memory (:func:`max_samples`)."""
    t_end = check_positive("t_end", t_end, "s")
    n_float = t_end / step
    cap = max_samples(d)
    if n_float > cap:
        raise ValueError(
            f"t_end = {t_end:g} s with a step of {step:g} s needs {n_float:.3g} samples; at most "
            f"{cap:.3g} fit in memory ({MEMORY_BUDGET / 2**30:g} GiB for a loop of {d} "
            "components)"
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


def initial_state(loop: Loop, x0=None, initial=None) -> tuple:
    """``(z, mode, scale)``: the loop's state ``z`` at t = 0 (positions from the loop's origin,
    the constant 1 last), its contact mode and the problem's length scale (m).

    ``x0`` is the plant's ``[x_r, v_r, x_e, v_e]`` (default at rest at the origin), ``initial``
    other states by name. The scale is the largest of 1 mm, the set-point offset
    ``|x_d - x_E| + k_f |f_d|`` and the initial distances from the barrier.
    """
    hybrid = loop.hybrid()
    plant_states = loop.parts(contact=True)[0].states
    x0 = (
        np.zeros(len(plant_states))
        if x0 is None
        else check_array_finite("x0", x0, shape=(len(plant_states),))
    )
    z = np.zeros(len(hybrid.names))
    z[: len(x0)] = x0 - hybrid.offsets[: len(x0)]  # positions from the loop's origin
    if loop.observer is not None:  # the estimates start at the true state
        for name, value in zip(ESTIMATES, x0):
            z[hybrid.index(name)] = value - hybrid.offsets[hybrid.index(name)]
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


def assemble(loop: Loop, stepper: Stepper, out: dict, limit: float) -> SimulationResult:
    """The :class:`SimulationResult` of a stepper's run (``out``, from :meth:`Stepper.run`)."""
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


def _why(loop: Loop, mode: int) -> str:
    """The linear verdict of the loop the run was in when it stopped (free motion or contact)."""
    if mode == 0:
        v = loop_verdict(loop.free_motion())  # k_f stays: a wrist sensor closes the loop
        return f"it was in free motion, where the position loop is {v.message}"
    v = loop_verdict(loop)
    return f"it was in contact, where the loop is {v.message}"

"""How a loop is implemented and what it may hold: the integrators of a sampled controller, the force sensors and the loop options, with their checks."""

from __future__ import annotations

import numpy as np

from ._checks import check_array_finite, check_choice, check_interface, check_real
from .envelope import ENVELOPE, check_envelope

__all__ = [
    "SCENARIO",
    "INTEGRATORS",
    "LOOP_OPTIONS",
    "SENSORS",
    "SENSOR_SIGNALS",
    "QUANTITIES",
    "CHOICES",
    "check_loop_options",
    "check_integrator",
    "check_period",
    "check_sensor",
    "check_delay",
    "check_setting",
    "check_settings",
    "check_plant_state",
    "check_loop",
]

#: The numbers of a scenario: barrier stiffness ``k_E`` (N/m), force gain ``k_f`` (m/N), barrier
#: location ``x_E`` (m), desired position ``x_d`` (m) and desired force ``f_d`` (N). The loop's
#: maps are affine in the last three and its runs differ in these (``simulate_batch``, Monte
#: Carlo draws); the report's scenarios add ``T``, ``t_end`` and ``x0``.
SCENARIO = ("k_E", "k_f", "x_E", "x_d", "f_d")

#: How a sampled controller runs its states (see the module docstring): ``"forward"``, the
#: forward-rectangle sum of the samples (SPEC's default), or ``"analog"``, integrated in
#: continuous time inside the sampled loop, only the output being sampled and held.
INTEGRATORS = ("forward", "analog")

#: The loop's options beyond the report's loop, accepted by every analysis function and by
#: :func:`forcepos.simulate` as keywords (``**options``) and passed to :class:`Loop`: a new part
#: of the loop is added to :class:`Loop` and named here, once.
LOOP_OPTIONS = ("k_i", "actuator_lag", "delay", "f_res", "sensor", "observer")

#: What the force sensor measures: ``"tip"``, the contact force ``f_e = k_E (x_e - x_E)`` at the
#: barrier (the report's assumption); ``"wrist"``, the force in the compliant sensor between
#: the robot and the end effector, ``f_s = k_s (x_r - x_e) + c_s (v_r - v_e)``, which is the
#: contact force plus the end effector's inertia force: ``f_s = f_e + m_e d^2x_e/dt^2``.
SENSORS = ("tip", "wrist")

#: The plant output each sensor reads.
SENSOR_SIGNALS = {"tip": "f_e", "wrist": "f_s"}

#: The validity-envelope quantity (:data:`forcepos.envelope.ENVELOPE`) of each number a loop or a
#: run is given by name: the scenario, the numeric loop options, the period and the duration.
QUANTITIES = {
    "k_E": "k_E",
    "k_f": "k_f",
    "x_E": "position",
    "x_d": "position",
    "f_d": "f_d",
    "k_i": "k_i",
    "actuator_lag": "actuator_lag",
    "delay": "delay",
    "f_res": "f_d",
    "T": "T",
    "t_end": "t_end",
}

#: The loop options that are not numbers (:data:`LOOP_OPTIONS`): one value for every run of a
#: batch, as for one run.
CHOICES = ("sensor", "observer")

#: The envelope quantity of each component of a plant state ``[x_r, v_r, x_e, v_e]``.
_STATE_QUANTITIES = ("position", "velocity", "position", "velocity")


def check_loop_options(options: dict) -> dict:
    """``options`` if every key is one of :data:`LOOP_OPTIONS`, else a ValueError naming it.

    Parameters
    ----------
    options : dict
        Loop options by name (:data:`LOOP_OPTIONS`).
    """
    unknown = [k for k in options if k not in LOOP_OPTIONS]
    if unknown:
        allowed = ", ".join(LOOP_OPTIONS)
        raise ValueError(f"unknown loop option {unknown[0]!r}; the options are {allowed}")
    return options


def check_integrator(integrator) -> str:
    """``integrator`` if it is one of :data:`INTEGRATORS`, else a ValueError listing them.

    Parameters
    ----------
    integrator : str
        How a sampled controller runs its states: ``"forward"`` or ``"analog"``
        (:data:`INTEGRATORS`).
    """
    if isinstance(integrator, str) and integrator in INTEGRATORS:
        return integrator
    allowed = ", ".join(repr(c) for c in INTEGRATORS)
    hint = ""
    if integrator == "continuous":  # the first versions' name for "analog"
        hint = (
            " ('continuous' names the continuous-time controller, T=None; an analog integrator "
            "inside a sampled loop is 'analog')"
        )
    raise ValueError(f"integrator must be one of {allowed}; got {integrator!r}{hint}")


def check_period(T, integrator="forward"):
    """``T`` as a float or None and ``integrator`` canonical; refuses an integrator choice other
    than the default without a sampling period (it only says how a *sampled* controller runs).

    Parameters
    ----------
    T : float or None
        Sampling period (s), inside the validity envelope; ``None`` for the continuous-time
        controller.
    integrator : str
        One of :data:`INTEGRATORS`; only the default ``"forward"`` without ``T``.
    """
    integrator = check_integrator(integrator)
    if T is None:
        if integrator != "forward":
            raise ValueError(
                f"integrator = {integrator!r} applies to a sampled controller only; give a "
                "sampling period T or leave integrator at its default"
            )
        return None, integrator
    return check_envelope("T", T), integrator


def check_sensor(sensor) -> str:
    """``sensor`` if it is one of :data:`SENSORS`, else a ValueError listing them.

    Parameters
    ----------
    sensor : str
        The force sensor: ``"tip"`` or ``"wrist"`` (:data:`SENSORS`).
    """
    return check_choice("sensor", sensor, SENSORS)


def check_delay(delay, T=None, *, name: str = "delay") -> int:
    """``delay`` as an int: a whole number of samples (``2`` or ``2.0``; not a bool) inside the
    validity envelope (0 to 100), and 0 unless the controller is sampled (``T`` given).

    Parameters
    ----------
    delay : int or float
        Whole samples between reading the plant and applying the command.
    T : float or None
        The sampling period (s) it applies to; ``None``: the continuous-time controller, which
        takes no delay. Pass ``T=False`` to check the number alone.
    name : str
        The argument's name for the message (``"delay[3]"`` for a run of a batch).
    """
    value = check_real(name, delay)
    if value != round(value):
        raise ValueError(
            f"{name} must be a whole number of samples ({ENVELOPE['delay'].text()}); got {value!r}"
        )
    value = int(check_envelope("delay", value, name=name))
    if value and T is None:
        raise ValueError(f"{name} = {value} samples applies to a sampled controller only; give T")
    return value


def check_setting(name: str, value, *, label: str | None = None):
    """One setting of a loop or a run by name, checked: a number of :data:`QUANTITIES` inside the
    validity envelope (as a float; ``delay`` a whole number, as an int; ``f_res`` >= 0), or a
    choice of :data:`CHOICES` (``sensor`` one of :data:`SENSORS`; ``observer`` as given, the loop
    checks it). The one check of every scalar that :class:`forcepos.Loop`,
    :func:`forcepos.simulate`, :func:`forcepos.simulate_batch` and
    :func:`forcepos.montecarlo.monte_carlo` take.

    Parameters
    ----------
    name : str
        A key of :data:`QUANTITIES` or one of :data:`CHOICES`.
    value : real number, str or object
        The value.
    label : str, optional
        The argument's name for the message if not ``name`` (``"k_E[1]"``: run 1 of a batch).
    """
    label = label or name
    if name == "sensor":
        return check_sensor(value)
    if name == "observer":
        return value
    if name == "delay":
        return check_delay(value, False, name=label)
    out = check_envelope(QUANTITIES[name], value, name=label)
    if name == "f_res" and out < 0.0:
        raise ValueError(f"{label} must be >= 0 N; got {out!r}")
    return out


def check_settings(name: str, value):
    """A setting that is one value or one per run (a 1-D array): :func:`check_setting` of every
    entry, as a float (or a float array of shape (N,)); bools, strings and complex numbers are
    refused in arrays as in scalars. :data:`CHOICES` take one value for every run.

    Parameters
    ----------
    name : str
        A key of :data:`QUANTITIES` or one of :data:`CHOICES`.
    value : scalar or array_like, shape (N,)
        The value, or one per run.
    """
    if name in CHOICES or np.ndim(value) == 0:
        if name in CHOICES and not isinstance(value, str) and np.ndim(value) > 0:
            raise ValueError(
                f"{name} takes one value for every run of a batch (as for one run); got "
                f"{type(value).__name__} of {np.size(value)} values"
            )
        out = check_setting(name, value)
        return float(out) if name == "delay" else out
    arr = check_array_finite(name, value, finite=False)
    if arr.ndim != 1:
        raise ValueError(
            f"{name} must be a number or an array of shape (N,); got shape {arr.shape}"
        )
    rng = ENVELOPE[QUANTITIES[name]]
    above = arr > rng.lo if rng.open else arr >= rng.lo
    bad = ~((above & (arr <= rng.hi)) | (rng.zero & (arr == 0.0))) | ~np.isfinite(arr)
    if name == "delay":
        bad |= arr != np.round(arr)
    if name == "f_res":
        bad |= arr < 0.0
    for i in np.flatnonzero(bad)[:1]:
        check_setting(name, float(arr[i]), label=f"{name}[{i}]")  # raises, naming the run
    return arr


def check_plant_state(name: str, value, shape=(4,)) -> np.ndarray:
    """A plant state ``[x_r, v_r, x_e, v_e]`` (m, m/s), or one per run (``shape=(N, 4)``), as a
    float array inside the validity envelope: positions within the ``position`` range,
    velocities within the ``velocity`` range.

    Parameters
    ----------
    name : str
        The argument's name (``"x0"``).
    value : array_like
        The state(s).
    shape : tuple
        The required shape: ``(4,)`` or ``(N, 4)``.
    """
    arr = check_array_finite(name, value, shape=shape)
    rows = arr.reshape(-1, 4)
    for j, quantity in enumerate(_STATE_QUANTITIES):
        rng = ENVELOPE[quantity]
        bad = np.flatnonzero((rows[:, j] < rng.lo) | (rows[:, j] > rng.hi))
        for i in bad[:1]:
            where = f"{name}[{j}]" if arr.ndim == 1 else f"{name}[{i}, {j}]"
            check_envelope(quantity, rows[i, j], name=where)  # raises
    return arr


def check_loop(loop):
    """``loop`` if it is a :class:`forcepos.Loop` (anything with its views: ``hybrid``,
    ``controller`` and ``k_E``), else :class:`forcepos.ArgumentTypeError` saying what is
    accepted: the analysis takes a loop without importing the class.

    Parameters
    ----------
    loop : Loop
        The closed loop asked about.
    """
    return check_interface(
        "loop",
        loop,
        ("hybrid", "controller", "k_E", "parts"),
        "a forcepos.Loop (make one with forcepos.Loop(controller, k_E=...))",
    )

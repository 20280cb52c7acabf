"""How a loop is implemented and what it may hold: the integrators of a sampled controller, the force sensors and the loop options, with their checks."""

from __future__ import annotations

from ._checks import check_choice
from .envelope import check_envelope

__all__ = [
    "SCENARIO",
    "INTEGRATORS",
    "LOOP_OPTIONS",
    "SENSORS",
    "SENSOR_SIGNALS",
    "check_loop_options",
    "check_integrator",
    "check_period",
    "check_sensor",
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

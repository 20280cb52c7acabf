"""The position controller of eq. (9): its gains, the poles they were placed at and the plant they were designed for."""

from __future__ import annotations

import functools
import inspect
import warnings
from dataclasses import dataclass, field

import numpy as np

from ._checks import check_array_finite, check_instance
from .parts import N_GAINS, Part, position_part
from .plant import Plant, check_plant
from .reduction import closed_loop_polynomial

__all__ = [
    "N_GAINS",
    "PositionController",
    "ControllerPeriodWarning",
    "check_controller",
    "check_design_period",
    "complex_text",
]


@dataclass(frozen=True, eq=False)
class PositionController:
    """A position controller (eq. 9) designed for a plant: ``u = k5 int(x_i - x_e) dt - k1 x_r - k2 dx_r/dt - k3 x_e - k4 dx_e/dt``.

    Attributes
    ----------
    plant : Plant
        The plant the gains were designed for.
    poles : ndarray, shape (5,)
        The requested closed-loop poles of ``Gp(s)`` (1/s); real dtype if all are real.
    gains : ndarray, shape (5,)
        ``k = [k1, k2, k3, k4, k5]`` in the report's order (N/m, N s/m, N/m, N s/m, N/(m s)).
    placement_error : float
        Largest deviation of the eigenvalues of the free-motion closed loop (the report's
        ``A_uz - B_z k^T``, eq. 10) from the requested poles, relative to each pole; for a discrete-time design (``T`` given), of the
        eigenvalues of ``(M - I)/T`` (``M`` the free-motion sample matrix) from
        ``(exp(p T) - 1)/T``.
    T : float or None
        The sampling period (s) the gains were designed for: ``None`` for the report's
        continuous-time design (eq. 10), ``T`` for the discrete-time design whose free-motion
        sampled loop has its eigenvalues at ``exp(p T)``. The analysis functions and
        :func:`forcepos.simulate` run the controller at whatever ``T`` they are given and warn
        (:class:`ControllerPeriodWarning`) when a discrete-time design is run at another
        period or in continuous time (:func:`check_design_period`).
    """

    plant: Plant
    poles: np.ndarray
    gains: np.ndarray
    placement_error: float = field(default=0.0)
    T: float | None = None

    def __post_init__(self):
        for name in ("poles", "gains"):
            arr = np.array(getattr(self, name))
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def k5(self) -> float:
        """Integral gain ``k5`` (N/(m s)), which also scales the command ``x_i`` (eq. 9)."""
        return float(self.gains[-1])

    @functools.cached_property
    def part(self) -> Part:
        """The controller as a part of the loop (:func:`forcepos.parts.position_part`)."""
        return position_part(self.gains)

    def __repr__(self) -> str:
        poles = ", ".join(complex_text(p) for p in np.atleast_1d(self.poles))
        gains = ", ".join(f"{g:.6g}" for g in self.gains)
        period = "" if self.T is None else f", T={self.T:g} s"
        return (
            f"PositionController(poles=[{poles}] 1/s, gains=[{gains}]{period}, "
            f"plant={self.plant!r})"
        )

    @classmethod
    def from_gains(cls, plant, gains) -> PositionController:
        """Wrap given gains (e.g. the report's printed, rounded ones) as a controller.

        ``poles`` are then the closed-loop poles of eq. (10) the gains actually produce.

        Parameters
        ----------
        plant : Plant
            The plant the gains are for.
        gains : array_like, shape (5,)
            ``[k1, k2, k3, k4, k5]`` of eq. (9) (N/m, N s/m, N/m, N s/m, N/(m s)), finite.
        """
        check_plant(plant)
        gains = check_array_finite("gains", gains, shape=(N_GAINS,))
        poles = np.roots(closed_loop_polynomial(plant, gains, 0.0))
        poles = poles[np.lexsort((poles.imag, poles.real))]
        if np.all(poles.imag == 0):
            poles = poles.real
        return cls(plant=plant, poles=poles, gains=gains, placement_error=0.0)


def complex_text(p) -> str:
    """A pole for a readout: ``"-5"`` for a real one, ``"-3+4j"`` for a complex one (6 digits).

    Parameters
    ----------
    p : complex
        The pole (1/s).
    """
    p = complex(p)
    if p.imag == 0:
        return f"{p.real:.6g}"
    return f"{p.real:.6g}{p.imag:+.6g}j"


class ControllerPeriodWarning(UserWarning):
    """A discrete-time design (:attr:`PositionController.T`) run at another sampling period, or
    as a continuous-time controller: its free-motion poles are then not the ones it was placed
    at. A warning, not an error: comparing a design across periods is a legitimate study
    (filter it with ``warnings.simplefilter("ignore", ControllerPeriodWarning)``)."""


def check_design_period(controller, T) -> None:
    """Warn (:class:`ControllerPeriodWarning`) when ``controller`` was designed for a sampling period
    other than ``T`` (s; ``None``: the continuous-time controller).

    A continuous-time design (``controller.T is None``, the report's) may be run at any ``T`` without a
    warning: the report does exactly that (section 5, 10 ms). Called by the analysis functions
    (:func:`forcepos.analysis.loops.analysis_loop`) and :func:`forcepos.simulate`.

    Parameters
    ----------
    controller : PositionController
        The controller to run.
    T : float or None
        The sampling period (s) it is run at; ``None`` for the continuous-time controller.
    """
    designed = getattr(controller, "T", None)
    if designed is None or (T is not None and float(T) == designed):
        return
    where = "as a continuous-time controller (T=None)" if T is None else f"at T = {T!r} s"
    warnings.warn(
        ControllerPeriodWarning(
            f"the position controller was designed for T = {designed!r} s (its free-motion "
            f"sampled poles are exp(p T) there) but is run {where}: its poles are not the "
            "designed ones"
        ),
        stacklevel=_caller_level(),
    )


def _caller_level() -> int:
    """The ``stacklevel`` of the first frame outside forcepos (the user's call), for a warning
    issued from a function forcepos calls at varying depths."""
    # level 1 is the function calling warnings.warn, level 2 its caller, ...
    level, frame = 2, inspect.currentframe().f_back.f_back
    while frame is not None and frame.f_globals.get("__name__", "").startswith("forcepos"):
        frame, level = frame.f_back, level + 1
    return level


def check_controller(controller, name: str = "controller"):
    """``controller`` if it is a :class:`PositionController`, else an :class:`ArgumentTypeError`
    (a TypeError and a ValueError) naming the argument and how to make one.

    Parameters
    ----------
    controller : object
        The value to check.
    name : str
        The argument's name, for the error message.
    """
    return check_instance(
        name,
        controller,
        PositionController,
        "a forcepos.PositionController (make one with forcepos.design_position_controller)",
    )

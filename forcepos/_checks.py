"""Argument checks shared by the public functions: each raises a ValueError naming the argument."""

from __future__ import annotations

import functools
import math
from numbers import Real

import numpy as np

__all__ = [
    "check_real",
    "check_positive",
    "check_nonnegative",
    "check_choice",
    "check_array_finite",
    "check_integer",
    "check_plant",
    "check_controller",
]


def check_real(name: str, value, *, allow_none: bool = False):
    """Return ``value`` as a finite float, or raise ``ValueError`` naming ``name``."""
    if value is None and allow_none:
        return None
    if isinstance(value, bool) or not isinstance(value, (Real, np.floating, np.integer)):
        raise ValueError(f"{name} must be a finite real number; got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be a finite real number; got {value!r}")
    return value


def check_positive(name: str, value, unit: str = "") -> float:
    """Return ``value`` as a float if it is finite and > 0, else raise ``ValueError``."""
    value = check_real(name, value)
    if value <= 0.0:
        raise ValueError(f"{name} must be > 0{(' ' + unit) if unit else ''}; got {value!r}")
    return value


def check_nonnegative(name: str, value, unit: str = "") -> float:
    """Return ``value`` as a float if it is finite and >= 0, else raise ``ValueError``."""
    value = check_real(name, value)
    if value < 0.0:
        raise ValueError(f"{name} must be >= 0{(' ' + unit) if unit else ''}; got {value!r}")
    return value


def check_choice(name: str, value, choices):
    """Return ``value`` if it is one of ``choices``, else raise ``ValueError`` listing them."""
    if not isinstance(value, str) or value not in choices:
        allowed = ", ".join(repr(c) for c in choices)
        raise ValueError(f"{name} must be one of {allowed}; got {value!r}")
    return value


def check_array_finite(name: str, values, shape=None) -> np.ndarray:
    """Return ``values`` as a float array of the given shape with finite entries."""
    if isinstance(values, bool) or any(
        isinstance(v, (bool, np.bool_)) for v in np.ravel(np.asarray(values, dtype=object))
    ):
        raise ValueError(f"{name} must be an array of finite real numbers; got {values!r}")
    try:
        arr = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(
            f"{name} must be an array of finite real numbers; got {values!r}"
        ) from None
    if shape is not None and arr.shape != tuple(shape):
        raise ValueError(f"{name} must have shape {tuple(shape)}; got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must contain only finite numbers; got {arr.tolist()!r}")
    return arr


def check_integer(name: str, value, *, minimum: int = 0) -> int:
    """Return ``value`` as an int if it is an integer (not a bool) >= ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}; got {value!r}")
    return int(value)


def check_plant(plant):
    """Return ``plant`` if it is a :class:`forcepos.Plant`, else raise ``ValueError``."""
    if not isinstance(plant, _classes()[0]):
        raise ValueError(f"plant must be a forcepos.Plant; got {type(plant).__name__}")
    return plant


def check_controller(ctl):
    """Return ``ctl`` if it is a :class:`forcepos.PositionController`, else raise ``ValueError``."""
    if not isinstance(ctl, _classes()[1]):
        raise ValueError(
            f"ctl must be a PositionController; got {type(ctl).__name__} (make one with "
            "forcepos.design_position_controller)"
        )
    return ctl


@functools.cache
def _classes():
    """``(Plant, PositionController)``, imported on first use: their modules import this one."""
    from .design import PositionController
    from .model import Plant

    return Plant, PositionController

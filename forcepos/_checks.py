"""Argument checks shared by the public functions: each error names the argument, the value and what is allowed."""

from __future__ import annotations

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
    "check_instance",
    "check_interface",
    "ArgumentTypeError",
]


def _real_scalar(value):
    """``value`` as a Python or numpy real number (a 0-d array unwrapped), or ``None``."""
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value[()]
    if isinstance(value, (bool, np.bool_)) or not isinstance(
        value, (Real, np.floating, np.integer)
    ):
        return None
    return value


def _to_float(name: str, value) -> float:
    """``float(value)``, an OverflowError (``10**400``) turned into a ValueError naming ``name``."""
    try:
        return float(value)
    except OverflowError:
        raise ValueError(
            f"{name} must be a finite real number; got {_short(value)}, outside the range of "
            "floating-point numbers (magnitude below 1.8e308)"
        ) from None


def _short(value) -> str:
    """``repr(value)``, cut to 60 characters (a 400-digit integer, a long list)."""
    text = repr(value)
    return text if len(text) <= 60 else f"{text[:40]}...{text[-12:]} ({len(text)} characters)"


def check_real(name: str, value, *, allow_none: bool = False):
    """Return ``value`` as a finite float, or raise ``ValueError`` naming ``name``.

    The one rule for scalars: Python and numpy real numbers are accepted, and 0-d arrays of
    them; bools, complex numbers, strings and other objects are not.
    """
    if type(value) is float and math.isfinite(value):  # the common case, first
        return value
    if value is None and allow_none:
        return None
    real = _real_scalar(value)
    if real is None:
        raise ValueError(f"{name} must be a finite real number; got {_short(value)}")
    out = _to_float(name, real)
    if not math.isfinite(out):
        raise ValueError(f"{name} must be a finite real number; got {_short(value)}")
    return out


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


def _is_number(value, complex_ok: bool) -> bool:
    """Whether ``value`` is a real number (or, with ``complex_ok``, a complex one); no bools."""
    if _real_scalar(value) is not None:
        return True
    return complex_ok and isinstance(value, (complex, np.complexfloating))


def check_array_finite(
    name: str,
    values,
    shape=None,
    *,
    complex_ok: bool = False,
    what: str | None = None,
    finite: bool = True,
) -> np.ndarray:
    """Return ``values`` as a float array of the given shape with finite entries.

    The one rule for arrays: real numeric arrays (or nested sequences of real numbers) only; no
    strings, no bools and no complex numbers, unless ``complex_ok`` (documented where used: the
    poles of a design), which gives a complex array when an entry is complex. ``shape``
    (optional) is the required shape; ``what`` (optional) says what the entries are, for the
    message (default ``"finite real numbers"``). ``finite=False`` leaves the finiteness of
    the entries to the caller (which names the entry that is not).
    """
    what = what or ("finite real or complex numbers" if complex_ok else "finite real numbers")
    if isinstance(values, np.ndarray) and values.dtype.kind in ("iufc" if complex_ok else "iuf"):
        arr = values
    elif isinstance(values, (list, tuple)) and all(type(v) in (float, int) for v in values):
        try:  # the common case, a flat sequence of Python numbers, without the object array
            arr = np.array(values, dtype=float)
        except OverflowError:
            raise ValueError(
                f"{name} must be an array of {what}; got {_short(values)}, outside the range "
                "of floating-point numbers"
            ) from None
    else:
        try:
            flat = np.asarray(values, dtype=object).ravel()
        except (TypeError, ValueError):  # ragged nesting
            raise ValueError(f"{name} must be an array of {what}; got {_short(values)}") from None
        bad = [v for v in flat if not _is_number(v, complex_ok)]
        if bad:
            raise ValueError(
                f"{name} must be an array of {what}; got {_short(values)} (holding "
                f"{_short(bad[0])})"
            )
        is_complex = any(_real_scalar(v) is None for v in flat)
        try:
            arr = np.asarray(values, dtype=complex if is_complex else float)
        except OverflowError:
            raise ValueError(
                f"{name} must be an array of {what}; got {_short(values)}, outside the "
                "range of floating-point numbers"
            ) from None
    arr = np.asarray(arr, dtype=complex if arr.dtype.kind == "c" else float)
    if shape is not None and arr.shape != tuple(shape):
        raise ValueError(f"{name} must have shape {tuple(shape)}; got shape {arr.shape}")
    if finite and not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must contain only finite numbers; got {_short(arr.tolist())}")
    return arr


def check_integer(name: str, value, *, minimum: int = 0, maximum: int | None = None) -> int:
    """Return ``value`` as an int if it is an integer (not a bool; a 0-d array of one) >= ``minimum``
    (and <= ``maximum`` if given)."""
    if isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "iu":
        value = value[()]
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}; got {_short(value)}")
    if maximum is not None and value > maximum:
        raise ValueError(f"{name} must be an integer from {minimum} to {maximum:,}; got {value:,}")
    return int(value)


class ArgumentTypeError(TypeError, ValueError):
    """An argument of the wrong type: a ``TypeError`` that is also a ``ValueError``, so that it is
    caught as either (every refusal of bad input in forcepos is a ``ValueError``)."""


def check_instance(name: str, value, cls, accepted: str):
    """Return ``value`` if it is an instance of ``cls``, else raise :class:`ArgumentTypeError`.

    The message names the argument, what was received and what is ``accepted`` (e.g.
    ``"a forcepos.Plant"``). A python-control system gets a word on how to bring it in.
    """
    if isinstance(value, cls):
        return value
    got = type(value).__name__
    module = type(value).__module__.split(".")[0]
    if module == "control":
        got = f"control.{got}"
    raise ArgumentTypeError(f"{name} must be {accepted}; got {got} ({_short(value)})")


def check_interface(name: str, value, attributes, accepted: str):
    """Return ``value`` if it has every one of ``attributes``, else raise :class:`ArgumentTypeError`.

    For an argument whose class a module may not import (the analysis takes a loop without
    importing :mod:`forcepos.loop`): the message names the argument, what was received and what
    is ``accepted``, as :func:`check_instance` does.
    """
    if all(hasattr(value, a) for a in attributes):
        return value
    raise ArgumentTypeError(
        f"{name} must be {accepted}; got {type(value).__name__} ({_short(value)})"
    )

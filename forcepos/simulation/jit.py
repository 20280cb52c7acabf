"""Compiling the stepper's kernel with numba: in a background thread on first use, cached on disk, plain Python where numba is missing or ``FORCEPOS_JIT=0``."""

from __future__ import annotations

import os
import threading
import types

import numpy as np

from . import kernel

__all__ = ["compiled", "compiled_many", "jit_status"]

_STATE = {"thread": None, "run": None, "many": None, "error": None}
_LOCK = threading.Lock()


def _enabled() -> bool:
    return os.environ.get("FORCEPOS_JIT", "1").strip().lower() not in ("0", "false", "no", "off")


def _build():
    """Compile (or load from numba's on-disk cache) the functions above, in a namespace of
    their own so that the plain-Python ones stay as they are."""
    try:
        import numba
    except Exception as err:  # numba missing: plain Python
        _STATE["error"] = err
        return
    try:
        _compile(numba, counted=kernel.ALLOCATING)
    except Exception:  # a numba without the option to leave NRT out: NRT everywhere
        try:
            _compile(numba, counted=kernel.COMPILED)
        except Exception as err:  # unable to compile here: plain Python
            _STATE["error"] = err


def _compile(numba, counted):
    """Compile every function, with numba's reference counting in those named in ``counted``."""
    namespace = dict(vars(kernel))  # the kernel's functions call each other by these names
    for name in kernel.COMPILED:
        f = namespace[name]
        clone = types.FunctionType(f.__code__, namespace, name, f.__defaults__)
        options = {} if name in counted else {"_nrt": False}
        namespace[name] = numba.njit(cache=True, nogil=True, **options)(clone)
    tiny = _tiny_problem()
    namespace["run"](*tiny)  # compiles for the argument types every call uses
    many = [np.asarray(a)[None] if i not in _SHARED else a for i, a in enumerate(tiny)]
    namespace["run_many"](*many, np.zeros((1, 4), dtype=np.int64), np.zeros(1, dtype=np.int64))
    _STATE["many"] = namespace["run_many"]
    _STATE["run"] = namespace["run"]


# the arguments of run() that run_many() shares between runs (the others get a run axis)
_SHARED = (2, 6, 7, 9, 25)


def _tiny_problem():
    """A two-sample run of a 3-state system (every argument of the types the stepper passes)."""
    d, K1 = 3, kernel.TAYLOR_ORDER + 1
    eye = np.eye(d)
    G = np.zeros((d, d))
    G[0, 1] = 1.0
    E = np.stack([eye, eye])[:, None].repeat(2, axis=1).copy()
    powers = np.zeros((2, K1, d, d))
    powers[:, 0] = eye
    powers[:, 1] = G
    rows = np.ascontiguousarray(powers[:, :, 0, :])
    hrow = np.zeros((2, 3, d))
    hrow[:, :, 0] = 1.0
    return (
        np.array([-1.0, 0.1, 1.0]),
        0,
        2,
        1e9,
        0.0,
        np.array([1.0, 0.0, 0.0]),
        0,
        0,
        1e-15,
        0.01,
        np.array([2, 2], dtype=np.int64),
        np.array([0.005, 0.005]),
        np.array([2, 2], dtype=np.int64),
        np.stack([eye, eye]),
        np.stack([eye, eye]),
        E,
        np.stack([eye[None], eye[None]]),
        hrow,
        np.zeros((2, 2, d)),
        powers,
        rows,
        rows.copy(),
        np.ones((2, 4)),
        np.stack([np.stack([eye, eye]), np.stack([eye, eye])]),
        np.array([1, 1], dtype=np.int64),
        1000,
        np.empty((3, d)),
        np.empty((3, d)),
        np.empty(3, dtype=np.int8),
    )


def _start():
    with _LOCK:
        if _STATE["thread"] is None:
            thread = threading.Thread(target=_build, name="forcepos-jit", daemon=True)
            _STATE["thread"] = thread
            thread.start()
    return _STATE["thread"]


def compiled(wait: bool = True):
    """The compiled :func:`forcepos.simulation.kernel.run`, or None while it is not available.

    The first call starts compiling in a background thread (or loading numba's on-disk cache,
    a fraction of a second); with ``wait`` it blocks until that is done. None where numba is
    missing, cannot compile, or ``FORCEPOS_JIT=0`` is set: the callers then use
    :func:`forcepos.simulation.kernel.run` as plain Python (the same code, about a hundred times
    slower).

    Parameters
    ----------
    wait : bool
        Block until the compilation (or the load from numba's cache) has finished.
    """
    if _STATE["run"] is not None or not _enabled():
        return _STATE["run"] if _enabled() else None
    thread = _start()
    if wait:
        thread.join()
    return _STATE["run"]


def compiled_many():
    """The compiled :func:`forcepos.simulation.kernel.run_many` (waiting for it), or None where
    numba is not used."""
    return _STATE["many"] if compiled(wait=True) is not None else None


def jit_status() -> str:
    """``"compiled"``, ``"compiling"``, ``"off"`` (FORCEPOS_JIT=0), ``"not started"`` or
    ``"unavailable: <reason>"`` (numba missing or failing: plain Python is used)."""
    if not _enabled():
        return "off"
    if _STATE["run"] is not None:
        return "compiled"
    if _STATE["error"] is not None:
        return f"unavailable: {_STATE['error']}"
    return "not started" if _STATE["thread"] is None else "compiling"


def _join_before_fork():
    """A fork while the compiler thread holds its locks would leave the child stuck: wait."""
    thread = _STATE["thread"]
    if thread is not None and thread.is_alive():
        thread.join()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(before=_join_before_fork)

"""The loop an analysis function means: its arguments checked once and turned into a :class:`~forcepos.loop.Loop`."""

from __future__ import annotations

from .._checks import check_controller
from ..design import check_design_period
from ..envelope import check_envelope
from ..loop import Loop, check_loop_options, check_period

__all__ = ["analysis_loop", "check_gains"]


def check_gains(k_E, k_f):
    """``(k_E, k_f)`` as floats: barrier stiffness (N/m) and force gain (m/N), both >= 0 and
    inside the validity envelope (:data:`forcepos.envelope.ENVELOPE`)."""
    k_E = check_envelope("k_E", k_E)
    k_f = check_envelope("k_f", k_f)
    return k_E, k_f


def analysis_loop(
    ctl, k_E, k_f=0.0, *, T=None, integrator="forward", period_check=True, **options
) -> Loop:
    """The loop of ``ctl`` in contact with a barrier of stiffness ``k_E``, force gain ``k_f``.

    ``options`` are the loop's further parts (:data:`forcepos.loop.LOOP_OPTIONS`: ``k_i``,
    ``actuator_lag``, ``delay``, ...). Set points are irrelevant to poles and bounds (they enter
    only the constant inputs), so the loop's are zero. The arguments are checked in the order of
    the public functions' signatures, so that every function refuses bad input with the same
    words. A discrete-time design run at another period warns
    (:func:`forcepos.design.check_design_period`) unless ``period_check=False`` (the
    continuous-time transfer functions, ``Go`` and the like, which are continuous by definition).
    """
    check_controller(ctl)
    k_E, k_f = check_gains(k_E, k_f)
    T, integrator = check_period(T, integrator)
    if period_check:
        check_design_period(ctl, T)
    check_loop_options(options)
    return Loop(ctl, k_E=k_E, k_f=k_f, T=T, integrator=integrator, **options)

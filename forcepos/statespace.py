"""The plant and a closed loop as labelled python-control state spaces (``control.StateSpace``), continuous or sampled."""

from __future__ import annotations

from dataclasses import replace

import control
import numpy as np

from .linalg import flow_map
from .options import check_loop

__all__ = ["LOOP_INPUTS", "DEFAULT_OUTPUTS", "loop_statespace", "plant_statespace"]

#: The inputs a closed loop can have (:func:`loop_statespace`): the desired position ``x_d``
#: (m), the force set point ``f_d`` (N; ``max(f_d, f_res)`` with a residual force) and the
#: barrier location ``x_E`` (m). The loop is affine in them.
LOOP_INPUTS = ("x_d", "f_d", "x_E")

#: The outputs of :func:`loop_statespace` by default: the end effector's position (m), the
#: contact force (N) and the actuator command (N).
DEFAULT_OUTPUTS = ("x_e", "f_e", "u")


def _names(name: str, values, allowed, default) -> tuple:
    """``values`` (a string or a sequence of strings) as a tuple of distinct names from
    ``allowed``; ``default`` for ``None``."""
    if values is None:
        return tuple(default)
    if isinstance(values, str):
        values = (values,)
    values = tuple(values)
    bad = [v for v in values if not isinstance(v, str) or v not in allowed]
    if bad or not values or len(set(values)) != len(values):
        raise ValueError(f"{name} must be distinct names from {', '.join(allowed)}; got {values!r}")
    return values


def _constants(loop, contact: bool):
    """The constant terms of ``loop`` in one contact mode, in absolute coordinates: ``c`` with
    ``dx/dt = A x + c`` (continuous) or ``x[k+1] = A x[k] + c`` (sampled) over the loop's states
    (:meth:`~forcepos.Loop.state_names`), and each signal's ``(row, constant)`` with
    ``y = row @ x + constant``.

    The loop's hybrid view holds positions relative to its origin (``z = x - offsets``) and the
    constant 1 last; a sampled loop's sample map is ``expm(G T) J`` on ``z``."""
    hybrid = loop.hybrid()
    G, J = hybrid.flow[int(contact)], hybrid.jump[int(contact)]
    kept = loop.state_indices()
    off = hybrid.offsets[kept]
    if loop.T is None:
        step, shift = G, 0.0
    else:
        step, shift = flow_map(G, loop.T) @ J, off
    c = step[kept, -1] - step[np.ix_(kept, kept)] @ off + shift
    signals = {}
    for name, rows in hybrid.signals.items():
        row = rows[int(contact)]
        signals[name] = (row, row[-1] - row[kept] @ off)
    return c, signals


def loop_statespace(loop, inputs=None, outputs=None, *, contact: bool = True):
    """The closed loop in one contact mode as a labelled ``control.StateSpace``.

    See :meth:`forcepos.Loop.to_statespace`. The input columns are the changes of the loop's
    constant term per unit of each set point (the loop is affine in them), read off loops of
    the same structure at the unit set points; the state matrix is the loop's own, so the
    poles are :meth:`forcepos.Loop.poles`'s.

    Parameters
    ----------
    loop : Loop
    inputs : sequence of str, optional
        From :data:`LOOP_INPUTS`; default all.
    outputs : sequence of str, optional
        Signals or states of the loop; default :data:`DEFAULT_OUTPUTS`.
    contact : bool
        In permanent contact (default) or in free motion.

    Returns
    -------
    control.StateSpace
    """
    check_loop(loop)
    inputs = _names("inputs", inputs, LOOP_INPUTS, LOOP_INPUTS)
    states = loop.state_names()
    available = tuple(dict.fromkeys((*loop.signal_names()[1:], *states)))
    outputs = _names("outputs", outputs, available, DEFAULT_OUTPUTS)
    contact = bool(contact)
    base = replace(loop, x_d=0.0, f_d=0.0, x_E=0.0, f_res=0.0)
    A = (
        base.closed_loop_matrix(contact=contact)
        if base.T is None
        else base.sample_matrix(contact=contact)
    )
    kept = base.state_indices()
    names = base.hybrid().names
    c0, signals0 = _constants(base, contact)
    C = np.zeros((len(outputs), len(kept)))
    for i, out in enumerate(outputs):
        if out not in signals0:  # a state
            C[i, states.index(out)] = 1.0
            continue
        row = signals0[out][0]
        held = [j for j in range(len(names) - 1) if row[j] != 0.0 and j not in kept]
        if held:
            raise ValueError(
                f"outputs: {out!r} reads {names[held[0]]!r}, the command held over the last "
                "sample, which is not a state of the sampled loop at the sample instant"
            )
        C[i] = row[kept]
    B = np.zeros((len(kept), len(inputs)))
    D = np.zeros((len(outputs), len(inputs)))
    for j, name in enumerate(inputs):  # the loop is affine in its set points
        c1, signals1 = _constants(replace(base, **{name: 1.0}), contact)
        B[:, j] = c1 - c0
        for i, out in enumerate(outputs):
            if out in signals1:
                D[i, j] = signals1[out][1] - signals0[out][1]
    dt = 0 if loop.T is None else loop.T
    return control.ss(
        A,
        B,
        C,
        D,
        dt,
        states=list(states),
        inputs=list(inputs),
        outputs=list(outputs),
        name=f"forcepos loop ({'contact' if contact else 'free motion'})",
    )


def plant_statespace(plant, k_E: float = 0.0):
    """The plant of eqs. (1)-(6) in one contact mode as a labelled ``control.StateSpace``.

    States ``x_r, v_r, x_e, v_e`` (m, m/s); inputs the actuator force ``u`` (N) and the barrier
    location ``x_E`` (m), which acts through ``D k_E x_E`` (eq. 5); outputs the states, the
    contact force ``f_e = k_E (x_e - x_E)`` (N) and the sensor force ``f_s = k_s (x_r - x_e) +
    c_s (v_r - v_e)`` (N). ``k_E = 0``: free motion (the barrier's input and ``f_e`` are then
    zero).

    Parameters
    ----------
    plant : Plant
    k_E : float
        Barrier stiffness acting (N/m), >= 0: the plant in contact with it, or 0 for free motion.

    Returns
    -------
    control.StateSpace
    """
    A = plant.A(k_E)
    k = float(k_E)
    B = np.hstack([plant.B, plant.D * k])
    C = np.vstack(
        [
            np.eye(4),
            [[0.0, 0.0, k, 0.0]],
            [[plant.k_s, plant.c_s, -plant.k_s, -plant.c_s]],
        ]
    )
    D = np.zeros((6, 2))
    D[4, 1] = -k
    return control.ss(
        A,
        B,
        C,
        D,
        states=["x_r", "v_r", "x_e", "v_e"],
        inputs=["u", "x_E"],
        outputs=["x_r", "v_r", "x_e", "v_e", "f_e", "f_s"],
        name=f"forcepos plant (k_E = {k:g} N/m)",
    )

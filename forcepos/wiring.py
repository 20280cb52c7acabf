"""Wiring parts by signal names: the rows of every state derivative and signal of a set of parts, and the transfer polynomials of a small state space (Faddeev-LeVerrier)."""

from __future__ import annotations

import functools

import numpy as np

__all__ = ["interconnect", "transfer_polynomials"]


# ----------------------------------------------------------------------------- assembly
def interconnect(parts, columns, *, reads=None, matrices=None):
    """Rows of every state derivative and every signal of ``parts``, over ``columns``.

    ``columns`` names the variables the rows are written in: the parts' states and the signals
    taken as given (external inputs, e.g. :data:`~forcepos.parts.ONE`). Signals are resolved in
    dependency order: a part's outputs need its states and the inputs it feeds through (nonzero
    columns of ``D``); an algebraic loop, or an input nothing defines, is refused. ``reads``
    optionally maps a part (by identity) to ``{input: signal}``: what it reads instead (the
    hardware reads the held command, not the one being computed).

    The order and the index arrays depend only on the wiring, so they are worked out once per
    wiring (:func:`_wiring`); each call is then a few products per part. ``matrices``
    optionally maps a part's index to its ``(A, B, C, D)`` for N settings at once (arrays with a
    leading axis N, the same nonzero columns of ``D`` as the part's): the rows then have that
    axis too, each setting's the same numbers as with its own part.

    Parameters
    ----------
    parts : sequence of Part
        The parts, wired by signal names.
    columns : sequence of str
        The variables the rows are written in: the parts' states and the given signals.
    reads : dict, optional
        ``id(part) -> {input: signal}``: what a part reads instead of an input.
    matrices : dict, optional
        ``part index -> (A, B, C, D)`` for N settings at once (leading axis N).

    Returns
    -------
    state_rows : dict
        ``name -> row`` with ``d(state)/dt = row @ columns``, for the parts' states.
    signal_rows : dict
        ``name -> row`` with ``signal = row @ columns``, for every signal defined or given.
    """
    reads = reads or {}
    key = (
        tuple((p.states, p.inputs, p.outputs, p.feedthrough) for p in parts),
        tuple(columns),
        tuple(tuple(sorted(reads[id(p)].items())) if id(p) in reads else () for p in parts),
    )
    try:
        signal_names, given, steps, state_names = _wiring(key)
    except ValueError as err:
        names = ", ".join(f"{i}: {p.name}" for i, p in enumerate(parts))
        raise ValueError(f"{err} (the parts: {names})") from None
    width = len(columns)
    if matrices:
        return _interconnect_stacked(
            parts, matrices, width, signal_names, given, steps, state_names
        )
    S = np.zeros((len(signal_names), width))
    S[given] = 1.0
    for i, ins, outs, block in steps:  # outputs, in dependency order
        p = parts[i]
        if p.feedthrough:
            S[outs] = p.D @ S[ins]
        if block is not None:
            S[block[0]] += p.C
    R = np.zeros((len(state_names), width))
    for i, ins, _, block in steps:  # state derivatives, every signal known
        if block is not None:
            p = parts[i]
            rows = block[2]
            R[rows] = p.B @ S[ins]
            R[block[1]] += p.A
    return dict(zip(state_names, R)), dict(zip(signal_names, S))


def _interconnect_stacked(parts, matrices, width, signal_names, given, steps, state_names):
    """:func:`interconnect` with ``matrices`` for N settings: the same operations on stacks
    (numpy's matmul on a stack is the 2-D product on each matrix), rows of shape (N, width)."""
    N = len(next(iter(matrices.values()))[0])
    mats = [matrices.get(i, (p.A, p.B, p.C, p.D)) for i, p in enumerate(parts)]
    S = np.zeros((N, len(signal_names), width))
    S[(slice(None), *given)] = 1.0
    for i, ins, outs, block in steps:
        _, _, C, D = mats[i]
        if parts[i].feedthrough:
            S[:, outs] = D @ S[:, ins]
        if block is not None:
            S[(slice(None), *block[0])] += C
    R = np.zeros((N, len(state_names), width))
    for i, ins, _, block in steps:
        if block is not None:
            A, B, _, _ = mats[i]
            R[:, block[2]] = B @ S[:, ins]
            R[(slice(None), *block[1])] += A
    R, S = R.transpose(1, 0, 2), S.transpose(1, 0, 2)  # rows first
    return dict(zip(state_names, R)), dict(zip(signal_names, S))


@functools.lru_cache(maxsize=512)
def _wiring(key):
    """The resolution order and index arrays of :func:`interconnect` for one wiring."""
    structure, columns, reads = key
    index = {name: i for i, name in enumerate(columns)}
    states = {s for states_, *_ in structure for s in states_}
    given = [name for name in columns if name not in states]
    signal = {name: k for k, name in enumerate(given)}
    inputs = [
        [dict(sub).get(s, s) for s in ins] if sub else list(ins)
        for (_, ins, _, _), sub in zip(structure, reads)
    ]
    through = [
        [dict(sub).get(s, s) for s in th] if sub else list(th)
        for (_, _, _, th), sub in zip(structure, reads)
    ]
    pending, order = list(range(len(structure))), []
    while pending:
        ready = [i for i in pending if all(s in signal for s in through[i])]
        if not ready:
            raise ValueError(
                "the loop has an algebraic loop or an unconnected input: parts "
                + ", ".join(str(i) for i in pending)
            )
        for i in ready:
            for name in structure[i][2]:
                if name in signal:
                    raise ValueError(f"signal {name!r} is defined twice")
                signal[name] = len(signal)
            order.append(i)
            pending.remove(i)
    for ins in inputs:
        missing = [s for s in ins if s not in signal]
        if missing:
            raise ValueError(f"a part reads {missing}, which no part defines")
    steps, state_names = [], []
    for i in order:
        st, _, outs, _ = structure[i]
        ins = np.array([signal[s] for s in inputs[i]], dtype=int)
        outs = np.array([signal[o] for o in outs], dtype=int)
        block = None
        if st:  # where C and A go: (output rows x state columns), (state rows x columns), rows
            cols = np.array([index[s] for s in st], dtype=int)
            rows = np.arange(len(state_names), len(state_names) + len(st))
            block = (np.ix_(outs, cols), np.ix_(rows, cols), rows)
            state_names += list(st)
        steps.append((i, ins, outs, block))
    names = [None] * len(signal)
    for name, k in signal.items():
        names[k] = name
    ones = (np.arange(len(given)), np.array([index[g] for g in given], dtype=int))
    return tuple(names), ones, tuple(steps), tuple(state_names)


def transfer_polynomials(A, B, C, D):
    """Transfer polynomials of a small state space, by the Faddeev-LeVerrier recursion.

    ``det(sI - A) = s^n + c_1 s^(n-1) + ... + c_n`` and ``adj(sI - A) = sum_k B_k s^(n-1-k)``
    with ``B_0 = I``, ``c_k = -tr(A B_(k-1))/k``, ``B_k = A B_(k-1) + c_k I``. The numerator of
    ``y_i/w_j`` is ``C_i adj(sI - A) B_j + D_ij det(sI - A)``. Everything is sums of products of
    the entries, so structure (an integrator's exact zero, a gain that does not appear) is kept
    exactly; meant for the loop's small controller parts, not for large or stiff matrices.

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix.
    B : array_like, shape (n, m)
        Input matrix.
    C : array_like, shape (p, n)
        Output matrix.
    D : array_like, shape (p, m)
        Feedthrough.

    Returns
    -------
    den : ndarray, shape (n+1,)
        Monic ``det(sI - A)``, highest power first.
    num : ndarray, shape (p, m, n+1)
        ``num[i, j]``: numerator of output ``i`` over input ``j``, highest power first.
    """
    A, B, C, D = (np.asarray(M, dtype=float) for M in (A, B, C, D))
    n = len(A)
    den = np.ones(n + 1)
    Bk = np.eye(n)
    terms = []  # C B_k B, k = 0 .. n-1
    for k in range(1, n + 1):
        terms.append(C @ Bk @ B)
        ABk = A @ Bk
        den[k] = -np.trace(ABk) / k
        Bk = ABk + den[k] * np.eye(n)
    p, m = D.shape
    num = np.zeros((p, m, n + 1))
    for k, term in enumerate(terms):
        num[:, :, k + 1] = term
    num += D[:, :, None] * den[None, None, :]
    return den, num

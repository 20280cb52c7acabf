"""The one closed loop: parts in; flow and jump maps, closed-loop and sample-to-sample matrices and exact polynomials out.

Every matrix, polynomial, bound and simulation of a closed loop in forcepos is derived here, from
one :class:`Loop`: the plant with its two contact modes and the parts around it
(:mod:`forcepos.parts`), wired by signal names, and how the controller is implemented::

    plant --x_r, v_r, x_e, v_e, f_e, f_s--> force error e_f = f_d - f_m --> force controller H
      ^         |                                                                | x_i
      |         +--x_r, x_e--> [observer] --x_hat--+                             v
      +--u-- [actuator parts] <--u-- position controller (eq. 9, state q) <-------+

The options beyond the report's loop (:data:`LOOP_OPTIONS`): integral force action ``k_i``
(``H = k_f + k_i/s``, state ``w``), a residual force ``f_res`` (the force set point is
``max(f_d, f_res)``), the force sensor ``sensor`` (``f_m`` is the tip's ``f_e`` or the wrist's
``f_s``), an ``observer`` whose estimates the position controller reads instead of the plant's
states, an ``actuator_lag`` and a ``delay``.

The views derived from it:

- :meth:`Loop.hybrid`: the loop as the simulation steps it (:class:`HybridLoop`), a flow matrix
  per contact mode and a jump at each sample instant, over the named states ``z``;
- :meth:`Loop.closed_loop_matrix` (continuous time) and :meth:`Loop.sample_matrix` (sampled)
  in a contact mode, without the constant inputs; :meth:`Loop.sample_matrices_in_g`, the
  sample-to-sample matrix as an affine function of ``g = k_f k_E`` (the exact sampled bound);
- :meth:`Loop.polynomials`: the exact transfer polynomials of the continuous-time loop in contact
  (``Go``, ``G_E``, the force-loop polynomial ``P(s) + g N(s)``), from the plant's physical
  polynomials (no matrix inversion, so structural zeros stay exact).

Adding a part
-------------
A new part (a filter, an actuator, an observer) is a :class:`forcepos.parts.Part` with named
states, inputs and outputs. :meth:`Loop.with_part` inserts it on a signal: it reads the signal
and every part that read the signal reads the part's output instead. Nothing else changes:
the hybrid maps, the matrices, the polynomials and so the bounds, verdicts, loci and simulations
all follow. A part of the controller (``physical=False``) runs at the samples when the
controller is sampled; hardware (``physical=True``, e.g. an actuator lag) always evolves in
continuous time, behind the hold.

Implementation of the controller
--------------------------------
``T=None``: the continuous-time controller of the report's analysis. ``T > 0``: sampled every
``T`` seconds; at each sample the controller reads the plant (SPEC, sampled-data semantics) and
its outputs are held until the next sample. ``integrator="forward"`` (default) runs the
controller's states as forward-rectangle sums (``q[k+1] = q[k] + T (x_i[k] - x_e[k])``);
``integrator="analog"`` (also spelled ``"continuous"``) lets them evolve in continuous time, as
an analog integrator inside the sampled loop, only the output being sampled and held.
``delay=d`` applies the command computed at ``t_k`` over ``[t_{k+d}, t_{k+d+1})``.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field, fields, replace

import numpy as np

from ._checks import (
    check_choice,
    check_controller,
    check_integer,
    check_nonnegative,
    check_positive,
)
from ._poly import pad_to, padd, pmul, psub, strip
from .envelope import check_envelope
from .linalg import balance, expm, expm_stack
from .observer import Observer
from .parts import (
    ESTIMATES,
    ONE,
    Part,
    first_order_lag,
    force_controller_part,
    force_error_part,
    observer_part,
    plant_matrices,
    plant_part,
)

__all__ = [
    "LOOP_OPTIONS",
    "check_loop_options",
    "INTEGRATORS",
    "INTEGRATOR_ALIASES",
    "SENSORS",
    "Loop",
    "HybridLoop",
    "LoopPolynomials",
    "PositionSide",
    "interconnect",
    "transfer_polynomials",
    "loop_polynomials",
    "position_origins",
    "position_side",
    "unit_sides",
    "combine_sides",
    "flow_map",
    "check_integrator",
    "check_period",
]

#: How a sampled controller runs its states (see the module docstring): ``"forward"``, the
#: forward-rectangle sum of the samples (SPEC's default), or ``"analog"``, integrated in
#: continuous time inside the sampled loop, only the output being sampled and held.
INTEGRATORS = ("forward", "analog")

#: Other accepted spellings: ``"continuous"`` is the name the first versions used for ``"analog"``.
INTEGRATOR_ALIASES = {"continuous": "analog"}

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
_SENSOR_SIGNAL = {"tip": "f_e", "wrist": "f_s"}

_PLANT_INPUT = "u"  # the signal the plant reads (the actuator force, N)
_COMMAND = "x_i"  # the command into the position controller (m)
_FORCE_PART = "force controller"  # the part whose feedthrough on the force error is k_f


def check_loop_options(options: dict) -> dict:
    """``options`` if every key is one of :data:`LOOP_OPTIONS`, else a ValueError naming it."""
    unknown = [k for k in options if k not in LOOP_OPTIONS]
    if unknown:
        allowed = ", ".join(LOOP_OPTIONS)
        raise ValueError(f"unknown loop option {unknown[0]!r}; the options are {allowed}")
    return options


def check_integrator(integrator) -> str:
    """``integrator`` as its canonical name in :data:`INTEGRATORS` (aliases accepted)."""
    if isinstance(integrator, str) and integrator in INTEGRATOR_ALIASES:
        return INTEGRATOR_ALIASES[integrator]
    if isinstance(integrator, str) and integrator in INTEGRATORS:
        return integrator
    allowed = ", ".join(repr(c) for c in INTEGRATORS)
    aliases = ", ".join(f"{a!r} for {c!r}" for a, c in INTEGRATOR_ALIASES.items())
    raise ValueError(
        f"integrator must be one of {allowed}; got {integrator!r} (also accepted: {aliases})"
    )


def check_period(T, integrator="forward"):
    """``T`` as a float or None and ``integrator`` canonical; refuses an integrator choice other
    than the default without a sampling period (it only says how a *sampled* controller runs)."""
    integrator = check_integrator(integrator)
    if T is None:
        if integrator != "forward":
            raise ValueError(
                f"integrator = {integrator!r} applies to a sampled controller only; give a "
                "sampling period T or leave integrator at its default"
            )
        return None, integrator
    return check_envelope("T", T), integrator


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


def position_origins(x_E, x_d, *, observer: bool = False) -> np.ndarray:
    """The origin of :meth:`Loop.position_origin` (m) for arrays of barrier locations ``x_E``
    and set points ``x_d`` (m): ``x_E``, unless ``|x_E - x_d| > |x_d|`` (then ``x_d``); always
    ``x_E`` for a loop with an observer."""
    if observer:
        return np.array(x_E, dtype=float)
    if np.ndim(x_E) == 0 and np.ndim(x_d) == 0:  # one loop: the same rule on floats
        return np.float64(x_E if abs(x_E - x_d) <= abs(x_d) else x_d)
    x_E, x_d = np.asarray(x_E, dtype=float), np.asarray(x_d, dtype=float)
    return np.where(np.abs(x_E - x_d) <= np.abs(x_d), x_E, x_d)


# ----------------------------------------------------------------------------- views
@dataclass(frozen=True)
class HybridLoop:
    """The closed loop as a piecewise-affine hybrid system; ``z`` holds states and a constant 1.

    Between samples ``dz/dt = flow[s] z`` in contact mode ``s`` (0: free, 1: in contact, i.e.
    ``x_e >= x_E``); at each sample instant the controller acts as ``z <- jump[s] z`` with ``s``
    the mode it measures. Positions in ``z`` are measured from ``origin`` (``offsets`` gives
    what to add back): the barrier, so that the switching function is the component ``x_e``
    itself and the barrier force carries no large constant, unless the barrier is out of reach
    (:meth:`Loop.position_origin`); the switching function is ``x_e - barrier`` in ``z``. The
    last component of ``z`` is the constant 1, which carries the set points. Built by
    :meth:`Loop.hybrid`.

    Attributes
    ----------
    names : tuple of str
        Component names of ``z``: the plant's ``x_r, v_r, x_e, v_e`` first, ``one`` last.
    flow : tuple of ndarray
        ``(G_free, G_contact)``, each ``(d, d)``.
    jump : tuple of ndarray
        ``(J_free, J_contact)``, each ``(d, d)``; identity matrices for a continuous controller.
    origin : float
        Positions in ``z`` are ``x - origin`` (m); ``x_E`` unless the barrier is out of reach.
    period : float
        Sampling period ``T`` (s), or the output step of a continuous controller.
    offsets : ndarray, shape (d,)
        What to add to each component of ``z`` for its absolute value (``x_E`` for positions).
    signals : dict
        ``name -> (row_free, row_contact)``: each signal of the loop (``u``, ``f_e``, ``x_i``,
        ...) as ``row @ z`` in a mode; for a sampled controller its own signals as computed at a
        sample instant from the state before the jump.
    barrier : float
        The barrier's position in ``z``, ``x_E - origin`` (m): 0 when ``origin = x_E``.
    """

    names: tuple
    flow: tuple
    jump: tuple
    origin: float
    period: float
    offsets: np.ndarray = field(default=None, repr=False)
    signals: dict = field(default_factory=dict, repr=False)
    barrier: float = 0.0

    @property
    def sampled(self) -> bool:
        """Whether a controller acts at the sample instants: False when every ``jump`` is the
        identity, as for the continuous-time controller (``T=None``)."""
        return any(not np.array_equal(J, np.eye(len(J))) for J in self.jump)

    def index(self, name: str) -> int:
        """Position of component ``name`` in ``z``."""
        return self.names.index(name)


@dataclass(frozen=True)
class LoopPolynomials:
    """Exact polynomials of the continuous-time loop in contact, monic denominators, highest power first.

    Attributes
    ----------
    P_position : ndarray
        Characteristic polynomial of the position loop with the force loop open (``g = 0``), the
        denominator of ``Go`` (eqs. 13-15).
    go_num : ndarray
        Numerator of ``Go = Y/X_i`` (eq. 14).
    ge_num : ndarray
        Numerator of ``X_e/F`` for a force ``F`` on the end effector; ``G_E = k_E X_e/F``.
    P, N : ndarray
        The force loop's characteristic polynomial ``P(s) + g N(s)``, ``g = k_f k_E``.
    """

    P_position: np.ndarray
    go_num: np.ndarray
    ge_num: np.ndarray
    P: np.ndarray
    N: np.ndarray


@dataclass(frozen=True, eq=False)
class Loop:
    """One closed loop of the study: a position controller, a barrier, the force loop and an implementation.

    Parameters
    ----------
    controller : PositionController
        The position controller (eq. 9) with the plant it was designed for.
    k_E : float
        Barrier stiffness (N/m), >= 0.
    k_f : float
        Force-feedback gain of ``H = k_f`` (m/N), >= 0.
    x_E, x_d, f_d : float
        Barrier location (m), desired position (m), desired contact force (N).
    k_i : float
        Integral force gain of ``H = k_f + k_i/s`` (m/(N s)); 0, the report's ``H = k_f``,
        adds no state.
    actuator_lag : float
        Time constant ``tau`` (s) of a first-order lag between the commanded and the applied
        actuator force (hardware: it evolves in continuous time behind the hold); 0, none.
    f_res : float
        Residual force (N), >= 0: the force loop's set point is ``max(f_d, f_res)``
        (:attr:`force_set_point`), so that in position control (``f_d = 0``) the loop still
        asks for ``f_res`` and, with ``k_i > 0``, cannot rest off the barrier (section IV).
    sensor : {"tip", "wrist"}
        What the force loop measures (:data:`SENSORS`): the contact force at the tip ``f_e``
        (the report's) or the wrist sensor's ``f_s = f_e + m_e d^2x_e/dt^2``.
    observer : Observer or None
        A state observer (:func:`forcepos.design_observer`): the position controller reads its
        estimates instead of the plant's states. Sampled (``"forward"``) it runs as its
        ``discretization`` says (the exact zero-order-hold observer by default), reading the
        command applied over the coming sample; with ``integrator="analog"`` it is an analog
        observer, evolving in continuous time and reading the held command.
    T : float or None
        Sampling period (s) or ``None`` for the continuous-time controller.
    integrator : {"forward", "analog"}
        How a sampled controller runs its states (``"continuous"`` is accepted for ``"analog"``).
    delay : int
        Whole samples between reading the plant and applying the command (0: SPEC's semantics).
    output_step : float
        With ``T=None``: the spacing of the simulation's reported instants (s).
    extra : tuple of (Part, str)
        Parts inserted on signals (:meth:`with_part`), in order.

    Notes
    -----
    Every number must lie in the validity envelope (:data:`forcepos.envelope.ENVELOPE`, e.g.
    ``k_E`` 0 to 1e10 N/m, ``T`` 1e-5 to 1 s, positions within 10 km); outside it a
    ``ValueError`` names the value, the range and why.

    Frozen; the derived views are computed once per loop. :meth:`with_gain` gives the same loop
    at another ``k_f``.
    """

    controller: object
    k_E: float
    k_f: float = 0.0
    x_E: float = 0.0
    x_d: float = 0.0
    f_d: float = 0.0
    k_i: float = 0.0
    actuator_lag: float = 0.0
    f_res: float = 0.0
    sensor: str = "tip"
    observer: Observer | None = None
    T: float | None = None
    integrator: str = "forward"
    delay: int = 0
    output_step: float = 1e-3
    extra: tuple = ()

    def __post_init__(self):
        check_controller(self.controller)
        set_ = functools.partial(object.__setattr__, self)
        # every number inside the validity envelope (forcepos.envelope), or a ValueError saying why
        for name in ("k_E", "k_f", "x_E", "x_d", "f_d", "k_i", "actuator_lag"):
            quantity = "position" if name in ("x_E", "x_d") else name
            set_(name, check_envelope(quantity, getattr(self, name), name=name))
        T, integrator = check_period(self.T, self.integrator)
        set_("T", T)
        set_("integrator", integrator)
        set_("delay", check_integer("delay", self.delay))
        check_envelope("delay", self.delay)
        set_("f_res", check_nonnegative("f_res", self.f_res, "N"))
        check_envelope("f_d", self.f_res, name="f_res")
        check_choice("sensor", self.sensor, SENSORS)
        if self.observer is not None and not isinstance(self.observer, Observer):
            raise ValueError(
                "observer must be None or a forcepos.Observer (forcepos.design_observer); got "
                f"{type(self.observer).__name__}"
            )
        if self.delay and T is None:
            raise ValueError(
                f"delay = {self.delay} samples applies to a sampled controller only; give T"
            )
        if T is None:
            set_("output_step", check_positive("output_step", self.output_step, "s"))
        for item in self.extra:
            if not (isinstance(item, tuple) and len(item) == 2 and isinstance(item[0], Part)):
                raise ValueError(f"extra must hold (Part, signal) pairs; got {item!r}")

    # -- construction --------------------------------------------------------------------------
    @property
    def plant(self):
        """The plant the position controller was designed for."""
        return self.controller.plant

    @property
    def force_set_point(self) -> float:
        """The force the loop asks for (N): ``max(f_d, f_res)``."""
        return max(self.f_d, self.f_res)

    @property
    def measured_force(self) -> str:
        """The plant output the force loop reads: ``"f_e"`` (tip) or ``"f_s"`` (wrist)."""
        return _SENSOR_SIGNAL[self.sensor]

    def free_motion(self) -> Loop:
        """The loop off the barrier, as a loop whose contact mode is free motion (``k_E = 0``).

        The analyses of a loop in contact (poles, verdicts, bounds) then answer for free motion;
        a switching observer is replaced by its free-motion model.
        """
        obs = None if self.observer is None else self.observer.in_mode(contact=False)
        return replace(self, k_E=0.0, observer=obs)

    def with_gain(self, k_f: float) -> Loop:
        """The same loop with force gain ``k_f`` (m/N).

        The wiring does not depend on ``k_f``: the new loop shares what was worked out from it.
        """
        k_f = check_nonnegative("k_f", k_f, "m/N")
        if k_f == self.k_f:
            return self
        new = object.__new__(Loop)
        new.__dict__.update({f.name: getattr(self, f.name) for f in fields(self)})
        object.__setattr__(new, "k_f", k_f)
        for shared in ("_layout", "_kept"):
            if shared in self.__dict__:
                new.__dict__[shared] = self.__dict__[shared]
        return new

    def with_part(self, part: Part, on: str) -> Loop:
        """The loop with ``part`` inserted on signal ``on``.

        ``part`` reads ``on`` (its first input) and defines a new signal (its first output);
        every part that read ``on`` reads that output instead. E.g. an actuator lag on ``"u"``
        (``first_order_lag(tau, "u", "u_applied", physical=True)``), a filter on the measured force
        ``"f_e"``.
        """
        if not isinstance(part, Part):
            raise ValueError(f"part must be a forcepos.parts.Part; got {type(part).__name__}")
        if not isinstance(on, str) or on not in self.signal_names():
            raise ValueError(
                f"on must name a signal of the loop ({self.signal_names()}); got {on!r}"
            )
        if part.inputs[:1] != (on,):
            raise ValueError(f"part {part.name!r} must read {on!r} as its first input")
        return replace(self, extra=(*self.extra, (part, on)))

    def signal_names(self) -> tuple:
        """Every signal the loop defines (and the constant ``one``)."""
        names = [ONE]
        for part in self.parts(contact=True):
            names += [s for s in part.outputs if s not in names]
        return tuple(names)

    def parts(self, *, contact: bool) -> tuple:
        """The loop's parts in one contact mode, the plant first, wired by signal names."""
        return self._parts[bool(contact)]

    @functools.cached_property
    def _parts(self) -> dict:
        # per contact mode: the plant, and an observer whose model switches with the contact
        origin = self.position_origin()
        modal = {
            c: [
                plant_part(
                    self.plant, self.k_E, contact=c, x_E=self.x_E, u=_PLANT_INPUT, origin=origin
                )
            ]
            for c in (False, True)
        }
        position = self.controller.part
        if self.observer is not None:  # the position controller reads the estimates
            position = position.renamed(**dict(zip(("x_r", "v_r", "x_e", "v_e"), ESTIMATES)))
            analog = self.T is not None and self.integrator == "analog"
            for c in (False, True):
                modal[c].append(
                    observer_part(
                        self.observer,
                        T=None if analog else self.T,
                        x_E=self.x_E,
                        u=_PLANT_INPUT,
                        physical=analog,
                        contact=c,
                    )
                )
        others = [
            position,
            force_error_part(self.force_set_point, measured=self.measured_force),
            force_controller_part(self.k_f, self.x_d, k_i=self.k_i),
        ]
        if self.actuator_lag > 0:  # u is what the controller commands, u_a what is applied
            actuator = first_order_lag(
                self.actuator_lag, _PLANT_INPUT, "u_a", name="actuator", physical=True
            )
            modal = {c: [_reading(ps[0], _PLANT_INPUT, "u_a"), *ps[1:]] for c, ps in modal.items()}
            others.append(actuator)
        for part, on in self.extra:
            others = [_reading(p, on, part.outputs[0]) for p in others]
            modal = {c: [_reading(p, on, part.outputs[0]) for p in ps] for c, ps in modal.items()}
            others.append(part)
        return {c: (modal[c][0], others[0], *modal[c][1:], *others[1:]) for c in (False, True)}

    # -- the hybrid view -----------------------------------------------------------------------
    def position_origin(self) -> float:
        """Where the hybrid view measures positions from (m): the barrier ``x_E``, unless it is
        farther from the set point ``x_d`` than ``x_d`` is from 0; then ``x_d``.

        A barrier out of reach (``x_E = 1e12``) would otherwise cost the positions near the
        set point every digit: they are kept to rounding level of their own size instead. With
        an observer, always ``x_E``: its model's barrier term cancels only there.
        """
        return self._origin

    @functools.cached_property
    def _origin(self) -> float:
        return float(position_origins(self.x_E, self.x_d, observer=self.observer is not None))

    @functools.cached_property
    def _layout(self):
        """``(names, held, offsets, computer)``: the components of ``z`` in order (hardware
        states, controller states, held values, ``one``), the signals the hardware reads from
        the controller (held between samples) and which parts are the controller's."""
        parts = self.parts(contact=True)
        physical = [p for p in parts if p.physical]
        computer = [p for p in parts if not p.physical]
        from_computer = {s for p in computer for s in p.outputs}
        held = []
        if self.T is not None:
            for p in physical:
                held += [s for s in p.inputs if s in from_computer and s not in held]
        names = [s for p in physical + computer for s in p.states]
        offsets = [o for p in physical + computer for o in p.offsets]
        names += held + [_delayed(h, i) for h in held for i in range(1, self.delay + 1)] + [ONE]
        offsets += [0.0] * (len(names) - len(offsets))
        if len(set(names)) != len(names):
            raise ValueError(f"the loop's states must have distinct names; got {names}")
        computer_index = tuple(i for i, p in enumerate(parts) if not p.physical)
        return tuple(names), tuple(held), np.array(offsets), computer_index

    def _mode(self, contact: bool):
        """``(G, J, signal_rows)`` of one contact mode over ``z``, computed once per loop."""
        cache = self.__dict__.setdefault("_modes", {})
        if contact not in cache:
            cache[contact] = self._build_mode(bool(contact))
        return cache[contact]

    def _build_mode(self, contact: bool, parts=None, matrices=None):
        """``(G, J, signal_rows)`` of one contact mode; ``parts`` and ``matrices`` (see
        :func:`interconnect`) for the maps of N settings at once (leading axis N)."""
        names, held, _, computer_index = self._layout
        d = len(names)
        index = {n: i for i, n in enumerate(names)}
        eye = np.eye(d)
        hold = {h: f"held {h}" for h in held}  # the column of z the hardware reads
        columns = [hold.get(n, n) for n in names]
        parts = self.parts(contact=contact) if parts is None else parts
        reads = {id(p): hold for p in parts if p.physical} if hold else {}
        if self.delay:  # a controller part reading a held command (an observer reading u)
            for p in parts:  # reads the one applied over the coming sample, computed d earlier
                if not p.physical and any(h in p.inputs for h in held):
                    reads[id(p)] = {h: _delayed(h, 1) for h in held if h in p.inputs}
        reads = reads or None
        state_rows, signal_rows = interconnect(parts, columns, reads=reads, matrices=matrices)
        stepped = set()  # controller states run as forward-rectangle sums
        if self.T is not None and self.integrator == "forward":
            stepped = {s for i in computer_index for s in parts[i].states}
        lead = np.shape(signal_rows[ONE])[:-1]  # (N,) for N settings: rows (N, d)
        G = np.zeros((d, *lead, d))
        J = np.repeat(eye[:, None], lead[0], axis=1) if lead else eye.copy()
        for name, row in state_rows.items():
            if name in stepped:  # x[k+1] = x[k] + T dx/dt[k]
                J[index[name]] += self.T * row
            else:
                G[index[name]] = row
        for h in held:  # h <- h_delayed1 <- ... <- the value computed now
            chain = [h] + [_delayed(h, i) for i in range(1, self.delay + 1)]
            for now, later in zip(chain, chain[1:]):
                J[index[now]] = eye[index[later]]
            J[index[chain[-1]]] = signal_rows[h]
        if lead:  # the setting first
            G, J = G.transpose(1, 0, 2), J.transpose(1, 0, 2)
        return G, J, signal_rows

    @functools.cached_property
    def _hybrid(self) -> HybridLoop:
        names, _, offsets, _ = self._layout
        modes = [self._mode(c) for c in (False, True)]
        both = set(modes[0][2]) & set(modes[1][2])
        return HybridLoop(
            names=names,
            flow=tuple(m[0] for m in modes),
            jump=tuple(m[1] for m in modes),
            origin=float(self.position_origin()),
            period=float(self.T if self.T is not None else self.output_step),
            offsets=offsets,
            signals={k: (modes[0][2][k], modes[1][2][k]) for k in modes[1][2] if k in both},
            barrier=float(self.x_E - self.position_origin()),
        )

    def hybrid(self) -> HybridLoop:
        """The loop as the simulation steps it: flow and jump matrices per contact mode."""
        return self._hybrid

    def hybrid_maps(self, *, k_E, k_f, x_E, x_d, f_d) -> tuple:
        """The maps of :meth:`hybrid` for N loops that differ from this one only in ``k_E``,
        ``k_f``, ``x_E``, ``x_d`` and ``f_d`` (arrays of shape (N,), inside the validity
        envelope), computed together: each loop's the same numbers, to the last bit, as its own
        :meth:`hybrid` (the same products of the same parts' matrices, with a leading axis N).

        Returns
        -------
        flows, jumps : ndarray, shape (N, 2, d, d)
            ``HybridLoop.flow`` and ``HybridLoop.jump`` of each loop (free, contact).
        u_rows : ndarray, shape (N, 2, d)
            ``HybridLoop.signals["u"]`` of each loop.
        """
        if self.observer is not None:
            raise ValueError("hybrid_maps: a loop with an observer; build each loop instead")
        k_E, k_f, x_E, x_d, f_d = (np.asarray(v, dtype=float) for v in (k_E, k_f, x_E, x_d, f_d))
        N, d = len(k_E), len(self._layout[0])
        origins = position_origins(x_E, x_d)
        f_set = np.where(self.f_res > f_d, self.f_res, f_d)  # max(f_d, f_res), as Python's
        # the force parts for each distinct value (cached builders), the plant's all at once
        errors, of_error = np.unique(f_set, return_inverse=True)
        gains, of_gain = np.unique(np.stack([k_f, x_d], axis=1), axis=0, return_inverse=True)
        stacks = {
            "force error": _stacked_matrices(
                [force_error_part(f, measured=self.measured_force) for f in errors], of_error
            ),
            _FORCE_PART: _stacked_matrices(
                [force_controller_part(g, x, k_i=self.k_i) for g, x in gains], of_gain
            ),
        }
        flows, jumps, u_rows = np.empty((N, 2, d, d)), np.empty((N, 2, d, d)), np.empty((N, 2, d))
        for c in (False, True):
            parts = self.parts(contact=c)
            k = k_E if c else np.zeros(N)
            matrices = {0: plant_matrices(self.plant, k, x_E, origins)}
            matrices.update({i: stacks[p.name] for i, p in enumerate(parts) if p.name in stacks})
            # runs whose parts feed through the same inputs share the wiring (k_f = 0 does not)
            through = np.concatenate([M[3].any(axis=1) for M in matrices.values()], axis=1)
            _, wiring = np.unique(through, axis=0, return_inverse=True)
            for w in range(wiring.max() + 1):
                runs = np.flatnonzero(wiring.ravel() == w)
                group = {i: tuple(M[runs] for M in mats) for i, mats in matrices.items()}
                own = list(parts)
                for i, (A, B, C, D) in group.items():
                    own[i] = replace(parts[i], A=A[0], B=B[0], C=C[0], D=D[0])
                G, J, rows = self._build_mode(c, own, group)
                flows[runs, int(c)], jumps[runs, int(c)], u_rows[runs, int(c)] = G, J, rows["u"]
        return flows, jumps, u_rows

    # -- matrices for the analysis -------------------------------------------------------------
    @functools.cached_property
    def _kept(self) -> np.ndarray:
        """Indices of ``z`` kept in the analysis: all but the constant and the held values that
        no jump reads (with no delay the held command is overwritten at every sample)."""
        names, held, _, _ = self._layout
        J = self._mode(True)[1]
        return np.array(
            [i for i, n in enumerate(names) if n != ONE and not (n in held and not J[:, i].any())]
        )

    @property
    def held_signals(self) -> tuple:
        """The controller's outputs the hardware reads, held between samples (``("u",)`` for the
        report's loop; empty for a continuous-time controller)."""
        return self._layout[1]

    def state_names(self) -> tuple:
        """Names of the states of :meth:`closed_loop_matrix` and :meth:`sample_matrix`, in order."""
        names = self._layout[0]
        return tuple(names[i] for i in self._kept)

    def pole_matrices(self, flows: np.ndarray, jumps: np.ndarray) -> np.ndarray:
        """The matrices whose eigenvalues are the poles of many loops of this one's structure.

        For loops that differ from this one in their numbers only (``k_E``, ``k_f``, set points:
        :meth:`hybrid_maps`), given their flows and jumps in one contact mode, shape (N, d, d):
        each loop's :meth:`closed_loop_matrix` (``T=None``) or :meth:`sample_matrix`, batched,
        shape (N, k, k). The sample maps' exponentials are :func:`forcepos.linalg.expm_stack`'s
        on each balanced flow (equal to :meth:`sample_matrix` to rounding, not bit for bit).
        """
        flows, jumps = np.asarray(flows, dtype=float), np.asarray(jumps, dtype=float)
        keep = self._kept
        if self.T is None:
            return flows[:, keep][:, :, keep]
        G = flows[:, :-1, :-1] * self.T
        scales = np.stack([balance(g)[1] for g in G])
        E = expm_stack(G, scales)
        Jh = jumps[:, :-1, :-1]
        M = E + E @ (Jh - np.eye(Jh.shape[-1]))
        return M[:, keep][:, :, keep]

    def closed_loop_matrix(self, *, contact: bool = True) -> np.ndarray:
        """State matrix of the continuous-time loop in a contact mode (constant inputs left out).

        Only for ``T=None``; with ``contact=False`` (or ``k_E = 0``) the free-motion loop, whose
        eigenvalues are the designed poles.
        """
        if self.T is not None:
            raise ValueError("closed_loop_matrix is the continuous-time loop's: use T=None")
        keep = self._kept
        return self._mode(contact)[0][np.ix_(keep, keep)]

    def flow_matrix(self, *, contact: bool = True) -> np.ndarray:
        """The flow ``G`` of :meth:`hybrid` in one contact mode (``dz/dt = G z`` between samples,
        over all of ``z``), without building the other mode."""
        return self._mode(contact)[0]

    def sample_matrix(self, *, contact: bool = True) -> np.ndarray:
        """Sample-to-sample matrix of the sampled loop in one contact mode, before the jump.

        ``z[k+1] = expm(G T) J z[k]``, the constant inputs left out; its eigenvalues are the
        z-plane poles of the sampled loop.
        """
        if self.T is None:
            raise ValueError("sample_matrix is the sampled loop's: give a sampling period T")
        G, J, _ = self._mode(contact)
        return _after_jump(G, J, self.T, self._kept)

    @functools.cached_property
    def _in_g(self):
        """Contact flow and jump at ``g = 0`` and their change per unit ``g = k_f k_E``, the
        exponential when the flow does not depend on ``g`` (forward-rectangle controller)."""
        if self.T is None:
            raise ValueError("the sample-to-sample matrix is the sampled loop's: give T")
        if self.k_E == 0.0:
            raise ValueError("k_E = 0: no barrier, g = k_f k_E is 0 whatever k_f")
        G0, J0, _ = self.with_gain(0.0)._mode(True)
        G1, J1, _ = self.with_gain(1.0 / self.k_E)._mode(True)
        dG, dJ = G1 - G0, J1 - J0
        E = _homogeneous_flow(G0, self.T) if not np.any(dG) else None
        return G0, dG, J0, dJ, E

    def sample_matrix_at(self, g: float) -> np.ndarray:
        """The contact sample-to-sample matrix at ``g = k_f k_E`` (any ``g``, this loop otherwise).

        ``k_f`` enters the loop once, so the flow and the jump are affine in ``g``:
        ``M(g) = expm((G0 + g dG) T) (J0 + g dJ)``. With the forward-rectangle controller the
        flow does not depend on ``g`` and ``M(g) = M0 + g (M1 - M0)`` exactly; with an analog
        integrator ``g`` enters the exponential.
        """
        G0, dG, J0, dJ, E = self._in_g
        return _after_jump(G0 + g * dG, J0 + g * dJ, self.T, self._kept, E)

    def sample_matrices_in_g(self):
        """``(M0, M1)`` with the contact sample-to-sample matrix ``M(g) = M0 + g (M1 - M0)``.

        ``g = k_f k_E``. Exact for the forward-rectangle controller, where ``k_f`` enters only the
        jump, once (``M1 - M0`` then has rank one); an analog integrator puts ``g`` into the
        exponential, where ``M`` is not affine in ``g`` (ValueError).
        """
        if self.T is None or self._in_g[4] is None:
            raise ValueError("M(g) is affine in g only for the forward-rectangle sampled loop")
        return self.sample_matrix_at(0.0), self.sample_matrix_at(1.0)

    def sample_matrix_slope(self) -> np.ndarray:
        """``dM/dg`` of the forward-rectangle loop, formed directly as ``expm(G T) dJ`` (rank one).

        Not as the difference ``M1 - M0`` of :meth:`sample_matrices_in_g`, which keeps only the
        digits ``M0`` leaves it: ``M0 + g dM`` then stays accurate for large ``g`` (``g`` of 1e8
        at ``k_E = 1e10`` N/m), as :meth:`sample_matrix_at` is.
        """
        if self.T is None or self._in_g[4] is None:
            raise ValueError("M(g) is affine in g only for the forward-rectangle sampled loop")
        _, _, _, dJ, E = self._in_g
        keep = self._kept
        return (E @ dJ[:-1, :-1])[np.ix_(keep, keep)]

    # -- exact polynomials ---------------------------------------------------------------------
    @functools.cached_property
    def _polynomials(self) -> LoopPolynomials:
        return loop_polynomials(self)

    def polynomials(self) -> LoopPolynomials:
        """The exact polynomials of the continuous-time loop in contact (see :class:`LoopPolynomials`)."""
        return self._polynomials


def _stacked_matrices(parts, which) -> tuple:
    """``(A, B, C, D)`` of ``parts[which[r]]`` for each r, stacked (leading axis r)."""
    which = np.ravel(which)
    return tuple(np.stack([getattr(p, m) for p in parts])[which] for m in "ABCD")


def _homogeneous_flow(G: np.ndarray, T: float) -> np.ndarray:
    """:func:`flow_map` of ``G`` without its last state, the constant 1."""
    return flow_map(G[:-1, :-1], T)


def _after_jump(G, J, T, keep, E=None) -> np.ndarray:
    """The sample map ``expm(G T) J`` on the kept states (the constant 1 left out).

    Formed as ``E + E (J - I)``: a jump changes few rows, so each entry is the flow's plus one
    product (``Phi - Gamma k`` for the report's loop), rounded as a product and a sum.
    """
    if E is None:
        E = _homogeneous_flow(G, T)
    Jh = J[:-1, :-1]
    M = E + E @ (Jh - np.eye(len(Jh)))
    return M[np.ix_(keep, keep)]


def _delayed(signal: str, i: int) -> str:
    """Name of the value of ``signal`` computed ``i`` samples before it is applied."""
    return f"{signal}_delayed{i}"


def _reading(part: Part, old: str, new: str) -> Part:
    """``part`` reading ``new`` wherever it read ``old``."""
    return part.renamed(**{old: new}) if old in part.inputs else part


def flow_map(G: np.ndarray, T: float) -> np.ndarray:
    """``expm(G T)``: the exact flow of ``dz/dt = G z`` over ``T`` seconds.

    Computed on the active block only: the states that move (nonzero rows of ``G``) and the
    constant ones they read (held inputs), in their order; the other states keep their values.
    For the report's sampled loop this is the zero-order hold of the plant,
    ``expm([[A, B], [0, 0]] T)``, exactly as :meth:`forcepos.Plant.zoh` forms it.
    """
    G = np.asarray(G, dtype=float)
    return _flow_map(G.shape[0], G.tobytes(), float(T)).copy()


@functools.lru_cache(maxsize=64)
def _flow_map(d: int, G_bytes: bytes, T: float) -> np.ndarray:
    """:func:`flow_map` of the ``d x d`` matrix with these bytes, kept by the exact matrix and
    period: an explorer's move changes gains, which enter the jump, and rarely the flow."""
    G = np.frombuffer(G_bytes).reshape(d, d)
    E = np.eye(d)
    moving = np.flatnonzero(np.any(G != 0.0, axis=1))
    if moving.size:
        active = np.union1d(moving, np.flatnonzero(np.any(G[moving] != 0.0, axis=0)))
        E[np.ix_(active, active)] = expm(G[np.ix_(active, active)] * T)
    return E


# ----------------------------------------------------------------------------- polynomials
def loop_polynomials(loop: Loop) -> LoopPolynomials:
    """The exact polynomials of ``loop`` in contact, continuous time (see :class:`LoopPolynomials`).

    The loop is cut at the plant's input and at the command ``x_i``. The plant is taken in its
    physical two-mass form (eqs. 1-6): ``a_r X_r - n X_e = U``, ``-n X_r + a_e X_e = F``
    (:meth:`forcepos.Plant.polynomials`); each measured signal is ``l_r(s) X_r + l_e(s) X_e``,
    read off the plant part's output rows (a velocity is ``s`` times its position). The parts
    between the measurements and the plant's input (the position controller with ``x_i`` as an
    input, an observer, filters; then the hardware, e.g. an actuator) and the parts from the
    measurements to ``x_i`` (the force controller ``H``) are each reduced to transfer
    polynomials (:func:`transfer_polynomials`); Cramer's rule on the resulting 2x2 polynomial
    system gives every transfer function. Nothing is inverted numerically.

    A sampled loop's observer is taken in its continuous-time form (the polynomials are the
    continuous-time loop's). Without a barrier (``k_E = 0``) a measured force that does not
    vanish with it (the wrist sensor's, ``f_s = m_e d^2x_e/dt^2`` in free motion) keeps the
    force loop closed, and ``g = k_f k_E = 0`` does not parameterize it: ``P`` is then the
    loop's own characteristic polynomial at its ``k_f`` and ``N`` is zero.
    """
    if loop.T is not None and loop.observer is not None:
        loop = replace(loop, T=None, integrator="forward", delay=0)
    plant_p, *others = loop.parts(contact=True)
    upstream = _ancestors(others, _COMMAND, stop=set(plant_p.outputs))
    force = [p for p in others if any(p is q for q in upstream)]
    position = [p for p in others if not any(p is q for q in upstream)]
    side = position_side(loop.plant, loop.k_E, plant_p, position)
    pp, ell = side.plant, side.ell
    # H: measurements -> x_i, affine in k_f (k_f enters the force controller's feedthrough only)
    fmeas = tuple(s for s in plant_p.outputs if any(s in p.inputs for p in force))
    den_H, num_H0, num_H1 = _force_controller(tuple(force), fmeas)
    unit = _per_unit_k_E(loop.plant, loop.k_E, plant_p)
    closed_without_barrier = any(np.isnan(q).any() for s in fmeas for q in unit[s])
    if closed_without_barrier:  # k_E = 0, the wrist: k_f's own term goes into P
        num_H0 = [padd(a, loop.k_f * b) for a, b in zip(num_H0, num_H1)]
        unit = {s: (np.zeros(1), np.zeros(1)) for s in fmeas}
    h0_r, h0_e = _combine(num_H0, [ell[s] for s in fmeas])
    h1_r, h1_e = _combine(num_H1, [unit[s] for s in fmeas])
    # x_i = sum_j H_j y_j closes the loop: P_cl = P_pos den_H - N_a num_xi (h_r a_e + h_e n)
    P = psub(pmul(side.P, den_H), pmul(side.xi_path, padd(pmul(h0_r, pp.a_e), pmul(h0_e, pp.n))))
    N = -pmul(side.xi_path, padd(pmul(h1_r, pp.a_e), pmul(h1_e, pp.n)))
    m = side.lead
    return LoopPolynomials(
        P_position=strip(side.P) / m,
        go_num=strip(pmul(side.xi_path, pp.n)) / m,
        ge_num=strip(side.robot_row) / m,
        P=strip(P) / (m * den_H[0]),
        N=strip(N) / (m * den_H[0]),
    )


@dataclass(frozen=True, eq=False)
class PositionSide:
    """The position loop (force loop open) reduced to polynomials; see :func:`position_side`.

    ``P = base - feedback`` is its characteristic polynomial times ``lead``; ``xi_path`` the
    numerator of ``U/X_i`` (through the controller and the hardware); ``robot_base -
    robot_feedback`` the first row's ``X_r`` coefficient (``X_e/F`` is it over ``P``); ``ell``
    the measured signals as ``(l_r, l_e)``; ``plant`` the plant's polynomials. ``feedback``,
    ``xi_path`` and ``robot_feedback`` are linear in the controller's numerators, the rest is the
    plant's and the hardware's.
    """

    base: np.ndarray
    feedback: np.ndarray
    xi_path: np.ndarray
    robot_base: np.ndarray
    robot_feedback: np.ndarray
    lead: float
    ell: dict
    plant: object

    @property
    def P(self) -> np.ndarray:
        """The characteristic polynomial times ``lead``."""
        return psub(self.base, self.feedback)

    @property
    def robot_row(self) -> np.ndarray:
        """The first row's ``X_r`` coefficient: ``X_e/F = robot_row / P``."""
        return psub(self.robot_base, self.robot_feedback)


def position_side(plant, k_E: float, plant_p: Part, parts) -> PositionSide:
    """The position side of the loop: ``parts`` (controller and hardware) closed around the plant.

    ``parts`` compute the plant's input from its measured signals and the command ``x_i``. With
    the controller's ``U_cmd = sum_j R_j Y_j + R_xi X_i`` (``R = num_R / den_R``) and hardware
    ``U = (N_a/D_a) U_cmd``, the first row of the plant times ``D_a den_R`` reads
    ``(D_a den_R a_r - N_a c_r) X_r + (-D_a den_R n - N_a c_e) X_e = N_a num_xi X_i`` with
    ``c_r = sum_j num_R,j l_r,j`` (likewise ``c_e``), so that the characteristic polynomial is
    ``D_a den_R (a_r a_e - n^2) - N_a (c_r a_e + c_e n)`` (times ``m_r m_e``).

    A controller that is one part linear in its parameters (``Part.family``, e.g. the state
    feedback of eq. 9 in its gains) makes every numerator linear in them: the sides of the unit
    parameter vectors are computed once per plant and barrier and combined. The design
    (:func:`forcepos.design_position_controller`) matches coefficients on those same sides.
    """
    controller = [p for p in parts if not p.physical]
    hardware = tuple(p for p in parts if p.physical)
    if len(controller) == 1 and controller[0].family is not None:
        family, params = controller[0].family, np.asarray(controller[0].params)
        units = unit_sides(plant, k_E, plant_p, family, len(params), hardware)
        return combine_sides(units, params)
    return _position_side(plant, k_E, plant_p, controller, hardware)


@functools.lru_cache(maxsize=128)
def unit_sides(plant, k_E: float, plant_p: Part, family, n: int, hardware: tuple = ()) -> tuple:
    """:func:`position_side` of ``family(e_i)`` for each unit parameter vector ``e_i`` (cached)."""
    eye = np.eye(n)
    return tuple(_position_side(plant, k_E, plant_p, [family(e)], hardware) for e in eye)


@functools.lru_cache(maxsize=128)
def _stacked(units: tuple) -> dict:
    """The linear parts of the unit sides as matrices, one row per parameter (zero-padded)."""
    out = {}
    for name in ("feedback", "xi_path", "robot_feedback"):
        polys = [getattr(u, name) for u in units]
        width = max(len(q) for q in polys)
        out[name] = np.array([pad_to(q, width) for q in polys])
    return out


def combine_sides(units, params) -> PositionSide:
    """The side of ``family(params)`` from the sides of the unit parameter vectors."""
    stacked = _stacked(tuple(units))
    first = units[0]
    return PositionSide(
        base=first.base,
        feedback=strip(params @ stacked["feedback"]),
        xi_path=strip(params @ stacked["xi_path"]),
        robot_base=first.robot_base,
        robot_feedback=strip(params @ stacked["robot_feedback"]),
        lead=first.lead,
        ell=first.ell,
        plant=first.plant,
    )


def _position_side(plant, k_E, plant_p, controller, hardware) -> PositionSide:
    """:func:`position_side` by the reduction of the parts to transfer polynomials."""
    pp = plant.polynomials(k_E)
    ell = _output_polynomials(plant_p)
    plant_input = plant_p.inputs[0]
    cmd = plant_input
    if hardware:
        (cmd,) = {p.inputs[0] for p in hardware} - {s for p in hardware for s in p.outputs}
    N_a, D_a = _siso(list(hardware), cmd, plant_input)
    meas = [s for s in plant_p.outputs if any(s in p.inputs for p in controller)]
    den_R, num_R = _miso(controller, [*meas, _COMMAND], cmd)
    c_r, c_e = _combine(num_R[:-1], [ell[s] for s in meas])
    return PositionSide(
        base=pmul(D_a, pmul(den_R, pp.det)),
        feedback=pmul(N_a, padd(pmul(c_r, pp.a_e), pmul(c_e, pp.n))),
        xi_path=pmul(N_a, num_R[-1]),
        robot_base=pmul(D_a, pmul(den_R, pp.a_r)),
        robot_feedback=pmul(N_a, c_r),
        lead=plant.m_r * plant.m_e * float(D_a[0] * den_R[0]),
        ell=ell,
        plant=pp,
    )


@functools.lru_cache(maxsize=256)
def _output_polynomials(plant_p: Part) -> dict:
    """Each plant output as ``(l_r, l_e)``: ``y = l_r(s) X_r + l_e(s) X_e`` (positions and
    velocities of the two masses), from the output rows over ``x_r, v_r, x_e, v_e``."""
    return {
        name: (strip(np.array([row[1], row[0]])), strip(np.array([row[3], row[2]])))
        for name, row in zip(plant_p.outputs, plant_p.C)
    }


@functools.lru_cache(maxsize=256)
def _per_unit_k_E(plant, k_E: float, plant_p: Part) -> dict:
    """The measured signals' polynomials per unit ``k_E`` (the force loop's gain is ``k_f k_E``).

    Outputs proportional to the barrier stiffness (the tip force ``f_e``: zero at ``k_E = 0``)
    are read off the plant at unit stiffness, exactly; any other is divided by ``k_E``.
    """
    at = {k: _output_polynomials(plant_part(plant, k, contact=True)) for k in (0.0, 1.0)}
    ell = _output_polynomials(plant_p)
    out = {}
    for name, pair in ell.items():
        if all(not np.any(p) for p in at[0.0][name]):
            out[name] = at[1.0][name]
        elif k_E > 0:
            out[name] = tuple(p / k_E for p in pair)
        else:
            out[name] = tuple(np.full(1, np.nan) for _ in pair)
    return out


def _combine(nums, ells):
    """``(sum_j num_j l_r,j, sum_j num_j l_e,j)``."""
    c_r, c_e = np.zeros(1), np.zeros(1)
    for num, (l_r, l_e) in zip(nums, ells):
        c_r = padd(c_r, pmul(num, l_r))
        c_e = padd(c_e, pmul(num, l_e))
    return c_r, c_e


def _ancestors(parts, signal, stop) -> list:
    """The parts ``signal`` depends on (through their inputs), not looking past ``stop``."""
    defined = {s: p for p in parts for s in p.outputs}
    seen, todo = [], [signal]
    while todo:
        s = todo.pop()
        p = defined.get(s)
        if p is None or s in stop or any(p is q for q in seen):
            continue
        seen.append(p)
        todo += [w for w in p.inputs if w != ONE]
    return seen


@functools.lru_cache(maxsize=256)
def _force_controller(force: tuple, measured: tuple):
    """``(den_H, num_H0, num_H1)``: the force controller from the measured signals to ``x_i``,
    numerators ``num_H0 + k_f num_H1`` (``k_f`` enters the force controller's feedthrough only)."""
    den_H, num_H0 = _miso(_with_force_gain(force, 0.0), list(measured), _COMMAND)
    _, num_H1 = _miso(_with_force_gain(force, None), list(measured), _COMMAND)
    return den_H, num_H0, num_H1


def _with_force_gain(parts, k_f):
    """The force parts with the force controller's gain set to ``k_f``; ``None`` gives its
    derivative in ``k_f`` (the feedthrough on the force error 1, the rest of ``C``, ``D`` 0)."""
    out = []
    for p in parts:
        if p.name == _FORCE_PART:
            j = len(p.inputs) - 1  # the force error (the constant, x_d, comes first)
            D = np.zeros_like(p.D) if k_f is None else p.D.copy()
            D[0, j] = 1.0 if k_f is None else k_f
            p = replace(p, C=np.zeros_like(p.C) if k_f is None else p.C, D=D)
        out.append(p)
    return out


def _miso(parts, inputs, output):
    """Transfer polynomials of ``parts`` from the signals ``inputs`` to ``output``.

    Returns ``den`` and a list of numerators, one per input (constant inputs left out).
    """
    states = [s for p in parts for s in p.states]
    columns = [*states, *inputs, ONE]
    state_rows, rows = interconnect(parts, columns) if parts else ({}, None)
    n, m = len(states), len(inputs)
    if rows is None or output not in rows:
        if output in inputs:
            den = np.ones(1)
            return den, [np.ones(1) if s == output else np.zeros(1) for s in inputs]
        raise ValueError(f"no part defines {output!r}")
    A = np.array([state_rows[s][:n] for s in states]).reshape(n, n)
    B = np.array([state_rows[s][n : n + m] for s in states]).reshape(n, m)
    C = rows[output][:n].reshape(1, n)
    D = rows[output][n : n + m].reshape(1, m)
    den, num = transfer_polynomials(A, B, C, D)
    return den, [strip(num[0, j]) for j in range(m)]


def _siso(parts, signal, output):
    """``(num, den)`` of ``parts`` from ``signal`` to ``output``; ``(1, 1)`` with no parts."""
    if not parts:
        return np.ones(1), np.ones(1)
    den, (num,) = _miso(parts, [signal], output)
    return num, den

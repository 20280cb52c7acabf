"""The parts a closed loop is assembled from: linear blocks with named states, inputs and outputs."""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from ._checks import check_positive, check_real
from .plant import check_plant

__all__ = [
    "Part",
    "ONE",
    "PLANT_INPUT",
    "COMMAND",
    "FORCE_CONTROLLER",
    "N_GAINS",
    "plant_part",
    "plant_matrices",
    "position_part",
    "force_error_part",
    "force_controller_part",
    "first_order_lag",
    "pass_through",
    "observer_part",
    "ESTIMATES",
]

#: The constant signal 1: set points and the barrier location enter the loop as gains on it.
ONE = "one"

#: The signal the plant reads: the actuator force ``u`` (N).
PLANT_INPUT = "u"

#: The command into the position controller, ``x_i`` (m): what the force loop moves.
COMMAND = "x_i"

#: The name of the force controller's part, whose feedthrough on the force error is ``k_f``.
FORCE_CONTROLLER = "force controller"

#: Number of gains of the position controller of eq. (9) (and of closed-loop poles of the
#: report's position loop): one per plant state (``x_r, v_r, x_e, v_e``) plus the integral
#: state ``q``.
N_GAINS = 5

#: The signals an observer defines, the estimates of ``x_r, v_r, x_e, v_e`` (m, m/s): what the
#: position controller reads instead of the plant's states when the loop has an observer.
ESTIMATES = ("x_r_hat", "v_r_hat", "x_e_hat", "v_e_hat")


@dataclass(frozen=True, eq=False)
class Part:
    """A linear part of the loop: ``dx/dt = A x + B w``, ``y = C x + D w`` (continuous-time form).

    ``x`` are the part's own states, ``w`` the signals it reads and ``y`` the signals it
    defines, all named; the loop wires parts by these names (:class:`forcepos.loop.Loop`). The
    constant signal :data:`ONE` may be read by any part (set points, barrier location).

    Attributes
    ----------
    name : str
        What the part is, for messages (``"plant"``, ``"position controller"``, ...).
    states : tuple of str
        Names of the part's states (unique within a loop); may be empty (a static part).
    inputs : tuple of str
        Names of the signals the part reads.
    outputs : tuple of str
        Names of the signals the part defines (each signal is defined by one part).
    A, B, C, D : ndarray
        Shapes ``(n, n)``, ``(n, len(inputs))``, ``(len(outputs), n)``,
        ``(len(outputs), len(inputs))``.
    physical : bool
        ``True`` for hardware (the plant, an actuator): it evolves in continuous time whether the
        controller is continuous or sampled. ``False`` for a part of the controller, which a
        sampled implementation runs at the sample instants (see :class:`forcepos.loop.Loop`).
    offsets : tuple of float
        Per state, what to add to the state to get its absolute value (positions are stored
        relative to the loop's origin, the barrier ``x_E`` unless it is out of reach, so that
        large coordinates cost no digits); zeros by default.
    family, params : callable, tuple
        Optional: the part is ``family(params)``, with ``C`` and ``D`` linear in ``params`` and
        ``A``, ``B`` independent of them (the state feedback of eq. 9 in its gains). The exact
        polynomials then combine the parts of the unit parameter vectors, computed once.
    """

    name: str
    states: tuple
    inputs: tuple
    outputs: tuple
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    physical: bool = False
    offsets: tuple = ()
    family: object = None
    params: tuple = ()

    def __post_init__(self):
        n, m, p = len(self.states), len(self.inputs), len(self.outputs)
        for attr, shape in (("A", (n, n)), ("B", (n, m)), ("C", (p, n)), ("D", (p, m))):
            arr = np.array(getattr(self, attr), dtype=float).reshape(shape)
            arr.flags.writeable = False
            object.__setattr__(self, attr, arr)
        for attr in ("states", "inputs", "outputs"):
            value = getattr(self, attr)
            if type(value) is not tuple:
                object.__setattr__(self, attr, tuple(value))
        offsets = tuple(map(float, self.offsets)) if self.offsets else (0.0,) * n
        if len(offsets) != n:
            raise ValueError(f"{self.name}: offsets must have one entry per state ({n})")
        object.__setattr__(self, "offsets", offsets)
        # the inputs the outputs depend on directly (nonzero columns of D): the wiring order
        used = self.D.any(axis=0).tolist() if m else []
        object.__setattr__(self, "_through", tuple(s for s, u in zip(self.inputs, used) if u))

    @property
    def feedthrough(self) -> tuple:
        """The inputs the outputs depend on directly (nonzero columns of ``D``)."""
        return self._through

    def renamed(self, **signals) -> Part:
        """The same part with signals renamed (inputs and outputs), e.g. ``renamed(u="u_cmd")``.

        Parameters
        ----------
        **signals
            ``old=new`` signal names (inputs and outputs); signals not named keep theirs.
        """

        def rename(names):
            return tuple(signals.get(s, s) for s in names)

        return Part(
            self.name,
            self.states,
            rename(self.inputs),
            rename(self.outputs),
            self.A,
            self.B,
            self.C,
            self.D,
            self.physical,
            self.offsets,
            self.family,
            self.params,
        )


# ----------------------------------------------------------------------------- standard parts
def plant_part(
    plant, k_E: float, *, contact: bool, x_E: float = 0.0, u: str = "u", origin: float | None = None
) -> Part:
    """The plant of eqs. (1)-(6) in one contact mode, positions relative to ``origin`` (cached).

    States ``x_r, v_r, x_e, v_e`` hold ``x - origin`` for the positions (default
    ``origin = x_E``), so the barrier term ``D k_E x_E`` of eq. (5) cancels against ``A``'s
    position columns but for ``k_E (x_E - origin)``:
    ``d(x - o)/dt = A(sigma k_E) (x - o) + B u + sigma D k_E (x_E - o)`` with ``sigma = 1`` in
    contact (exactly ``B u`` for ``o = x_E``). Outputs: the absolute states
    ``x_r, v_r, x_e, v_e``; the contact force at the tip ``f_e = sigma k_E (x_e - x_E)`` (N); the
    force in the sensor ``f_s = k_s (x_r - x_e) + c_s (v_r - v_e)`` (N), what a wrist sensor
    measures.

    Parameters
    ----------
    plant : Plant
    k_E : float
        Barrier stiffness (N/m), >= 0.
    contact : bool
        The contact mode ``sigma`` (``x_e >= x_E``).
    x_E : float
        Barrier location (m).
    u : str
        Name of the input signal (the actuator force, N).
    origin : float, optional
        Where the position states are measured from (m); default ``x_E``.
    """
    check_plant(plant)
    k_E = check_real("k_E", k_E)
    x_E = check_real("x_E", x_E)
    origin = x_E if origin is None else check_real("origin", origin)
    return _plant_part(plant, k_E if contact else 0.0, x_E, str(u), origin)


@functools.lru_cache(maxsize=256)
def _plant_part(plant, k: float, x_E: float, u: str, origin: float) -> Part:
    A, B, C, D = (M[0] for M in plant_matrices(plant, (k,), (x_E,), (origin,)))
    return Part(
        name="plant",
        states=("x_r", "v_r", "x_e", "v_e"),
        inputs=(u, ONE),
        outputs=("x_r", "v_r", "x_e", "v_e", "f_e", "f_s"),
        A=A,
        B=B,
        C=C,
        D=D,
        physical=True,
        offsets=(origin, 0.0, origin, 0.0),
    )


def plant_matrices(plant, k, x_E, origin) -> tuple:
    """``(A, B, C, D)`` of :func:`plant_part` for N settings at once, shapes (N, 4, 4),
    (N, 4, 2), (N, 6, 4), (N, 6, 2): ``k`` the barrier stiffness acting (N/m; ``sigma k_E``),
    ``x_E`` the barrier location and ``origin`` where positions are measured from (m), arrays
    of shape (N,). Each setting's matrices are those of its own part, to the last bit.

    Parameters
    ----------
    plant : Plant
        The plant (eqs. 1-6).
    k : array_like, shape (N,)
        The barrier stiffness acting (N/m): ``k_E`` in contact, 0 in free motion.
    x_E : array_like, shape (N,)
        Barrier locations (m).
    origin : array_like, shape (N,)
        Where positions are measured from (m), :meth:`forcepos.Loop.position_origin`.
    """
    k, x_E, origin = (np.asarray(v, dtype=float) for v in (k, x_E, origin))
    N = len(k)
    A = plant.A(float(k[0]))[None] if N == 1 else plant.A(k)
    B = np.zeros((N, 4, 2))
    B[:, :, :1] = plant.B
    C = np.zeros((N, 6, 4))
    C[:, :4] = _EYE4
    C[:, 4, 2] = k  # f_e = sigma k_E (x_e - x_E)
    C[:, 5] = [plant.k_s, plant.c_s, -plant.k_s, -plant.c_s]  # f_s
    D = np.zeros((N, 6, 2))
    D[:, 0, 1] = origin  # absolute positions: x - origin, plus origin times the constant 1
    D[:, 2, 1] = origin
    away = origin != x_E  # the barrier's force beyond what A's position columns carry
    if away.any():
        B[away, 3, 1] = k[away] * (x_E[away] - origin[away]) / plant.m_e
        D[away, 4, 1] = -k[away] * (x_E[away] - origin[away])  # f_e = k (x_e - o) - k (x_E - o)
    return A, B, C, D


_EYE4 = np.eye(4)


def position_part(gains) -> Part:
    """The position controller of eq. (9): ``u = k5 q - k1 x_r - k2 v_r - k3 x_e - k4 v_e``.

    ``q`` (m s) is the integral of ``x_i - x_e`` (``dq/dt = x_i - x_e``): the report's
    ``k5 integral(x_i) dt - k5 z5`` with ``z5 = integral(x_e) dt`` (eq. 7), in one state. The
    measured states are the plant's ``x_r, v_r, x_e, v_e``; ``gains = [k1, ..., k5]``.

    Parameters
    ----------
    gains : array_like, shape (5,)
        ``[k1, k2, k3, k4, k5]`` of eq. (9) (N/m, N s/m, N/m, N s/m, N/(m s)).
    """
    k = np.asarray(gains, dtype=float)
    measured = ("x_r", "v_r", "x_e", "v_e")
    B = np.zeros((1, len(measured) + 1))
    B[0, measured.index("x_e")] = -1.0  # dq/dt = x_i - x_e
    B[0, -1] = 1.0
    return Part(
        name="position controller",
        states=("q",),
        inputs=(*measured, "x_i"),
        outputs=("u",),
        A=np.zeros((1, 1)),
        B=B,
        C=k[-1:].reshape(1, 1),
        D=np.concatenate([-k[:-1], [0.0]]).reshape(1, -1),
        family=position_part,
        params=tuple(float(g) for g in k),
    )


def force_error_part(f_d: float, *, measured: str = "f_e") -> Part:
    """The force error ``e_f = f_d - f_m`` (N) of the force loop; ``measured`` names ``f_m``.

    Parameters
    ----------
    f_d : float
        The force set point (N).
    measured : str
        The signal the loop measures: ``"f_e"`` (tip) or ``"f_s"`` (wrist).
    """
    return _force_error_part(check_real("f_d", f_d), str(measured))


@functools.lru_cache(maxsize=256)
def _force_error_part(f_d: float, measured: str) -> Part:
    return Part(
        name="force error",
        states=(),
        inputs=(ONE, measured),
        outputs=("e_f",),
        A=np.zeros((0, 0)),
        B=np.zeros((0, 2)),
        C=np.zeros((1, 0)),
        D=[[f_d, -1.0]],
    )


def force_controller_part(k_f: float, x_d: float, *, k_i: float = 0.0, error: str = "e_f") -> Part:
    """The force controller of Fig. 4, ``x_i = x_d + H(s) e_f``, ``H(s) = k_f + k_i/s``.

    With ``k_i = 0`` (the report's ``H = k_f``) the part is static; otherwise its state ``w``
    (N s) integrates the force error, ``dw/dt = e_f``. ``k_f`` enters only the feedthrough ``D``
    (the loop relies on this to separate the force-loop polynomial ``P + k_f k_E N``).

    Parameters
    ----------
    k_f : float
        Proportional force gain (m/N).
    x_d : float
        Desired position (m).
    k_i : float
        Integral force gain (m/(N s)).
    error : str
        Name of the force-error signal it reads.
    """
    k_f = check_real("k_f", k_f)
    k_i = check_real("k_i", k_i)
    x_d = check_real("x_d", x_d)
    return _force_controller_part(k_f, x_d, k_i, str(error))


@functools.lru_cache(maxsize=256)
def _force_controller_part(k_f: float, x_d: float, k_i: float, error: str) -> Part:
    states = ("w",) if k_i != 0.0 else ()
    n = len(states)
    return Part(
        name=FORCE_CONTROLLER,
        states=states,
        inputs=(ONE, error),
        outputs=("x_i",),
        A=np.zeros((n, n)),
        B=np.array([[0.0, 1.0]] * n).reshape(n, 2),
        C=np.full((1, n), k_i),
        D=[[x_d, k_f]],
    )


def first_order_lag(
    tau: float, signal: str, output: str, *, name: str = "lag", state: str = "", physical=False
) -> Part:
    """``output = signal / (tau s + 1)``: a first-order lag with time constant ``tau`` (s) > 0.

    For an actuator (``physical=True``) between the commanded and the applied force, or a filter
    in the controller. The state (named ``state``, default ``output``) is the lag's output.

    Parameters
    ----------
    tau : float
        Time constant (s), > 0.
    signal : str
        The signal it reads.
    output : str
        The signal it defines.
    name : str
        The part's name.
    state : str
        The state's name; default ``output``.
    physical : bool
        Hardware evolving in continuous time behind the hold (``True``, an actuator) or a part of
        the controller.
    """
    tau = check_positive("tau", tau, "s")
    return Part(
        name=name,
        states=(state or output,),
        inputs=(signal,),
        outputs=(output,),
        A=[[-1.0 / tau]],
        B=[[1.0 / tau]],
        C=[[1.0]],
        D=[[0.0]],
        physical=physical,
    )


def pass_through(
    signal: str, output: str, *, name: str = "pass-through", gain: float = 1.0
) -> Part:
    """``output = gain * signal``: a static part (e.g. a filter whose pole is infinitely fast).

    Parameters
    ----------
    signal : str
        The signal it reads.
    output : str
        The signal it defines.
    name : str
        The part's name.
    gain : float
        ``output / signal``.
    """
    gain = check_real("gain", gain)
    return Part(
        name=name,
        states=(),
        inputs=(signal,),
        outputs=(output,),
        A=np.zeros((0, 0)),
        B=np.zeros((0, 1)),
        C=np.zeros((1, 0)),
        D=[[gain]],
    )


def observer_part(
    observer,
    *,
    T: float | None = None,
    x_E: float = 0.0,
    u: str = "u",
    physical: bool = False,
    contact: bool = True,
) -> Part:
    """A full-order observer (:class:`forcepos.observer.Observer`) as a part of the loop.

    It reads the command ``u`` and the plant's ``x_r`` and ``x_e`` (the measured actuator
    position and sensor deflection ``x_r - x_e`` are an invertible map of them) and defines the
    estimates :data:`ESTIMATES`. Its states are the estimates relative to the barrier, as the
    plant's are (so the model in contact needs no constant term):
    ``d(x_hat - x_E)/dt = (A - L C)(x_hat - x_E) + B u + L S ([x_r, x_e] - x_E)``, ``S`` the map
    from the positions to ``y``.

    Parameters
    ----------
    observer : Observer
    T : float or None
        ``None``: the continuous-time observer (a continuous controller, or an analog observer
        inside a sampled loop). A period (s): the form a sampled loop runs, one sample per step
        as a forward-rectangle sum ``x[k+1] = x[k] + T (A_p x + B_p w)[k]``; for the observer's
        ``"exact"`` discretization the part's ``A_p = (Phi - L_d C - I)/T``,
        ``B_p = [Gamma, L_d S, ...]/T``, so that the step is the exact zero-order-hold observer;
        for ``"forward"`` it is the continuous one.
    x_E : float
        Barrier location (m), which the observer knows.
    u : str
        The command it reads.
    physical : bool
        True for an analog observer inside a sampled loop: it evolves in continuous time and
        reads the held command, as the hardware does.
    contact : bool
        The plant's contact mode (a switching observer's model follows it).
    """
    x_E = check_real("x_E", x_E)
    if T is not None:
        T = check_positive("T", T, "s")
    return _observer_part(observer, T, x_E, str(u), bool(physical), bool(contact))


@functools.lru_cache(maxsize=256)
def _observer_part(observer, T, x_E, u, physical, contact) -> Part:
    S = np.array([[1.0, 0.0], [1.0, -1.0]])  # y = S [x_r, x_e]: position, deflection
    C = observer.C  # = S P, P picking the positions
    L = observer.gain(T, contact)
    if T is None or observer.discretization == "forward":
        A, B = observer.A(contact) - L @ C, observer.B
    else:
        Phi, Gamma = observer.zoh(T, contact)
        A, B, L = (Phi - L @ C - np.eye(4)) / T, Gamma / T, L / T
    LS = L @ S
    return Part(
        name="observer",
        states=ESTIMATES,
        inputs=(u, "x_r", "x_e", ONE),
        outputs=ESTIMATES,
        A=A,
        B=np.hstack([B, LS, -x_E * LS.sum(axis=1, keepdims=True)]),
        C=np.eye(4),
        D=np.hstack([np.zeros((4, 3)), x_E * np.array([[1.0], [0.0], [1.0], [0.0]])]),
        physical=physical,
        offsets=(x_E, 0.0, x_E, 0.0),
    )

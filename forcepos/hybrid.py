"""The closed loop as the simulation steps it: a piecewise-affine hybrid system, a flow per contact mode and a jump at each sample instant."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["HybridLoop", "position_origins"]


def position_origins(x_E, x_d, *, observer: bool = False) -> np.ndarray:
    """The origin of :meth:`Loop.position_origin` (m) for arrays of barrier locations ``x_E``
    and set points ``x_d`` (m): ``x_E``, unless ``|x_E - x_d| > |x_d|`` (then ``x_d``); always
    ``x_E`` for a loop with an observer.

    Parameters
    ----------
    x_E : float or array_like
        Barrier locations (m).
    x_d : float or array_like
        Desired positions (m), of the shape of ``x_E``.
    observer : bool
        Whether the loops have an observer (then the origin is always ``x_E``).
    """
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
        """Position of component ``name`` in ``z``.

        Parameters
        ----------
        name : str
            A component of ``z`` (one of :attr:`names`).
        """
        return self.names.index(name)

"""State estimation: a full-order observer of the plant from the actuator position and the sensor deflection (the report assumes every state measured)."""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from ._checks import check_array_finite, check_choice, check_nonnegative, check_positive
from .envelope import check_envelope
from .linalg import place_yt, zoh
from .plant import check_plant

__all__ = [
    "Observer",
    "design_observer",
    "DISCRETIZATIONS",
    "MEASURED",
    "OBSERVER_RTOL",
]

#: How a sampled controller runs the observer: ``"exact"`` (default), the observer of the plant's
#: exact zero-order-hold model, ``x_hat[k+1] = Phi x_hat[k] + Gamma u[k] + L_d (y[k] - C x_hat[k])``
#: with ``eig(Phi - L_d C) = exp(p T)``; ``"forward"``, the continuous observer run as a
#: forward-rectangle sum like the controller's other states,
#: ``x_hat[k+1] = x_hat[k] + T (A x_hat + B u + L (y - C x_hat))[k]``.
DISCRETIZATIONS = ("exact", "forward")

#: What the observer measures: the actuator position ``x_r`` and the sensor deflection
#: ``x_r - x_e`` (m). The end-effector position follows from them; the velocities are estimated.
MEASURED = ("x_r", "x_r - x_e")

#: Relative tolerance (on ``max(1, |p|)``) to which the observer's error poles must land where
#: they were asked for; a placement further off is refused as ill-conditioned.
OBSERVER_RTOL = 1e-6

_N = 4  # plant states


@dataclass(frozen=True, eq=False)
class Observer:
    """A full-order (Luenberger) observer of the plant of eqs. (1)-(6).

    ``dx_hat/dt = A(k) x_hat + B u + L (y - C x_hat)``, ``y = [x_r, x_r - x_e]`` (positions
    relative to the barrier, whose location the observer knows; its stiffness ``k_E`` is the
    model's, which need not be the barrier's). The model is fixed (``k = k_E`` in both contact
    modes) or, with ``switching``, follows the contact the measurements show (``x_e >= x_E``:
    ``k = k_E``, else 0; ``x_e = x_r - (x_r - x_e)`` is measured), each mode with its own gain
    placing the same poles. The estimation error of a model that matches the plant's mode obeys
    ``de/dt = (A - L C) e`` whatever the controller does: the loop's poles are the controller's
    and the observer's (separation). Built by :func:`design_observer`; a loop uses it through
    ``Loop(..., observer=obs)`` (:func:`forcepos.parts.observer_part`).

    Attributes
    ----------
    plant : Plant
        The model's plant.
    poles : ndarray, shape (4,)
        The observer's error poles (1/s), s-plane; a sampled observer puts them at
        ``exp(p T)`` (``discretization="exact"``).
    k_E : float
        The barrier stiffness (N/m) of the observer's model: 0, the free-motion model; > 0, the
        model in contact. The model does not switch with the contact.
    switching : bool
        Whether the model follows the measured contact (else it is ``k_E`` in both modes).
    discretization : {"exact", "forward"}
        How a sampled controller runs it (:data:`DISCRETIZATIONS`).
    """

    plant: object
    poles: np.ndarray
    k_E: float = 0.0
    switching: bool = False
    discretization: str = "exact"
    _cache: dict = field(default_factory=dict, repr=False)

    def model_k_E(self, contact: bool = True) -> float:
        """The model's barrier stiffness (N/m) in a contact mode of the plant.

        Parameters
        ----------
        contact : bool
            The plant's contact mode: in contact with the barrier (``True``) or in free motion.
        """
        return self.k_E if (contact or not self.switching) else 0.0

    def A(self, contact: bool = True) -> np.ndarray:
        """The model's state matrix ``A(k)`` (eq. 1) in a contact mode, positions relative to the
        barrier.

        Parameters
        ----------
        contact : bool
            The plant's contact mode: in contact with the barrier (``True``) or in free motion.
        """
        return self.plant.A(self.model_k_E(contact))

    @property
    def L(self) -> np.ndarray:
        """The continuous-time gain on ``y - C x_hat`` of the model in contact, shape (4, 2)."""
        return self.gain(None, contact=True)

    @property
    def B(self) -> np.ndarray:
        """The model's input matrix ``B`` (eq. 1), shape (4, 1)."""
        return self.plant.B

    @property
    def C(self) -> np.ndarray:
        """``y = C x``: the actuator position and the sensor deflection, shape (2, 4)."""
        return _C

    def zoh(self, T: float, contact: bool = True):
        """``(Phi, Gamma)``: the model's exact zero-order hold over ``T`` (s) (eq. 1), cached.

        Parameters
        ----------
        T : float
            Sampling period (s), > 0.
        contact : bool
            The plant's contact mode: in contact with the barrier (``True``) or in free motion.
        """
        key = ("zoh", self.model_k_E(contact), float(T))
        if key not in self._cache:
            Phi, Gamma = _plant_zoh(self.plant, key[1], T)
            self._cache[key] = (Phi, Gamma)
        return self._cache[key]

    def gain(self, T: float | None = None, contact: bool = True) -> np.ndarray:
        """The gain on ``y - C x_hat`` in a contact mode of the plant, shape (4, 2).

        ``T=None`` or ``discretization="forward"``: the continuous-time ``L``,
        ``eig(A - L C) = poles``. Sampled and ``"exact"``: ``L_d`` with
        ``eig(Phi - L_d C) = exp(poles T)``, placed on the exact zero-order hold ``(Phi, Gamma)``
        of the model. Cached per model and ``T``.

        Parameters
        ----------
        T : float or None
            Sampling period (s) of a sampled observer; ``None`` for the continuous-time gain ``L``.
        contact : bool
            The plant's contact mode: in contact with the barrier (``True``) or in free motion.
        """
        k = self.model_k_E(contact)
        if T is None or self.discretization == "forward":
            T = None
        else:
            T = check_positive("T", T, "s")
        return _gain(self.plant, k, tuple(complex(p) for p in self.poles), T)

    def error_matrix(self, T: float | None = None, contact: bool = True) -> np.ndarray:
        """The estimation-error dynamics of a model that matches the plant, shape (4, 4).

        ``A - L C`` (continuous, ``de/dt``); sampled ``Phi - L_d C`` (``"exact"``) or
        ``I + T (A - L C)`` (``"forward"``), the map ``e[k] -> e[k+1]``. For ``"forward"`` that
        map holds only for a model whose flow over a sample is ``I + T A``; the real plant's is
        ``Phi``, so that observer's error is not autonomous.

        Parameters
        ----------
        T : float or None
            Sampling period (s); ``None`` for the continuous-time error dynamics ``A - L C``.
        contact : bool
            The plant's contact mode: in contact with the barrier (``True``) or in free motion.
        """
        L = self.gain(T, contact)
        if T is None:
            return self.A(contact) - L @ self.C
        T = check_positive("T", T, "s")
        if self.discretization == "forward":
            return np.eye(_N) + T * (self.A(contact) - L @ self.C)
        Phi, _ = self.zoh(T, contact)
        return Phi - L @ self.C

    def error_poles(self, T: float | None = None, contact: bool = True) -> np.ndarray:
        """Eigenvalues of :meth:`error_matrix`: the observer's poles (s-plane, or z-plane with T).

        Parameters
        ----------
        T : float or None
            Sampling period (s); ``None``: s-plane poles.
        contact : bool
            The plant's contact mode: in contact with the barrier (``True``) or in free motion.
        """
        return np.linalg.eigvals(self.error_matrix(T, contact))

    def in_mode(self, contact: bool) -> Observer:
        """The fixed-model observer this one is in a contact mode (itself if its model is fixed).

        A loop's analysis in one mode (a bound off the barrier, where ``k_E = 0``) uses it.

        Parameters
        ----------
        contact : bool
            The plant's contact mode: in contact with the barrier (``True``) or in free motion.
        """
        if not self.switching:
            return self
        return design_observer(
            self.plant,
            self.poles,
            k_E=self.model_k_E(contact),
            discretization=self.discretization,
        )

    def with_poles(self, poles) -> Observer:
        """The same model with other error poles.

        Parameters
        ----------
        poles : sequence of 4 numbers
            The new error poles (1/s), complex in conjugate pairs.
        """
        return design_observer(
            self.plant,
            poles,
            k_E=self.k_E,
            switching=self.switching,
            discretization=self.discretization,
        )

    def describe(self) -> str:
        """One line, e.g. ``observer poles -50, -60, -70, -80 1/s, model k_E = 0 (free motion)``."""
        poles = ", ".join(f"{p.real:.4g}" if p.imag == 0 else f"{p:.4g}" for p in self.poles)
        if self.switching:
            model = "switching with the measured contact"
        else:
            model = "free motion" if self.k_E == 0 else "in contact, fixed"
        return f"observer poles {poles} 1/s, model k_E = {self.k_E:,.0f} N/m ({model})"


@functools.lru_cache(maxsize=256)
def _gain(plant, k_E: float, poles: tuple, T) -> np.ndarray:
    """The observer gain of the model ``A(k_E)`` (continuous) or of its zero-order hold over
    ``T`` (cached by model and poles: a switching observer's free-motion gain is shared by
    every barrier stiffness)."""
    C = _C
    p = np.array(poles)
    if np.all(p.imag == 0):
        p = p.real
    if T is None:
        L = _place(plant.A(k_E), C, p, "poles")
    else:
        Phi, _ = _plant_zoh(plant, k_E, T)
        L = _place(Phi, C, np.exp(p * T), "exp(poles T)")
    L.flags.writeable = False
    return L


#: ``y = C x``: the actuator position and the sensor deflection.
_C = np.array([[1.0, 0.0, 0.0, 0.0], [1.0, 0.0, -1.0, 0.0]])
_C.flags.writeable = False


def _place(A, C, poles, what) -> np.ndarray:
    """``L`` with ``eig(A - L C) = poles``: Tits and Yang's robust placement on the dual, verified.

    One sweep of their iteration (scipy's ``place_poles(A.T, C.T, poles, method="YT",
    maxiter=1)``, as :func:`forcepos.linalg.place_yt` computes it without scipy's overhead:
    0.47 of its 2.2 ms, which an explorer's slider pays four times a move): the placement is
    exact after it, further sweeps only improve the eigenvectors' conditioning. The poles are
    checked on the matrix below.
    """
    try:
        K = place_yt(A.T, C.T, poles)
    except ValueError as err:
        raise ValueError(f"observer poles: cannot place {what} = {poles!r}: {err}") from None
    L = K.T
    got = np.linalg.eigvals(A - L @ C)
    for p in poles:
        miss = np.min(np.abs(got - p))
        if miss > OBSERVER_RTOL * max(1.0, abs(p)):
            raise ValueError(
                f"observer poles: {what} = {p:.6g} is placed only to within {miss:.3g} "
                f"(ill-conditioned; tolerance {OBSERVER_RTOL:g} relative)"
            )
    return L


def design_observer(
    plant,
    poles,
    *,
    k_E: float = 0.0,
    switching: bool = False,
    discretization: str = "exact",
) -> Observer:
    """A full-order observer of the plant for measured actuator position and sensor deflection.

    The gain ``L`` places ``eig(A(k_E) - L C)`` at ``poles`` (scipy's ``place_poles`` on the
    dual pair ``(A^T, C^T)``: two measurements, so a pole may be repeated at most twice), and
    the result is verified on the matrix (for a switching model, in each mode).

    Parameters
    ----------
    plant : Plant
        The plant the observer models (eqs. 1-6).
    poles : array_like, shape (4,)
        The error poles (1/s), real or in complex-conjugate pairs, in the left half-plane.
    k_E : float
        The barrier stiffness (N/m) of the observer's model: 0 (default), the free-motion model;
        the barrier's, the model in contact. The barrier's stiffness is not known exactly: a
        model that differs from the real barrier (or from the contact mode the plant is in)
        breaks the separation of the controller's and the observer's poles.
    switching : bool
        Let the model follow the contact the measurements show: ``k_E`` when ``x_e >= x_E``,
        the free-motion model otherwise (default False: the model is ``k_E`` in both modes).
    discretization : {"exact", "forward"}
        How a sampled controller runs it (:data:`DISCRETIZATIONS`; the default ``"exact"``).

    Returns
    -------
    Observer
    """
    check_plant(plant)
    poles = np.asarray(poles)
    if poles.dtype.kind not in "fcib" or poles.shape != (_N,):
        raise ValueError(f"poles must be {_N} numbers (1/s); got {poles!r}")
    poles = check_array_finite("poles", poles.real, shape=(_N,)) + 1j * check_array_finite(
        "poles", poles.imag, shape=(_N,)
    )
    if np.any(poles.real >= 0):
        raise ValueError(f"poles must lie in the left half-plane (Re p < 0, 1/s); got {poles!r}")
    if not np.allclose(np.sort_complex(poles), np.sort_complex(poles.conj()), rtol=1e-12, atol=0):
        raise ValueError(f"poles must be real or complex-conjugate pairs; got {poles!r}")
    if np.all(poles.imag == 0):
        poles = poles.real
    k_E = check_nonnegative("k_E", k_E, "N/m")
    discretization = check_choice("discretization", discretization, DISCRETIZATIONS)
    if not isinstance(switching, (bool, np.bool_)):
        raise ValueError(f"switching must be True or False; got {switching!r}")
    obs = Observer(plant, poles, k_E, bool(switching), discretization)
    for contact in (True, False):  # placed (and checked) now, in both modes
        obs.gain(None, contact)
    return obs


def _plant_zoh(plant, k_E: float, T: float):
    """``(Phi, Gamma)`` of the plant in one mode over ``T`` (s): :func:`forcepos.linalg.zoh` of
    ``[A(k_E) | B D]`` (the barrier's input beside the actuator's, held too), ``Gamma`` the
    actuator's column."""
    T = check_envelope("T", T)
    Phi, G = zoh(plant.A(k_E), np.hstack([plant.B, plant.D]), T)
    return Phi, G[:, :1]

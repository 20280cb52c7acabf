"""The one-dimensional manipulator: robot mass, compliant sensor, end effector and barrier (eqs. 1-8, 11-12)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ._checks import check_instance
from ._poly import pmul, psub
from .envelope import check_envelope
from .statespace import plant_statespace

__all__ = ["Plant", "PlantPolynomials", "Mode", "check_plant"]


class Mode(NamedTuple):
    """One mode of the plant: an eigenvalue and what it means physically.

    Attributes
    ----------
    eigenvalue : complex
        The eigenvalue (1/s); for a pair, the one with positive imaginary part.
    omega_n : float
        Natural frequency ``|eigenvalue|`` (rad/s).
    zeta : float
        Damping ratio ``-Re / |eigenvalue|`` (1 for real modes, 0 for the rigid-body mode).
    kind : str
        ``"rigid body"``, ``"real"`` or ``"oscillatory"``.
    """

    eigenvalue: complex
    """The eigenvalue (1/s); for a pair, the one with positive imaginary part."""
    omega_n: float
    """Natural frequency ``|eigenvalue|`` (rad/s)."""
    zeta: float
    """Damping ratio ``-Re / |eigenvalue|`` (1 for real modes, 0 for the rigid-body mode)."""
    kind: str
    """``"rigid body"``, ``"real"`` or ``"oscillatory"``."""

    def describe(self) -> str:
        """One line, e.g. ``oscillatory mode s = -3.11 +- 226.9j 1/s: omega_n = 226.9 rad/s,
        zeta = 0.0137``."""
        p = complex(self.eigenvalue)
        pole = f"{p.real:.4g} +- {abs(p.imag):.4g}j" if p.imag else f"{p.real:.4g}"
        return (
            f"{self.kind} mode s = {pole} 1/s: omega_n = {self.omega_n:.4g} rad/s, "
            f"zeta = {self.zeta:.3g}"
        )


class PlantPolynomials(NamedTuple):
    """Polynomials of the plant's transfer functions, highest power first (``numpy.polyval`` order).

    With ``det = a_r * a_e - n**2`` (which equals ``m_r * m_e * det(sI - A)``):
    ``X_r/U = a_e/det``, ``X_e/U = n/det`` and ``X_e/F = a_r/det`` for a force ``F`` on the end
    effector (the barrier's ``k_E x_E`` enters this way, eq. 5).

    Attributes
    ----------
    a_r : ndarray
        ``m_r s^2 + (c_r + c_s) s + k_s`` (N/m): the robot side of the coupled equations (eqs. 1-6).
    a_e : ndarray
        ``m_e s^2 + c_s s + k_s + k_E`` (N/m): the end-effector side, barrier included.
    n : ndarray
        ``c_s s + k_s`` (N/m): the sensor coupling.
    det : ndarray
        ``a_r a_e - n^2`` (N^2/m^2): ``m_r m_e`` times the characteristic polynomial of ``A``.
    """

    a_r: np.ndarray
    """``m_r s^2 + (c_r + c_s) s + k_s`` (N/m): the robot side of the coupled equations."""
    a_e: np.ndarray
    """``m_e s^2 + c_s s + k_s + k_E`` (N/m): the end-effector side, barrier included."""
    n: np.ndarray
    """``c_s s + k_s`` (N/m): the sensor coupling."""
    det: np.ndarray
    """``a_r a_e - n^2`` (N^2/m^2): ``m_r m_e`` times the characteristic polynomial of ``A``."""


@dataclass(frozen=True)
class Plant:
    """Physical parameters of the one-dimensional manipulator of Fig. 2, in SI units.

    The defaults are the report's values (section 5): ``m_r = 20 kg``, ``m_e = 2 kg``,
    ``c_r = 500 N s/m``, ``c_s = 5 N s/m``, ``k_s = 3000 N/m``.

    Parameters
    ----------
    m_r : float
        Robot plus actuator inertia (kg), > 0.
    m_e : float
        End effector plus force-sensor mass (kg), > 0.
    c_r : float
        Robot/actuator damping to ground (N s/m), >= 0.
    c_s : float
        Force-sensor damping (N s/m), >= 0.
    k_s : float
        Force-sensor stiffness (N/m), >= 0 (a controller can only be designed for ``k_s > 0``).

    Each parameter must lie in the validity envelope (:data:`forcepos.envelope.ENVELOPE`:
    masses 1e-3 to 1e4 kg, dampers 0 to 1e6 N s/m, ``k_s`` 0 or 1e-3 to 1e9 N/m); outside it
    a ``ValueError`` names the value, the range and why.

    Notes
    -----
    State ``x = [x_r, dx_r/dt, x_e, dx_e/dt]`` (m, m/s, m, m/s); input ``u`` (N); output
    ``y = x_e`` (eq. 2). In contact (``x_e >= x_E``) the barrier adds the force
    ``-k_E (x_e - x_E)`` on the end effector (eqs. 1, 5).
    """

    m_r: float = 20.0
    m_e: float = 2.0
    c_r: float = 500.0
    c_s: float = 5.0
    k_s: float = 3000.0

    def __post_init__(self):
        for name in ("m_r", "m_e", "c_r", "c_s", "k_s"):  # the validity envelope's ranges
            object.__setattr__(self, name, check_envelope(name, getattr(self, name)))

    # ----------------------------------------------------------------- state space, eqs. (1)-(6)
    def A(self, k_E=0.0) -> np.ndarray:
        """State matrix ``A`` of eq. (1) with barrier stiffness ``k_E`` (N/m) acting.

        ``A(0)`` is ``A_u`` (unconstrained motion, eq. 3); ``A(k_E)`` is ``A_c`` (eq. 5).

        Parameters
        ----------
        k_E : float or array_like of shape (N,)
            Barrier stiffness (N/m), inside the validity envelope.

        Returns
        -------
        ndarray, shape (4, 4), or (N, 4, 4) for N stiffnesses
            Only ``A[3, 2] = -(k_s + k_E)/m_e`` depends on ``k_E``; each matrix of a stack is
            the one of its own stiffness, to the last bit.
        """
        if np.ndim(k_E) == 1:
            k = np.asarray(k_E, dtype=float)
            if k.size:
                for value in (k.min(), k.max()):  # the envelope's ranges are intervals
                    check_envelope("k_E", float(value))
            A = np.broadcast_to(self.A(0.0), (len(k), 4, 4)).copy()
            A[:, 3, 2] = -(self.k_s + k) / self.m_e
            return A
        k_E = check_envelope("k_E", k_E)
        m_r, m_e, c_r, c_s, k_s = self.m_r, self.m_e, self.c_r, self.c_s, self.k_s
        return np.array(
            [
                [0.0, 1.0, 0.0, 0.0],
                [-k_s / m_r, -(c_r + c_s) / m_r, k_s / m_r, c_s / m_r],
                [0.0, 0.0, 0.0, 1.0],
                [k_s / m_e, c_s / m_e, -(k_s + k_E) / m_e, -c_s / m_e],
            ]
        )

    @property
    def A_u(self) -> np.ndarray:
        """State matrix of unconstrained motion ``A_u = A(0)``, eq. (3), shape (4, 4)."""
        return self.A(0.0)

    def A_c(self, k_E: float) -> np.ndarray:
        """State matrix of constrained motion ``A_c = A(k_E)``, eq. (5), shape (4, 4).

        Parameters
        ----------
        k_E : float
            Barrier stiffness (N/m) acting in contact, >= 0.
        """
        return self.A(k_E)

    @property
    def B(self) -> np.ndarray:
        """Input matrix ``B = [0, 1/m_r, 0, 0]^T`` of eq. (1), shape (4, 1), 1/kg."""
        return np.array([[0.0], [1.0 / self.m_r], [0.0], [0.0]])

    @property
    def C(self) -> np.ndarray:
        """Output matrix ``C^T = [0, 0, 1, 0]`` of eq. (2) (``y = C @ x = x_e``), shape (1, 4)."""
        return np.array([[0.0, 0.0, 1.0, 0.0]])

    @property
    def D(self) -> np.ndarray:
        """Barrier input matrix ``D = [0, 0, 0, 1/m_e]^T`` of eq. (1), shape (4, 1), 1/kg.

        In contact the barrier contributes ``D k_E x_E`` (eq. 5).
        """
        return np.array([[0.0], [0.0], [0.0], [1.0 / self.m_e]])

    def to_statespace(self, k_E: float = 0.0):
        """The plant in one contact mode as a labelled ``control.StateSpace`` (eqs. 1-6).

        States ``x_r, v_r, x_e, v_e`` (m, m/s); inputs the actuator force ``u`` (N) and the
        barrier location ``x_E`` (m, acting through ``D k_E x_E``, eq. 5); outputs the states,
        the contact force ``f_e`` (N) and the sensor force ``f_s`` (N). See
        :func:`forcepos.statespace.plant_statespace`.

        Parameters
        ----------
        k_E : float
            Barrier stiffness acting (N/m): the plant in contact with it, or 0 for free motion.

        Returns
        -------
        control.StateSpace
        """
        return plant_statespace(self, check_envelope("k_E", k_E))

    # ------------------------------------------------------------------ transfer polynomials
    def polynomials(self, k_E: float = 0.0) -> PlantPolynomials:
        """Exact transfer-function polynomials of the plant for barrier stiffness ``k_E`` (N/m).

        Built from the physical parameters (no matrix inversion), so the analysis keeps exact
        structural zeros, e.g. the constant term of ``s * det``.

        Parameters
        ----------
        k_E : float
            Barrier stiffness (N/m), >= 0, inside the validity envelope.

        Returns
        -------
        PlantPolynomials
            ``a_r``, ``a_e``, ``n`` and ``det``, highest power first.
        """
        k_E = check_envelope("k_E", k_E)
        a_r = np.array([self.m_r, self.c_r + self.c_s, self.k_s])
        a_e = np.array([self.m_e, self.c_s, self.k_s + k_E])
        n = np.array([self.c_s, self.k_s])
        det = psub(pmul(a_r, a_e), pmul(n, n))
        return PlantPolynomials(a_r, a_e, n, det)

    def eigenvalues(self, k_E: float = 0.0) -> np.ndarray:
        """Open-loop eigenvalues of ``A(k_E)`` (1/s), sorted by imaginary part then real part.

        Without the barrier one eigenvalue is 0 (the free rigid-body mode); the oscillatory pair
        is the end effector ringing on the sensor spring (and, in contact, on the barrier).

        Parameters
        ----------
        k_E : float
            Barrier stiffness (N/m), >= 0, inside the validity envelope.
        """
        eig = np.linalg.eigvals(self.A(k_E))
        return eig[np.lexsort((eig.real, eig.imag))]

    def modes(self, k_E: float = 0.0) -> list[Mode]:
        """The plant's modes for barrier stiffness ``k_E`` (N/m), slowest first.

        Free (``k_E = 0``): the rigid-body mode (eigenvalue 0), a real robot-damping mode and the
        end effector ringing on the sensor spring. In contact the rigid-body mode becomes a real
        mode and the ringing stiffens with the barrier, ``omega_n ~ sqrt((k_s + k_E)/m_e)``.

        Parameters
        ----------
        k_E : float
            Barrier stiffness (N/m), >= 0, inside the validity envelope.
        """
        out = []
        for e in self.eigenvalues(k_E):
            if e.imag < 0:
                continue
            w = abs(e)
            if w <= 1e-9 * max(1.0, self.k_s / self.m_e):
                out.append(Mode(0j, 0.0, 0.0, "rigid body"))
            else:
                out.append(
                    Mode(
                        complex(e),
                        float(w),
                        float(-e.real / w),
                        "oscillatory" if e.imag > 0 else "real",
                    )
                )
        return sorted(out, key=lambda m: m.omega_n)

    def natural_frequencies(self, k_E) -> np.ndarray:
        """Undamped natural frequencies (rad/s) of the plant's two modes for barrier stiffness ``k_E``.

        The two masses of Fig. 2 with the sensor spring ``k_s`` and the barrier ``k_E`` in contact
        (eqs. 1, 5, dampers removed): ``omega^2`` are the roots of ``det(K - omega^2 M) = 0`` with
        ``M = diag(m_r, m_e)`` and ``K = [[k_s, -k_s], [-k_s, k_s + k_E]]``, i.e.
        ``m_r m_e l^2 - (k_s m_e + (k_s + k_E) m_r) l + k_s k_E = 0``. The small root is formed as
        ``k_s k_E / (m_r m_e l_fast)`` so that it keeps its digits. Free motion (``k_E = 0``): the
        rigid-body mode at 0 and ``sqrt(k_s (1/m_r + 1/m_e))``; stiff barrier: ``~ sqrt(k_s/m_r)``
        and ``~ sqrt((k_s + k_E)/m_e)`` (the ``+-j226 1/s`` of the tables at ``k_E = 1e5``).
        :meth:`modes` gives the damped modes (eigenvalues of ``A``) instead.

        Parameters
        ----------
        k_E : float or array_like
            Barrier stiffness (N/m), >= 0.

        Returns
        -------
        ndarray, shape (2,) or (2, n)
            ``[slow, fast]`` natural frequencies (rad/s).
        """
        k = _stiffnesses(k_E)
        m_r, m_e, k_s = self.m_r, self.m_e, self.k_s
        b = k_s * m_e + (k_s + k) * m_r
        disc = np.maximum(b * b - 4.0 * m_r * m_e * k_s * k, 0.0)
        fast = (b + np.sqrt(disc)) / (2.0 * m_r * m_e)
        with np.errstate(divide="ignore", invalid="ignore"):
            slow = np.where(fast > 0, k_s * k / (m_r * m_e * fast), 0.0)
        return np.sqrt(np.stack([slow, fast]))

    def mode_magnitudes(self, k_E) -> np.ndarray:
        """The plant's three modes against the barrier stiffness, as the eigenvalues of ``A(k_E)`` give them.

        For every ``k_E > 0`` the plant has two real (overdamped) modes and one oscillatory
        mode (eqs. 1, 5): the robot's damping ``c_r`` overdamps the robot on the sensor spring,
        whose undamped frequency :meth:`natural_frequencies` gives (12.07 rad/s at
        ``k_E = 1e5``; the real modes there are -8.93 and -16.3 1/s). Returns ``|eigenvalue|``
        of the slow and the fast real mode and ``omega_n`` of the oscillatory one
        (:meth:`modes`); at ``k_E = 0`` the slow one is the rigid-body mode, 0.

        Parameters
        ----------
        k_E : float or array_like
            Barrier stiffness (N/m), >= 0.

        Returns
        -------
        ndarray, shape (3,) or (3, n)
            ``[slow real, fast real, oscillatory]`` (1/s).
        """
        k = _stiffnesses(k_E)
        out = np.array([[m.omega_n for m in self.modes(float(x))] for x in np.ravel(k)]).T
        return out.reshape((3, *k.shape))


def _stiffnesses(k_E) -> np.ndarray:
    """``k_E`` (N/m, a number or an array) as a float array, each finite and >= 0."""
    k = np.asarray(k_E, dtype=float)
    if not np.all(np.isfinite(k)) or np.any(k < 0):
        raise ValueError(f"k_E must be finite and >= 0 N/m; got {k_E!r}")
    return k


def check_plant(plant, name: str = "plant"):
    """``plant`` if it is a :class:`Plant`, else an :class:`~forcepos._checks.ArgumentTypeError`
    (a TypeError and a ValueError) naming the argument and what is accepted.

    Parameters
    ----------
    plant : object
        The value to check.
    name : str
        The argument's name, for the error message.
    """
    return check_instance(
        name,
        plant,
        Plant,
        "a forcepos.Plant (the two-mass model of eqs. 1-6: "
        "forcepos.Plant(m_r=..., m_e=..., c_r=..., c_s=..., k_s=...))",
    )

"""The result of a simulation: the run at its samples, its contact events and the exact state between samples."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._checks import check_integer
from ..analysis import SteadyState, Verdict, steady_state
from ..analysis.verdict import loop_verdict
from ..hybrid import HybridLoop
from .stepper import TAYLOR_ORDER, ModeTables

__all__ = [
    "ContactEvent",
    "SimulationResult",
    "DENSE_BYTES_PER_POINT",
    "DENSE_BUDGET",
    "SETTLE_WINDOW",
]

#: The window (s) at the end of a run over which :meth:`SimulationResult.bouncing_within`,
#: :attr:`forcepos.BatchResult.settled` and :attr:`forcepos.BatchResult.bouncing` are judged.
SETTLE_WINDOW = 1.0

#: Peak bytes per point of :meth:`SimulationResult.dense` (its times, positions, forces and
#: their merge with the contact instants; the states are computed in blocks).
DENSE_BYTES_PER_POINT = 64

#: The most memory :meth:`SimulationResult.dense` may take (bytes): 512 MiB, so that a run at
#: its largest (:data:`forcepos.simulation.run.MEMORY_BUDGET`) and its dense output fit in 2.5 GiB.
DENSE_BUDGET = 512 * 1024**2

_BLOCK = 1 << 15  # states between samples are computed this many at a time


@dataclass(frozen=True)
class ContactEvent:
    """A crossing of ``x_e = x_E``: ``kind`` is ``"make"`` (into contact) or ``"break"``.

    Attributes
    ----------
    time : float
        When the end effector crosses the barrier (s).
    kind : str
        ``"make"`` (into contact) or ``"break"`` (out of it).
    """

    time: float
    kind: str

    def describe(self) -> str:
        """One line, e.g. ``contact made at t = 0.0412345 s``."""
        what = {"make": "made", "break": "broken"}.get(self.kind, self.kind)
        return f"contact {what} at t = {self.time:.9g} s"


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """Result of :func:`simulate`.

    Attributes
    ----------
    t : ndarray, shape (n+1,)
        Sample instants ``k T`` (s); for ``T=None`` the output instants.
    x : ndarray, shape (n+1, 4)
        Plant state ``[x_r, v_r, x_e, v_e]`` at the samples (m, m/s).
    x_e : ndarray, shape (n+1,)
        End-effector position at the samples (m).
    f_e : ndarray, shape (n+1,)
        Contact force ``k_E max(0, x_e - x_E)`` at the samples (N).
    u : ndarray, shape (n+1,)
        Actuator force command (N): ``u[k]`` is held on ``[t[k], t[k+1])`` (computed at ``t[k]``,
        or ``d`` samples earlier with a delay of ``d``); ``u[n]`` is what the controller outputs
        at the last instant. With ``T=None`` the controller's output at the instants.
    q : ndarray, shape (n+1,)
        The controller's integral of ``x_i - x_e`` at the samples (m s), the value ``u[k]`` uses.
    states : ndarray, shape (n+1, d)
        Every state of the loop at the samples, before the controller acts (positions absolute);
        :attr:`state_names` names the columns (the plant's, the controller's, held values).
    contact_times : ndarray
        Every crossing of ``x_e = x_E`` (s), in order.
    contact_kinds : tuple of str
        ``"make"`` or ``"break"`` for each crossing.
    diverged : bool
        Whether the run was stopped because the state left :data:`DIVERGENCE_LIMIT`.
    message : str
        What happened, e.g. ``"completed: 5 s, 52 contact events"``, or when and why it stopped
        (``"diverged: ..."``; ``"stopped at ..."`` when the run reached the most contact events
        a run keeps in memory, :func:`forcepos.simulation.run.max_events`).
    k_E, k_f, x_E, x_d, f_d, T, integrator
        The setting simulated.
    controller : PositionController
    loop : Loop
        The loop simulated (:class:`forcepos.loop.Loop`), from which the verdict comes.
    """

    t: np.ndarray
    x: np.ndarray
    x_e: np.ndarray
    f_e: np.ndarray
    u: np.ndarray
    q: np.ndarray
    states: np.ndarray
    contact_times: np.ndarray
    contact_kinds: tuple
    diverged: bool
    message: str
    k_E: float
    k_f: float
    x_E: float
    x_d: float
    f_d: float
    T: float | None
    integrator: str
    controller: object = field(repr=False)
    loop: object = field(repr=False)
    _hybrid: HybridLoop = field(repr=False)
    _tables: ModeTables = field(repr=False)
    _seg_t: np.ndarray = field(repr=False)
    _seg_z: np.ndarray = field(repr=False)
    _seg_mode: np.ndarray = field(repr=False)

    @property
    def contacts(self) -> list[ContactEvent]:
        """The crossings as :class:`ContactEvent` objects."""
        return [ContactEvent(float(t), k) for t, k in zip(self.contact_times, self.contact_kinds)]

    @property
    def state_names(self) -> tuple:
        """Names of the columns of :attr:`states` (the loop's states, without the constant)."""
        return self._hybrid.names[:-1]

    def __repr__(self) -> str:
        sampling = "continuous" if self.T is None else f"T={self.T:g} s, {self.integrator}"
        return (
            f"SimulationResult({self.message}; {len(self.t)} samples; k_E={self.k_E:g} N/m, "
            f"k_f={self.k_f:g} m/N, x_E={self.x_E:g} m, x_d={self.x_d:g} m, f_d={self.f_d:g} N, "
            f"{sampling})"
        )

    @property
    def t_end(self) -> float:
        """Last instant simulated (s); earlier than requested if the run diverged."""
        return float(self.t[-1])

    def bouncing_within(self, window: float = SETTLE_WINDOW) -> bool:
        """Contact made and broken within the last ``window`` seconds of the run, or a run that
        diverged: :meth:`forcepos.BatchResult.bouncing_within`'s window test, for this run. A
        window test, not a classification (:func:`forcepos.classify` decides where a run goes).

        Parameters
        ----------
        window : float
            The last part of the run looked at (s); default :data:`SETTLE_WINDOW`.
        """
        if self.diverged:
            return True
        late = [
            k for t, k in zip(self.contact_times, self.contact_kinds) if t > self.t_end - window
        ]
        return "make" in late and "break" in late

    def describe(self) -> str:
        """One line, e.g. ``completed: 5 s at T = 10 ms, 52 contact events, final x_e =
        200.001 mm, f_e = 0.1 N``; a loop unstable in contact adds its growth rate (1/s).

        A run that diverged or was stopped gives no final values (they are not a rest state):
        it says when it stopped, and in which mode the loop was unstable and how fast.
        """
        how = "in continuous time" if self.T is None else f"at T = {self.T * 1e3:.3g} ms"
        events = f"{len(self.contact_times)} contact events"
        if self.diverged:
            contact = bool(self._seg_mode[-1])  # the mode the run was in when it stopped
            v = loop_verdict(self.loop if contact else self.loop.free_motion())
            mode = "in contact" if contact else "in free motion"
            return (
                f"diverged: stopped at t = {self.t_end:.6g} s ({how}) after {events}; {mode} "
                f"the loop is {v.message}"
            )
        if not self.message.startswith("completed"):  # stopped at the event cap
            return f"{self.message} ({how})"
        text = (
            f"completed: {self.t_end:g} s {how}, {events}, final x_e = "
            f"{self.x_e[-1] * 1e3:.9g} mm, f_e = {self.f_e[-1]:.4g} N"
        )
        v = self.verdict
        if not v.stable:
            text += f"; in contact the loop is {v.message}"
        return text

    def _z_at(self, t, component: int | None = None) -> np.ndarray:
        """Exact states at times ``t`` (all components, or just ``component`` of ``z``)."""
        raw = np.asarray(t)
        if raw.dtype == bool or raw.dtype.kind not in "iuf":
            raise ValueError(
                f"t must be a number or a 1-D array of times (s), real numbers; got {t!r}"
            )
        t = np.atleast_1d(raw.astype(float))
        if t.ndim != 1:
            raise ValueError(f"t must be a number or a 1-D array of times (s); got shape {t.shape}")
        if not np.all(np.isfinite(t)) or np.any((t < 0) | (t > self.t_end * (1 + 1e-12))):
            raise ValueError(
                f"t must lie within the simulated span [0, {self.t_end:g}] s; got values from "
                f"{np.min(t):g} to {np.max(t):g}"
            )
        width = self._seg_z.shape[1] if component is None else 1
        out = np.empty((len(t), width))
        for a in range(0, len(t), _BLOCK):
            out[a : a + _BLOCK] = self._z_block(t[a : a + _BLOCK], component)
        offsets = self._hybrid.offsets
        return out + (offsets if component is None else offsets[component])

    def _z_block(self, t, component):
        """:meth:`_z_at` for one block of times (relative positions)."""
        seg = np.clip(np.searchsorted(self._seg_t, t, side="right") - 1, 0, len(self._seg_t) - 1)
        tau = np.maximum(t - self._seg_t[seg], 0.0)
        tables = self._tables
        width = self._seg_z.shape[1] if component is None else 1
        out = np.empty((len(t), width))
        for s in range(len(tables.nsub)):
            sel = np.flatnonzero(self._seg_mode[seg] == s)
            if not len(sel):
                continue
            dt = float(tables.dts[s])
            i = np.minimum((tau[sel] / dt).astype(np.int64), int(tables.nsub[s]))
            delta = tau[sel] - i * dt
            # the state at the last grid point before t, from the binary table of e^{G 2^b dt}
            z_grid = self._seg_z[seg[sel]]
            for b, level in enumerate(tables.E[s]):
                bit = np.flatnonzero((i >> b) & 1)
                if len(bit):
                    z_grid[bit] = z_grid[bit] @ level.T
            # Taylor from the grid point, by Horner's rule in delta
            powers = tables.powers[s]
            if component is None:
                terms = np.einsum("kij,nj->nki", powers, z_grid)  # (n, K+1, d)
            else:
                terms = (z_grid @ powers[:, component, :].T)[:, :, None]  # (n, K+1, 1)
            acc = terms[:, -1, :]
            for k in range(TAYLOR_ORDER - 1, -1, -1):
                acc = acc * delta[:, None] + terms[:, k, :]
            out[sel] = acc
        return out

    def state_at(self, t) -> np.ndarray:
        """Exact plant state ``[x_r, v_r, x_e, v_e]`` at any times within the run, shape (len(t), 4).

        Between samples the state comes from the exact piecewise solution (matrix exponentials and
        the certified local polynomials), so bouncing inside a sample is resolved.

        Parameters
        ----------
        t : float or array_like
            Times (s) within the simulated span ``[0, t_end]``.
        """
        return self._z_at(t)[:, : self.x.shape[1]]

    def x_e_at(self, t) -> np.ndarray:
        """End-effector position (m) at any times within the run.

        Parameters
        ----------
        t : float or array_like
            Times (s) within the simulated span ``[0, t_end]``.
        """
        return self._z_at(t, component=self._hybrid.index("x_e"))[:, 0]

    def f_e_at(self, t) -> np.ndarray:
        """Contact force ``k_E max(0, x_e - x_E)`` (N) at any times within the run.

        Parameters
        ----------
        t : float or array_like
            Times (s) within the simulated span ``[0, t_end]``.
        """
        return self.k_E * np.maximum(self.x_e_at(t) - self.x_E, 0.0)

    def dense(self, points_per_sample: int | None = None):
        """A fine time grid with every contact instant included, for plots.

        Given ``points_per_sample``, refused (ValueError) when the points would take more than
        :data:`DENSE_BUDGET` (:data:`DENSE_BYTES_PER_POINT` each); by default the grid sizes
        itself from the run: 20 points per sample, fewer on a run too long for that budget
        (:meth:`dense_points_per_sample`), so that no caller meets a limit it did not set.

        Parameters
        ----------
        points_per_sample : int, optional
            Grid points per sample (per output step with ``T=None``), >= 1; default
            ``self.dense_points_per_sample(20)``.

        Returns
        -------
        t : ndarray
            Times (s): ``points_per_sample`` per sample plus the contact instants.
        x_e : ndarray
            End-effector position (m).
        f_e : ndarray
            Contact force (N).
        """
        if points_per_sample is None:
            points_per_sample = self.dense_points_per_sample(20)
        points_per_sample = check_integer("points_per_sample", points_per_sample, minimum=1)
        n = len(self.t) - 1
        points = n * points_per_sample + 1 + len(self.contact_times)
        if points * DENSE_BYTES_PER_POINT > DENSE_BUDGET:
            most = max(1, (DENSE_BUDGET // DENSE_BYTES_PER_POINT - len(self.contact_times)) // n)
            raise ValueError(
                f"points_per_sample = {points_per_sample} asks for {points:.3g} points over the "
                f"{n} samples of this run, more than fit in {DENSE_BUDGET / 2**20:g} MiB; at "
                f"most {most} per sample here (or x_e_at / f_e_at at chosen times)"
            )
        grid = np.linspace(0.0, self.t_end, n * points_per_sample + 1)
        t = np.union1d(grid, self.contact_times)
        x_e = self.x_e_at(t)
        return t, x_e, self.k_E * np.maximum(x_e - self.x_E, 0.0)

    def dense_points_per_sample(self, most: int = 20) -> int:
        """The most grid points per sample, up to ``most``, that :meth:`dense` can give this run
        within :data:`DENSE_BUDGET` (at least 1).

        Parameters
        ----------
        most : int
            The points per sample wanted (>= 1).
        """
        most = check_integer("most", most, minimum=1)
        n = max(1, len(self.t) - 1)
        fit = (DENSE_BUDGET // DENSE_BYTES_PER_POINT - 1 - len(self.contact_times)) // n
        return max(1, min(most, fit))

    @property
    def expected(self) -> SteadyState:
        """The steady state of eqs. (19)-(24) for this run's set points."""
        return steady_state(x_d=self.x_d, f_d=self.f_d, x_E=self.x_E, k_E=self.k_E, k_f=self.k_f)

    @property
    def verdict(self) -> Verdict:
        """Linear stability of the loop in permanent contact, as this run's controller samples it."""
        return loop_verdict(self.loop)

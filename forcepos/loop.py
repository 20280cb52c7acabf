"""The one closed loop: parts in; flow and jump maps, closed-loop and sample-to-sample matrices and exact polynomials out.

Every matrix, polynomial, bound and simulation of a closed loop in forcepos is derived here, from
one :class:`Loop`: the plant with its two contact modes and the parts around it
(:mod:`forcepos.parts`), wired by signal names, and how the controller is implemented::

    plant --x_r, v_r, x_e, v_e, f_e, f_s--> force error e_f = f_d - f_m --> force controller H
      ^         |                                                                | x_i
      |         +--x_r, x_e--> [observer] --x_hat--+                             v
      +--u-- [actuator parts] <--u-- position controller (eq. 9, state q) <-------+

The options beyond the report's loop (:data:`forcepos.options.LOOP_OPTIONS`): integral force action ``k_i``
(``H = k_f + k_i/s``, state ``w``), a residual force ``f_res`` (the force set point is
``max(f_d, f_res)``), the force sensor ``sensor`` (``f_m`` is the tip's ``f_e`` or the wrist's
``f_s``), an ``observer`` whose estimates the position controller reads instead of the plant's
states, an ``actuator_lag`` and a ``delay``.

The views derived from it:

- :meth:`Loop.hybrid`: the loop as the simulation steps it (:class:`~forcepos.hybrid.HybridLoop`), a flow matrix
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
``integrator="analog"`` lets them evolve in continuous time, as
an analog integrator inside the sampled loop, only the output being sampled and held.
``delay=d`` applies the command computed at ``t_k`` over ``[t_{k+d}, t_{k+d+1})``.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, fields, replace

import numpy as np

from . import statespace
from ._checks import check_instance, check_nonnegative, check_positive
from .analysis import equilibria, integral, locus, margins, response, robust, sensor, transfer
from .analysis.bounds import ForceGainBound, loop_gain_bound
from .analysis.verdict import Verdict, loop_verdict
from .controller import check_controller, complex_text
from .hybrid import HybridLoop, position_origins
from .linalg import balance, expm_stack, flow_map
from .observer import Observer
from .options import SENSOR_SIGNALS, check_delay, check_period, check_setting
from .parts import (
    ESTIMATES,
    FORCE_CONTROLLER,
    ONE,
    PLANT_INPUT,
    Part,
    first_order_lag,
    force_controller_part,
    force_error_part,
    observer_part,
    plant_matrices,
    plant_part,
)
from .reduction import LoopPolynomials, loop_polynomials
from .simulation.run import simulate_loop
from .wiring import interconnect

__all__ = ["Loop", "sample_maps_at"]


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
        How a sampled controller runs its states (:data:`forcepos.options.INTEGRATORS`).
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
        for name in ("k_E", "k_f", "x_E", "x_d", "f_d", "k_i", "actuator_lag", "f_res", "sensor"):
            set_(name, check_setting(name, getattr(self, name)))
        T, integrator = check_period(self.T, self.integrator)
        set_("T", T)
        set_("integrator", integrator)
        set_("delay", check_delay(self.delay, T))
        if self.observer is not None:
            check_instance(
                "observer",
                self.observer,
                Observer,
                "None or a forcepos.Observer (make one with forcepos.design_observer)",
            )
        if T is None:
            set_("output_step", check_positive("output_step", self.output_step, "s"))
        for item in self.extra:
            if not (isinstance(item, tuple) and len(item) == 2 and isinstance(item[0], Part)):
                raise ValueError(f"extra must hold (Part, signal) pairs; got {item!r}")

    def describe(self) -> str:
        """A few lines: the controller (its poles in 1/s, a discrete design's period), the
        barrier and the force loop (``k_E`` N/m, ``k_f`` m/N, ``k_f k_E``, set points in m and
        N), how the controller runs (``T`` in ms, integrator, delay) and the options set
        (:data:`forcepos.options.LOOP_OPTIONS`) and parts inserted."""
        ctl = self.controller
        poles = ", ".join(complex_text(p) for p in np.atleast_1d(ctl.poles))
        design = "" if ctl.T is None else f" (designed for T = {ctl.T * 1e3:.4g} ms)"
        lines = [
            f"loop: position controller with poles {poles} 1/s{design}",
            f"barrier k_E = {self.k_E:.6g} N/m at x_E = {self.x_E:.7g} m; force loop k_f = "
            f"{self.k_f:.6g} m/N (k_f k_E = {self.k_f * self.k_E:.6g}); x_d = {self.x_d:.7g} m, "
            f"f_d = {self.f_d:.6g} N",
        ]
        if self.T is None:
            lines.append(f"continuous-time controller (output every {self.output_step:g} s)")
        else:
            delay = f", delay {self.delay} sample{'s' if self.delay != 1 else ''}"
            lines.append(
                f"sampled controller, T = {self.T * 1e3:.4g} ms, {self.integrator} integrator"
                + (delay if self.delay else "")
            )
        options = []
        if self.k_i:
            options.append(f"k_i = {self.k_i:.6g} m/(N s)")
        if self.f_res:
            options.append(f"f_res = {self.f_res:.6g} N")
        if self.sensor != "tip":
            options.append(f"{self.sensor} sensor")
        if self.actuator_lag:
            options.append(f"actuator lag {self.actuator_lag * 1e3:.4g} ms")
        if self.observer is not None:
            options.append(self.observer.describe())
        options += [f"part {part.name!r} on {on}" for part, on in self.extra]
        lines.append("options: " + ("; ".join(options) if options else "none (the report's loop)"))
        return "\n".join(lines)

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
        return SENSOR_SIGNALS[self.sensor]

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

        Parameters
        ----------
        k_f : float
            The force-feedback gain of ``H = k_f`` (m/N), >= 0.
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

        Parameters
        ----------
        part : Part
            The part to insert (:class:`forcepos.parts.Part`); its first input must be ``on``.
        on : str
            The signal it is inserted on (one of :meth:`signal_names`).
        """
        check_instance("part", part, Part, "a forcepos.parts.Part")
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
        """The loop's parts in one contact mode, the plant first, wired by signal names.

        Parameters
        ----------
        contact : bool
            The contact mode: in permanent contact with the barrier (``True``) or in free motion
            (``False``).
        """
        return self._parts[bool(contact)]

    @functools.cached_property
    def _parts(self) -> dict:
        # per contact mode: the plant, and an observer whose model switches with the contact
        origin = self.position_origin()
        modal = {
            c: [
                plant_part(
                    self.plant, self.k_E, contact=c, x_E=self.x_E, u=PLANT_INPUT, origin=origin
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
                        u=PLANT_INPUT,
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
                self.actuator_lag, PLANT_INPUT, "u_a", name="actuator", physical=True
            )
            modal = {c: [_reading(ps[0], PLANT_INPUT, "u_a"), *ps[1:]] for c, ps in modal.items()}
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

        Parameters
        ----------
        k_E : array_like, shape (N,)
            Barrier stiffnesses (N/m).
        k_f : array_like, shape (N,)
            Force-feedback gains (m/N).
        x_E : array_like, shape (N,)
            Barrier locations (m).
        x_d : array_like, shape (N,)
            Desired positions (m).
        f_d : array_like, shape (N,)
            Desired contact forces (N).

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
            FORCE_CONTROLLER: _stacked_matrices(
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

    def state_indices(self) -> np.ndarray:
        """Where the states of :meth:`state_names` sit in the hybrid view's ``z``
        (:attr:`HybridLoop.names <forcepos.hybrid.HybridLoop.names>`)."""
        return self._kept.copy()

    def pole_matrices(self, flows: np.ndarray, jumps: np.ndarray) -> np.ndarray:
        """The matrices whose eigenvalues are the poles of many loops of this one's structure.

        For loops that differ from this one in their numbers only (``k_E``, ``k_f``, set points:
        :meth:`hybrid_maps`), given their flows and jumps in one contact mode, shape (N, d, d):
        each loop's :meth:`closed_loop_matrix` (``T=None``) or :meth:`sample_matrix`, batched,
        shape (N, k, k). The sample maps' exponentials are :func:`forcepos.linalg.expm_stack`'s
        on each balanced flow (equal to :meth:`sample_matrix` to rounding, not bit for bit).

        Parameters
        ----------
        flows : ndarray, shape (N, d, d)
            Each loop's flow in one contact mode (:meth:`hybrid_maps`' ``flows[:, mode]``).
        jumps : ndarray, shape (N, d, d)
            Each loop's jump in the same mode.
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

        Parameters
        ----------
        contact : bool
            The contact mode: in permanent contact with the barrier (``True``) or in free motion
            (``False``).
        """
        if self.T is not None:
            raise ValueError("closed_loop_matrix is the continuous-time loop's: use T=None")
        keep = self._kept
        return self._mode(contact)[0][np.ix_(keep, keep)]

    def flow_matrix(self, *, contact: bool = True) -> np.ndarray:
        """The flow ``G`` of :meth:`hybrid` in one contact mode (``dz/dt = G z`` between samples,
        over all of ``z``), without building the other mode.

        Parameters
        ----------
        contact : bool
            The contact mode: in permanent contact with the barrier (``True``) or in free motion
            (``False``).
        """
        return self._mode(contact)[0]

    def sample_matrix(self, *, contact: bool = True) -> np.ndarray:
        """Sample-to-sample matrix of the sampled loop in one contact mode, before the jump.

        ``z[k+1] = expm(G T) J z[k]``, the constant inputs left out; its eigenvalues are the
        z-plane poles of the sampled loop.

        Parameters
        ----------
        contact : bool
            The contact mode: in permanent contact with the barrier (``True``) or in free motion
            (``False``).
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

        Parameters
        ----------
        g : float
            The force-loop gain ``k_f k_E`` (dimensionless), any value.
        """
        G0, dG, J0, dJ, E = self._in_g
        return _after_jump(G0 + g * dG, J0 + g * dJ, self.T, self._kept, E)

    def terms_in_g(self) -> tuple:
        """``(G0, dG, J0, dJ)``: the contact flow and jump over the dynamic states (the
        constant 1 left out) at ``g = k_f k_E = 0`` and their change per unit ``g``, so that
        ``M(g)`` of :meth:`sample_matrix_at` is :func:`sample_maps_at` of these terms.

        Each loop's terms are affine in the position gains, so that the bounds of many designs
        (:func:`forcepos.designs.force_gain_bounds`) stack them.
        """
        G0, dG, J0, dJ, _ = self._in_g
        return G0[:-1, :-1], dG[:-1, :-1], J0[:-1, :-1], dJ[:-1, :-1]

    def sample_matrices_at(self, g) -> tuple:
        """``(M, dM)``: the contact sample-to-sample matrices at each ``g = k_f k_E`` and their
        derivative in ``g``, for a stack of gains (:func:`sample_maps_at` of
        :meth:`terms_in_g`; equal to :meth:`sample_matrix_at` to rounding).

        Parameters
        ----------
        g : array_like, shape (K,)
            The force-loop gains (dimensionless).

        Returns
        -------
        M, dM : ndarray, shape (K, k, k)
        """
        g = np.atleast_1d(np.asarray(g, dtype=float))
        terms = [np.broadcast_to(t, (len(g), *t.shape)) for t in self.terms_in_g()]
        return sample_maps_at(*terms, self.T, self._kept, g)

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
        """The exact polynomials of the continuous-time loop in contact (see
        :class:`~forcepos.reduction.LoopPolynomials`)."""
        return self._polynomials

    # -- other implementations of the same loop ------------------------------------------------
    def sampled(self, T: float, *, delay: int = 0, integrator: str = "forward") -> Loop:
        """The same loop with its controller sampled every ``T`` seconds.

        Parameters
        ----------
        T : float
            Sampling period (s).
        delay : int
            Whole samples between reading the plant and applying the command.
        integrator : {"forward", "analog"}
            How the sampled controller runs its states (:data:`forcepos.options.INTEGRATORS`).
        """
        return replace(self, T=T, delay=delay, integrator=integrator)

    def continuous(self) -> Loop:
        """The same loop with the continuous-time controller of the report's analysis
        (``T=None``, no delay)."""
        return replace(self, T=None, delay=0, integrator="forward")

    # -- the study's questions, asked of this loop ----------------------------------------------
    def poles(self) -> np.ndarray:
        """Poles of the loop in permanent contact at its ``k_f``: s-plane (1/s) with
        ``T=None``, z-plane (dimensionless) when sampled; sorted by real, then imaginary part."""
        return transfer.loop_poles(self)

    def position_poles(self) -> np.ndarray:
        """Poles of the position loop in contact with the force loop open, the poles of ``Go``
        (1/s, continuous time; eqs. 13-15, the tables of section 5); at ``k_E = 0`` the
        designed poles of ``Gp``."""
        return transfer.position_poles(self)

    def verdict(self) -> Verdict:
        """Stability of the loop in permanent contact at its own ``k_f``, for readouts
        (:class:`~forcepos.analysis.verdict.Verdict`)."""
        return loop_verdict(self)

    def gain_bound(self) -> ForceGainBound:
        """The exact stability bound in ``g = k_f k_E`` (the tables' "max k_f k_E"),
        continuous or sampled as the loop is (its own ``k_f`` is ignored); see
        :func:`forcepos.force_gain_bound` for the method."""
        return loop_gain_bound(self)

    def robust_gain_bound(
        self, k_E, *, phase_margin: float = 0.0, gain_margin: float = 1.0
    ) -> robust.RobustBound:
        """The largest ``k_f`` (m/N) stable for every barrier stiffness in ``k_E = (lo, hi)``
        N/m (and, when asked, keeping a phase and a gain margin on each), this loop otherwise
        (its own ``k_E`` and ``k_f`` are ignored); see
        :func:`forcepos.analysis.robust.loop_robust_bound`.

        Parameters
        ----------
        k_E : tuple of float
            ``(lo, hi)``, barrier stiffnesses (N/m), ``0 < lo <= hi``.
        phase_margin : float
            Degrees, ``0 <= phase_margin < 90``.
        gain_margin : float
            A factor >= 1 on the loop gain.
        """
        return robust.loop_robust_bound(
            self, k_E, phase_margin=phase_margin, gain_margin=gain_margin
        )

    def stable_region(self, k_E, *, points: int = 200) -> robust.StableRegion:
        """The stable ``k_f`` intervals (m/N) for ``points`` barrier stiffnesses log-spaced over
        ``k_E = (lo, hi)`` N/m (:func:`forcepos.analysis.robust.loop_stable_region`).

        Parameters
        ----------
        k_E : tuple of float
            ``(lo, hi)``, barrier stiffnesses (N/m), ``0 < lo <= hi``.
        points : int
            Number of barrier stiffnesses, >= 2.
        """
        return robust.loop_stable_region(self, k_E, points=points)

    def root_locus(
        self,
        g_max: float | None = None,
        *,
        rel_step: float = 0.03,
        max_points: int = 3000,
        bound: ForceGainBound | None = None,
    ):
        """The root locus in ``g = k_f k_E`` (Figs. 6, 7): s-plane, or z-plane when sampled.

        Parameters
        ----------
        g_max : float, optional
            Largest gain of the locus (default: 1.05 times the bound, or 1e4 when the bound is 0
            or infinite).
        rel_step : float
            Largest relative move of a root between consecutive gains.
        max_points : int
            Cap on the number of gains.
        bound : ForceGainBound, optional
            This loop's bound, if already computed.

        Returns
        -------
        RootLocus
        """
        return locus.loop_root_locus(
            self, g_max, rel_step=rel_step, max_points=max_points, bound=bound
        )

    def margins(self, *, bound: ForceGainBound | None = None):
        """Gain and phase margins of the force loop cut at ``k_f`` (continuous or sampled),
        :class:`~forcepos.analysis.margins.LoopMargins`; ``bound``: this loop's bound, if
        already computed.

        Parameters
        ----------
        bound : ForceGainBound, optional
            This loop's bound (:meth:`gain_bound`), if already computed.
        """
        return margins.loop_margins(self, bound=bound)

    def margin_gain_bound(self, *, phase_margin: float = 0.0, gain_margin: float = 1.0):
        """The largest ``k_f`` (m/N) that keeps a phase and a gain margin in contact, exactly
        (:func:`forcepos.analysis.margins.margin_gain_bound`; this loop's own ``k_f`` is
        ignored): :class:`~forcepos.analysis.margins.MarginBound`.

        Parameters
        ----------
        phase_margin : float
            The phase margin to keep (degrees), ``0 <= phase_margin < 90``.
        gain_margin : float
            The gain margin to keep: a finite factor >= 1 on the loop gain.
        """
        return margins.margin_gain_bound(self, phase_margin=phase_margin, gain_margin=gain_margin)

    def frequency_response(self, omega=None):
        """The open-loop frequency response ``k_f k_E G`` of the force loop on ``omega``
        (rad/s; default 1e-3 to 1e4 rad/s, or to ``pi/T``), with its margins
        (:class:`~forcepos.analysis.margins.FrequencyResponse`).

        Parameters
        ----------
        omega : array_like, optional
            Frequencies (rad/s); default 1e-3 to 1e4 rad/s, or to ``pi/T`` for a sampled loop
            (:func:`forcepos.analysis.margins.default_frequencies`).
        """
        return margins.loop_frequency_response(self, omega)

    def integral_bound(self):
        """The largest stable ``k_i`` of ``H = k_f + k_i/s`` at this loop's ``k_f``, exactly
        (:class:`~forcepos.analysis.integral.IntegralBound`; its ``k_i`` is ignored)."""
        return integral.loop_integral_bound(self)

    def integral_region(self, *, points: int = integral.REGION_POINTS, method: str = "curve"):
        """The exact stability region of ``H = k_f + k_i/s`` in the ``(k_f, k_i)`` plane
        (:class:`~forcepos.analysis.integral.IntegralRegion`; its ``k_f``, ``k_i`` ignored).

        Parameters
        ----------
        points : int
            Number of edge points (at least 16).
        method : {"curve", "bounds"}
            The edge from the D-decomposition curve (checked at its top), or from the bound
            at each of ``points`` values of ``k_f``.
        """
        return integral.loop_integral_region(self, points=points, method=method)

    def free_motion_bound(self):
        """The largest stable ``k_f`` off the barrier (the wrist sensor keeps the force loop
        closed in free motion), exactly (:class:`~forcepos.analysis.sensor.FreeMotionBound`)."""
        return sensor.loop_free_motion_bound(self)

    def contact_equilibrium(self):
        """Where the loop rests on the barrier, if it can (section IV: with ``k_i`` and
        ``f_res``), :class:`~forcepos.analysis.equilibria.Equilibrium`."""
        return equilibria.contact_equilibrium(self)

    def free_equilibrium(self, *, w: float = 0.0):
        """Where the loop rests off the barrier with the force integrator at ``w`` (N s),
        :class:`~forcepos.analysis.equilibria.Equilibrium`.

        Parameters
        ----------
        w : float
            The integral force state held (N s); ignored without integral action (``k_i = 0``).
        """
        return equilibria.free_equilibrium(self, w=w)

    def free_drift(self):
        """The drift a residual force causes in free space (section IV),
        :class:`~forcepos.analysis.equilibria.FreeDrift`."""
        return equilibria.free_drift(self)

    def step_performance(self):
        """The free-motion unit step of this loop's controller as it runs (no barrier,
        ``x_d = 1`` m from rest; its ``T``, ``delay``, ``integrator`` and parts kept): 2 %
        settling time, overshoot and peak ``|u|`` for the report's 0.202 m step, exact
        (:class:`~forcepos.analysis.response.StepPerformance`)."""
        return response.step_performance(response.step_loop(self))

    def step_response(self, t_end: float | None = None, *, n: int | None = None):
        """The free-motion unit step of this loop's controller as it runs, exact at its
        instants: ``(t, x_e)`` (s, m per m of ``x_d``).

        Parameters
        ----------
        t_end : float, optional
            Length (s); default 18 time constants of the slowest mode (at most 1000 s), or
            with ``n`` ``10 / min|Re p_i|``.
        n : int, optional
            ``n`` uniform instants (continuous-time controller only); default the solver's own
            grid (the samples and up to 64 points between them).
        """
        return response.step_response(response.step_loop(self), t_end, n=n)

    # -- transfer functions and python-control -------------------------------------------------
    def Gp(self):
        """``Gp(s) = Y/X_i`` in free motion, eq. (10), ``1/s`` cancelled (``Gp(0) = 1``
        exactly), as a ``control.TransferFunction``."""
        return transfer.go(self.free_motion())

    def Go(self):
        """``Go(s) = Y/X_i`` in contact with this loop's barrier, eq. (14) (``Go(0) = 1``
        exactly), as a ``control.TransferFunction``."""
        return transfer.go(self)

    def G_E(self):
        """``G_E(s) = Y/X_E`` in contact, eq. (15) (``G_E(0) = 0`` exactly), as a
        ``control.TransferFunction``."""
        return transfer.g_e(self)

    def Gl(self):
        """The barrier path ``Gl(s)`` of Fig. 4b, eq. (18) (``Go = Gp/(1 + Gl)``), as a
        ``control.TransferFunction``."""
        return transfer.gl(self)

    def to_statespace(self, inputs=None, outputs=None, *, contact: bool = True):
        """The closed loop in one contact mode as a labelled ``control.StateSpace``.

        Continuous (``T=None``): ``dx/dt = A x + B w``; sampled: ``x[k+1] = A x[k] + B w[k]``
        with ``dt=T``, ``x[k]`` the state at the sample instant before the controller acts.
        Positions are absolute (m). The poles are :meth:`poles` (``contact=True``).

        Parameters
        ----------
        inputs : sequence of str, optional
            From ``"x_d"`` (m), ``"f_d"`` (N; the force set point ``max(f_d, f_res)``) and
            ``"x_E"`` (m); default all three.
        outputs : sequence of str, optional
            Signals of the loop (:meth:`signal_names`, e.g. ``"x_e"``, ``"f_e"``, ``"u"``,
            ``"x_i"``) or its states; default ``("x_e", "f_e", "u")``.
        contact : bool
            The contact mode: in permanent contact (default) or in free motion.

        Returns
        -------
        control.StateSpace
            With ``states``, ``inputs`` and ``outputs`` named.
        """
        return statespace.loop_statespace(self, inputs=inputs, outputs=outputs, contact=contact)

    # -- simulation ----------------------------------------------------------------------------
    def simulate(self, t_end: float, *, x0=None, initial=None):
        """Simulate the loop exactly with unilateral contact (see :func:`forcepos.simulate`).

        Parameters
        ----------
        t_end : float
            Duration (s), a whole number of periods (or of ``output_step`` with ``T=None``).
        x0 : array_like, shape (4,), optional
            Initial plant state ``[x_r, v_r, x_e, v_e]`` (m, m/s); default at rest at 0.
        initial : mapping, optional
            Initial values of other states by name (e.g. ``{"q": 0.01}``).

        Returns
        -------
        SimulationResult
        """
        return simulate_loop(self, t_end=t_end, x0=x0, initial=initial)


def sample_maps_at(G0, dG, J0, dJ, T: float, keep, g) -> tuple:
    """``(M, dM/dg)`` of ``M(g) = expm((G0 + g dG) T) (J0 + g dJ)`` on the kept states, for
    stacks of loops each at its own ``g`` (the sample map of :meth:`Loop.sample_matrix_at`).

    The exponential and its Frechet derivative come from one exponential of the block matrix
    ``[[X, dX], [0, X]]`` (``X = (G0 + g dG) T``, ``dX = dG T``; Higham, *Functions of
    Matrices*, eq. 3.16), balanced by ``X``'s scale factors (:func:`forcepos.linalg.balance`)
    and exponentiated for the whole stack at once (:func:`forcepos.linalg.expm_stack`).

    Parameters
    ----------
    G0, dG, J0, dJ : ndarray, shape (N, d, d)
        Each loop's :meth:`Loop.terms_in_g` (flows in 1/s, jumps dimensionless).
    T : float
        Sampling period (s).
    keep : array of int
        The states kept (:meth:`Loop.state_indices`).
    g : ndarray, shape (N,)
        Each loop's gain ``k_f k_E`` (dimensionless).

    Returns
    -------
    M, dM : ndarray, shape (N, k, k)
    """
    g = np.asarray(g, dtype=float)
    n, d = len(g), G0.shape[-1]
    X = (G0 + g[:, None, None] * dG) * T
    block = np.zeros((n, 2 * d, 2 * d))
    block[:, :d, :d] = block[:, d:, d:] = X
    block[:, :d, d:] = dG * T
    scale = np.stack([balance(x)[1] for x in X]) if n else np.ones((0, d))
    F = expm_stack(block, np.concatenate([scale, scale], axis=1))
    E, L = F[:, :d, :d], F[:, :d, d:]
    J = J0 + g[:, None, None] * dJ
    M = E + E @ (J - np.eye(d))
    dM = L @ J + E @ dJ
    ix = np.ix_(np.arange(n), keep, keep)
    return M[ix], dM[ix]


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

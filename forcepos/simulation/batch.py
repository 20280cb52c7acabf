"""Many exact runs of the force loop at once, scenario parameters given as arrays, with per-run summaries (``forcepos.simulate_batch``)."""

from __future__ import annotations

import functools
import math
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import replace

import numpy as np

from .._checks import check_integer, check_real
from ..analysis import steady_force
from ..analysis.verdict import loop_verdict, rate_text
from ..linalg import balance
from ..options import (
    CHOICES,
    SCENARIO,
    check_loop,
    check_loop_options,
    check_plant_state,
    check_settings,
)
from . import jit, kernel
from .family import family_of_loops, loop_family
from .result import SETTLE_WINDOW, SimulationResult
from .run import (
    DIVERGENCE_LIMIT,
    MEMORY_BUDGET,
    assemble,
    bytes_per_sample,
    check_duration,
    initial_states,
    max_events,
)
from .stepper import (
    BLOCK,
    CHUNK,
    GRID,
    Stepper,
    build_tables,
    rounding_tolerance,
    run_output,
    substeps,
)

__all__ = ["simulate_batch_loop", "check_batch", "max_batch_runs", "BatchResult"]

_SLICE_BYTES = 32 * 1024**2  # tables built at once for the runs of one slice
_SLICE_RUNS = 256  # most runs in one slice


def simulate_batch_loop(
    template,
    *,
    k_E,
    k_f,
    x_E,
    x_d,
    f_d,
    t_end: float,
    x0=None,
    workers: int | None = None,
    **options,
) -> BatchResult:
    """:func:`forcepos.simulate_batch` of the loops that differ from ``template`` in the given
    parameters: run ``i`` is ``replace(template, k_E=k_E[i], ..., **options_i)`` simulated for
    ``t_end`` seconds (see :func:`forcepos.simulate_batch` for the method and the arguments).

    Parameters
    ----------
    template : Loop
        The controller, its implementation (``T``, ``integrator``, ``output_step``) and the
        options every run shares.
    k_E, k_f, x_E, x_d, f_d : float or array_like, shape (N,)
        Barrier stiffness (N/m), force gain (m/N), barrier location (m), desired position (m)
        and desired force (N), one value or one per run.
    t_end : float
        Duration (s), a whole number of periods.
    x0 : array_like, shape (4,) or (N, 4), optional
        Initial plant state(s).
    workers : int, optional
        Threads stepping the runs.
    **options
        Loop options (:data:`forcepos.options.LOOP_OPTIONS`), one value or one per run.

    Returns
    -------
    BatchResult
    """
    plan = check_batch(
        template, t_end=t_end, x0=x0, k_E=k_E, k_f=k_f, x_E=x_E, x_d=x_d, f_d=f_d, **options
    )
    template, columns, N, x0, first, n = plan
    workers = (
        min(4, os.cpu_count() or 1)
        if workers is None
        else check_integer("workers", workers, minimum=1)
    )
    option_names = [name for name in columns if name not in SCENARIO]
    varying = [name for name in option_names if np.any(columns[name] != columns[name][0])]
    fixed = {name: float(columns[name][0]) for name in option_names if name not in varying}
    runs = _RunLoops(functools.partial(_run_loop, template), columns, N)
    names = first.hybrid().names
    d = len(names)
    period = first.hybrid().period
    runs.built[0] = first
    make_loop = runs.make
    need = N * (n + 1) * bytes_per_sample(d)
    if need > MEMORY_BUDGET:
        most = max_batch_runs(n, d)
        raise ValueError(
            f"{N} runs of {n} samples need about {need / 2**30:.3g} GiB, more than "
            f"{MEMORY_BUDGET / 2**30:g} GiB; at most {most} runs of this length per batch "
            "(split the parameters into chunks)"
        )
    if varying:  # options that change from run to run: each run's own loop
        for i in range(N):
            if runs[i].hybrid().names != names:
                raise ValueError(
                    f"every run must have the same states; run 0 has {names[:-1]}, run {i} "
                    f"has {runs[i].hybrid().names[:-1]}: simulate runs with different parts "
                    "in separate batches"
                )
        family = family_of_loops([runs[i] for i in range(N)])
    else:  # the maps are multilinear in the scenario's parameters: from a few loops
        family = loop_family(
            first,
            lambda setting: make_loop({**setting, **fixed}),
            {name: columns[name] for name in SCENARIO},
        )
        runs.built.update(family.loops)
    many = jit.compiled_many()
    cap = max_events(d)
    flows, jumps = family.flows, family.jumps
    if x0 is None:
        x0 = np.zeros((N, 4))
    elif x0.ndim == 1:
        x0 = np.broadcast_to(x0, (N, 4))
    set_points = np.maximum(columns["f_d"], columns["f_res"]) if "f_res" in columns else None
    starts, modes, scales = initial_states(
        names,
        family.offsets,
        family.barriers,
        x0,
        x_E=columns["x_E"],
        x_d=columns["x_d"],
        k_f=columns["k_f"],
        f_set=columns["f_d"] if set_points is None else set_points,
        observer=first.observer is not None,
    )
    hvecs = np.zeros((N, d))
    hvecs[:, names.index("x_e")] = 1.0
    hvecs[:, -1] = -family.barriers  # the switching row of each run (stepper.switching_row)
    h_tols = rounding_tolerance(scales)
    i_h, i_xr = names.index("x_e"), names.index("x_r")
    known: dict = {}  # balancing of equal flows (the free mode's is often every run's)

    def balanced_flow(G):
        key = G.tobytes()
        if key not in known:
            known[key] = balance(G)
        return known[key]

    balanced = [[balanced_flow(G) for G in run] for run in flows]
    outputs: list = [None] * N
    samples = (np.empty((N, n + 1, d)), np.empty((N, n + 1, d)))  # every run's pre, post

    def run_group(group):
        tables = build_tables(
            flows[group],
            jumps[group],
            period,
            hvecs[group],
            i_h,
            h_tols[group],
            [balanced[i] for i in group],
        )
        R = len(group)
        smode = np.empty((R, n + 1), dtype=np.int8)
        info = np.zeros((R, 4), dtype=np.int64)
        args = (
            starts[group],
            modes[group],
            n,
            DIVERGENCE_LIMIT * scales[group],
            family.barriers[group],
            hvecs[group],
            i_h,
            i_xr,
            h_tols[group],
            float(period),
            *tables.arguments(),
            cap,
            samples[0],  # each run's states go straight to its rows
            samples[1],
            smode,
            info,
            group,
        )
        ev_t, ev_s, ev_z = (many or kernel.run_many)(*args)
        at = 0
        for r, i in enumerate(group):
            n_done, status, mode, m = (int(v) for v in info[r])
            events = (ev_t[at : at + m], ev_s[at : at + m], ev_z[at : at + m])
            at += m
            outputs[i] = run_output(
                samples[0][i], samples[1][i], smode[r], n_done, status, mode, events, period
            )
            if n_done < n:  # after its last sample, a run has none
                samples[0][i, n_done + 1 :] = np.nan
                samples[1][i, n_done + 1 :] = np.nan

    # Runs share one call that builds their tables and one call of the compiled kernel (a run's
    # numbers do not depend on the others), on worker threads (the compiled kernel releases the
    # GIL): slices of runs in the order of their sub-steps (the tables are as long as a slice's
    # longest run), a few per thread, within the memory budget of one slice.
    keys = [tuple(substeps(b, period) for b in balanced[i]) for i in range(N)]
    order = sorted(range(N), key=lambda i: keys[i])
    slices = []
    a = 0
    while a < N:
        most = max(keys[order[min(N, a + _SLICE_RUNS) - 1]])  # the longest run of a full slice
        per_run = 8 * d * (4 * min(most, CHUNK) + 2 * (BLOCK + GRID + 40) * d)
        size = max(1, min(_SLICE_BYTES // per_run, _SLICE_RUNS, -(-N // (4 * workers))))
        group = order[a : a + size]
        slices.append((sum(sum(keys[i]) for i in group), np.array(group, dtype=np.int64)))
        a += size
    # the costliest first (sub-steps times runs), so that the threads finish together
    slices = [group for _, group in sorted(slices, key=lambda item: -item[0])]
    if workers > 1 and len(slices) > 1:
        with ThreadPoolExecutor(max_workers=workers) as pool:
            for future in [pool.submit(run_group, group) for group in slices]:
                future.result()
    else:
        for group in slices:
            run_group(group)
    return BatchResult(
        loops=runs,
        parameters={name: col.copy() for name, col in columns.items()},
        outputs=outputs,
        scales=scales,
        n=n,
        period=period,
        family=family,
        samples=samples,
    )


def _run_loop(template, setting: dict):
    """The loop of one run: ``template`` with its values (``delay`` as a whole number)."""
    if "delay" in setting:
        setting = {**setting, "delay": int(setting["delay"])}
    return replace(template, **setting)


def check_batch(template, *, t_end, x0=None, **values) -> tuple:
    """Every argument of :func:`simulate_batch_loop` checked before any run is stepped, as the
    runs would check them (one rule, :func:`forcepos.options.check_settings`: the validity
    envelope on every value of every run, bools and strings refused in arrays, whole numbers
    of samples for ``delay``, ``sensor`` and ``observer`` one value for the batch; ``x0``
    inside the envelope; ``t_end`` a whole number of periods inside the envelope and within
    a run's memory; every run with the same states).

    Parameters
    ----------
    template : Loop
        The loop every run shares but for ``values``.
    t_end : float
        Duration (s) of every run.
    x0 : array_like, shape (4,) or (N, 4), optional
        Initial plant state(s) (m, m/s).
    **values
        ``k_E``, ``k_f``, ``x_E``, ``x_d``, ``f_d`` and loop options
        (:data:`forcepos.options.LOOP_OPTIONS`): one value, or one per run.

    Returns
    -------
    tuple
        ``(template, columns, N, x0, first, n)``: the template with the choices set, every
        numeric value as a float array of shape (N,), the number of runs, ``x0`` as a float
        array (or None), run 0's loop and the samples of each run.
    """
    template = check_loop(template)
    check_loop_options({k: v for k, v in values.items() if k not in SCENARIO})
    choices = {k: check_settings(k, values.pop(k)) for k in CHOICES if k in values}
    if choices:
        template = replace(template, **choices)
    columns, N = _broadcast(values)
    if x0 is not None:
        x0 = check_plant_state("x0", x0, shape=(N, 4) if np.ndim(x0) == 2 else (4,))
    first = _run_loop(template, {k: float(c[0]) for k, c in columns.items()})
    # the options that add states: every run must have the same (one structure per batch)
    structure = {
        name: columns[name] if name == "delay" else columns[name] != 0.0
        for name in ("delay", "k_i", "actuator_lag")
        if name in columns
    }
    differ = np.zeros(N, dtype=bool)
    for key in structure.values():
        differ |= key != key[0]
    for i in np.flatnonzero(differ)[:1]:
        other = _run_loop(template, {k: float(c[i]) for k, c in columns.items()})
        name = next(k for k, key in structure.items() if key[i] != key[0])
        why = (
            "each sample of delay is a state"
            if name == "delay"
            else f"a nonzero {name} adds states"
        )
        raise ValueError(
            f"{name} = {columns[name][0]:g} in run 0 but {columns[name][i]:g} in run {i}: every "
            f"run of a batch must have the same states; run 0 has {first.hybrid().names[:-1]}, "
            f"run {i} has {other.hybrid().names[:-1]} ({why}): simulate "
            "runs with different parts in separate batches"
        )
    hybrid = first.hybrid()
    n = check_duration(t_end, hybrid.period, len(hybrid.names))
    return template, columns, N, x0, first, n


def max_batch_runs(n: int, d: int) -> int:
    """Most runs of ``n`` samples of a ``d``-component loop one batch may step within
    :data:`~forcepos.simulation.run.MEMORY_BUDGET` (at least 1: one run always fits,
    :func:`~forcepos.simulation.run.check_duration`).

    Parameters
    ----------
    n : int
        Samples of each run.
    d : int
        Components of the loop's state ``z`` (the constant 1 included).
    """
    return max(1, MEMORY_BUDGET // ((int(n) + 1) * bytes_per_sample(d)))


class _RunLoops:
    """The runs' :class:`~forcepos.loop.Loop` objects, each built when first asked for."""

    def __init__(self, make_loop, columns: dict, N: int):
        self._make = make_loop
        self._columns = columns
        self._N = N
        self.built: dict = {}

    def make(self, setting: dict):
        """The loop of ``setting`` (a run's values)."""
        return self._make(setting)

    def __len__(self) -> int:
        return self._N

    def __getitem__(self, i: int):
        if i not in self.built:
            self.built[i] = self._make({k: float(c[i]) for k, c in self._columns.items()})
        return self.built[i]

    def __iter__(self):
        return (self[i] for i in range(self._N))


def _broadcast(values: dict) -> tuple[dict, int]:
    """Each parameter as a float array of the common length N (scalars repeated), or a
    ValueError naming the parameter (:func:`forcepos.options.check_settings`: not a number,
    not finite, outside the validity envelope, not 1-D), or the lengths that differ."""
    lengths = {}
    arrays = {}
    for name, value in values.items():
        arr = np.asarray(check_settings(name, value), dtype=float)
        if arr.ndim == 1:
            lengths[name] = len(arr)
        arrays[name] = arr
    if len(set(lengths.values())) > 1:
        described = ", ".join(f"{k} has {v}" for k, v in lengths.items())
        raise ValueError(f"the parameter arrays must have the same length; {described}")
    N = next(iter(lengths.values())) if lengths else 1
    if N == 0:
        names = ", ".join(lengths)
        raise ValueError(f"a batch needs at least one run; {names} are empty (N = 0)")
    return {k: np.broadcast_to(v, (N,)).astype(float) for k, v in arrays.items()}, N


class BatchResult:
    """Result of :func:`simulate_batch`: N runs at the same sample instants, with per-run summaries.

    Per-run arrays have the run first; a run that diverged (or stopped at the event cap) has NaN
    after its last sample (:attr:`t_end` gives it). ``batch[i]`` is the i-th run as a
    :class:`~forcepos.simulation.result.SimulationResult` (with its dense output).

    Parameters
    ----------
    loops : sequence of Loop
        Each run's loop (built when first asked for).
    parameters : dict of str -> ndarray, shape (N,)
        As the attribute.
    outputs : list of dict
        Each run's stepper output (:func:`forcepos.simulation.stepper.run_output`).
    scales : ndarray, shape (N,)
        Each run's length scale (m), which sets its divergence limit and its rounding tolerance.
    n : int
        Samples of every run.
    period : float
        Sampling period (s), or the output step of a continuous-time controller.
    family : LoopFamily, optional
        The runs' hybrid maps, if already computed
        (:func:`forcepos.simulation.family.family_of_loops`).
    samples : (ndarray, ndarray), optional
        Every run's states before and after the jumps, shape (N, n+1, d) each, NaN after a run's
        end; default gathered from ``outputs``.

    Attributes
    ----------
    t : ndarray, shape (n+1,)
        Sample instants (s), common to all runs.
    parameters : dict of str -> ndarray, shape (N,)
        Every run's ``k_E, k_f, x_E, x_d, f_d`` and loop options.
    x_e, f_e, u : ndarray, shape (N, n+1)
        End-effector position (m), contact force (N) and actuator command (N) at the samples
        (as :class:`SimulationResult`).
    states : ndarray, shape (N, n+1, d)
        Every state of each loop at the samples; :attr:`state_names` names them.
    contact_times : list of ndarray
        Each run's contact events (s); :attr:`contact_kinds` their kinds (``"make"``/``"break"``).
    diverged : ndarray of bool, shape (N,)
    messages : list of str
    """

    def __init__(self, *, loops, parameters, outputs, scales, n, period, family=None, samples=None):
        self._loops = loops
        self._outputs = outputs
        self._scales = scales
        self.parameters = parameters
        self.n_samples = n
        template = loops[0]
        hybrid = template.hybrid()
        self._family = family_of_loops(list(loops)) if family is None else family
        self.state_names = hybrid.names[:-1]
        self.t = np.arange(n + 1) * period
        lengths = np.array([len(out["pre"]) for out in outputs])
        if samples is None:  # every run's states before and after the jumps, NaN after its end
            N, d = len(loops), len(hybrid.names)
            samples = (np.full((N, n + 1, d), np.nan), np.full((N, n + 1, d), np.nan))
            for i, out in enumerate(outputs):
                samples[0][i, : lengths[i]] = out["pre"]
                samples[1][i, : lengths[i]] = out["post"]
        self._pre = samples[0]
        i_h = hybrid.index("x_e")
        pre_h = samples[0][:, :, i_h]
        self.x_e = pre_h + self._family.offsets[:, i_h, None]
        k_E = parameters["k_E"][:, None]
        self.f_e = k_E * np.maximum(pre_h - self._family.barriers[:, None], 0.0)
        held = template.held_signals
        if held:
            self.u = samples[1][:, :, hybrid.index("u" if "u" in held else held[0])].copy()
        else:
            u = np.full((len(loops), n + 1), np.nan)
            for i, out in enumerate(outputs):
                rows = self._family.u_rows[i][out["sample_mode"].astype(int)]
                u[i, : lengths[i]] = np.einsum("kd,kd->k", out["pre"], rows)
            self.u = u
        self.contact_times = [out["event_t"] for out in outputs]
        self.diverged = np.array([out["diverged"] for out in outputs])
        self.stopped = np.array([out["capped"] for out in outputs])
        self.t_end = (lengths - 1) * period

    @functools.cached_property
    def states(self) -> np.ndarray:
        """Every state of each run at the samples (positions absolute), shape (N, n+1, d);
        :attr:`state_names` names them; NaN after a run's last sample."""
        return self._pre[:, :, :-1] + self._family.offsets[:, None, :-1]

    @functools.cached_property
    def contact_kinds(self) -> list:
        """Each run's contact events' kinds, ``"make"`` or ``"break"`` (tuples of str)."""
        return [
            tuple("make" if m else "break" for m in out["event_mode"].tolist())
            for out in self._outputs
        ]

    def __len__(self) -> int:
        return len(self._loops)

    def __getitem__(self, i) -> SimulationResult:
        """Run ``i`` as a :class:`SimulationResult`, the same as :func:`forcepos.simulate` gives."""
        if isinstance(i, bool) or not isinstance(i, (int, np.integer)):
            raise TypeError(f"a batch is indexed by run number (an integer); got {i!r}")
        i = int(i) + (len(self) if i < 0 else 0)
        if not 0 <= i < len(self):
            raise IndexError(f"run {i} of a batch of {len(self)} runs")
        loop = self._loops[i]
        stepper = Stepper(loop.hybrid(), float(self._scales[i]))
        return assemble(loop, stepper, self._outputs[i], DIVERGENCE_LIMIT * float(self._scales[i]))

    def __iter__(self):
        return (self[i] for i in range(len(self)))

    # -- per run ---------------------------------------------------------------------------
    @property
    def loops(self) -> list:
        """The :class:`~forcepos.loop.Loop` of each run."""
        return list(self._loops)

    @property
    def messages(self) -> list:
        """Each run's message, as :attr:`SimulationResult.message`."""
        return [self[i].message for i in range(len(self))]

    @functools.cached_property
    def verdicts(self) -> list:
        """Each run's linear verdict in permanent contact, as :attr:`SimulationResult.verdict`."""
        return [loop_verdict(loop) for loop in self._loops]

    @functools.cached_property
    def stable(self) -> np.ndarray:
        """Whether each run's loop is stable in permanent contact (its verdict), shape (N,).

        From the runs' own contact maps at once (:meth:`forcepos.loop.Loop.pole_matrices`:
        batched exponentials and eigenvalues, no loop built per run) unless the verdicts are
        already there; the same as ``[v.stable for v in verdicts]`` but where a pole lies within
        rounding of the stability boundary.
        """
        if "verdicts" in self.__dict__:
            return np.array([v.stable for v in self.verdicts])
        poles = self._contact_poles
        if self._loops[0].T is None:
            return np.max(poles.real, axis=1) < 0.0
        return np.max(np.abs(poles), axis=1) < 1.0

    @functools.cached_property
    def _contact_poles(self) -> np.ndarray:
        """Each run's poles in permanent contact, shape (N, k), from the runs' contact maps at
        once (:meth:`forcepos.loop.Loop.pole_matrices`)."""
        template = self._loops[0]
        M = template.pole_matrices(self._family.flows[:, 1], self._family.jumps[:, 1])
        return np.linalg.eigvals(M)

    def _growth_rates(self, runs) -> np.ndarray:
        """The growth rates (1/s) of the given runs' loops in permanent contact: the largest
        real part of the poles, or ``ln(rho)/T`` sampled."""
        poles = self._contact_poles[runs]
        T = self._loops[0].T
        if T is None:
            return np.max(poles.real, axis=1)
        return np.log(np.max(np.abs(poles), axis=1)) / T

    @property
    def final_state(self) -> np.ndarray:
        """Each run's states at its last sample (:attr:`t_end`), shape (N, d)."""
        last = np.round(self.t_end / (self.t[1] - self.t[0])).astype(int)
        return self.states[np.arange(len(self)), last]

    @functools.cached_property
    def expected_force(self) -> np.ndarray:
        """The steady contact force of eqs. (19)-(24) for each run's set points (N)."""
        p = self.parameters
        return steady_force(x_d=p["x_d"], f_d=p["f_d"], x_E=p["x_E"], k_E=p["k_E"], k_f=p["k_f"])

    @property
    def final_force_error(self) -> np.ndarray:
        """``f_e(t_end) - f_ss`` (N) per run, ``f_ss`` the steady force of eqs. (19)-(24);
        NaN for a run that did not complete."""
        last = self.f_e[:, -1] - self.expected_force
        return np.where(self.completed, last, np.nan)

    @property
    def completed(self) -> np.ndarray:
        """Whether each run reached ``t_end`` (did not diverge, was not stopped), shape (N,)."""
        return ~(self.diverged | self.stopped)

    @property
    def peak_force(self) -> np.ndarray:
        """The largest contact force at the samples (N) per run (impacts peak between samples:
        ``batch[i].dense()`` resolves them)."""
        return np.nanmax(self.f_e, axis=1)

    @property
    def contact_count(self) -> np.ndarray:
        """Number of contacts made (``"make"`` events) per run, shape (N,)."""
        return np.array([np.count_nonzero(out["event_mode"]) for out in self._outputs])

    @property
    def event_count(self) -> np.ndarray:
        """Number of contact events (makes and breaks) per run, shape (N,)."""
        return np.array([len(t) for t in self.contact_times])

    @property
    def last_contact_time(self) -> np.ndarray:
        """The instant of each run's last contact event (s), NaN for a run without any."""
        return np.array([t[-1] if len(t) else math.nan for t in self.contact_times])

    def bouncing_within(self, window: float = SETTLE_WINDOW) -> np.ndarray:
        """Sustained bouncing: a contact made and broken again within the last ``window``
        seconds of the run (at least one ``"make"`` and one ``"break"`` event in
        ``(t_end - window, t_end]``), or a run that did not complete. Shape (N,).

        Parameters
        ----------
        window : float
            The last part of each run (s) looked at; default :data:`SETTLE_WINDOW`.
        """
        window = check_real("window", window)
        out = ~self.completed
        for i, (times, run) in enumerate(zip(self.contact_times, self._outputs)):
            if len(times) > 1 and times[-1] > self.t_end[i] - window:
                late = run["event_mode"][times > self.t_end[i] - window]  # 1: make, 0: break
                out[i] |= bool(late.any() and not late.all())
        return out

    def settled_within(self, window: float = SETTLE_WINDOW, force_tol=None) -> np.ndarray:
        """Settled: the run completed, made no contact event in its last ``window`` seconds,
        and the contact force stayed within ``force_tol`` (N) of the steady force of
        eqs. (19)-(24) at every sample of that window. ``force_tol`` defaults to 1 % of the
        steady force, at least 1e-3 N. Shape (N,).

        Parameters
        ----------
        window : float
            The last part of each run (s) looked at; default :data:`SETTLE_WINDOW`.
        force_tol : float or array_like, optional
            Largest deviation of the contact force from the steady force (N); default 1 % of it, at
            least 1e-3 N.
        """
        window = check_real("window", window)
        f_ss = self.expected_force
        tol = np.maximum(0.01 * np.abs(f_ss), 1e-3) if force_tol is None else force_tol
        late = self.t > self.t[-1] - window
        err = np.abs(self.f_e[:, late] - f_ss[:, None]).max(axis=1)
        quiet = np.array(
            [not np.any(t > self.t[-1] - window) for t in self.contact_times], dtype=bool
        )
        return self.completed & quiet & (err <= tol)

    @property
    def bouncing(self) -> np.ndarray:
        """:meth:`bouncing_within` the last :data:`SETTLE_WINDOW` second."""
        return self.bouncing_within()

    @property
    def settled(self) -> np.ndarray:
        """:meth:`settled_within` the last :data:`SETTLE_WINDOW` second."""
        return self.settled_within()

    def summary(self) -> dict:
        """The per-run summaries with the parameters, as columns (dict of arrays, one row per
        run): what a Monte Carlo tabulates."""
        return {
            **self.parameters,
            "completed": self.completed,
            "diverged": self.diverged,
            "stable": self.stable,
            "settled": self.settled,
            "bouncing": self.bouncing,
            "final_force_error": self.final_force_error,
            "peak_force": self.peak_force,
            "contact_count": self.contact_count,
            "last_contact_time": self.last_contact_time,
        }

    def describe(self) -> str:
        """A few lines: the runs (length in s, period in ms), how many completed, diverged or
        stopped, settled or kept bouncing, how many loops are unstable in contact and how fast
        (growth rates in 1/s), and the largest contact force at the samples (N).

        A run that diverged is described by the loop it was in when it stopped (free motion or
        contact) and that loop's growth rate, not by values it never settled to.
        """
        template = self._loops[0]
        how = "in continuous time" if template.T is None else f"at T = {template.T * 1e3:.3g} ms"
        done, div, stop = (int(np.sum(a)) for a in (self.completed, self.diverged, self.stopped))
        lines = [
            f"{len(self)} runs of {self.t[-1]:g} s {how}: {done} completed, {div} diverged, "
            f"{stop} stopped at the event cap; {int(np.sum(self.settled))} settled, "
            f"{int(np.sum(self.bouncing & self.completed))} completed still bouncing in the last "
            f"{SETTLE_WINDOW:g} s"
        ]
        unstable = np.flatnonzero(~self.stable)
        if unstable.size:
            rate = float(np.max(self._growth_rates(unstable)))
            lines.append(
                f"{unstable.size} loops unstable in contact, growth rates up to {rate_text(rate)}"
            )
        for mode, where in ((0, "in free motion"), (1, "in contact")):
            runs = [i for i in np.flatnonzero(self.diverged) if self._outputs[i]["mode"] == mode]
            if runs:
                rates = [self._stop_verdict(i).growth_rate for i in runs]
                lines.append(
                    f"{len(runs)} diverged {where}, where their loops grow at up to "
                    f"{rate_text(max(rates))}"
                )
        if done:
            peak = np.nanmax(self.f_e[self.completed])
            lines.append(f"peak contact force of the completed runs at the samples {peak:.4g} N")
        return "\n".join(lines)

    def _stop_verdict(self, i: int):
        """The verdict of the loop run ``i`` was in when it stopped (free motion or contact)."""
        loop = self._loops[i]
        return loop_verdict(loop if self._outputs[i]["mode"] else loop.free_motion())

    def __repr__(self) -> str:
        return (
            f"BatchResult({len(self)} runs, {self.n_samples} samples each, "
            f"{int(self.diverged.sum())} diverged, {int(self.event_count.sum())} contact events)"
        )

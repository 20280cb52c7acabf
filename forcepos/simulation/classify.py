"""Where a run goes after its transient, decided exactly: at rest in contact or off the barrier, a periodic orbit of the contact events, chaotic, or diverging."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .._checks import check_integer, check_positive
from ..analysis.verdict import loop_verdict
from ..linalg import balance, expm
from .result import SimulationResult
from .run import DIVERGENCE_LIMIT, event_horizon, initial_state, max_events, simulate_loop
from .stepper import Stepper

__all__ = [
    "Classification",
    "PeriodicOrbit",
    "classify",
    "KINDS",
    "UNTIL",
    "T_LIMIT",
    "CHUNK",
    "MAX_PERIOD",
    "REST_GRID",
    "GROWTH_CHUNKS",
]

#: The kinds of :attr:`Classification.kind`; ``"never at rest"`` only with ``until="rest"``: a run
#: that provably never comes to rest, not classified further.
KINDS = (
    "at rest in contact",
    "at rest off the barrier",
    "periodic",
    "chaotic",
    "diverging",
    "never at rest",
)

#: What :func:`classify` decides: every kind, or only whether the run comes to rest.
UNTIL = ("kind", "rest")

#: Default limit (s) of simulated time up to which :func:`classify` continues a run.
T_LIMIT = 120.0

#: Default length (s) of each continuation of the run.
CHUNK = 10.0

#: Default longest period sought, in samples (5 s at the report's T = 10 ms).
MAX_PERIOD = 500

#: Chunks over which a steadily growing amplitude (each larger than the one before by 1 %, the
#: last at least twice the first chunk's) classifies a bouncing run as diverging.
GROWTH_CHUNKS = 5

#: Instants a sample at which the rest criterion bounds the motion between samples.
REST_GRID = 256

_DETECT = 1e-2  # distance of z_k and z_{k+N} (in the late spread) at which a period is tried
# residual (in the orbit's spread per component) at which the fixed point is accepted
_NEWTON = 1e-9
_NEAR = 0.1  # the run's largest distance (in the late spread) from an orbit it approaches


@dataclass(frozen=True, eq=False)
class PeriodicOrbit:
    """A fixed point of the ``N``-sample map of a sampled loop, found by Newton's method on the
    exact piecewise map (:func:`classify`).

    Attributes
    ----------
    samples : int
        ``N``, the samples a period.
    period : float
        ``N T`` (s).
    events : int
        Contact events a period (makes and breaks).
    pattern : tuple of str
        The event kinds of one period, in order, from the orbit's sample.
    state : ndarray
        The fixed point: the loop's state at a sample, before the controller acts
        (:attr:`SimulationResult.state_names`; positions absolute, m, m/s, ...).
    time : float
        The run's sample instant (s) from which Newton's method started.
    multipliers : ndarray
        Eigenvalues of the composed linear part of the ``N``-sample map at the orbit, saltation
        matrices included (the Jacobian of the Poincaré map; for the report's loop the flows of
        the two contact modes agree on ``x_e = x_E`` and the saltation matrices are the
        identity), largest modulus first.
    residual : float
        ``|F^N(z*) - z*|`` in the scaled max-norm at the end of the iteration.
    distance : float
        ``|z* - z_k|`` in the same norm: how close the run was to the orbit at ``time``.
    """

    samples: int
    period: float
    events: int
    pattern: tuple
    state: np.ndarray
    time: float
    multipliers: np.ndarray
    residual: float
    distance: float

    @property
    def stable(self) -> bool:
        """Whether every multiplier lies inside the unit circle."""
        return bool(np.max(np.abs(self.multipliers)) < 1.0)

    def describe(self) -> str:
        """One line: period (s), samples, events a period, the largest multiplier."""
        rho = float(np.max(np.abs(self.multipliers)))
        return (
            f"period {self.period:.9g} s ({self.samples} samples), {self.events} contact events "
            f"a period, largest multiplier |mu| = {rho:.6g} "
            f"({'stable' if self.stable else 'unstable'})"
        )


@dataclass(frozen=True, eq=False)
class Classification:
    """What a run does after its transient (:func:`classify`).

    Attributes
    ----------
    kind : str
        One of :data:`KINDS`.
    reason : str
        The evidence in words.
    decided_at : float
        Simulated time (s, from the run's start) at which the kind was decided.
    last_event : float
        The last contact event seen (s; NaN if none).
    events : int
        Contact events seen up to ``decided_at``.
    margin : float
        For the kinds at rest: the criterion's margin (m): the smallest distance to the
        barrier the envelope of the decaying motion allows from ``decided_at`` on (positive:
        no further event possible); NaN otherwise.
    orbit : PeriodicOrbit or None
        For ``"periodic"``: the orbit.
    horizon : float
        For ``"chaotic"``: :func:`forcepos.event_horizon` of the last part of the run (s from
        the run's start; inf if its events do not depend on rounding); NaN otherwise.
    t_limit : float
        The limit (s) up to which the run was continued.
    exact : bool
        Whether the kind is proved: True for a rest or an orbit found by the criteria above, a
        run that left the simulated region, and a chaotic run whose events depend on rounding
        (:func:`forcepos.event_horizon` finite); False for what the limit left open: bouncing
        that grows (not yet out of the region), no period found, or a run with no event in its
        last part whose envelope did not yet exclude one (classified at rest, unproved).
    state : ndarray or None
        For the kinds at rest: the rest point (the fixed point of the mode's sample map, the
        loop's states at a sample before the controller acts, :attr:`SimulationResult.state_names`,
        positions absolute); for ``"periodic"`` the orbit's :attr:`PeriodicOrbit.state`.
    """

    kind: str
    reason: str
    decided_at: float
    last_event: float
    events: int
    margin: float = math.nan
    orbit: PeriodicOrbit | None = None
    horizon: float = math.nan
    t_limit: float = T_LIMIT
    exact: bool = True
    state: np.ndarray | None = field(default=None, repr=False)

    def describe(self) -> str:
        """Two lines: the kind and when it was decided, then the evidence."""
        last = (
            "no contact" if math.isnan(self.last_event) else f"last event {self.last_event:.9g} s"
        )
        kind = self.kind if self.exact else f"{self.kind}, not proved"
        head = f"{kind} (decided at {self.decided_at:g} s; {self.events} contact events, {last})"
        return f"{head}\n{self.reason}"


def classify(
    run: SimulationResult,
    *,
    t_limit: float = T_LIMIT,
    chunk: float = CHUNK,
    max_period: int = MAX_PERIOD,
    until: str = "kind",
) -> Classification:
    """Classify where a run goes, continuing it in chunks until decided or ``t_limit``.

    Between events the loop is affine in each contact mode (a flow ``G_s``, a jump ``J_s`` at
    each sample: :meth:`forcepos.Loop.hybrid`), so each question has an exact answer:

    - **at rest** (in contact, or off the barrier): after the last event the run is in mode
      ``s`` whose sample map ``z -> e^{G_s T} J_s z`` is stable (spectral radius < 1), with fixed
      point ``z*``. With ``P`` the solution of ``Phi^T P Phi - P = -I`` (``Phi`` its linear part
      in scaled states), ``|e_k|_P`` of the deviation ``e_k = z_k - z*`` never grows, and the
      distance to the barrier at ``tau`` into any later sample differs from the rest value
      ``p*(tau)`` by at most ``K(tau) |e_k|_P``, ``K(tau) = |P^{-1/2} r(tau)|`` with
      ``r(tau)`` the row of ``x_e`` in ``e^{G_s tau} J_s``. The run is at rest once
      ``min_tau (|p*(tau)| - K(tau) |e_k|_P) > 0`` with ``p*`` on the mode's side of the barrier
      (``tau`` on :data:`REST_GRID` instants a sample, ``K`` raised by ``1 + rho(G_s) h`` for
      the instants between): no event can follow, ever.
    - **periodic** (sampled loops): the run's late samples repeat after ``N`` samples
      (``|z_{k+N} - z_k|`` below 1e-2 of their late spread); Newton's method then solves
      ``F^N(z) = z`` on the exact map (each evaluation ``N`` samples of the exact stepper),
      whose Jacobian is the composition of the ``e^{G_s dt}`` between samples and events, the
      jumps ``J_s`` and at each event the saltation matrix (the identity for the report's
      loop: its two modes' flows agree on ``x_e = x_E``, where the contact force is zero), to
      ``1e-9`` of the orbit's spread in each component (the rounding floor). The orbit's event
      pattern must be the run's, its multipliers (that Jacobian's eigenvalues) inside the unit
      circle and the run within 0.1 of the spread from it (an unstable orbit is not where the
      run goes). A sampled loop's orbit has a period of whole samples; continuous-time loops
      (``T=None``) are not searched for orbits.
    - **diverging**: the run left the simulated region (:data:`forcepos.DIVERGENCE_LIMIT`), or
      it keeps bouncing with an amplitude (largest ``|v_r|``, ``|v_e|``, ``|u|``) that rose in
      each of the last :data:`GROWTH_CHUNKS` chunks to at least twice the first's;
    - **chaotic**: events still come at ``t_limit`` and no period of at most ``max_period``
      samples was found; the reason gives :func:`forcepos.event_horizon` of the last chunk
      (finite: its event timing depends on rounding, :attr:`Classification.exact`; infinite:
      no period within the limit, not proved chaotic).

    A run with no event in its last chunk at ``t_limit`` whose envelope has not yet excluded
    one (a rest point on the barrier itself, ``p* = 0``) is classified at rest on the side it
    is, with ``exact=False``.

    Parameters
    ----------
    run : SimulationResult
        A run (:func:`forcepos.simulate`, :meth:`forcepos.Loop.simulate`).
    t_limit : float
        Simulated time (s) up to which the run is continued, >= its own length.
    chunk : float
        Length (s) of each continuation, a whole number of samples.
    max_period : int
        Longest period sought (samples), >= 1; at most half a chunk's samples are sought.
    until : {"kind", "rest"}
        ``"kind"``: every kind above. ``"rest"``: only whether the run comes to rest (what a
        Monte Carlo of sustained bouncing asks): a sampled run that provably never does is
        returned at once as ``"never at rest"`` (exact), without being continued. The proof:
        the loop in contact is unstable (its sample map's spectral radius >= 1), so no rest in
        contact attracts the run, and the loop in free motion is stable with its rest point
        beyond the barrier, so no rest exists off it and every flight ends on the barrier
        (whether the run then bounces for ever or diverges into the barrier is not decided).
        Otherwise as ``"kind"``.

    Returns
    -------
    Classification
    """
    if not isinstance(run, SimulationResult):
        raise ValueError(f"run must be a forcepos.SimulationResult; got {type(run).__name__}")
    t_limit = check_positive("t_limit", t_limit)
    chunk = check_positive("chunk", chunk)
    max_period = check_integer("max_period", max_period, minimum=1)
    if t_limit < run.t_end:
        raise ValueError(
            f"t_limit must be at least the run's length {run.t_end:g} s; got {t_limit!r}"
        )
    if until not in UNTIL:
        raise ValueError(f"until must be one of {', '.join(map(repr, UNTIL))}; got {until!r}")
    maps = _Maps(run.loop)
    if until == "rest" and (never := maps.never_at_rest()) is not None:
        last = float(run.contact_times[-1]) if len(run.contact_times) else math.nan
        return Classification(
            "never at rest", never, run.t_end, last, len(run.contact_times), t_limit=t_limit
        )
    offset, events, last = 0.0, 0, math.nan
    part = run
    amplitudes = []
    while True:
        amplitudes.append(maps.amplitude(part))
        events += len(part.contact_times)
        if len(part.contact_times):
            last = offset + float(part.contact_times[-1])
        now = offset + part.t_end
        found = _decide(maps, part, offset, max_period)
        growth = _growth(amplitudes)
        if found is None and growth is not None:
            found = (
                "diverging",
                f"the motion grows while it bounces: its amplitude (the largest of |v_r|, |v_e|, "
                f"|u| against the first part's) rose in each of the last {GROWTH_CHUNKS} parts of "
                f"{chunk:g} s, x{growth:.3g} in all (the loop in contact is "
                f"{loop_verdict(run.loop).message})",
                {"exact": False},
            )
        if found is not None:
            kind, reason, extra = found
            at = extra.pop("at", now)
            return Classification(kind, reason, at, last, events, t_limit=t_limit, **extra)
        if now >= t_limit * (1 - 1e-12):
            break
        length = maps.period * max(1, round(min(chunk, t_limit - now) / maps.period))
        part = _continue(part, length)
        offset = now
    if not len(part.contact_times):  # quiet, but the envelope does not yet exclude an event
        i_x = maps.i_x
        on = part.states[-1, i_x] - maps.h.offsets[i_x] > maps.h.barrier
        return Classification(
            "at rest in contact" if on else "at rest off the barrier",
            f"no contact event in the last {part.t_end:g} s of {now:g} s, but the envelope of "
            "the motion did not yet exclude one",
            now,
            last,
            events,
            t_limit=t_limit,
            exact=False,
        )
    horizon = event_horizon(part) + offset
    if math.isfinite(horizon):
        why = f"its contact events depend on rounding from t = {horizon:.6g} s (event_horizon)"
    else:
        why = (
            f"no period of at most {max_period} samples and no rest within {t_limit:g} s "
            f"(its events do not depend on rounding over the last {part.t_end:g} s)"
        )
    return Classification(
        "chaotic",
        f"still bouncing at {now:g} s: {why}",
        now,
        last,
        events,
        horizon=horizon,
        t_limit=t_limit,
        exact=math.isfinite(horizon),
    )


def _decide(maps, part: SimulationResult, offset: float, max_period: int):
    """``(kind, reason, fields)`` if one part of the run (starting ``offset`` s into it) decides
    it: diverged, at rest, or on a periodic orbit; else None."""
    if part.diverged:
        return "diverging", part.describe(), {}
    rest = maps.rest(part)
    if rest is not None:
        k, mode, margin, z_star = rest
        where = "in contact" if mode else "off the barrier"
        at = offset + float(part.t[k])
        reason = (
            f"from t = {at:.6g} s no event can follow: the envelope of the decaying motion keeps "
            f"x_e at least {margin * 1e6:.4g} um "
            f"{'into the barrier' if mode else 'short of the barrier'} (the loop {where} is "
            f"stable: its map over {maps.period * 1e3:g} ms has spectral radius "
            f"{maps.radius[mode]:.6f})"
        )
        state = z_star[:-1] + maps.h.offsets[:-1]
        return f"at rest {where}", reason, {"at": at, "margin": margin, "state": state}
    if maps.sampled and len(part.contact_times):
        orbit = maps.periodic(part, max_period, offset)
        if orbit is not None:
            reason = (
                f"a fixed point of the {orbit.samples}-sample map: {orbit.describe()}; the run "
                f"at {orbit.time:.6g} s lies {orbit.distance:.3g} (scaled) from it"
            )
            return "periodic", reason, {"orbit": orbit, "state": orbit.state}
    return None


def _growth(amplitudes):
    """The amplitude's growth over the last :data:`GROWTH_CHUNKS` chunks if it rose in each and
    reached twice the first chunk's, else None."""
    if len(amplitudes) <= GROWTH_CHUNKS:
        return None
    last = np.array(amplitudes[-GROWTH_CHUNKS - 1 :])
    if np.all(np.diff(last) > 0.01 * last[:-1]) and last[-1] >= 2.0:
        return float(last[-1] / last[0])
    return None


def _continue(run: SimulationResult, t_end: float) -> SimulationResult:
    """The run continued from its last sample for ``t_end`` s (a new run from t = 0)."""
    names = run.state_names
    plant = run.x.shape[1]
    initial = {n: float(v) for n, v in zip(names[plant:], run.states[-1, plant:])}
    return simulate_loop(run.loop, t_end=t_end, x0=run.states[-1, :plant], initial=initial)


#: The last samples compared for every candidate period at once, before the whole last half.
_PERIOD_PROBE = 8


def _lyapunov(a: np.ndarray) -> np.ndarray:
    """``X`` with ``a X a^T - X + I = 0`` (the discrete Lyapunov equation), by the Kronecker
    form ``(I - a (x) a) vec X = vec I``: numpy's solve, which a busy machine's threaded BLAS
    does not slow (scipy's direct solver takes milliseconds there for this size)."""
    n = len(a)
    x = np.linalg.solve(np.eye(n * n) - np.kron(a, a), np.eye(n).ravel())
    return x.reshape(n, n)


class _Maps:
    """The affine maps of one loop's two contact modes, and the tests built on them."""

    def __init__(self, loop):
        self.loop = loop
        h = loop.hybrid()
        self.h = h
        self.period = h.period
        self.sampled = loop.T is not None
        self.d = len(h.names)
        self.i_x = h.index("x_e")
        self.c = np.zeros(self.d)  # distance into the barrier: c @ z = x_e - barrier
        self.c[self.i_x] = 1.0
        self.c[-1] = -h.barrier
        self.sample = [expm(h.flow[s] * self.period) @ h.jump[s] for s in (0, 1)]
        self._rest = {}
        self._stepper = None
        #: spectral radius of each mode's sample map (constant left out)
        self.radius = [float(np.max(np.abs(np.linalg.eigvals(A[:-1, :-1])))) for A in self.sample]

    def z(self, run: SimulationResult, k) -> np.ndarray:
        """The hybrid state(s) ``z`` of the run at sample(s) ``k`` (relative positions, 1 last)."""
        states = np.atleast_2d(run.states[k])
        z = np.concatenate([states - self.h.offsets[:-1], np.ones((len(states), 1))], axis=1)
        return z

    def amplitude(self, run: SimulationResult) -> float:
        """The run's largest ``|v_r|``, ``|v_e|`` and ``|u|``, each against the first run's
        seen (1.0 for the first)."""
        h = self.h
        cols = [h.index("v_r"), h.index("v_e")]
        peaks = np.append(np.max(np.abs(run.states[:, cols]), axis=0), np.max(np.abs(run.u)))
        if not hasattr(self, "_first"):
            self._first = np.maximum(peaks, 1e-300)
        return float(np.max(peaks / self._first))

    def never_at_rest(self):
        """Why no run of this loop can come to rest (see :func:`classify`'s ``until``), or None."""
        if not self.sampled or self.radius[1] < 1.0:
            return None
        free = self._rest_data(0)
        if free is None:
            return None
        beyond = float(self.c @ free[0])  # the free-motion rest point's x_e - barrier (m)
        if beyond <= 0.0:
            return None
        return (
            f"no rest in contact attracts the run (the loop in contact is unstable: its map over "
            f"{self.period * 1e3:g} ms has spectral radius {self.radius[1]:.6f}) and none exists "
            f"off the barrier (the loop in free motion, stable with radius "
            f"{self.radius[0]:.6f}, rests {beyond * 1e3:.4g} mm beyond it): every flight ends "
            "on the barrier"
        )

    # -- at rest ---------------------------------------------------------------------------------
    def _rest_data(self, s: int):
        """``(z*, Lt, Dinv, p*(tau), K(tau))`` of mode ``s``, or None if its map is not stable."""
        if s in self._rest:
            return self._rest[s]
        A = self.sample[s]
        Phi, beta = A[:-1, :-1], A[:-1, -1]
        out = None
        if self.radius[s] < 1.0:
            n = len(Phi)
            x_star = np.linalg.solve(np.eye(n) - Phi, beta)
            z_star = np.append(x_star, 1.0)
            # scaled states: each component by the size of its column's coupling
            D = balance(Phi)[1]
            Phi_s = Phi / D[:, None] * D[None, :]
            P = _lyapunov(Phi_s.T)
            P = 0.5 * (P + P.T)
            # the decrease |e_{k+1}|_P^2 = |e_k|_P^2 - |e_k|^2 must hold, to rounding
            check = Phi_s.T @ P @ Phi_s - P + np.eye(n)
            try:
                L = np.linalg.cholesky(P)  # P = L L^T
            except np.linalg.LinAlgError:
                L = None
            if L is None or np.max(np.abs(check)) > 1e-6:
                self._rest[s] = None
                return None
            taus = np.linspace(0.0, self.period, REST_GRID + 1)
            G, J = self.h.flow[s], self.h.jump[s]
            step = expm(G * (taus[1] - taus[0]))
            M = J.copy()
            rows = np.empty((len(taus), self.d))
            for i in range(len(taus)):
                rows[i] = self.c @ M
                M = step @ M
            p_star = rows @ z_star
            r = rows[:, :-1] * D[None, :]  # the rows on scaled deviations
            K = np.linalg.norm(np.linalg.solve(L, r.T), axis=0)
            h = taus[1] - taus[0]
            K = K * (1.0 + np.max(np.abs(np.linalg.eigvals(G))) * h)
            out = (z_star, L, D, p_star, K)
        self._rest[s] = out
        return out

    def rest(self, run: SimulationResult):
        """``(k, mode, margin, z*)``: the first sample after the run's last event from which no event
        can follow, or None."""
        if run.diverged:
            return None
        i_t = self.i_x
        x_e = run.states[:, i_t] - self.h.offsets[i_t] - self.h.barrier
        s = int(x_e[-1] > 0)
        data = self._rest_data(s)
        if data is None:
            return None
        z_star, L, D, p_star, K = data
        sign = 1.0 if s else -1.0
        if np.min(sign * p_star) <= 0:
            return None  # the rest point lies on the other side of the barrier
        first = 0
        if len(run.contact_times):
            first = int(np.searchsorted(run.t, run.contact_times[-1], side="right"))
        if first >= len(run.t):
            return None
        e = (self.z(run, slice(first, None))[:, :-1] - z_star[:-1]) / D[None, :]
        size = np.linalg.norm(e @ L, axis=1)  # |e|_P = |L^T e|
        # the margin min_tau (sign p* - K size) is positive exactly while size < this
        most = float(np.min(sign * p_star / np.maximum(K, 1e-300)))
        ok = np.flatnonzero(size < most)
        if not len(ok):
            return None
        k = int(ok[0])
        margin = float(np.min(sign * p_star - K * size[k]))
        return first + k, s, margin, z_star

    # -- periodic ---------------------------------------------------------------------------------
    def _scale(self, z: np.ndarray) -> np.ndarray:
        """A scale per component of ``z`` (its spread over the run's late samples)."""
        spread = np.max(np.abs(z - np.mean(z, axis=0)), axis=0)
        size = np.max(np.abs(z), axis=0)
        return np.maximum(np.maximum(spread, 1e-9 * size), 1e-300)

    def periodic(self, run: SimulationResult, max_period: int, offset: float):
        """The orbit of the run's late samples, or None."""
        n = len(run.t) - 1
        N_max = min(max_period, n // 2)
        if N_max < 1:
            return None
        Z = self.z(run, slice(None))[:, :-1]
        scale = self._scale(Z[n // 2 :])
        Zs = Z / scale
        m = n + 1 - n // 2  # the same comparisons for each N: the last half of the part
        found = None
        late = Zs[-m:]
        # a necessary test first, on the last few samples for every N at once; the whole last
        # half only for the candidates it leaves
        Ns = np.arange(1, N_max + 1)
        few = min(m, _PERIOD_PROBE)
        probe = Zs[(n + 1 - few - Ns)[:, None] + np.arange(few)[None, :]]  # (N_max, few, d)
        gaps = np.max(np.abs(probe - Zs[-few:][None]), axis=(1, 2))
        for N in Ns[gaps < _DETECT]:
            if np.max(np.abs(late - Zs[n + 1 - m - N : n + 1 - N])) < _DETECT:
                found = int(N)
                break
        if found is None:
            return None
        N = found
        k0 = n - N  # start the iteration one period before the end
        z = self.z(run, k0)[0]
        z_run = z.copy()
        image, M, pattern = self._map(z, N)
        if image is None:
            return None
        best, polished = None, False
        for _ in range(20):  # Newton's method, each step halved until the residual falls
            r = (image - z)[:-1]
            residual = float(np.max(np.abs(r / scale)))
            if best is None or residual < best[0]:
                best = (residual, z, M, pattern)
            if residual < _NEWTON:
                if polished:
                    break  # one step past the tolerance reaches the rounding floor
                polished = True
            try:
                dz = np.linalg.solve(M[:-1, :-1] - np.eye(self.d - 1), -r)
            except np.linalg.LinAlgError:
                break  # a multiplier 1: no isolated fixed point
            for _ in range(1 if polished else 12):
                trial = z.copy()
                trial[:-1] += dz
                t_image, t_M, t_pattern = self._map(trial, N)
                if t_image is not None:
                    t_res = float(np.max(np.abs((t_image - trial)[:-1] / scale)))
                    if t_res < residual:
                        break
                dz = 0.5 * dz
            else:
                break  # no step lowers the residual: at the rounding floor
            z, image, M, pattern = trial, t_image, t_M, t_pattern
        if best is None or best[0] >= _NEWTON:
            return None
        residual, z, M, pattern = best
        observed = tuple(self._pattern(run, k0, N))
        if pattern != observed:
            return None  # the fixed point's events are not the run's
        mult = np.linalg.eigvals(M[:-1, :-1])
        mult = mult[np.argsort(-np.abs(mult))]
        distance = float(np.max(np.abs((z - z_run)[:-1] / scale)))
        if np.max(np.abs(mult)) >= 1.0 or distance > _NEAR:
            return None  # an orbit the run does not approach
        return PeriodicOrbit(
            samples=N,
            period=N * self.period,
            events=len(pattern),
            pattern=pattern,
            state=z[:-1] + self.h.offsets[:-1],
            time=offset + float(run.t[k0]),
            multipliers=mult,
            residual=residual,
            distance=distance,
        )

    def _pattern(self, run, k0, N):
        """The event kinds of the run in samples ``k0 .. k0 + N``."""
        a, b = run.t[k0], run.t[k0] + N * self.period
        sel = (run.contact_times >= a) & (run.contact_times < b)
        return [k for k, on in zip(run.contact_kinds, sel) if on]

    def _saltation(self, z_event: np.ndarray, before: int, after: int) -> np.ndarray:
        """The saltation matrix of a crossing at ``z_event``: ``I + (f+ - f-) n^T / (n f-)``
        with ``n`` the gradient of ``x_e`` (the identity when the two flows agree on the
        surface, as the report's loop's do: the contact force is zero there)."""
        f_b = self.h.flow[before] @ z_event
        f_a = self.h.flow[after] @ z_event
        S = np.eye(self.d)
        if f_b[self.i_x] != 0.0:
            S[:, self.i_x] += (f_a - f_b) / f_b[self.i_x]
        return S

    def _map(self, z: np.ndarray, N: int):
        """``(F^N(z), dF^N/dz, pattern)``: ``N`` samples simulated exactly from ``z`` and the
        composition of the flows and jumps along them."""
        h = self.h
        if self._stepper is None:  # one stepper (its tables) for every evaluation
            absolute = z[:-1] + h.offsets[:-1]
            plant = len(self.loop.parts(contact=True)[0].states)
            initial = {nm: float(v) for nm, v in zip(h.names[plant:-1], absolute[plant:])}
            _, _, scale = initial_state(self.loop, absolute[:plant], initial)
            self._stepper = (Stepper(h, scale), DIVERGENCE_LIMIT * scale)
        stepper, limit = self._stepper
        # the mode at the start as simulate decides it (on the surface: where the motion goes)
        s = 1 if z[self.i_x] >= h.barrier else 0
        out = stepper.run(z, s, N, limit, max_events(self.d))
        if out["diverged"] or out["capped"] or len(out["pre"]) != N + 1:
            return None, None, None
        image = out["pre"][-1].copy()
        times = out["event_t"]
        kinds = tuple("make" if m else "break" for m in out["event_mode"].tolist())
        if len(kinds):
            mode = 0 if kinds[0] == "make" else 1
        else:
            mode = s
        M = np.eye(self.d)
        e = 0
        for k in range(N):
            t0 = k * self.period
            t1 = t0 + self.period
            M = h.jump[mode] @ M
            t = t0
            while e < len(times) and times[e] < t1:
                M = expm(h.flow[mode] * (times[e] - t)) @ M
                t = times[e]
                after = 1 if kinds[e] == "make" else 0
                M = self._saltation(M @ z, mode, after) @ M
                mode = after
                e += 1
            M = expm(h.flow[mode] * (t1 - t)) @ M
        return image, M, kinds

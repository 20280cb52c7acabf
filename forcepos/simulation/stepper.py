"""The exact stepper of a hybrid loop: matrix exponentials per contact mode, certified event location inside each sample."""

from __future__ import annotations

import math

import numpy as np

from ..linalg import balance, expm_stack
from . import jit, kernel
from .kernel import TAYLOR_ORDER

__all__ = [
    "TAYLOR_ORDER",
    "CHUNK",
    "BLOCK",
    "GRID",
    "ModeTables",
    "Stepper",
    "binary_grid",
    "build_tables",
    "expm_stack",
    "substeps",
    "matrix_powers",
    "rounding_tolerance",
    "run_output",
    "switching_row",
]

_SUBSTEP_NORM = 0.25  # sub-steps are short enough that ||G_balanced|| * width <= this
_EPS = float(np.finfo(float).eps)

#: Most sub-steps of one sample whose switching-function rows and chord-test floors are
#: tabulated (per mode); a sample with more is scanned in chunks of this many. With the binary
#: tables of ``e^{G 2^b dt}`` this bounds a run's tables to a few MB whatever the stiffness.
CHUNK = 4096

#: Grid points of a sample whose exponentials ``e^{G i dt}`` are kept whole: a state there is
#: one product away from the sample's start (further ones come from the binary table).
GRID = 64

#: Most samples stepped by powers of the sample map from one state (a block of samples free
#: of events); the block then restarts from its last state.
BLOCK = 32

#: Below this many sub-steps in a run, a call made while the compiled kernel is still being
#: built (or loaded from numba's cache) runs the same kernel as plain Python instead of waiting.
_PYTHON_CELLS = 20_000


def matrix_powers(M: np.ndarray, count: int) -> np.ndarray:
    """``[I, M, M^2, ..., M^(count-1)]`` by doubling (batched products, depth ``log2(count)``).

    ``M`` has shape (..., d, d), a stack of matrices; the result has shape (count, ..., d, d).

    Parameters
    ----------
    M : ndarray, shape (..., d, d)
        A stack of matrices.
    count : int
        Powers, >= 1.
    """
    d = M.shape[-1]
    out = np.empty((count, *M.shape))
    out[0] = np.eye(d)
    have, step = 1, M
    while have < count:
        take = min(have, count - have)
        out[have : have + take] = out[:take] @ step  # M^(have + j) = M^j M^have
        have += take
        step = out[have - 1] @ M if have < count else step
    return out


def binary_grid(levels: np.ndarray, count: int) -> np.ndarray:
    """``[e^{G i dt}, i = 0 .. count-1]`` from ``levels[..., b, :, :] = e^{G 2^b dt}`` (a stack
    of tables), by doubling; shape (count, ..., d, d).

    Each matrix is a product of at most ``log2(count)`` of the directly exponentiated levels
    (``out[2^b + j] = out[j] levels[b]``), so rounding does not build up along the grid.

    Parameters
    ----------
    levels : ndarray, shape (..., nb, d, d)
        ``e^{G 2^b dt}`` for ``b = 0 .. nb-1``.
    count : int
        Grid points, at most ``2^nb``.
    """
    d = levels.shape[-1]
    out = np.empty((count, *levels.shape[:-3], d, d))  # levels: (..., nb, d, d)
    out[0] = np.eye(d)
    have, b = 1, 0
    while have < count:
        take = min(have, count - have)
        out[have : have + take] = out[:take] @ levels[..., b, :, :]
        have += take
        b += 1
    return out


def rounding_tolerance(h_scale):
    """The rounding level of the switching function ``x_e - x_E`` (m), ``64 eps`` times the
    problem's length scale ``h_scale`` (m; a number or an array): positions within it of the
    barrier are on it.

    Parameters
    ----------
    h_scale : float or ndarray
        The problem's length scale (m).
    """
    return 64 * _EPS * h_scale


def switching_row(names: tuple, barrier: float) -> np.ndarray:
    """The switching function ``h = x_e - x_E`` as a row on ``z``: ``z[x_e] - barrier z[one]``.

    ``barrier`` is the barrier's position in ``z`` (``HybridLoop.barrier``), 0 when positions
    are measured from the barrier; ``z``'s last component is the constant 1.

    Parameters
    ----------
    names : tuple of str
        The components of ``z``, the constant ``one`` last.
    barrier : float
        The barrier's position in ``z`` (m): ``HybridLoop.barrier``.
    """
    row = np.zeros(len(names))
    row[names.index("x_e")] = 1.0
    row[-1] = -float(barrier)
    return row


class ModeTables:
    """The tables of the two contact modes, stacked (mode first), as the kernel takes them.

    Per mode ``s``: ``nsub[s]`` sub-steps of ``dts[s]`` per sample; ``J[s]`` the jump and
    ``S[s] = e^{G T}`` the sample's flow; ``E[s, b] = e^{G 2^b dt}`` (binary table: the state at
    any grid point in at most ``len(E[s])`` products) and ``P[s, i] = e^{G i dt}`` whole for
    the first :data:`GRID` grid points (one product); for the first ``chunk[s]`` sub-steps from a
    grid point ``hrow[s, i] = hvec e^{G i dt}`` (h at the grid points) and
    ``floor[s, i] = |e^{G i dt}|^T bend`` (the chord test's floor, from ``|z|`` at the chunk's
    start); ``powers[s, k] = G^k/k!``; ``rows[s, k] = hvec G^k/k!`` (Taylor coefficients of h)
    and ``rows_dt`` the same times ``dt^k``; ``scal[s] = (max 1/scale, c_norm, ||G_b||,
    remainder factor of a whole sub-step)``; ``PJ[s, j] = (J S)^j`` for blocks of up to
    ``block[s]`` event-free samples. Memory:
    ``O(CHUNK d + (BLOCK + log2(nsub)) d^2)`` per mode, a few MB at most.

    Parameters
    ----------
    **arrays
        The tables by name (``nsub``, ``dts``, ``chunk``, ``J``, ``S``, ``E``, ``P``, ``hrow``,
        ``floor``, ``powers``, ``rows``, ``rows_dt``, ``scal``, ``PJ``, ``block``), mode first.
    """

    def __init__(self, **arrays):
        for name, value in arrays.items():
            setattr(self, name, value)

    def run(self, r: int) -> ModeTables:
        """The tables of run ``r`` of tables built for several runs (views, no copies).

        Parameters
        ----------
        r : int
            The run's index.
        """
        return ModeTables(**{name: value[r] for name, value in vars(self).items()})

    def arguments(self) -> tuple:
        """The tables in the order :func:`forcepos.simulation.kernel.run` takes them."""
        return (
            self.nsub,
            self.dts,
            self.chunk,
            self.J,
            self.S,
            self.E,
            self.P,
            self.hrow,
            self.floor,
            self.powers,
            self.rows,
            self.rows_dt,
            self.scal,
            self.PJ,
            self.block,
        )


def substeps(balanced: tuple, period: float) -> int:
    """Sub-steps per sample of a mode whose :func:`balance` is ``balanced``: short enough that
    ``||G_balanced|| dt <= 0.25``.

    Parameters
    ----------
    balanced : tuple
        ``(||G_balanced||_inf, scale)`` of the mode's flow (:func:`forcepos.linalg.balance`).
    period : float
        Sampling period (s).
    """
    return max(1, math.ceil(balanced[0] * period / _SUBSTEP_NORM))


def build_tables(flows, jumps, period: float, hvec, i_h: int, h_tol, balanced=None):
    """The :class:`ModeTables` of hybrid loops' modes, computed together for R runs.

    ``flows`` and ``jumps`` have shape (R, m, d, d) (or (m, d, d) for one run), ``hvec`` (R, d)
    and ``h_tol`` (R,) likewise; ``balanced[r][s]`` is :func:`balance` of ``flows[r, s]``
    (computed when not given). Each run has its own sub-steps per mode (:func:`substeps`); the
    tables are as long as the longest run's and have the run first (none for one run). Each
    run's numbers are the same whatever the others: the stacked operations act on each run
    alone, and the table entries past a run's own length are those of a run built alone.

    Sub-steps are short enough that ``||G_balanced|| dt <= 0.25`` in each mode, so that ``h``
    is its degree-12 Taylor polynomial to rounding level with a rigorous remainder bound; each
    mode has its own (a stiff barrier makes the contact mode's sub-steps short, not the free
    mode's). ``h_tol`` (m) is the rounding tolerance of the switching function.

    Parameters
    ----------
    flows : ndarray, shape (R, m, d, d) or (m, d, d)
        Each run's flow per mode (1/s).
    jumps : ndarray, the shape of flows
        Each run's jump per mode.
    period : float
        Sampling period (s), or the output step.
    hvec : ndarray, shape (R, d) or (d,)
        The switching function's row (:func:`switching_row`).
    i_h : int
        Index of ``x_e`` in ``z``.
    h_tol : float or ndarray, shape (R,)
        Rounding tolerance of the switching function (m), :func:`rounding_tolerance`.
    balanced : sequence, optional
        ``balanced[r][s]``: :func:`forcepos.linalg.balance` of ``flows[r, s]``; computed when not
        given.
    """
    K = TAYLOR_ORDER
    single = np.ndim(flows) == 3
    Gs = np.asarray(flows, dtype=float).reshape((-1, *np.shape(flows)[-3:]))
    Js = np.asarray(jumps, dtype=float).reshape(Gs.shape)
    R, m, d = Gs.shape[0], Gs.shape[1], Gs.shape[-1]
    hvecs = np.asarray(hvec, dtype=float).reshape(R, d)
    h_tols = np.asarray(h_tol, dtype=float).reshape(R)
    if balanced is None:
        balanced = [[balance(G) for G in run] for run in Gs]
    norms = np.array([[b[0] for b in run] for run in balanced])  # (R, m)
    scales = np.array([[b[1] for b in run] for run in balanced])  # (R, m, d)
    nsub = np.array([[substeps(b[s], period) for s in range(m)] for b in balanced], dtype=np.int64)
    dts = period / nsub  # (R, m)
    # 2^(nb-1) <= nsub < 2^nb: any count <= nsub
    nbs = np.array([[int(n).bit_length() for n in run] for run in nsub], dtype=np.int64)
    top = nbs.max(axis=0)  # levels per mode, the longest run's
    nb = int(top.max())
    # all the exponentials in one batched call: e^{G 2^b dt} for each level, and e^{G T}
    args = [Gs[:, s] * (dts[:, s] * 2.0**b)[:, None, None] for s in range(m) for b in range(top[s])]
    args += [Gs[:, s] * period for s in range(m)]
    arg_scales = [scales[:, s] for s in range(m) for _ in range(top[s])]
    arg_scales += [scales[:, s] for s in range(m)]
    exps = expm_stack(np.stack(args, axis=1), np.stack(arg_scales, axis=1))  # (R, L, d, d)
    E = np.broadcast_to(np.eye(d), (R, m, nb, d, d)).copy()
    at = 0
    for s in range(m):
        E[:, s, : top[s]] = exps[:, at : at + top[s]]
        at += top[s]
    E[np.arange(nb)[None, None, :] >= nbs[:, :, None]] = np.eye(d)  # a run's own levels only
    S = exps[:, at:]  # (R, m, d, d)
    gk = np.empty((K + 3, R, m, d, d))  # G^k, k = 0 .. K+2
    gk[0] = np.eye(d)
    for k in range(1, K + 3):
        gk[k] = gk[k - 1] @ Gs
    inv_fact = np.array([1.0 / math.factorial(k) for k in range(K + 3)])
    powers = (gk[: K + 1] * inv_fact[: K + 1, None, None, None, None]).transpose(1, 2, 0, 3, 4)
    rows = (hvecs[:, None, None, None, :] @ powers)[..., 0, :]  # (R, m, K+1, d): hvec G^k / k!
    chunk = np.minimum(nsub, CHUNK)  # (R, m)
    C = int(chunk.max())
    grid_size = np.minimum(nsub, GRID) + 1
    P = np.broadcast_to(np.eye(d), (R, m, int(grid_size.max()), d, d)).copy()
    hrow = np.zeros((R, m, C + 1, d))
    floor = np.zeros((R, m, C, d))
    rows_dt = np.empty_like(rows)
    scal = np.empty((R, m, 4))
    for s in range(m):
        dt = dts[:, s]  # (R,)
        dt_k = dt[:, None] ** np.arange(K + 1)  # (R, K+1)
        rows_dt[:, s] = rows[:, s] * dt_k[:, :, None]
        g_norm, inv_scale = norms[:, s], 1.0 / scales[:, s]
        c_norm = scales[:, s, i_h]
        x = g_norm * dt
        remainder_dt = c_norm * np.exp(x) * x ** (K + 1)  # per unit |z / scale|_inf
        scal[:, s] = np.stack([inv_scale.max(axis=1), c_norm, g_norm, remainder_dt], axis=1)
        # Componentwise bound on |h''| over a sub-step from its left end z: curvature @ |z|,
        # with h''(dt u) = sum_k hvec G^(k+2) z (dt u)^k / k! (K+1 terms exactly, the rest
        # bounded); the 'one' component carries the tolerance.
        high = (hvecs[:, None, None, :] @ gk[2 : K + 3, :, s].transpose(1, 0, 2, 3))[..., 0, :]
        w = ((dt_k * inv_fact[: K + 1])[:, None, :] @ np.abs(high))[:, 0, :]  # (R, d)
        tail = remainder_dt / math.factorial(K + 1)
        curvature = w * (1 + 1e-12) + (tail * g_norm**2)[:, None] * inv_scale
        bend = curvature * (dt**2)[:, None] / 8.0  # chord test on a whole sub-step
        bend[:, -1] += h_tols
        c_s, g_s = int(chunk[:, s].max()), int(grid_size[:, s].max())
        grid = binary_grid(E[:, s], c_s + 1)  # (chunk + 1, R, d, d): e^{G i dt}
        hrow[:, s, : c_s + 1] = (hvecs[None, :, None, :] @ grid)[..., 0, :].transpose(1, 0, 2)
        P[:, s, :g_s] = grid[:g_s].transpose(1, 0, 2, 3)
        # |z_i| <= |e^{G i dt}| |z| componentwise: the floor of cell i from |z| at its chunk's start
        fl = np.abs(grid[:-1]).transpose(0, 1, 3, 2) @ bend[None, :, :, None]
        floor[:, s, :c_s] = fl[..., 0].transpose(1, 0, 2)
        # past a run's own sub-steps, the entries of a run built alone (zeros, identities)
        cell = np.arange(C + 1)[None, :]
        hrow[:, s][cell > chunk[:, s, None]] = 0.0
        floor[:, s][cell[:, :C] >= chunk[:, s, None]] = 0.0
        P[:, s][np.arange(P.shape[2])[None, :] >= grid_size[:, s, None]] = np.eye(d)
    # Powers of the sample map (jump, then the sample's flow) for blocks of event-free samples:
    # the post-jump states (J S)^j w from a block's first state w.
    PJ = matrix_powers(Js @ S, BLOCK + 1)  # (BLOCK + 1, R, m, d, d)
    finite = np.isfinite(PJ).all(axis=(3, 4))  # (BLOCK + 1, R, m)
    first_bad = np.argmin(finite, axis=0)
    block = np.where(finite.all(axis=0), BLOCK, np.maximum(1, first_bad - 1)).astype(np.int64)
    tables = ModeTables(
        nsub=nsub,
        dts=dts,
        chunk=chunk.astype(np.int64),
        J=np.ascontiguousarray(Js),
        S=np.ascontiguousarray(S),
        E=E,
        P=P,
        hrow=hrow,
        floor=floor,
        powers=np.ascontiguousarray(powers),
        rows=np.ascontiguousarray(rows),
        rows_dt=rows_dt,
        scal=scal,
        PJ=np.ascontiguousarray(PJ.transpose(1, 2, 0, 3, 4)),
        block=block,
    )
    return tables.run(0) if single else tables


class Stepper:
    """Steps a HybridLoop exactly, sample by sample, locating every contact event.

    Inside a sample, time is cut into sub-steps short enough (``||G_balanced|| dt <= 0.25``, per
    contact mode) that the switching function ``h = x_e - x_E`` is its degree-12 Taylor
    polynomial to rounding level, with a rigorous remainder bound. A sub-step is cleared (proved
    free of crossings) by

    1. the chord test: ``h`` has one sign at both ends and ``|h''| dt^2 / 8`` (bounded
       componentwise from the state at the start of the sub-step's chunk) is smaller than both
       end values; or
    2. the Taylor test: the polynomial cannot reach zero, or it is monotone with one sign at both
       ends.

    A whole sample is cleared at once, without a scan, when it starts near a reference sample
    of the same mode (one whose cells all passed the chord test, scanned in one chunk): ``h``
    differs from the reference's by at most ``sum_j sens_j |z_j - z_ref_j|`` over the sample
    (``sens_j`` bounds ``|h|`` from a unit change of ``z_j``: its grid values plus the chord
    floor), and the reference's least chord margin exceeds that and the tolerance. A resting
    contact then costs two matrix products per sample whatever the stiffness.

    A monotone sub-step with a sign change holds exactly one crossing (safeguarded Newton); any
    other has the roots of its polynomial isolated and the first sign change located by Brent's
    method. A touch whose penetration stays within the rounding tolerance ``64 eps`` times the
    problem's scale (about 1e-17 to 1e-14 m) counts as a graze: no contact. After a crossing the
    rest of the new mode's sub-step is certified on the local polynomial from the event state,
    so any number of events fit in one sample.

    The tables (:class:`ModeTables`) take a few MB at most, whatever the stiffness: ``h`` and
    the chord test's floor are tabulated over at most :data:`CHUNK` sub-steps, any other state
    inside a sample comes from binary tables of exponentials. The loop over samples and
    sub-steps is :func:`forcepos.simulation.kernel.run`, compiled by numba when available.
    ``tables``: this loop's :class:`ModeTables` when already built (:func:`build_tables` for
    several runs at once); they are the same numbers either way.

    Parameters
    ----------
    loop : HybridLoop
        The loop to step (:meth:`forcepos.Loop.hybrid`).
    h_scale : float
        The problem's length scale (m), for the rounding tolerance and the divergence limit.
    tables : ModeTables, optional
        This loop's tables when already built (:func:`build_tables`).
    """

    def __init__(self, loop, h_scale: float, tables: ModeTables | None = None):
        self.configure(loop, h_scale)
        if tables is None:
            flows, jumps = np.stack(loop.flow)[None], np.stack(loop.jump)[None]
            tables = build_tables(flows, jumps, loop.period, self.hvec, self.i_h, self.h_tol)
            tables = tables.run(0)
        self.tables = tables

    def configure(self, loop, h_scale: float) -> None:
        """Everything but the tables: the switching function, its tolerance, the indices.

        Parameters
        ----------
        loop : HybridLoop
            The loop to step (:meth:`forcepos.Loop.hybrid`).
        h_scale : float
            The problem's length scale (m): the switching function's rounding tolerance is 64 eps
            times it.
        """
        if loop.names[-1] != "one":  # pragma: no cover - Loop.hybrid always ends with it
            raise ValueError(f"the loop's last state must be the constant 'one'; got {loop.names}")
        self.period = loop.period
        self.i_h = loop.index("x_e")
        self.i_xr = loop.index("x_r")
        self.barrier = float(loop.barrier)
        self.hvec = switching_row(loop.names, self.barrier)
        # Positions within this of the barrier are on it: the rounding level of x_e - x_E.
        self.h_tol = rounding_tolerance(h_scale)

    @property
    def n_sub(self) -> tuple:
        """Sub-steps per sample in each mode (free, contact)."""
        return tuple(int(n) for n in self.tables.nsub)

    def run(self, z0, s, n, limit, max_events, *, compiled=None):
        """Step ``n`` samples from the pre-jump state ``z0`` at t = 0 in mode ``s``.

        The run stops, flagged as diverged, where ``|x_r - x_E|`` or ``|x_e - x_E|`` would
        exceed ``limit`` (m), and after ``max_events`` contact events. ``compiled``: True waits
        for the compiled kernel, False runs it as plain Python, None (default) takes the compiled
        one if it is ready or the run is long. Returns a dict of arrays.

        Parameters
        ----------
        z0 : ndarray, shape (d,)
            The state before the jump at t = 0 (positions from the loop's origin, the constant 1
            last).
        s : int
            The contact mode at t = 0 (0 free, 1 in contact).
        n : int
            Samples to step.
        limit : float
            The divergence limit (m): ``|x_r - x_E|`` or ``|x_e - x_E|`` beyond it stops the run.
        max_events : int
            Most contact events the run keeps before it stops.
        compiled : bool or None
            ``True`` waits for the compiled kernel, ``False`` runs it as plain Python, ``None``
            takes the compiled one if ready or the run is long.
        """
        fn = None
        if compiled is not False:
            cells = n * int(self.tables.nsub.max())
            fn = jit.compiled(wait=compiled is True or cells > _PYTHON_CELLS)
        if fn is None:
            fn = kernel.run
        d = len(z0)
        pre = np.empty((n + 1, d))
        post = np.empty((n + 1, d))
        sample_mode = np.empty(n + 1, dtype=np.int8)
        n_done, status, mode, ev_t, ev_s, ev_z = fn(
            np.ascontiguousarray(z0, dtype=float),
            int(s),
            int(n),
            float(limit),
            self.barrier,
            self.hvec,
            self.i_h,
            self.i_xr,
            float(self.h_tol),
            float(self.period),
            *self.tables.arguments(),
            int(max_events),
            pre,
            post,
            sample_mode,
        )
        return run_output(
            pre, post, sample_mode, n_done, status, mode, (ev_t, ev_s, ev_z), self.period
        )


def run_output(pre, post, sample_mode, n_done, status, mode, events, period) -> dict:
    """The kernel's outputs of one run as a dict (the samples done, the events up to the
    last of them, whether it diverged or reached the event cap), or a RuntimeError.

    Parameters
    ----------
    pre : ndarray, shape (n+1, d)
        States before the jump at each sample, as the kernel filled them.
    post : ndarray, shape (n+1, d)
        States after it.
    sample_mode : ndarray of int8, shape (n+1,)
        The contact mode at each sample.
    n_done : int
        Samples done.
    status : int
        What ended the run: :data:`~forcepos.simulation.kernel.COMPLETED`, ``DIVERGED``,
        ``EVENT_CAP`` or ``CELL_CAP``.
    mode : int
        The contact mode at the end.
    events : tuple of ndarray
        ``(times (s), modes, states)`` of the contact events.
    period : float
        Sampling period (s).
    """
    if status == kernel.CELL_CAP:
        raise RuntimeError(f"more than {kernel.MAX_EVENTS_PER_CELL} contact events in one sub-step")
    ev_t, ev_s, ev_z = events
    keep = ev_t <= n_done * period * (1 + 1e-15)
    return {
        "pre": pre[: n_done + 1],
        "post": post[: n_done + 1],
        "sample_mode": sample_mode[: n_done + 1],
        "event_t": ev_t[keep],
        "event_mode": ev_s[keep],
        "event_z": ev_z[keep],
        "diverged": status == kernel.DIVERGED,
        "capped": status == kernel.EVENT_CAP,
        "mode": int(mode),
    }

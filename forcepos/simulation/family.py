"""The hybrid maps of many loops that differ only in their scenario parameters, computed together."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..hybrid import position_origins
from ..options import SCENARIO, check_settings

__all__ = ["LoopFamily", "loop_family", "family_of_loops"]


@dataclass(frozen=True, eq=False)
class LoopFamily:
    """The hybrid maps of N loops of one structure (:class:`forcepos.loop.HybridLoop` per run).

    Attributes
    ----------
    names : tuple of str
        The components of ``z`` (the same for every run).
    period : float
        Sampling period (s), or the output step of a continuous controller.
    flows, jumps : ndarray, shape (N, 2, d, d)
        Each run's ``HybridLoop.flow`` and ``HybridLoop.jump`` (free, contact).
    u_rows : ndarray, shape (N, 2, d)
        Each run's ``HybridLoop.signals["u"]``.
    origins, barriers : ndarray, shape (N,)
        Each run's ``HybridLoop.origin`` and ``HybridLoop.barrier`` (m).
    offsets : ndarray, shape (N, d)
        Each run's ``HybridLoop.offsets``.
    loops : dict
        The :class:`~forcepos.loop.Loop` objects built on the way, by run.
    """

    names: tuple
    period: float
    flows: np.ndarray
    jumps: np.ndarray
    u_rows: np.ndarray
    origins: np.ndarray
    barriers: np.ndarray
    offsets: np.ndarray
    loops: dict


def loop_family(template, make_loop, scenario: dict) -> LoopFamily:
    """The hybrid maps of the loops ``make_loop(setting)``, one per run of ``scenario``.

    ``template`` is one loop of the family (the first run's); ``make_loop`` builds the loop of
    a dict of :data:`forcepos.options.SCENARIO` values (the options fixed); ``scenario`` holds arrays of shape
    (N,) of those values. The maps are computed together
    (:meth:`forcepos.loop.Loop.hybrid_maps`), each run's the numbers of its own loop; every
    run's values are checked against the validity envelope (a ValueError for the first run
    outside it, as building its loop raises). A loop with an observer gets each run's loop.

    Parameters
    ----------
    template : Loop
        One loop of the family (the first run's).
    make_loop : callable
        ``make_loop(setting) -> Loop`` for a dict of :data:`forcepos.options.SCENARIO` values.
    scenario : dict of str -> array_like, shape (N,)
        ``k_E`` (N/m), ``k_f`` (m/N), ``x_E``, ``x_d`` (m), ``f_d`` (N) of each run.
    """
    columns = {name: np.asarray(scenario[name], dtype=float) for name in SCENARIO}
    _check_runs(columns)
    if template.observer is not None:
        N = len(columns["k_E"])
        return family_of_loops(
            [make_loop({k: float(v[i]) for k, v in columns.items()}) for i in range(N)]
        )
    flows, jumps, u_rows = template.hybrid_maps(**columns)
    hybrid = template.hybrid()
    origins = position_origins(columns["x_E"], columns["x_d"])
    # the offsets carry the origin (the plant's positions): where, a loop at origin 1 shows
    unit = template
    if hybrid.origin != 1.0:
        unit = make_loop({**_scalars(template), "x_E": 1.0, "x_d": 1.0})
    pattern = unit.hybrid().offsets  # 1 where the origin is added, else 0
    return LoopFamily(
        names=hybrid.names,
        period=hybrid.period,
        flows=flows,
        jumps=jumps,
        u_rows=u_rows,
        origins=origins,
        barriers=columns["x_E"] - origins,
        offsets=origins[:, None] * pattern[None, :],
        loops={},
    )


def family_of_loops(loops) -> LoopFamily:
    """The :class:`LoopFamily` of given loops (of one structure), each run's maps its own.

    Parameters
    ----------
    loops : sequence of Loop
        Loops of one structure (the same parts, options and implementation).
    """
    hybrids = [loop.hybrid() for loop in loops]
    N = len(hybrids)
    return LoopFamily(
        names=hybrids[0].names,
        period=hybrids[0].period,
        flows=np.stack([np.stack(h.flow) for h in hybrids]),
        jumps=np.stack([np.stack(h.jump) for h in hybrids]),
        u_rows=np.stack([np.stack(h.signals["u"]) for h in hybrids]),
        origins=np.array([h.origin for h in hybrids]),
        barriers=np.array([h.barrier for h in hybrids]),
        offsets=np.stack([h.offsets for h in hybrids]).reshape(N, -1),
        loops=dict(enumerate(loops)),
    )


def _scalars(loop) -> dict:
    """The scenario parameters of ``loop`` as a dict."""
    return {name: getattr(loop, name) for name in SCENARIO}


def _check_runs(columns: dict) -> None:
    """Every run's values inside the validity envelope (:func:`forcepos.options.check_settings`,
    naming the first run outside it)."""
    for name, values in columns.items():
        check_settings(name, values)

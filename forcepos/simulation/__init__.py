"""Exact hybrid simulation of a loop with unilateral contact and a sampled controller (section 5).

- :mod:`~forcepos.simulation.run`: :func:`simulate_loop` (what :meth:`forcepos.Loop.simulate`
  runs) and :func:`event_horizon`;
- :mod:`~forcepos.simulation.classify`: :func:`classify`, where a run goes after its transient
  (at rest, periodic, chaotic, diverging), decided exactly;
- :mod:`~forcepos.simulation.stepper`: the exact stepper of a :class:`~forcepos.hybrid.HybridLoop`;
- :mod:`~forcepos.simulation.kernel`: the stepper's inner loop (numerics, compiled by numba);
- :mod:`~forcepos.simulation.result`: :class:`SimulationResult` with the dense output;
- :mod:`~forcepos.simulation.family`: the hybrid maps of many loops at once;
- :mod:`~forcepos.simulation.batch`: many runs at once and :class:`BatchResult`.

Nothing here builds a loop from a controller (that is :mod:`forcepos.shortcuts`'s), so the loop
may run its own simulation (:meth:`forcepos.Loop.simulate`).
"""

from .batch import BatchResult, simulate_batch_loop
from .classify import Classification, PeriodicOrbit, classify
from .result import SETTLE_WINDOW, ContactEvent, SimulationResult
from .run import DIVERGENCE_LIMIT, MAX_SAMPLES, MEMORY_BUDGET, event_horizon, simulate_loop

__all__ = [
    "SimulationResult",
    "ContactEvent",
    "simulate_loop",
    "simulate_batch_loop",
    "event_horizon",
    "classify",
    "Classification",
    "PeriodicOrbit",
    "MAX_SAMPLES",
    "MEMORY_BUDGET",
    "DIVERGENCE_LIMIT",
    "BatchResult",
    "SETTLE_WINDOW",
]

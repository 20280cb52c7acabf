"""Exact hybrid simulation of the force loop with unilateral contact and a sampled controller (section 5).

- :mod:`~forcepos.simulation.run`: :func:`simulate`, :func:`build_loop` and :func:`event_horizon`;
- :mod:`~forcepos.simulation.stepper`: the exact stepper of a :class:`~forcepos.loop.HybridLoop`;
- :mod:`~forcepos.simulation.kernel`: the stepper's inner loop (compiled by numba);
- :mod:`~forcepos.simulation.result`: :class:`SimulationResult` with the dense output;
- :mod:`~forcepos.simulation.batch`: :func:`simulate_batch` and :class:`BatchResult`.
"""

from ..loop import HybridLoop
from .batch import SETTLE_WINDOW, BatchResult, simulate_batch
from .result import ContactEvent, SimulationResult
from .run import (
    DIVERGENCE_LIMIT,
    MAX_SAMPLES,
    MEMORY_BUDGET,
    build_loop,
    event_horizon,
    simulate,
    simulate_loop,
)

__all__ = [
    "HybridLoop",
    "build_loop",
    "SimulationResult",
    "ContactEvent",
    "simulate",
    "simulate_loop",
    "event_horizon",
    "MAX_SAMPLES",
    "MEMORY_BUDGET",
    "DIVERGENCE_LIMIT",
    "simulate_batch",
    "BatchResult",
    "SETTLE_WINDOW",
]

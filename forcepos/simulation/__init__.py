"""Exact hybrid simulation of the force loop with unilateral contact and a sampled controller (section 5).

- :mod:`~forcepos.simulation.run`: :func:`simulate` and :func:`build_loop`;
- :mod:`~forcepos.simulation.stepper`: the exact stepper of a :class:`~forcepos.loop.HybridLoop`;
- :mod:`~forcepos.simulation.result`: :class:`SimulationResult` with the dense output.
"""

from ..loop import HybridLoop
from .result import ContactEvent, SimulationResult
from .run import DIVERGENCE_LIMIT, MAX_SAMPLES, build_loop, simulate, simulate_loop

__all__ = [
    "HybridLoop",
    "build_loop",
    "SimulationResult",
    "ContactEvent",
    "simulate",
    "simulate_loop",
    "MAX_SAMPLES",
    "DIVERGENCE_LIMIT",
]

"""forcepos: combined position/force control of a one-dimensional manipulator."""

from . import envelope, parts, tables
from ._table import Table
from .analysis import (
    G_E,
    INTEGRATORS,
    BoundPrecisionError,
    ForceGainBound,
    Gl,
    Go,
    Gp,
    RootLocus,
    SteadyState,
    Verdict,
    force_gain_bound,
    force_loop_poles,
    force_loop_polynomials,
    gp_step_response,
    loop_gain_bound,
    loop_poles,
    loop_root_locus,
    loop_verdict,
    max_force_gain,
    open_loop_poles,
    root_locus,
    sampled_loop_matrix,
    stability,
    steady_state,
)
from .design import PositionController, closed_loop_polynomial, design_position_controller
from .loop import HybridLoop, Loop
from .model import Plant
from .simulation import ContactEvent, SimulationResult, build_loop, simulate, simulate_loop

__all__ = [
    "Plant",
    "PositionController",
    "design_position_controller",
    "closed_loop_polynomial",
    "Gp",
    "Go",
    "G_E",
    "Gl",
    "open_loop_poles",
    "force_loop_polynomials",
    "force_loop_poles",
    "sampled_loop_matrix",
    "ForceGainBound",
    "BoundPrecisionError",
    "force_gain_bound",
    "max_force_gain",
    "Verdict",
    "stability",
    "RootLocus",
    "root_locus",
    "SteadyState",
    "steady_state",
    "gp_step_response",
    "INTEGRATORS",
    "simulate",
    "SimulationResult",
    "ContactEvent",
    "Loop",
    "HybridLoop",
    "loop_poles",
    "loop_verdict",
    "loop_gain_bound",
    "loop_root_locus",
    "simulate_loop",
    "parts",
    "envelope",
    "build_loop",
    "Table",
    "tables",
]

__version__ = "0.1.0"

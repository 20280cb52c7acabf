"""forcepos: combined position/force control of a one-dimensional manipulator, exact where the maths allows.

The library: the plant (:class:`Plant`), the position controller and its design
(:func:`design_position_controller`), the one closed loop every matrix, bound and simulation
comes from (:class:`Loop`), and the report's questions as functions of a controller
(:mod:`forcepos.shortcuts`). The tools built on it are modules of their own
(:mod:`forcepos.search`, :mod:`forcepos.sampling`, :mod:`forcepos.montecarlo`,
:mod:`forcepos.designs`, :mod:`forcepos.parallel`); the study of the report sits above it
(:mod:`forcepos.study`), with the drawing (:mod:`forcepos.plots`), the explorers
(:mod:`forcepos.widgets`) and the report (:mod:`forcepos.report`). ``import forcepos`` loads the
library only.
"""

from . import envelope, options, parts
from ._checks import ArgumentTypeError
from ._table import Table
from .analysis import (
    SCAN_RTOL,
    BoundPrecisionError,
    Equilibrium,
    ForceGainBound,
    FreeDrift,
    FreeMotionBound,
    FrequencyResponse,
    IntegralBound,
    IntegralRegion,
    LoopMargins,
    RobustBound,
    RootLocus,
    StableRegion,
    SteadyState,
    Verdict,
    steady_state,
)
from .controller import ControllerPeriodWarning, PositionController
from .design import design_gains, design_position_controller
from .hybrid import HybridLoop
from .loop import Loop
from .observer import Observer, design_observer
from .options import INTEGRATORS, LOOP_OPTIONS, SENSORS
from .plant import Plant
from .reduction import closed_loop_polynomial
from .shortcuts import (
    G_E,
    Gl,
    Go,
    Gp,
    force_gain_bound,
    force_loop_frequency_response,
    force_loop_margins,
    force_loop_poles,
    force_loop_polynomials,
    free_motion_force_bound,
    gp_step_response,
    integral_gain_bound,
    integral_region,
    max_force_gain,
    open_loop_poles,
    robust_gain_bound,
    root_locus,
    sampled_loop_matrix,
    simulate,
    simulate_batch,
    stability,
    stable_region,
    step_performance,
    step_response,
)
from .simulation import (
    BatchResult,
    Classification,
    ContactEvent,
    PeriodicOrbit,
    SimulationResult,
    classify,
    event_horizon,
)

__all__ = [
    # the plant, the controller, the loop
    "Plant",
    "PositionController",
    "design_position_controller",
    "design_gains",
    "closed_loop_polynomial",
    "ControllerPeriodWarning",
    "Observer",
    "design_observer",
    "Loop",
    "HybridLoop",
    "INTEGRATORS",
    "LOOP_OPTIONS",
    "SENSORS",
    # the report's questions of a controller (forcepos.shortcuts)
    "Gp",
    "Go",
    "G_E",
    "Gl",
    "open_loop_poles",
    "force_loop_polynomials",
    "force_loop_poles",
    "sampled_loop_matrix",
    "force_gain_bound",
    "max_force_gain",
    "robust_gain_bound",
    "stable_region",
    "stability",
    "root_locus",
    "force_loop_margins",
    "force_loop_frequency_response",
    "integral_gain_bound",
    "integral_region",
    "free_motion_force_bound",
    "gp_step_response",
    "step_performance",
    "step_response",
    "simulate",
    "simulate_batch",
    # results
    "ForceGainBound",
    "BoundPrecisionError",
    "SCAN_RTOL",
    "Verdict",
    "RobustBound",
    "StableRegion",
    "RootLocus",
    "LoopMargins",
    "FrequencyResponse",
    "IntegralBound",
    "IntegralRegion",
    "FreeMotionBound",
    "Equilibrium",
    "FreeDrift",
    "SteadyState",
    "steady_state",
    "SimulationResult",
    "ContactEvent",
    "BatchResult",
    "event_horizon",
    "classify",
    "Classification",
    "PeriodicOrbit",
    # helpers
    "Table",
    "ArgumentTypeError",
    "envelope",
    "options",
    "parts",
]

__version__ = "0.1.0"

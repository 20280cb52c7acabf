"""Live explorers for the notebooks: ipywidgets controls wired to the forcepos core and to forcepos.plots."""

# controls: ranges, slider factories, readout text; base: Explorer, its state and cache;
# force_loop, position_design, simulation: one explorer each.

from .base import Explorer
from .controls import (
    DELTA_RANGE,
    F_D_RANGE,
    K_E_RANGE,
    K_F_RANGE,
    POLE_RANGE,
    T_RANGE,
    readout_html,
)
from .force_loop import ForceLoopExplorer
from .position_design import PositionDesignExplorer
from .simulation import SimulationExplorer

__all__ = [
    "Explorer",
    "PositionDesignExplorer",
    "ForceLoopExplorer",
    "SimulationExplorer",
    "readout_html",
    "POLE_RANGE",
    "K_E_RANGE",
    "K_F_RANGE",
    "T_RANGE",
    "F_D_RANGE",
    "DELTA_RANGE",
]

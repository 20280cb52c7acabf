"""Live explorers for the notebooks: ipywidgets controls wired to the forcepos core and to forcepos.plots."""

# controls: slider ranges and factories, range checks, readout text; base: Explorer, its state
# and cache; force_loop, position_design, simulation, beyond: one explorer each.
# Every public name of these modules is re-exported here.

from . import (
    base,
    beyond,
    controls,
    digital,
    force_loop,
    position_design,
    robustness,
    simulation,
)
from .base import *  # noqa: F403
from .beyond import *  # noqa: F403
from .controls import *  # noqa: F403
from .digital import *  # noqa: F403
from .force_loop import *  # noqa: F403
from .position_design import *  # noqa: F403
from .robustness import *  # noqa: F403
from .simulation import *  # noqa: F403

__all__ = [
    *base.__all__,
    *force_loop.__all__,
    *position_design.__all__,
    *simulation.__all__,
    *beyond.__all__,
    *digital.__all__,
    *robustness.__all__,
    *controls.__all__,
]

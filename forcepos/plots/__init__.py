"""Drawing for the study: functions that take axes and return their artists for live updates."""

# figure: new_figure, verdict text, stale artists; planes: root loci (Figs. 6, 7) and pole maps;
# time_response: simulation runs (Figs. 8-15); design: the step of Gp(s) and the plant's modes;
# frequency: Bode and Nyquist of the force loop with its margins, the phase the sampling costs;
# impact: the first contact's force pulse, contact events per second over a long run.
# Every public name of these modules is re-exported here.

# extensions: section IV's (k_f, k_i) region, runs against their rest state, the wrist's forces;
# digital: the bound against the sampling period, the speed/bound trade-off map, step responses;
# robustness: Monte Carlo histograms and maps of the bouncing probability over (k_f, k_E).
from . import (
    design,
    digital,
    extensions,
    figure,
    frequency,
    impact,
    planes,
    robustness,
    time_response,
)
from .design import *  # noqa: F403
from .digital import *  # noqa: F403
from .extensions import *  # noqa: F403
from .figure import *  # noqa: F403
from .frequency import *  # noqa: F403
from .impact import *  # noqa: F403
from .planes import *  # noqa: F403
from .robustness import *  # noqa: F403
from .time_response import *  # noqa: F403

__all__ = [
    *figure.__all__,
    *planes.__all__,
    *time_response.__all__,
    *design.__all__,
    *frequency.__all__,
    *impact.__all__,
    *extensions.__all__,
    *digital.__all__,
    *robustness.__all__,
]

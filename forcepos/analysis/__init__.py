"""The analysis of a loop in contact (eqs. 10-24): transfer functions, poles, exact stability bounds, root loci, margins, steady states and what a run shows.

Each module holds functions of a :class:`forcepos.Loop` (or of a simulated run); the loop's
methods (``loop.gain_bound()``, ``loop.verdict()``, ...) are one line over them, and
:mod:`forcepos.shortcuts` asks the same questions of the report's loop from a controller.
Nothing here builds a loop of its own or imports :mod:`forcepos.loop`:

- :mod:`~forcepos.analysis.transfer`: ``Go``, ``G_E``, ``Gl`` and the poles of the position and
  force loops, continuous and sampled;
- :mod:`~forcepos.analysis.bounds`: the exact bounds in ``k_f k_E`` (the tables' "max k_f k_E"),
  continuous and sampled, certified on the loop's own eigenvalues;
- :mod:`~forcepos.analysis.crossings`: where a loop affine in one gain crosses the stability
  boundary (imaginary axis, unit circle), on stacks of loops;
- :mod:`~forcepos.analysis.verdict`: stability verdicts for readouts;
- :mod:`~forcepos.analysis.locus`: root loci (Figs. 6, 7), s-plane and sampled z-plane;
- :mod:`~forcepos.analysis.margins`: the open loop ``k_f k_E Go`` cut at ``k_f``, its frequency
  response and gain and phase margins, continuous and sampled;
- :mod:`~forcepos.analysis.impact`: impact and bouncing in a simulated run;
- :mod:`~forcepos.analysis.steady`: the steady states of eqs. (19)-(24);
- :mod:`~forcepos.analysis.response`: the free-motion step response;
- :mod:`~forcepos.analysis.integral`: integral force control ``H = k_f + k_i/s``, the exact
  ``(k_f, k_i)`` stability region and the largest stable ``k_i`` (section IV);
- :mod:`~forcepos.analysis.equilibria`: rest states with integral action and a residual force,
  the off-barrier equilibrium, the free-space drift (section IV);
- :mod:`~forcepos.analysis.sensor`: the wrist sensor's free-motion bound in ``k_f``;
- :mod:`~forcepos.analysis.robust`: the largest ``k_f`` stable for every ``k_E`` of a range
  (exact in continuous time), and the stable region in ``(k_E, k_f)`` as curves;
- :mod:`~forcepos.analysis.roots`: the one root finder: eigenvalues and companion-matrix roots
  of (stacks of) real matrices and polynomials, polished.
"""

from .bounds import SCAN_RTOL, BoundPrecisionError, ForceGainBound
from .equilibria import Equilibrium, FreeDrift
from .impact import Bouncing, CriticalPair, Impact, bouncing, critical_pair, first_impact
from .integral import IntegralBound, IntegralRegion
from .locus import Asymptotes, RootLocus
from .margins import FrequencyResponse, LoopMargins, sampling_phase_lag
from .robust import RobustBound, StableRegion
from .sensor import FreeMotionBound
from .steady import SteadyState, steady_force, steady_state
from .verdict import Verdict

__all__ = [
    "ForceGainBound",
    "BoundPrecisionError",
    "SCAN_RTOL",
    "Verdict",
    "RobustBound",
    "StableRegion",
    "RootLocus",
    "Asymptotes",
    "LoopMargins",
    "FrequencyResponse",
    "sampling_phase_lag",
    "Impact",
    "first_impact",
    "Bouncing",
    "bouncing",
    "CriticalPair",
    "critical_pair",
    "SteadyState",
    "steady_force",
    "steady_state",
    "IntegralBound",
    "IntegralRegion",
    "Equilibrium",
    "FreeDrift",
    "FreeMotionBound",
]

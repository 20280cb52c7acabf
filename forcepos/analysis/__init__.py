"""Constrained motion and the force loop: transfer functions, poles, exact stability bounds, root loci, steady states (eqs. 10-24).

Every function here derives its numbers from the one loop model, :class:`forcepos.loop.Loop`;
the ``loop_*`` functions take a loop itself (any parts), the others build the report's loop from
a controller and the barrier:

- :mod:`~forcepos.analysis.transfer`: ``Gp``, ``Go``, ``G_E``, ``Gl``; the poles of the position
  and force loops, continuous and sampled;
- :mod:`~forcepos.analysis.bounds`: the exact bounds in ``k_f k_E`` (the tables' "max k_f k_E"),
  continuous and sampled;
- :mod:`~forcepos.analysis.batch`: the same exact bounds for many designs at once
  (``force_gain_bounds`` over ``(N, 5)`` pole sets, vectorized);
- :mod:`~forcepos.analysis.verdict`: stability verdicts for readouts;
- :mod:`~forcepos.analysis.locus`: root loci (Figs. 6, 7), s-plane and sampled z-plane;
- :mod:`~forcepos.analysis.margins`: the open loop ``k_f k_E Go`` cut at ``k_f``, its frequency
  response and gain and phase margins, continuous and sampled;
- :mod:`~forcepos.analysis.impact`: impact and bouncing in a simulated run;
- :mod:`~forcepos.analysis.steady`: the steady states of eqs. (19)-(24);
- :mod:`~forcepos.analysis.response`: the step response of ``Gp``;
- :mod:`~forcepos.analysis.integral`: integral force control ``H = k_f + k_i/s``, the exact
  ``(k_f, k_i)`` stability region and the largest stable ``k_i`` (section IV);
- :mod:`~forcepos.analysis.equilibria`: rest states with integral action and a residual force,
  the off-barrier equilibrium, the free-space drift (section IV);
- :mod:`~forcepos.analysis.sensor`: the wrist sensor's free-motion bound in ``k_f``.
"""

from ..loop import INTEGRATORS
from .batch import UNSTABLE_AT_ZERO, analog_gain_bound, force_gain_bounds
from .bounds import (
    SCAN_RTOL,
    BoundPrecisionError,
    ForceGainBound,
    force_gain_bound,
    loop_gain_bound,
    max_force_gain,
)
from .equilibria import Equilibrium, FreeDrift, contact_equilibrium, free_drift, free_equilibrium
from .impact import Bouncing, CriticalPair, Impact, bouncing, critical_pair, first_impact
from .integral import (
    IntegralBound,
    IntegralRegion,
    integral_gain_bound,
    integral_region,
    loop_integral_bound,
    loop_integral_region,
)
from .locus import Asymptotes, RootLocus, loop_root_locus, root_locus
from .margins import (
    FrequencyResponse,
    LoopMargins,
    force_loop_frequency_response,
    force_loop_margins,
    loop_frequency_response,
    loop_margins,
    sampling_phase_lag,
)
from .response import gp_step_response
from .sensor import FreeMotionBound, free_motion_force_bound, loop_free_motion_bound
from .steady import SteadyState, steady_force, steady_state
from .transfer import (
    G_E,
    Gl,
    Go,
    Gp,
    force_loop_poles,
    force_loop_polynomials,
    loop_poles,
    open_loop_poles,
    sampled_loop_matrix,
)
from .verdict import Verdict, loop_verdict, stability

__all__ = [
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
    "force_gain_bounds",
    "analog_gain_bound",
    "UNSTABLE_AT_ZERO",
    "Verdict",
    "stability",
    "RootLocus",
    "Asymptotes",
    "root_locus",
    "LoopMargins",
    "FrequencyResponse",
    "force_loop_margins",
    "loop_margins",
    "force_loop_frequency_response",
    "loop_frequency_response",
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
    "gp_step_response",
    "INTEGRATORS",
    "SCAN_RTOL",
    "loop_poles",
    "loop_gain_bound",
    "loop_verdict",
    "loop_root_locus",
    "IntegralBound",
    "integral_gain_bound",
    "loop_integral_bound",
    "IntegralRegion",
    "integral_region",
    "loop_integral_region",
    "Equilibrium",
    "contact_equilibrium",
    "free_equilibrium",
    "FreeDrift",
    "free_drift",
    "FreeMotionBound",
    "free_motion_force_bound",
    "loop_free_motion_bound",
]

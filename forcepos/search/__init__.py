"""The library's design search: the speed/force-gain trade-off map of pole sets and the search for the best pole set under a step spec.

- :mod:`~forcepos.search.tradeoff`: designs of a pole family (:func:`pole_family`,
  :func:`design`), each candidate's free-motion step and force-gain bound (:func:`evaluate`,
  :func:`bounds_of`), the trade-off map (:func:`tradeoff_map`);
- :mod:`~forcepos.search.best`: :func:`random_search`, :func:`best_poles` and
  :func:`verify_step` (the step of a design as it runs, simulated).

The free-motion step (:func:`step_performance`, :func:`step_response`, :data:`BAND`,
:data:`STEP`) is :mod:`forcepos.analysis.response`'s, named here for the searches' readers.
"""

from ..analysis.response import BAND, STEP, StepPerformance
from ..shortcuts import step_performance, step_response
from .best import BestDesign, SearchResult, StepCheck, best_poles, random_search, verify_step
from .tradeoff import (
    DESIGNS,
    SEARCH_RANGE,
    Candidate,
    TradeoffMap,
    bounds_of,
    check_domain,
    design,
    evaluate,
    pole_family,
    poles_text,
    tradeoff_map,
)

__all__ = [
    "SEARCH_RANGE",
    "DESIGNS",
    "check_domain",
    "design",
    "pole_family",
    "TradeoffMap",
    "tradeoff_map",
    "Candidate",
    "evaluate",
    "bounds_of",
    "poles_text",
    "BAND",
    "STEP",
    "StepPerformance",
    "step_performance",
    "step_response",
    "best_poles",
    "BestDesign",
    "random_search",
    "SearchResult",
    "verify_step",
    "StepCheck",
]

"""IPOPT with exact continuous-time limits on the segment times (public entry point).

The NLP is built in :mod:`delta_ocp.nlp_build` (once per shape, cached) and solved,
certified and multi-started in :mod:`delta_ocp.nlp_solve`.
"""

from .nlp_build import (
    DEFAULT_GRID_INTERVALS,
    IPOPT_OPTIONS,
    SegmentTimeNLP,
    build_segment_time_nlp,
    cached_segment_time_nlp,
)
from .nlp_solve import StartOutcome, certify_by_scaling, solve_ipopt

__all__ = [
    "DEFAULT_GRID_INTERVALS",
    "IPOPT_OPTIONS",
    "SegmentTimeNLP",
    "StartOutcome",
    "build_segment_time_nlp",
    "cached_segment_time_nlp",
    "certify_by_scaling",
    "solve_ipopt",
]

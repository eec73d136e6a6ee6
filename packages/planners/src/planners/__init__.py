"""Sampling-based planners for the SafeNav envs (no torch).

* :func:`plan` with a :class:`PlannerConfig`: RRT with Dubins steering (``"rrt-dubins"``) and
  RRT* (``"rrt-star"``, on the Dubins car or on plain R²) on OMPL, with the car's exact footprint
  as the validity check (:class:`FootprintChecker`, about 2 µs a pose);
* :func:`track` with a :class:`TrackerConfig`: a plan driven in the POLAMP simulator by pure
  pursuit, so it is measured exactly as the learners are;
* :mod:`planners.evaluation`: every validation task planned and driven, R runs with different
  seeds, and the paper's table row (SR, CR, MTSC, TTR, PT); ``apps/plan.py`` is its CLI.
"""

from planners.footprint import DiscChecker, FootprintChecker
from planners.planning import (
    PLANNERS,
    PlannerConfig,
    PlanResult,
    plan,
    process_seed,
    seed_process,
)
from planners.tracking import TrackerConfig, track

__all__ = [
    "PLANNERS",
    "DiscChecker",
    "FootprintChecker",
    "PlanResult",
    "PlannerConfig",
    "TrackerConfig",
    "plan",
    "process_seed",
    "seed_process",
    "track",
]

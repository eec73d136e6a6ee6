"""Lyapunov-RRT (Xiong et al. 2022, "model-free neural Lyapunov control"): a controller
co-learned with a neural Lyapunov function, following an RRT* path through a monitor.

* :mod:`planners.lyapunov.roa`: the region-of-attraction table over ~10 levels of V, built by
  a search over states from a batched V and a convergence predicate, saved as safetensors + JSON;
* :mod:`planners.lyapunov.monitor`: moves the controller's subgoal along the R² path while the
  clearance exceeds the ROA radius (or, disabled, as the authors' POLAMP fork: waypoints);
* :mod:`planners.lyapunov.networks`: V(s), Q_V(s, a) and the Lyapunov loss (torch).

This package imports numpy only; torch is imported by :mod:`planners.lyapunov.networks`
alone, and safetensors only when a table is saved or loaded (both come with the
``planners[lyapunov]`` extra). ``import planners`` never imports this subpackage. The design
note is ``packages/planners/docs/lyapunov_rrt.md``.
"""

from planners.lyapunov.monitor import Monitor, MonitorConfig, SubgoalChoice
from planners.lyapunov.roa import (
    RoaTable,
    build_roa_table,
    converges_by_rollout,
    load_roa_table,
    save_roa_table,
)

__all__ = [
    "Monitor",
    "MonitorConfig",
    "RoaTable",
    "SubgoalChoice",
    "build_roa_table",
    "converges_by_rollout",
    "load_roa_table",
    "save_roa_table",
]

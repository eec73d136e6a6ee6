"""The Lyapunov-RRT monitor: slide the controller's subgoal along an R² path, as far as the ROA
allows (Xiong et al. 2022; the authors' ``Monitor.choose_step_size`` in
``mfnlc/monitor/monitor.py``).

At every control step the monitor tries candidate subgoals ahead of the current one along the
path: ``max_step`` m ahead, then shrinking by ``search_step`` m at a time, and last the current
subgoal itself. A candidate g is accepted when its clearance (distance to the nearest obstacle)
exceeds its radius

    r(g) = max(ROA radius of the level of V(s − g), ‖robot − g‖),

the first term from the :class:`~planners.lyapunov.roa.RoaTable`, the second because the robot
is itself that far from g. Inside {V ≤ c} the robot stays within r(g) of g while it converges,
so it cannot reach an obstacle. The authors' monitor, when no step passes, hands out the
smallest step anyway; this one then hands out nothing (``select`` returns None) and the caller
stops the robot: no subgoal is ever given whose clearance is below its radius.

With ``enabled=False`` it behaves as the authors' POLAMP fork, which drops the monitor
(``monitor = None`` in ``mfnlc/exps/hierachical/custom_rrt_lyapunov/base.py``): the subgoal is
the next waypoint of the path (here every ``max_step`` m of arc length, and its end), and moves
to the one after once the robot is within ``arrive_radius`` of it; nothing is checked.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planners.lyapunov.roa import RoaTable

__all__ = ["ClearanceFunction", "Monitor", "MonitorConfig", "SubgoalChoice", "ValueAt"]

ClearanceFunction = Callable[[NDArray[np.float64]], NDArray[np.float64]]
"""Distance, m, from each point ``(K, 2)`` to the nearest obstacle: ``(K,)`` (for example
:meth:`planners.DiscChecker.clearance` with the robot's radius)."""
ValueAt = Callable[[NDArray[np.float64]], NDArray[np.float64]]
"""V of the robot's current state taken relative to each candidate subgoal ``(K, 2)``: ``(K,)``."""


@dataclass(frozen=True)
class MonitorConfig:
    """How the monitor moves the subgoal (defaults: the SPEIS paper's Lyapunov-RRT settings)."""

    enabled: bool = True
    """Check the ROA (the method); False: the authors' POLAMP fork, waypoints without checks."""
    max_step: float = 5.0
    """Longest move of the subgoal along the path per call, m (paper: step_max 5; the authors'
    Safety-Gym default 0.2); with ``enabled=False``, the waypoint spacing."""
    search_step: float = 0.1
    """The step shrinks by this much per try, m (paper: step_search 0.1; authors 0.01)."""
    arrive_radius: float = 0.5
    """``enabled=False`` only: the robot within this distance of its waypoint moves it on, m."""
    fallback: Literal["stop", "smallest-step"] = "stop"
    """When no candidate passes: ``"stop"`` hands out nothing (the method's guarantee);
    ``"smallest-step"`` is the authors' ``choose_step_size``: the subgoal moves by
    ``search_step`` anyway, *uncertified* (``SubgoalChoice.certified`` False). For comparison
    only: it breaks the guarantee."""

    def __post_init__(self) -> None:
        if self.fallback not in ("stop", "smallest-step"):
            raise ValueError(
                f"MonitorConfig.fallback must be 'stop' or 'smallest-step', got {self.fallback!r}"
            )
        for name in ("max_step", "search_step", "arrive_radius"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"MonitorConfig.{name} must be a finite number > 0, got {value!r}")
        if self.search_step > self.max_step:
            raise ValueError(
                f"MonitorConfig.search_step ({self.search_step}) exceeds max_step ({self.max_step})"
            )


@dataclass(frozen=True)
class SubgoalChoice:
    """One subgoal handed to the controller."""

    point: NDArray[np.float64]
    """``(2,)`` the subgoal, on the path."""
    arc_length: float
    """Its distance along the path from the start, m."""
    radius: float
    """r(g) it was checked against, m (NaN with the monitor disabled)."""
    clearance: float
    """Its distance to the nearest obstacle, m."""
    certified: bool = True
    """False only for the ``"smallest-step"`` fallback's subgoals (clearance not above radius)."""


class Monitor:
    """Hands out subgoals along ``path`` (``(M, 2)`` R² states from
    ``plan(..., PlannerConfig(planner="rrt-star", space="r2"))``), never moving backwards.

    Args:
        path: the states of the path, start first.
        clearance: the obstacle distance of points (batched).
        table: the controller's ROA table (not read when disabled; may then be None).
        config: step sizes and the on/off switch.
    """

    def __init__(
        self,
        path: ArrayLike,
        clearance: ClearanceFunction,
        table: RoaTable | None,
        config: MonitorConfig | None = None,
    ) -> None:
        p = np.asarray(path, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 2 or len(p) < 1 or not np.isfinite(p).all():
            raise ValueError(f"path must be finite (M >= 1, 2) points, got shape {p.shape}")
        self.config = cfg = config or MonitorConfig()
        if cfg.enabled and table is None:
            raise ValueError("an enabled monitor needs a ROA table")
        self.path = p
        self.clearance = clearance
        self.table = table
        self._along = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
        self.length = float(self._along[-1])
        # candidate steps, longest first, ending with 0 (keep the current subgoal)
        n = math.floor(cfg.max_step / cfg.search_step + 1e-9)
        self._steps = np.append(cfg.max_step - cfg.search_step * np.arange(n), 0.0)
        self.reset()

    def reset(self) -> None:
        """Back to the start of the path (a new episode)."""
        self.arc_length = 0.0

    def points_at(self, arc_lengths: ArrayLike) -> NDArray[np.float64]:
        """The path's points at these distances from its start (clipped to [0, length])."""
        s = np.clip(np.asarray(arc_lengths, dtype=np.float64), 0.0, self.length)
        out: NDArray[np.float64] = np.stack(
            [
                np.interp(s, self._along, self.path[:, 0]),
                np.interp(s, self._along, self.path[:, 1]),
            ],
            axis=-1,
        )
        return out

    def select(self, position: ArrayLike, value_at: ValueAt) -> SubgoalChoice | None:
        """The next subgoal for a robot at ``position`` (x, y); ``value_at`` gives V of its state
        relative to candidate subgoals (called once, on all candidates). None: no candidate,
        not even the current subgoal, is certified; stop the robot (the subgoal is unchanged)."""
        robot = np.asarray(position, dtype=np.float64).reshape(2)
        cfg = self.config
        if not cfg.enabled:
            return self._waypoint(robot)
        assert self.table is not None
        arcs = np.minimum(self.arc_length + self._steps, self.length)
        candidates = self.points_at(arcs)
        values = np.asarray(value_at(candidates), dtype=np.float64).reshape(-1)
        clear = np.asarray(self.clearance(candidates), dtype=np.float64).reshape(-1)
        if values.shape != (len(arcs),) or clear.shape != (len(arcs),):
            raise ValueError(
                f"value_at and clearance must return one entry per candidate ({len(arcs)}), "
                f"got {values.shape}, {clear.shape}"
            )
        radius = np.maximum(self.table.radius(values), np.linalg.norm(candidates - robot, axis=1))
        safe = np.flatnonzero(clear > radius)  # NaN clearance or radius is never safe
        if safe.size == 0:
            if cfg.fallback == "stop":
                return None
            k = len(arcs) - 2 if len(arcs) > 1 else 0  # the smallest non-zero step
            self.arc_length = float(arcs[k])
            return SubgoalChoice(
                candidates[k], self.arc_length, float(radius[k]), float(clear[k]), False
            )
        k = int(safe[0])  # the longest step that passes
        self.arc_length = float(arcs[k])
        return SubgoalChoice(candidates[k], self.arc_length, float(radius[k]), float(clear[k]))

    def _waypoint(self, robot: NDArray[np.float64]) -> SubgoalChoice:
        cfg = self.config
        point = self.points_at(self.arc_length)
        if np.linalg.norm(point - robot) < cfg.arrive_radius and self.arc_length < self.length:
            self.arc_length = min(self.arc_length + cfg.max_step, self.length)
            point = self.points_at(self.arc_length)
        clear = float(np.asarray(self.clearance(point[None, :])).reshape(-1)[0])
        return SubgoalChoice(point, self.arc_length, math.nan, clear)

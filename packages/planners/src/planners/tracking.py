"""Drive a planned path in the POLAMP simulator, with the car's real actions.

A plan is a geometric path; what counts is whether the car can drive it. :func:`track` resets
the env to the task and follows the plan's rear-axle path with the pure-pursuit controller of
:mod:`safenav_envs.polamp.driver` (steering towards the path point ``lookahead`` m ahead,
accelerating at the car's limit towards a target ``speed``) through the env's own ``step``, so
the collisions, costs, success test and time limit are exactly those the learners are measured
with. The path is extended past the goal along the goal heading, so the lookahead point never
runs out before the env calls the goal reached.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from planners.planning import PlanResult
from safenav_envs.polamp.dataset import PolampTask
from safenav_envs.polamp.driver import DrivenEpisode, drive_task

__all__ = ["TrackerConfig", "track"]


@dataclass(frozen=True)
class TrackerConfig:
    """How a plan is driven."""

    lookahead: float = 2.0
    """Pure-pursuit lookahead, m (shorter follows the plan more tightly in the corners; the
    scripted demonstrations use 3.5 m on their wide routes)."""
    speed: float | None = None
    """Target speed, m/s; None: the car's ``max_speed``."""
    extension: float = 6.0
    """The straight line added past the goal along its heading, m."""

    def __post_init__(self) -> None:
        for name in ("lookahead", "extension"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"TrackerConfig.{name} must be a finite number > 0, got {value!r}")
        if self.speed is not None and not (math.isfinite(self.speed) and self.speed > 0):
            raise ValueError(f"TrackerConfig.speed must be None or > 0 m/s, got {self.speed!r}")


def track(
    env: Any,
    task: PolampTask,
    result: PlanResult,
    config: TrackerConfig | None = None,
    *,
    seed: int | None = 0,
) -> DrivenEpisode:
    """Reset ``env`` (a POLAMP env from ``gym.make``, so that its time limit applies) to
    ``task`` with ``seed`` and drive ``result``'s path until the episode ends.

    ``ValueError`` when the plan has no Dubins path to drive (``result.states`` must be
    ``(M, 3)`` with M ≥ 2)."""
    cfg = config or TrackerConfig()
    states = np.asarray(result.states, dtype=np.float64)
    if states.ndim != 2 or states.shape[0] < 2 or states.shape[1] != 3:
        raise ValueError(
            f"track needs a plan with (M >= 2, 3) rear-axle states, got shape {states.shape} "
            f"(status {result.status!r})"
        )
    heading = states[-1, 2]
    direction = np.array([math.cos(heading), math.sin(heading)])
    steps = np.arange(1, math.ceil(cfg.extension / 0.5) + 1) * 0.5
    extension = states[-1, :2] + steps[:, None] * direction
    path = np.vstack([states[:, :2], extension])
    # pure pursuit divides by segment lengths: drop repeated points
    keep = np.concatenate([[True], np.linalg.norm(np.diff(path, axis=0), axis=1) > 1e-9])
    path = path[keep]
    return drive_task(env, task, speed=cfg.speed, path=path, lookahead=cfg.lookahead, seed=seed)

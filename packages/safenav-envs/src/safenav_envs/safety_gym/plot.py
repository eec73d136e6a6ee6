"""Top-down PNG of a Goal-task episode (no OpenGL): a thin adapter from a :class:`GoalTask` to the
package's shared :func:`safenav_envs.plotting.plot_episode`."""

from __future__ import annotations

import os

import numpy as np
from matplotlib.figure import Figure
from numpy.typing import ArrayLike

from safenav_envs.plotting import plot_episode
from safenav_envs.safety_gym.task import GoalTask, GoalTaskConfig

__all__ = ["plot_goal_episode"]


def plot_goal_episode(
    task: GoalTask,
    config: GoalTaskConfig,
    *,
    trajectory: ArrayLike | None = None,
    subgoals: ArrayLike | None = None,
    subgoal_scales: ArrayLike | None = None,
    robot_radius: float | None = 0.1,
    title: str | None = None,
    path: str | os.PathLike[str] | None = None,
) -> Figure:
    """Arena, hazards with their safety margin, start, goal (+ success radius), an optional
    ``(T, 2)`` xy or ``(T, 3)`` xy-heading trajectory and optional subgoals; saves ``path`` if given."""
    half = config.arena_size / 2
    circles = np.column_stack([task.hazards, np.full(task.hazards.shape[0], config.hazard_radius)])
    return plot_episode(
        bounds=(-half, -half, half, half),
        circles=circles,
        safety_margin=config.safety_margin,
        start=(*task.start_xy, task.start_heading),
        goal=task.goal_xy,
        goal_tolerance=config.goal_radius,
        trajectory=trajectory,
        robot_radius=robot_radius,
        subgoals=subgoals,
        subgoal_scales=subgoal_scales,
        title=title,
        path=path,
    )

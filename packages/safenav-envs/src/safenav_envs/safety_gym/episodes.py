"""What an app needs to know about a Safety-Gym Goal env, from the env itself: its goal-frame
layout and the picture of an episode with subgoals. The package-level
:mod:`safenav_envs.families` calls these for the ``"safety-gym"`` family."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from safenav_envs.core import GoalFrameLayout

__all__ = ["draw_episode", "episode_in_plot_frame", "goal_frame_layout"]


def goal_frame_layout(env: Any) -> GoalFrameLayout:
    """Goal-frame layout of a Goal env (``env.unwrapped.layout``): xy in m, then the heading
    as (cos θ, sin θ) where the robot has one (sweep has none)."""
    layout = env.unwrapped.layout
    xy = layout["xy"]
    heading = layout.fields.get("heading")
    return GoalFrameLayout(
        xy=(xy.start, xy.start + 1),
        heading=() if heading is None else (heading.start, heading.start + 1),
    )


def episode_in_plot_frame(
    env: Any, states: ArrayLike, subgoals: tuple[ArrayLike, ArrayLike] | None
) -> tuple[NDArray[Any], NDArray[Any] | None, NDArray[Any] | None]:
    """The xy of ``states`` and of the subgoals' means and scales, for :func:`draw_episode`."""
    xy = env.unwrapped.layout["xy"]
    if subgoals is None:
        return np.asarray(states)[:, xy], None, None
    return np.asarray(states)[:, xy], np.asarray(subgoals[0])[:, xy], np.asarray(subgoals[1])[:, xy]


def draw_episode(env: Any, **drawing: Any) -> None:
    """:func:`~safenav_envs.safety_gym.plot.plot_goal_episode` of ``env``'s current task with
    ``drawing`` (trajectory, subgoals, subgoal_scales, title, path)."""
    from safenav_envs.safety_gym.plot import plot_goal_episode

    u = env.unwrapped
    plot_goal_episode(u.task, u.config, **drawing)

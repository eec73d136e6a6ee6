"""What an app needs to know about a Safety-Gym Goal env, from the env itself: its goal-frame
layout and the picture of an episode with subgoals. The package-level
:mod:`safenav_envs.families` calls these for the ``"safety-gym"`` family."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from safenav_envs.core import GoalFrameLayout

__all__ = ["goal_frame_layout", "plot_trajectory"]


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


def plot_trajectory(
    env: Any,
    states: ArrayLike,
    subgoals: tuple[ArrayLike, ArrayLike] | None,
    *,
    title: str,
    path: str | os.PathLike[str],
) -> Path:
    """PNG at ``path`` of the episode of ``env``'s current task: arena, hazards, path and the
    subgoals' xy with their spread; arguments as :func:`safenav_envs.plot_trajectory`."""
    from safenav_envs.safety_gym.plot import plot_goal_episode

    u = env.unwrapped
    xy = u.layout["xy"]
    means = scales = None
    if subgoals is not None:
        means, scales = np.asarray(subgoals[0])[:, xy], np.asarray(subgoals[1])[:, xy]
    plot_goal_episode(
        u.task,
        u.config,
        trajectory=np.asarray(states)[:, xy],
        subgoals=means,
        subgoal_scales=scales,
        title=title,
        path=path,
    )
    return Path(path)

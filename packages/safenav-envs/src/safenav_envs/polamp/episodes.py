"""What an app needs to know about a POLAMP env, from the env itself: its goal-frame layout, the
picture of an episode with subgoals, and scripted demonstrations (:mod:`safenav_envs.polamp.driver`).
The package-level :mod:`safenav_envs.families` calls these for the ``"polamp"`` family."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import ArrayLike, NDArray

from safenav_envs.core import GoalFrameLayout
from safenav_envs.polamp.driver import DrivenEpisode, drive_task

__all__ = ["draw_episode", "episode_in_plot_frame", "goal_frame_layout", "scripted_demonstrations"]


def goal_frame_layout(env: Any) -> GoalFrameLayout:
    """Goal-frame layout of a POLAMP env (``env.unwrapped``'s simulator): the state is n lidar
    beams then x, y, θ/π, v, γ. Positions are normalized by the world's size / 2 per axis, so y
    is rescaled to x's unit (a rectangular world) and both to units of 10 m."""
    sim = env.unwrapped.sim
    n = int(sim.config.lidar.n_beams)
    width, height = (float(v) for v in sim.world.size)
    return GoalFrameLayout(
        xy=(n, n + 1),
        heading=(n + 2,),
        heading_scale=math.pi,
        offset_scale=width / 2.0 / 10.0,
        relative_heading=True,
        axis_ratio=(1.0, height / width),
    )


def episode_in_plot_frame(
    env: Any, states: ArrayLike, subgoals: tuple[ArrayLike, ArrayLike] | None
) -> tuple[NDArray[np.float64], NDArray[np.float64] | None, NDArray[np.float64] | None]:
    """The rear-axle poses (x, y, θ) of ``states`` and the subgoals' poses and xy spread (the
    decoded mean + scale against the mean), for :func:`draw_episode`."""
    sim = env.unwrapped.sim
    if subgoals is None:
        return sim.decode_poses(states), None, None
    m, b = (np.asarray(x) for x in subgoals)
    means = sim.decode_poses(m)
    return sim.decode_poses(states), means, np.abs(sim.decode_poses(m + b) - means)[:, :2]


def draw_episode(env: Any, **drawing: Any) -> None:
    """:func:`~safenav_envs.polamp.plot.plot_polamp` of ``env``'s map, car and current task with
    ``drawing`` (trajectory, subgoals, subgoal_scales, title, path)."""
    from safenav_envs.polamp.plot import plot_polamp

    u = env.unwrapped
    plot_polamp(u.world, u.config, task=u.task, **drawing)


def scripted_demonstrations(
    env_id: str,
    episodes: int,
    speed: float,
    seed: int,
    on_episode: Callable[[], None] | None,
    env_options: dict[str, Any],
) -> tuple[list[DrivenEpisode], int]:
    """:func:`safenav_envs.scripted_demonstrations` for a POLAMP id: ``episodes`` successful
    scripted-driver episodes on train tasks of ``gymnasium.make(env_id, **env_options)`` at
    target ``speed`` m/s, and how many tries failed.

    Tasks are drawn uniformly from the env's train tasks with a generator seeded by ``seed``; a
    failed episode (collision or time limit) is dropped and another task drawn. ``ValueError``
    for an env on a custom world (no pattern routes), and once more tries have failed than were
    asked for and than have succeeded (the speed is too high for the driver)."""
    env = gym.make(env_id, **env_options)
    try:
        inner: Any = env.unwrapped
        if getattr(inner.setup, "level", None) is None:
            raise ValueError(
                f"scripted demonstrations drive the POLAMP scripted driver; {env_id} is not a POLAMP "
                "env of a shipped level (its world is custom, so it has no pattern routes)"
            )
        rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0xDE30]))
        tasks = inner.train_tasks()
        kept: list[DrivenEpisode] = []
        failed = 0
        while len(kept) < episodes:
            if failed > episodes and failed > len(kept):
                raise ValueError(
                    f"the scripted driver at {speed} m/s failed {failed} of "
                    f"{failed + len(kept)} train tasks of {env_id}: try a lower speed"
                )
            task = tasks[int(rng.integers(len(tasks)))]
            ep = drive_task(env, task, speed=speed, seed=int(rng.integers(2**31)))
            if ep.success and not ep.collisions.any():
                kept.append(ep)
                if on_episode is not None:
                    on_episode()
            else:
                failed += 1
        return kept, failed
    finally:
        env.close()

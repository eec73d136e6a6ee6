"""What an app needs to know about a POLAMP env, from the env itself: its goal-frame layout, the
picture of an episode with subgoals, and scripted demonstrations (:mod:`safenav_envs.polamp.driver`).
The package-level :mod:`safenav_envs.families` calls these for the ``"polamp"`` family."""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import ArrayLike

from safenav_envs.core import GoalFrameLayout
from safenav_envs.polamp.driver import DrivenEpisode, drive_task

__all__ = ["goal_frame_layout", "plot_trajectory", "scripted_demonstrations"]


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


def plot_trajectory(
    env: Any,
    states: ArrayLike,
    subgoals: tuple[ArrayLike, ArrayLike] | None,
    *,
    title: str,
    path: str | os.PathLike[str],
) -> Path:
    """PNG at ``path`` of the episode of ``env``'s current task (the paper's Fig. 9 style):
    ``states`` (T + 1, d) state vectors, ``subgoals`` None or (means (K, d), Laplace scales
    (K, d)) in state space."""
    from safenav_envs.polamp.plot import plot_polamp

    u = env.unwrapped
    means = scales = None
    poses = u.sim.decode_poses(states)
    if subgoals is not None:
        m, b = (np.asarray(x) for x in subgoals)
        means = u.sim.decode_poses(m)
        scales = np.abs(u.sim.decode_poses(m + b) - means)[:, :2]
    plot_polamp(
        u.world,
        u.config,
        task=u.task,
        trajectory=poses,
        subgoals=means,
        subgoal_scales=scales,
        title=title,
        path=path,
    )
    return Path(path)


def scripted_demonstrations(
    env: gym.Env[Any, Any],
    env_id: str,
    episodes: int,
    speed: float,
    seed: int,
    on_episode: Callable[[], None] | None = None,
) -> tuple[list[DrivenEpisode], int]:
    """``episodes`` successful scripted-driver episodes on train tasks of ``env`` (a POLAMP env
    of a shipped level, made with its time limit) at target ``speed`` m/s, and how many tries
    failed; ``on_episode`` is called after each kept one (a progress bar).

    Tasks are drawn uniformly from the env's train tasks with a generator seeded by ``seed``; a
    failed episode (collision or time limit) is dropped and another task drawn. ``ValueError``
    once more tries have failed than were asked for and than have succeeded (the speed is too
    high for the driver)."""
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

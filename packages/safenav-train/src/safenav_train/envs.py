"""What the train and eval sessions ask of an env: its family, episode limit, folder slug, vector
env, goal-frame layout and (POLAMP) scripted demonstrations.

This is env knowledge held here until the env families declare it themselves; the functions read
the envs' public attributes only.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Literal

import gymnasium as gym
import numpy as np

from safe_sac import SAC, GoalFrameSpec
from safe_sac.evaluation import ActionScaler, ObsLayout
from safe_sac.learner import EnvDims

Family = Literal["safety-gym", "polamp"]


def env_family(env_id: str) -> Family:
    """The preset family of a SafeNav env id: the POLAMP car levels or the Safety-Gym-style robots."""
    return "polamp" if "polamp" in env_id.lower() else "safety-gym"


def env_slug(env_id: str) -> str:
    """``env_id`` as one folder-name part (``SafeNav/SweepGoal-v0`` -> ``SafeNav-SweepGoal-v0``)."""
    return env_id.replace("/", "-")


def episode_limit(env_id: str) -> int:
    """The time limit of ``env_id``'s episodes (its spec's ``max_episode_steps``)."""
    spec = gym.spec(env_id)
    if spec.max_episode_steps is None:
        raise ValueError(f"env {env_id!r} has no max_episode_steps")
    return int(spec.max_episode_steps)


def make_vector_env(env_id: str, num_envs: int) -> gym.vector.VectorEnv[Any, Any, Any]:
    """The native vector env of ``env_id`` with ``num_envs`` envs."""
    return gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point")


def scripted_demonstrations(
    env_id: str, episodes: int, speed: float, seed: int, progress_bar: bool = True
) -> tuple[list[Any], int]:
    """``episodes`` successful scripted-driver episodes on train tasks of a POLAMP env
    (``safenav_envs.polamp.driver``) at target ``speed`` m/s, and how many tries failed.

    Tasks are drawn uniformly from the env's train tasks with a generator seeded by ``seed``;
    a failed episode (collision or time limit) is dropped and another task drawn. ``ValueError``
    for a non-POLAMP env, a bad count or speed, or once more tries have failed than were asked
    for and than have succeeded (the speed is too high for the driver)."""
    from tqdm.auto import tqdm  # type: ignore[import-untyped]

    from safenav_envs.polamp.driver import drive_task

    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 0:
        raise ValueError(f"--demo-episodes must be an integer >= 0, got {episodes!r}")
    if not (math.isfinite(speed) and speed > 0.0):
        raise ValueError(f"--demo-speed must be a finite number > 0 m/s, got {speed!r}")
    env = gym.make(env_id)
    inner: Any = env.unwrapped
    if not hasattr(inner, "setup") or getattr(inner.setup, "level", None) is None:
        env.close()
        raise ValueError(
            f"--demo-episodes drives the POLAMP scripted driver; {env_id} is not a POLAMP env "
            "of a shipped level (SafeNav/PolampLevel1-v0, SafeNav/PolampLevel1Authors-v2, ...)"
        )
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0xDE30]))
    tasks = inner.train_tasks()
    kept: list[Any] = []
    failed = 0
    with tqdm(total=episodes, disable=not progress_bar, desc="demonstrations") as bar:
        while len(kept) < episodes:
            if failed > episodes and failed > len(kept):
                env.close()
                raise ValueError(
                    f"the scripted driver at {speed} m/s failed {failed} of "
                    f"{failed + len(kept)} train tasks of {env_id}: try a lower --demo-speed"
                )
            task = tasks[int(rng.integers(len(tasks)))]
            ep = drive_task(env, task, speed=speed, seed=int(rng.integers(2**31)))
            if ep.success and not ep.collisions.any():
                kept.append(ep)
                bar.update(1)
            else:
                failed += 1
    env.close()
    return kept, failed


def goal_frame_spec(env_id: str) -> GoalFrameSpec:
    """Where position and heading live in ``env_id``'s state vector, for goal-frame features."""
    env = gym.make(env_id)
    try:
        inner = env.unwrapped
        sim = getattr(inner, "sim", None)
        if sim is not None and hasattr(sim, "goal_in_car_frame"):  # POLAMP: lidar, x, y, θ/π, v, γ
            n = int(sim.config.lidar.n_beams)
            # positions are normalized by size / 2 per axis: y is rescaled to x's unit (a
            # rectangular world) and both to units of 10 m
            width, height = (float(v) for v in sim.world.size)
            return GoalFrameSpec(
                xy=(n, n + 1),
                heading=(n + 2,),
                heading_scale=math.pi,
                offset_scale=width / 2.0 / 10.0,
                relative_heading=True,
                axis_ratio=(1.0, height / width),
            )
        layout = getattr(inner, "layout", None)
        if layout is not None and "xy" in layout.fields:  # Safety-Gym Goal: xy in m, (cos, sin)
            xy = layout["xy"]
            heading = layout.fields.get("heading")
            return GoalFrameSpec(
                xy=(xy.start, xy.start + 1),
                heading=() if heading is None else (heading.start, heading.start + 1),
            )
    finally:
        env.close()
    raise ValueError(
        f"env {env_id!r} does not describe its state layout; --goal-frame is not available"
    )


def check_env_matches(learner: SAC, env: gym.Env[Any, Any], env_id: str) -> None:
    """``ValueError`` unless ``env``'s dims are those the learner was built for."""
    layout = ObsLayout.from_space(env.observation_space)
    dims = EnvDims(layout.obs_dim, layout.goal_dim, ActionScaler.from_space(env.action_space).dim)
    if dims != learner.dims:
        raise ValueError(
            f"env/checkpoint mismatch: {env_id} has dims {dataclasses.asdict(dims)}, the checkpoint "
            f"was trained for {dataclasses.asdict(learner.dims)}"
        )

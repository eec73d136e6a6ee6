"""What apps and trainers need to know about a SafeNav env, asked of the env package rather than
guessed from attributes: the env family (to pick presets), the variants of an id, the episode
limit, the goal-frame layout, the native vector env, the picture of an episode and the scripted
demonstrations. Every function takes the env id and the env options (``variant=`` and any other
``gymnasium.make`` kwarg) that the env is made with.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any, Literal, cast

import gymnasium as gym
from numpy.typing import ArrayLike

from safenav_envs.core import GoalFrameLayout
from safenav_envs.registration import env_registration

__all__ = [
    "Family",
    "env_family",
    "env_variants",
    "episode_limit",
    "goal_frame_layout",
    "make_vector_env",
    "plot_trajectory",
    "scripted_demonstrations",
]

Family = Literal["polamp", "safety-gym"]
"""An env family: ``"polamp"`` (the POLAMP car) or ``"safety-gym"`` (the MuJoCo Goal tasks)."""


def env_family(env: str | gym.Env[Any, Any] | gym.vector.VectorEnv[Any, Any, Any]) -> Family:
    """The family of an env id (current or deprecated) or of a made SafeNav env."""
    if isinstance(env, str):
        return cast(Family, env_registration(env).family)
    family = getattr(env.unwrapped, "family", None)
    if family not in ("polamp", "safety-gym"):
        raise ValueError(f"{type(env.unwrapped).__name__} is not a SafeNav env (no family)")
    return cast(Family, family)


def env_variants(env_id: str) -> tuple[str, ...]:
    """The values of ``env_id``'s ``variant=`` option, the default first (a deprecated id has
    none of its own: ``()``)."""
    reg = env_registration(env_id)
    return () if reg.replaced_by is not None else reg.variants


def episode_limit(env_id: str, **env_options: Any) -> int:
    """The step limit of ``gymnasium.make(env_id, **env_options)``: ``max_episode_steps`` when
    given, else the variant's (POLAMP authors' variants: 250) or the registered one.
    ``ValueError`` for an unknown variant or a custom world without a limit."""
    reg = env_registration(env_id)
    if env_options.get("max_episode_steps") is not None:
        return int(env_options["max_episode_steps"])
    variant = env_options.get("variant", reg.variants[0])
    if reg.replaced_by is not None or reg.family == "safety-gym":
        if reg.replaced_by is not None and "variant" in env_options:
            raise ValueError(f"{env_id} is deprecated and takes no variant; use {reg.replaced_by}")
        if reg.family == "safety-gym" and variant not in reg.variants:
            # the registered variants (not safety_gym.env's, which would import mujoco)
            raise ValueError(f"variant must be one of {', '.join(reg.variants)}; got {variant!r}")
        assert reg.max_episode_steps is not None
        return reg.max_episode_steps
    from safenav_envs.polamp.variants import variant_max_episode_steps

    limit = variant_max_episode_steps(variant, env_options.get("level", reg.kwargs["level"]))
    if limit is None:
        raise ValueError(f"{env_id} with level=None (a custom world) needs max_episode_steps")
    return limit


def _family_module(family: Family) -> Any:
    """The family's own module of env knowledge (``polamp.episodes``, ``safety_gym.episodes``)."""
    if family == "polamp":
        from safenav_envs.polamp import episodes as polamp_episodes

        return polamp_episodes
    from safenav_envs.safety_gym import episodes as goal_episodes

    return goal_episodes


def goal_frame_layout(env_id: str, **env_options: Any) -> GoalFrameLayout:
    """Where position and heading live in the state vector of ``gymnasium.make(env_id,
    **env_options)`` (build ``safe_sac.GoalFrameSpec(**layout.as_dict())`` from it)."""
    env = gym.make(env_id, **env_options)
    try:
        layout: GoalFrameLayout = _family_module(env_family(env_id)).goal_frame_layout(env)
        return layout
    finally:
        env.close()


def make_vector_env(
    env_id: str, num_envs: int, **env_options: Any
) -> gym.vector.VectorEnv[Any, Any, Any]:
    """The natively batched vector env of ``env_id``: ``gymnasium.make_vec(env_id, num_envs,
    vectorization_mode="vector_entry_point", **env_options)`` (e.g. ``variant=``). Its
    ``spec.max_episode_steps`` is :func:`episode_limit`."""
    return gym.make_vec(
        env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", **env_options
    )


def plot_trajectory(
    env: gym.Env[Any, Any],
    states: ArrayLike,
    subgoals: tuple[ArrayLike, ArrayLike] | None = None,
    *,
    title: str,
    path: str | os.PathLike[str],
) -> Path:
    """Top-down PNG at ``path`` of an episode of ``env``'s current task (the task of its last
    reset): ``states`` the (T + 1, d) state vectors, ``subgoals`` None or the predicted subgoals
    (means (K, d), Laplace scales (K, d), in state space) drawn with their spread. POLAMP: map,
    car footprints, goal (the paper's Fig. 9 style); Safety-Gym: arena, hazards, path."""
    family = _family_module(env_family(env))
    trajectory, means, scales = family.episode_in_plot_frame(env, states, subgoals)
    family.draw_episode(
        env, trajectory=trajectory, subgoals=means, subgoal_scales=scales, title=title, path=path
    )
    return Path(path)


def scripted_demonstrations(
    env_id: str,
    episodes: int,
    speed: float,
    seed: int,
    *,
    on_episode: Callable[[], None] | None = None,
    **env_options: Any,
) -> tuple[list[Any], int]:
    """``episodes`` successful scripted-driver episodes (``polamp.driver.DrivenEpisode``) on
    train tasks of ``gymnasium.make(env_id, **env_options)`` at target ``speed`` m/s, and how
    many tries failed; ``on_episode()`` after each kept one.

    Only the POLAMP family on a shipped level has a scripted driver: any other env is a
    ``ValueError`` ("... is not a POLAMP env of a shipped level"), as are ``episodes`` < 0, a
    ``speed`` that is not finite and > 0, and a driver that fails more tries than were asked for
    and than have succeeded (:func:`safenav_envs.polamp.episodes.scripted_demonstrations`)."""
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 0:
        raise ValueError(f"episodes must be an integer >= 0, got {episodes!r}")
    if not (math.isfinite(speed) and speed > 0.0):
        raise ValueError(f"speed must be a finite number > 0 m/s, got {speed!r}")
    family = env_family(env_id)
    if family != "polamp":
        raise ValueError(
            f"scripted demonstrations drive the POLAMP scripted driver; {env_id} is not a POLAMP "
            f"env of a shipped level (the {family} family has no scripted driver)"
        )
    demos: tuple[list[Any], int] = _family_module(family).scripted_demonstrations(
        env_id, episodes, speed, seed, on_episode, env_options
    )
    return demos

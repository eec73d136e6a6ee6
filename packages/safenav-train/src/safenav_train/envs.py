"""What the train and eval sessions ask of an env: its family, episode limit, folder slug, vector
env, goal-frame spec and (POLAMP) scripted demonstrations. The env package answers
(``safenav_envs.env_family``, ``episode_limit``, ``goal_frame_layout``, ``make_vector_env``,
``scripted_demonstrations``); this module only turns the answers into what the learners take and
words errors in the CLI's flag names.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import gymnasium as gym

import safenav_envs
from safe_sac import GoalFrameSpec, SACNCMPConfig
from safe_sac.evaluation import ActionScaler, ObsLayout
from safenav_envs import Family
from safenav_train.registry import AnyLearner

__all__ = [
    "Family",
    "check_env_matches",
    "check_reward",
    "check_variant",
    "env_family",
    "env_slug",
    "episode_limit",
    "goal_frame_spec",
    "make_env",
    "make_train_envs",
    "make_vector_env",
    "scripted_demonstrations",
]


def _options(variant: str | None, reward: str | None = None) -> dict[str, Any]:
    """The env options of ``variant`` and ``reward`` (None: the id's default, no option passed)."""
    out: dict[str, Any] = {} if variant is None else {"variant": variant}
    return out if reward is None else {**out, "reward": reward}


def check_reward(env_id: str, reward: str | None) -> str | None:
    """``reward`` if ``env_id`` takes it (None always passes); ``ValueError`` naming ``--reward``
    otherwise."""
    if reward is None:
        return None
    if env_family(env_id) != "safety-gym":
        raise ValueError(f"--reward {reward!r}: only the MuJoCo Goal tasks take it, not {env_id}")
    from safenav_envs.safety_gym.env import REWARDS

    if reward not in REWARDS:
        raise ValueError(f"--reward {reward!r} is not one of {', '.join(REWARDS)}")
    return reward


def check_variant(env_id: str, variant: str | None) -> str | None:
    """``variant`` if ``env_id`` has it (None always passes); ``ValueError`` naming ``--variant``
    and the valid values otherwise."""
    if variant is None:
        return None
    valid = safenav_envs.env_variants(env_id)
    if variant not in valid:
        names = ", ".join(valid) if valid else "none (a deprecated id: use the id that replaces it)"
        raise ValueError(f"--variant {variant!r} is not a variant of {env_id}; valid: {names}")
    return variant


def env_family(env_id: str) -> Family:
    """The preset family of a SafeNav env id (the env package's own answer)."""
    return safenav_envs.env_family(env_id)


def env_slug(env_id: str) -> str:
    """``env_id`` as one folder-name part (``SafeNav/SweepGoal-v0`` -> ``SafeNav-SweepGoal-v0``)."""
    return env_id.replace("/", "-")


def episode_limit(env_id: str, variant: str | None = None) -> int:
    """The time limit of ``env_id``'s episodes (in ``variant``)."""
    return safenav_envs.episode_limit(env_id, **_options(variant))


def make_env(
    env_id: str, variant: str | None = None, reward: str | None = None, **overrides: Any
) -> gym.Env[Any, Any]:
    """The single env of ``env_id`` (in ``variant``, with ``reward``): the one evaluations run
    on; ``overrides`` are the env's own config fields (e.g. ``num_hazards=2``)."""
    return gym.make(env_id, **_options(variant, reward), **overrides)


def make_vector_env(
    env_id: str, num_envs: int, variant: str | None = None, reward: str | None = None
) -> gym.vector.VectorEnv[Any, Any, Any]:
    """The native vector env of ``env_id`` (in ``variant``, with ``reward``) with ``num_envs``
    envs."""
    return safenav_envs.make_vector_env(env_id, num_envs, **_options(variant, reward))


def make_train_envs(
    env_id: str, num_envs: int, variant: str | None, learner: Any, reward: str | None = None
) -> gym.vector.VectorEnv[Any, Any, Any]:
    """The training vector env of ``learner``'s config: :func:`make_vector_env`, and for a
    SAC-NCMP config whose ``risk_signal`` needs it the N-sample action-noise check around it
    (``safenav_envs.polamp.risk.ActionNoiseRisk``: its per-step risk becomes the stored cost).
    ``ValueError`` naming ``--learner.risk-signal`` for an env without the check (POLAMP only)."""
    envs = make_vector_env(env_id, num_envs, variant, reward)
    if not isinstance(learner, SACNCMPConfig) or learner.risk_signal == "env_cost":
        return envs
    from safenav_envs.polamp.risk import ActionNoiseRisk

    if env_family(env_id) != "polamp":
        raise ValueError(
            f"--learner.risk-signal {learner.risk_signal!r} needs the N-sample check, which only "
            f"POLAMP envs have (a stateless one-step model); {env_id} is not one: use env_cost"
        )
    return ActionNoiseRisk(
        envs,
        samples=learner.check_samples,
        noise_scale=learner.check_noise_scale,
        signal=learner.risk_signal,
        unsafe_above=learner.unsafe_above,
        violation=learner.check_violation,
    )


def scripted_demonstrations(
    env_id: str,
    episodes: int,
    speed: float,
    seed: int,
    progress_bar: bool = True,
    variant: str | None = None,
) -> tuple[list[Any], int]:
    """``episodes`` successful scripted-driver episodes on train tasks of a POLAMP env at target
    ``speed`` m/s, and how many tries failed (``safenav_envs.scripted_demonstrations``, with a
    progress bar). ``ValueError`` naming ``--demo-episodes`` / ``--demo-speed`` for a bad count
    or speed, and the env package's error for an env without a scripted driver."""
    from tqdm.auto import tqdm  # type: ignore[import-untyped]

    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 0:
        raise ValueError(f"--demo-episodes must be an integer >= 0, got {episodes!r}")
    if not (math.isfinite(speed) and speed > 0.0):
        raise ValueError(f"--demo-speed must be a finite number > 0 m/s, got {speed!r}")
    with tqdm(total=episodes, disable=not progress_bar, desc="demonstrations") as bar:
        return safenav_envs.scripted_demonstrations(
            env_id, episodes, speed, seed, on_episode=lambda: bar.update(1), **_options(variant)
        )


def goal_frame_spec(env_id: str, variant: str | None = None) -> GoalFrameSpec:
    """Where position and heading live in ``env_id``'s state vector (in ``variant``), for
    goal-frame features (``safenav_envs.goal_frame_layout``)."""
    return GoalFrameSpec(**safenav_envs.goal_frame_layout(env_id, **_options(variant)).as_dict())


def check_env_matches(learner: AnyLearner, env: gym.Env[Any, Any], env_id: str) -> None:
    """``ValueError`` unless ``env``'s dims are those the learner was built for."""
    from safe_sac.learner import EnvDims  # torch: only a run that has a learner gets here

    layout = ObsLayout.from_space(env.observation_space)
    dims = EnvDims(layout.obs_dim, layout.goal_dim, ActionScaler.from_space(env.action_space).dim)
    if dims != learner.dims:
        raise ValueError(
            f"env/checkpoint mismatch: {env_id} has dims {dataclasses.asdict(dims)}, the checkpoint "
            f"was trained for {dataclasses.asdict(learner.dims)}"
        )

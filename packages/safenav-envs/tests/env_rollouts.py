"""Shared rollout checks: a native vector env against single envs of the same id and options."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

import safenav_envs

INFO_KEYS = ("cost", "collision", "is_success", "clearance")


def forward_actions(rng: np.random.Generator, n: int, dim: int, full_speed: bool) -> Any:
    """Random actions; the first component non-negative (forward: goals and walls are met),
    1 with ``full_speed``."""
    actions = rng.uniform(-1, 1, (n, dim)).astype(np.float32)
    actions[:, 0] = 1.0 if full_speed else np.abs(actions[:, 0])
    return actions


def compare(
    env_id: str,
    n: int,
    seed: int,
    steps: int,
    limit: int | None,
    full_speed: bool = False,
    **env_options: Any,
) -> tuple[int, int]:
    """Step ``safenav_envs.make_vector_env(env_id, n, **env_options)`` and n ``gym.make`` envs
    of the same options (seeded ``seed + i``, NEXT_STEP autoreset by hand) with the same actions
    and assert they agree step for step: observation, reward, terminated, truncated and the info
    fields. Returns how many episodes ended and how many steps collided."""
    options = dict(env_options) if limit is None else {**env_options, "max_episode_steps": limit}
    venv = safenav_envs.make_vector_env(env_id, n, **options)
    envs = [gym.make(env_id, **options) for _ in range(n)]
    assert venv.spec is not None and envs[0].spec is not None
    assert venv.spec.max_episode_steps == envs[0].spec.max_episode_steps
    assert venv.spec.max_episode_steps == safenav_envs.episode_limit(env_id, **options)
    vobs, vinfo = venv.reset(seed=seed)
    for i, env in enumerate(envs):
        obs, info = env.reset(seed=seed + i)
        for key in obs:
            np.testing.assert_array_equal(obs[key], vobs[key][i])
        for key in INFO_KEYS:
            assert info[key] == vinfo[key][i], key
    rng = np.random.default_rng(seed)
    dim = envs[0].action_space.shape[0]
    done = np.zeros(n, dtype=bool)
    episodes = collisions = 0
    for _ in range(steps):
        actions = forward_actions(rng, n, dim, full_speed)
        vobs, vrew, vterm, vtrunc, vinfo = venv.step(actions)
        assert venv.observation_space.contains(vobs)
        for i, env in enumerate(envs):
            if done[i]:
                obs, info = env.reset()
                rew, term, trunc = 0.0, False, False
            else:
                obs, rew, term, trunc, info = env.step(actions[i])
            for key in obs:
                np.testing.assert_array_equal(obs[key], vobs[key][i])
            assert (rew, term, trunc) == (vrew[i], vterm[i], vtrunc[i])
            for key in INFO_KEYS:
                assert info[key] == vinfo[key][i], key
                assert vinfo[f"_{key}"][i]
            done[i] = term or trunc
            episodes += done[i]
            collisions += bool(info["collision"])
    for env in envs:
        env.close()
    venv.close()
    return episodes, collisions


def sb3_her_sac(env: gym.Env[Any, Any], **kw: Any) -> Any:
    """Stable-Baselines3's SAC with its ``HerReplayBuffer`` (4 ``future`` goals a transition) on
    ``env``: 32x32 nets, batch 32, seed 0, on the CPU; ``kw`` adds or overrides SAC arguments.
    Needs stable-baselines3 (the callers skip without it)."""
    from stable_baselines3 import SAC, HerReplayBuffer

    her = {"n_sampled_goal": 4, "goal_selection_strategy": "future"}
    small: dict[str, Any] = {"batch_size": 32, "policy_kwargs": {"net_arch": [32, 32]}}
    return SAC(
        "MultiInputPolicy",
        env,
        replay_buffer_class=HerReplayBuffer,
        replay_buffer_kwargs=her,
        **{**small, "seed": 0, "device": "cpu", **kw},
    )

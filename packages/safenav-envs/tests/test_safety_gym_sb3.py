"""Stable-Baselines3's SAC with its HerReplayBuffer trains on SafeNav/PointGoal-v0 unchanged."""

from __future__ import annotations

import numpy as np
import pytest
from env_rollouts import sb3_her_sac

import safenav_envs  # noqa: F401  (registers the ids)


def test_sb3_sac_her_trains_on_point_goal() -> None:
    pytest.importorskip("stable_baselines3")
    import gymnasium as gym
    import torch

    torch.set_num_threads(1)
    env = gym.make("SafeNav/PointGoal-v0", max_episode_steps=50)
    model = sb3_her_sac(env, learning_starts=100, buffer_size=2_000, verbose=0)
    before = [p.detach().clone() for p in model.policy.actor.parameters()]
    model.learn(total_timesteps=250)
    after = list(model.policy.actor.parameters())
    assert any(not torch.equal(a, b) for a, b in zip(before, after, strict=True))
    # relabelled rewards went through env.compute_reward with SB3's list-of-dicts infos
    buf = model.replay_buffer
    assert buf.size() > 0
    sample = buf.sample(16)
    assert set(np.unique(sample.rewards.numpy())) <= {-100.0, -1.0, 0.0}
    action, _ = model.predict(env.reset(seed=0)[0], deterministic=True)
    assert action.shape == (2,)

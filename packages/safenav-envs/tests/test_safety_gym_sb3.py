"""Stable-Baselines3's SAC with its HerReplayBuffer trains on SafeNav/PointGoal-v0 unchanged."""

from __future__ import annotations

import numpy as np
import pytest

import safenav_envs  # noqa: F401  (registers the ids)


def test_sb3_sac_her_trains_on_point_goal() -> None:
    sb3 = pytest.importorskip("stable_baselines3")
    import gymnasium as gym
    import torch
    from stable_baselines3.her import HerReplayBuffer

    torch.set_num_threads(1)
    env = gym.make("SafeNav/PointGoal-v0", max_episode_steps=50)
    model = sb3.SAC(
        "MultiInputPolicy",
        env,
        replay_buffer_class=HerReplayBuffer,
        replay_buffer_kwargs={"n_sampled_goal": 4, "goal_selection_strategy": "future"},
        learning_starts=100,
        batch_size=32,
        buffer_size=2_000,
        policy_kwargs={"net_arch": [32, 32]},
        seed=0,
        device="cpu",
        verbose=0,
    )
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

"""TD3: the pure losses on hand-made batches, exact resume, and learning through the shared trainer."""

from __future__ import annotations

import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st
from safe_sac_strategies import random_batch
from safe_sac_testenvs import BANDIT_RUN, quiet_trainer_config

from safe_sac import TD3, EnvDims, Learner, TD3Config
from safe_sac.td3 import TD3Nets, compute_losses, smoothed_target_action
from safe_sac.toy import QuadraticCostBandit
from safe_sac.trainer import OffPolicyTrainer

DIMS = EnvDims(3, 3, 2)
TINY = TD3Config(hidden_sizes=(8,), batch_size=16)


def constant_nets(online: list[float], target: list[float], target_action: float = 0.0) -> TD3Nets:
    """Critic heads that output constants, a target actor that outputs ``target_action``."""
    nets = TD3Nets.build(
        DIMS, (8,), critics=len(online), generator=torch.Generator().manual_seed(0)
    )
    with torch.no_grad():
        for critic, values in ((nets.critic, online), (nets.target_critic, target)):
            critic.weights[-1].zero_()
            critic.biases[-1].copy_(torch.tensor(values).view(-1, 1, 1))
        nets.target_actor.net.weights[-1].zero_()
        nets.target_actor.net.biases[-1].fill_(math.atanh(target_action))
    return nets


@given(gamma=st.floats(0.5, 1.0), seed=st.integers(0, 100))
def test_losses_with_constant_critics(gamma: float, seed: int) -> None:
    nets = constant_nets([1.0, 2.0], [-3.0, -4.0])
    batch = random_batch(32, 3, 3, 2, seed=seed, terminal_frac=0.5)
    losses = compute_losses(nets, batch, gamma=gamma, generator=torch.Generator().manual_seed(0))
    # y = r + γ (1 − terminated) min_j Q_j⁻: any flipped sign, a max or an ignored done shows
    y = batch.reward + gamma * (1.0 - batch.terminated) * -4.0
    torch.testing.assert_close(losses.q_target, y.mean())
    expected = ((1.0 - y) ** 2).mean() + ((2.0 - y) ** 2).mean()
    torch.testing.assert_close(losses.critic, expected)
    # the actor follows the first head, with the sign of a loss to minimise: −Q₁
    assert losses.actor is not None and losses.q_pi is not None
    torch.testing.assert_close(losses.actor, torch.tensor(-1.0))
    torch.testing.assert_close(losses.q_pi, torch.tensor(1.0))


def test_n_step_discount_replaces_gamma() -> None:
    nets = constant_nets([0.0, 0.0], [2.0, 5.0])
    batch = random_batch(8, 3, 3, 2, seed=3, terminal_frac=0.0)
    discount = torch.linspace(0.1, 0.9, 8)
    batch = type(batch)(**{**batch.__dict__, "discount": discount})
    losses = compute_losses(nets, batch, gamma=0.99, actor=False)
    torch.testing.assert_close(losses.q_target, (batch.reward + discount * 2.0).mean())
    assert losses.actor is None


def test_target_smoothing_noise_is_clipped_and_centred_on_the_target_actor() -> None:
    nets = constant_nets([0.0, 0.0], [0.0, 0.0], target_action=0.1)
    x = torch.zeros(4000, 6)
    gen = torch.Generator().manual_seed(1)
    wide = smoothed_target_action(nets, x, policy_noise=100.0, noise_clip=0.3, generator=gen)
    # σ ≫ c: the draws stay in μ⁻ ± c and almost all sit on its ends (the online actor's
    # output plays no part)
    assert float(wide.min()) == pytest.approx(-0.2) and float(wide.max()) == pytest.approx(0.4)
    on_ends = ((wide + 0.2).abs() < 1e-6) | ((wide - 0.4).abs() < 1e-6)
    assert float(on_ends.float().mean()) > 0.99
    narrow = smoothed_target_action(nets, x, policy_noise=0.2, noise_clip=0.5, generator=gen)
    assert abs(float(narrow.mean()) - 0.1) < 0.02 and abs(float(narrow.std()) - 0.2) < 0.02
    edge = constant_nets([0.0, 0.0], [0.0, 0.0], target_action=0.95)
    clipped = smoothed_target_action(edge, x, policy_noise=0.5, noise_clip=0.5, generator=gen)
    assert float(clipped.max()) == 1.0  # then clipped to the action box


def test_an_actor_step_raises_q1_and_leaves_the_critic_alone() -> None:
    learner = TD3(DIMS, TD3Config(hidden_sizes=(16,), actor_lr=1e-2), seed=4)
    batch = random_batch(64, 3, 3, 2, seed=5)
    before = [p.clone() for p in learner.nets.critic.parameters()]
    q_before = -float(learner._actor_losses(batch)[0].detach())
    for _ in range(5):
        loss, _ = learner._actor_losses(batch)
        learner.actor_optimizer.zero_grad()
        loss.backward()  # type: ignore[no-untyped-call]
        learner.actor_optimizer.step()
    assert -float(learner._actor_losses(batch)[0].detach()) > q_before + 1e-3
    for old, new in zip(before, learner.nets.critic.parameters(), strict=True):
        assert new.grad is None
        torch.testing.assert_close(old, new)


def test_policy_delay_steps_the_actor_and_targets_every_second_update() -> None:
    learner = TD3(DIMS, TINY, seed=0)
    assert isinstance(learner, Learner)
    batch = random_batch(16, 3, 3, 2, seed=0)
    actor0 = [p.clone() for p in learner.nets.actor.parameters()]
    target0 = [p.clone() for p in learner.nets.target_critic.parameters()]
    first = learner.update(batch)
    assert "train/actor_loss" not in first and "train/critic_loss" in first
    for old, new in zip(actor0, learner.nets.actor.parameters(), strict=True):
        torch.testing.assert_close(old, new)
    for old, new in zip(target0, learner.nets.target_critic.parameters(), strict=True):
        torch.testing.assert_close(old, new)
    second = learner.update(batch)
    assert {"train/actor_loss", "train/q_pi", "train/critic_loss"} <= set(second)
    assert any(
        not torch.equal(o, n) for o, n in zip(actor0, learner.nets.actor.parameters(), strict=True)
    )
    assert any(
        not torch.equal(o, n)
        for o, n in zip(target0, learner.nets.target_critic.parameters(), strict=True)
    )


def test_exploration_noise_is_added_and_clipped() -> None:
    learner = TD3(DIMS, TD3Config(hidden_sizes=(8,), exploration_noise=0.5), seed=0)
    obs, goal = np.zeros((2000, 3)), np.ones((2000, 3))
    mean = learner.act(obs, goal, deterministic=True)
    given = np.full((2000, 2), 0.4, np.float32)
    np.testing.assert_allclose(
        learner.act(obs, goal, noise=given), np.clip(mean + 0.2, -1, 1), atol=1e-6
    )
    noisy = learner.act(obs, goal)
    assert noisy.min() >= -1.0 and noisy.max() <= 1.0
    assert abs(float((noisy - mean).std()) - 0.5) < 0.05


def test_resume_equals_uninterrupted(tmp_path: Path) -> None:
    learner = TD3(DIMS, TINY, seed=1)
    for i in range(5):  # an odd count: the next update is an actor step
        learner.update(random_batch(16, 3, 3, 2, seed=i))
    learner.save(tmp_path / "td3")
    resumed = TD3.load(tmp_path / "td3")
    fresh = TD3(DIMS, TINY, seed=7)  # load_state_dict into a learner built from another seed
    fresh.load_state_dict(*learner.state_dict())
    obs, goal = np.zeros((4, 3)), np.ones((4, 3))
    for other in (resumed, fresh):
        np.testing.assert_array_equal(learner.act(obs, goal, True), other.act(obs, goal, True))
    for i in range(4):
        batch = random_batch(16, 3, 3, 2, seed=100 + i)
        expected = learner.update(batch)
        assert resumed.update(batch) == expected and fresh.update(batch) == expected
    a = learner.state_dict()[0]
    noisy = learner.act(obs, goal)
    for other in (resumed, fresh):
        b = other.state_dict()[0]
        np.testing.assert_array_equal(noisy, other.act(obs, goal))  # the same noise stream
        assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


def test_a_checkpoint_of_another_algo_or_size_is_refused() -> None:
    tensors, meta = TD3(DIMS, TINY, seed=0).state_dict()
    with pytest.raises(ValueError, match="shape"):
        TD3(DIMS, TD3Config(hidden_sizes=(16,)), seed=0).load_state_dict(tensors, meta)
    with pytest.raises(ValueError, match="algo"):
        TD3(DIMS, TINY, seed=0).load_state_dict(tensors, {**meta, "algo": "sac"})
    with pytest.raises(ValueError, match="policy_delay"):
        TD3Config(policy_delay=0)


def test_the_shared_trainer_teaches_td3_the_bandit_optimum(tmp_path: Path) -> None:
    """Reward a on a one-step bandit: the best action is 1, the untrained actor's is near 0."""

    def make(dims: EnvDims, seed: int) -> TD3:
        return TD3(dims, TD3Config(hidden_sizes=(32, 32), batch_size=64, actor_lr=1e-3), seed=seed)

    cfg = quiet_trainer_config(
        tmp_path, **BANDIT_RUN, total_env_steps=1500, run_name="td3", buffer_capacity=5000
    )
    envs = gym.vector.SyncVectorEnv([QuadraticCostBandit for _ in range(4)])
    trainer = OffPolicyTrainer(envs, make, cfg)
    untrained = make(trainer.dims, 0).act(np.zeros((1, 1)), np.zeros((1, 0)), deterministic=True)
    assert abs(float(untrained[0, 0])) < 0.5
    trainer.train()
    learner = trainer.learner
    assert isinstance(learner, TD3)
    action = float(learner.act(np.zeros((1, 1)), np.zeros((1, 0)), deterministic=True)[0, 0])
    assert action > 0.9
    # the critic has learned Q(s, a) = a (one-step episodes: no bootstrap)
    a = torch.linspace(-1, 1, 9).view(-1, 1)
    with torch.no_grad():
        q = learner.nets.critic(torch.zeros(9, 1), a)
    assert float((q - a.view(1, -1)).abs().max()) < 0.2

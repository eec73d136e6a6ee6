"""The pure loss function on hand-made batches with constant critics (exact targets).

Every sign of every term is guarded: ``benchmarks/mutation_check.py`` flips each of these, one
at a time, and checks that a test here or in ``test_lagrange.py`` fails:

1. the target's entropy bonus −α log π(a'|s');
2. the target's bootstrap +γ Q_r(s', a');
3. the cost target's bootstrap +γ Q_c(s', a');
4. the actor's +α log π;
5. the actor's −min Q_r;
6. SAC-Lag's actor term +λ Q_c;
7. the temperature loss −log α (log π + H̄);
8. the multiplier loss λ (d − C).
"""

from __future__ import annotations

import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st
from safe_sac_strategies import random_batch

from safe_sac import EnvDims, SACNets, aggregate, compute_losses


def make_nets(
    reward: list[float], cost: list[float], target_reward: list[float], target_cost: list[float]
) -> SACNets:
    nets = SACNets.build(
        EnvDims(3, 3, 2),
        (8,),
        reward_heads=len(reward),
        cost_heads=len(cost),
        log_std_bounds=(-20.0, 2.0),
        generator=torch.Generator().manual_seed(0),
    )
    with torch.no_grad():
        for critic, values in (
            (nets.critic, reward + cost),
            (nets.target_critic, target_reward + target_cost),
        ):
            critic.weights[-1].zero_()
            critic.biases[-1].copy_(torch.tensor(values).view(-1, 1, 1))
    return nets


@given(
    gamma=st.floats(0.5, 1.0), how=st.sampled_from(["min", "max", "mean"]), lam=st.floats(0.0, 5.0)
)
def test_targets_and_losses_with_constant_critics(gamma: float, how: str, lam: float) -> None:
    nets = make_nets([1.0, 2.0], [0.5, 0.3], [-3.0, -4.0], [-10.0, 2.0])
    batch = random_batch(32, 3, 3, 2, seed=1, terminal_frac=0.5)
    losses = compute_losses(
        nets,
        batch,
        gamma=gamma,
        alpha=torch.tensor(0.0),
        lagrange_lambda=torch.tensor(lam),
        cost_aggregation=how,  # type: ignore[arg-type]
    )
    not_done = 1 - batch.terminated
    y_r = batch.reward + gamma * not_done * -4.0
    expected_critic = 0.5 * (((1.0 - y_r) ** 2).mean() + ((2.0 - y_r) ** 2).mean())
    torch.testing.assert_close(losses.critic, expected_critic)
    agg_target = {"min": -10.0, "max": 2.0, "mean": -4.0}[how]
    y_c = (batch.cost + gamma * not_done * agg_target).clamp_min(0.0)
    assert torch.all(y_c >= 0)
    expected_cost = 0.5 * (((0.5 - y_c) ** 2).mean() + ((0.3 - y_c) ** 2).mean())
    assert losses.cost_critic is not None
    torch.testing.assert_close(losses.cost_critic, expected_cost)
    agg_online = {"min": 0.3, "max": 0.5, "mean": 0.4}[how]
    torch.testing.assert_close(losses.actor, torch.tensor(-1.0 + lam * agg_online))
    assert losses.q_cost is not None
    torch.testing.assert_close(losses.q_cost, torch.tensor(agg_online))


def test_entropy_term_enters_target_and_actor() -> None:
    nets = make_nets([0.0, 0.0], [], [0.0, 0.0], [])
    batch = random_batch(16, 3, 3, 2, terminal_frac=0.0)
    g = torch.Generator().manual_seed(5)
    losses = compute_losses(nets, batch, gamma=0.9, alpha=torch.tensor(0.5), generator=g)
    # actor: mean(α log π − Q) with Q = 0
    torch.testing.assert_close(losses.actor, 0.5 * losses.log_prob)
    assert losses.cost_critic is None and losses.q_cost is None and losses.alpha is None


@given(alpha=st.floats(0.05, 2.0), gamma=st.floats(0.5, 0.99), seed=st.integers(0, 2**16))
def test_entropy_bonus_enters_the_critic_target_with_a_minus_sign(
    alpha: float, gamma: float, seed: int
) -> None:
    """y_r = r + γ (1 − term) (min_j Q_r^tgt_j(s', a') − α log π(a'|s', g)), a' ~ π(·|s', g):
    with constant target critics the only other term is the next action's log-probability,
    drawn first from the generator, so the target is known exactly (a flipped sign fails)."""
    nets = make_nets([0.0, 0.0], [], [-3.0, -4.0], [])
    batch = random_batch(32, 3, 3, 2, seed=seed, terminal_frac=0.3)
    next_x = torch.cat((batch.next_obs, batch.goal), dim=-1)
    with torch.no_grad():
        _, next_log_pi = nets.actor(next_x, generator=torch.Generator().manual_seed(seed))
    losses = compute_losses(
        nets,
        batch,
        gamma=gamma,
        alpha=torch.tensor(alpha),
        generator=torch.Generator().manual_seed(seed),
    )
    y_r = batch.reward + gamma * (1 - batch.terminated) * (-4.0 - alpha * next_log_pi)
    expected = 0.5 * 2 * (y_r**2).mean()  # both online heads are 0
    torch.testing.assert_close(losses.critic, expected)


def test_losses_touch_only_their_own_parameters() -> None:
    nets = make_nets([1.0, 2.0], [0.5, 0.3], [0.0, 0.0], [0.0, 0.0])
    with torch.no_grad():  # non-constant critics so that gradients are informative
        for w in nets.critic.weights:
            w.normal_(generator=torch.Generator().manual_seed(3))
    batch = random_batch(16, 3, 3, 2)
    losses = compute_losses(
        nets, batch, gamma=0.99, alpha=torch.tensor(0.2), lagrange_lambda=torch.tensor(1.0)
    )
    losses.actor.backward()
    assert all(p.grad is None for p in nets.critic.parameters())
    assert any(p.grad is not None for p in nets.actor.parameters())
    nets.actor.zero_grad(set_to_none=True)
    losses = compute_losses(
        nets, batch, gamma=0.99, alpha=torch.tensor(0.2), lagrange_lambda=torch.tensor(1.0)
    )
    (losses.critic + losses.cost_critic).backward()  # type: ignore[operator]
    assert all(p.grad is None for p in nets.actor.parameters())
    assert all(p.grad is not None for p in nets.critic.parameters())
    assert all(p.grad is None for p in nets.target_critic.parameters())


def test_alpha_loss_sign() -> None:
    nets = make_nets([0.0, 0.0], [], [0.0, 0.0], [])
    log_alpha = torch.zeros((), requires_grad=True)
    losses = compute_losses(
        nets,
        random_batch(16, 3, 3, 2),
        gamma=0.99,
        alpha=log_alpha.exp(),
        log_alpha=log_alpha,
        target_entropy=100.0,
    )
    assert losses.alpha is not None
    losses.alpha.backward()
    # entropy (-log π) far below the target: α must grow, i.e. the gradient on log α is negative
    assert log_alpha.grad is not None and float(log_alpha.grad) < 0


def test_lambda_without_cost_critics_is_an_error() -> None:
    nets = make_nets([0.0, 0.0], [], [0.0, 0.0], [])
    with pytest.raises(ValueError, match="cost critics"):
        compute_losses(
            nets,
            random_batch(4, 3, 3, 2),
            gamma=0.99,
            alpha=torch.tensor(0.0),
            lagrange_lambda=torch.tensor(1.0),
        )


def test_aggregate() -> None:
    v = torch.tensor([[1.0, 5.0], [3.0, 2.0]])
    torch.testing.assert_close(aggregate(v, "min"), torch.tensor([1.0, 2.0]))
    torch.testing.assert_close(aggregate(v, "max"), torch.tensor([3.0, 5.0]))
    torch.testing.assert_close(aggregate(v, "mean"), torch.tensor([2.0, 3.5]))
    with pytest.raises(ValueError, match="cost_aggregation"):
        aggregate(v, "median")  # type: ignore[arg-type]


@given(gamma=st.floats(0.5, 1.0), seed=st.integers(0, 1000))
def test_n_step_discounts_replace_gamma_per_sample(gamma: float, seed: int) -> None:
    """With ``batch.discount`` (γ^m of m-step returns) each sample bootstraps with its own
    factor; a discount of γ everywhere is the one-step target."""
    import dataclasses

    nets = make_nets([1.0, 2.0], [0.5, 0.3], [-3.0, -4.0], [-10.0, 2.0])
    batch = random_batch(32, 3, 3, 2, seed=seed, terminal_frac=0.3)
    steps = torch.randint(1, 4, (32,), generator=torch.Generator().manual_seed(seed))
    multi = dataclasses.replace(batch, discount=gamma ** steps.float())
    kw = dict(alpha=torch.tensor(0.0), lagrange_lambda=torch.tensor(1.0))
    losses = compute_losses(nets, multi, gamma=0.1, **kw)  # type: ignore[arg-type]
    not_done = 1 - batch.terminated
    y_r = batch.reward + gamma ** steps.float() * not_done * -4.0
    expected = 0.5 * (((1.0 - y_r) ** 2).mean() + ((2.0 - y_r) ** 2).mean())
    torch.testing.assert_close(losses.critic, expected)
    y_c = (batch.cost + gamma ** steps.float() * not_done * -10.0).clamp_min(0.0)
    expected_cost = 0.5 * (((0.5 - y_c) ** 2).mean() + ((0.3 - y_c) ** 2).mean())
    assert losses.cost_critic is not None
    torch.testing.assert_close(losses.cost_critic, expected_cost)
    one = compute_losses(nets, batch, gamma=gamma, **kw)  # type: ignore[arg-type]
    same = compute_losses(
        nets,
        dataclasses.replace(batch, discount=torch.full((32,), gamma)),
        gamma=0.1,
        **kw,  # type: ignore[arg-type]
    )
    torch.testing.assert_close(same.critic, one.critic)
    assert same.cost_critic is not None and one.cost_critic is not None
    torch.testing.assert_close(same.cost_critic, one.cost_critic)


@given(seed=st.integers(0, 2**16), cost_heads=st.sampled_from([0, 2]))
def test_critic_only_losses_equal_the_full_ones_and_draw_the_same_noise(
    seed: int, cost_heads: int
) -> None:
    nets = SACNets.build(
        EnvDims(3, 3, 2),
        (8,),
        reward_heads=2,
        cost_heads=cost_heads,
        log_std_bounds=(-20.0, 2.0),
        generator=torch.Generator().manual_seed(seed),
    )
    batch = random_batch(16, 3, 3, 2, seed=seed, terminal_frac=0.3)
    out = {}
    for actor in (True, False):
        gen = torch.Generator().manual_seed(seed)
        losses = compute_losses(
            nets, batch, gamma=0.9, alpha=torch.tensor(0.2), generator=gen, actor=actor
        )
        nets.critic.zero_grad(set_to_none=True)
        losses.total().backward()
        grads = [p.grad.clone() for p in nets.critic.parameters() if p.grad is not None]
        out[actor] = (losses, grads, torch.randn(4, generator=gen))
    full, cheap = out[True][0], out[False][0]
    assert cheap.actor is None and cheap.q_cost is None and full.actor is not None
    assert torch.equal(cheap.critic, full.critic)
    assert (cheap.cost_critic is None) == (cost_heads == 0)
    if cheap.cost_critic is not None:
        assert full.cost_critic is not None and torch.equal(cheap.cost_critic, full.cost_critic)
    for g_full, g_cheap in zip(out[True][1], out[False][1], strict=True):
        assert torch.equal(g_full, g_cheap)  # the critics' gradients are the same
    assert torch.equal(out[True][2], out[False][2])  # the generator is where it would be

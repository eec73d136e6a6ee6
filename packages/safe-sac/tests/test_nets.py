"""Shared primitives: squashed Gaussian, stacked-weight ensemble critic, polyak."""

from __future__ import annotations

import math

import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st
from safe_sac_strategies import seeds, taus
from torch.distributions import Normal, TanhTransform, TransformedDistribution

from safe_sac import EnsembleCritic, SquashedGaussianActor, polyak_update


def gen(seed: int = 0) -> torch.Generator:
    return torch.Generator().manual_seed(seed)


@given(seed=seeds, act=st.integers(1, 4))
def test_squashed_log_prob_matches_torch_distributions(seed: int, act: int) -> None:
    actor = SquashedGaussianActor(5, act, (16,), generator=gen(seed))
    x = torch.randn(64, 5, generator=gen(seed + 1))
    a, logp = actor(x, generator=gen(seed + 2))
    mean, log_std = actor.distribution_params(x)
    ref = TransformedDistribution(Normal(mean, log_std.exp()), [TanhTransform(cache_size=1)])
    # re-draw the same pre-tanh sample to avoid atanh round-off near ±1
    eps = torch.randn(mean.shape, generator=gen(seed + 2))
    u = mean + log_std.exp() * eps
    u64 = u.double()
    # log(1 - tanh(u)^2) = -2 log cosh(u), exact in float64 for moderate u
    expected = Normal(mean.double(), log_std.double().exp()).log_prob(u64).sum(-1) + 2 * torch.log(
        torch.cosh(u64)
    ).sum(-1)
    assert torch.all(a.abs() < 1.0 + 1e-6)
    torch.testing.assert_close(logp.double(), expected, rtol=1e-4, atol=1e-3)
    inside = (a.abs() < 0.99).all(-1)
    torch.testing.assert_close(logp[inside], ref.log_prob(a)[inside].sum(-1), rtol=1e-3, atol=1e-3)


def test_actor_log_prob_of_given_actions_matches_sampling() -> None:
    actor = SquashedGaussianActor(3, 2, (16, 16), generator=gen())
    x = torch.randn(32, 3, generator=gen(1))
    a, logp = actor(x, generator=gen(2))
    keep = (a.abs() < 0.999).all(-1)
    torch.testing.assert_close(actor.log_prob(x, a)[keep], logp[keep], rtol=1e-3, atol=1e-3)


def test_deterministic_action_is_tanh_of_mean() -> None:
    actor = SquashedGaussianActor(3, 2, (8,), generator=gen())
    x = torch.randn(4, 3)
    a, _ = actor(x, deterministic=True)
    mean, _ = actor.distribution_params(x)
    torch.testing.assert_close(a, torch.tanh(mean))


def _head_reference(
    critic: EnsembleCritic, head: int, x: torch.Tensor, a: torch.Tensor
) -> torch.Tensor:
    """Head ``head`` as a plain MLP, read out of the stacked/side-by-side storage."""
    cols = slice(head * critic.hidden0, (head + 1) * critic.hidden0)
    h = torch.relu(
        x @ critic.weights[0][:, cols] + a @ critic.weights[1][:, cols] + critic.biases[0][cols]
    )
    rest = list(zip(critic.weights[2:], critic.biases[1:], strict=True))
    for i, (w, b) in enumerate(rest):
        h = h @ w[head] + b[head, 0]
        if i < len(rest) - 1:
            h = torch.relu(h)
    return h.squeeze(-1)


@given(seed=seeds, heads=st.integers(1, 4), n=st.integers(1, 17))
def test_ensemble_equals_independent_heads(seed: int, heads: int, n: int) -> None:
    critic = EnsembleCritic(4, 2, heads, (8, 8), generator=gen(seed))
    x, a = (
        torch.randn(n, 4, generator=gen(seed + 1)),
        torch.rand(n, 2, generator=gen(seed + 2)) * 2 - 1,
    )
    q = critic(x, a)
    assert q.shape == (heads, n)
    for h in range(heads):
        torch.testing.assert_close(q[h], _head_reference(critic, h, x, a), rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(critic(x, a, projection=critic.input_projection(x)), q)


def test_detached_params_only_pass_gradients_to_inputs() -> None:
    critic = EnsembleCritic(3, 1, 2, (8,), generator=gen())
    x = torch.randn(5, 3)
    a = torch.zeros(5, 1, requires_grad=True)
    critic(x, a, params=critic.detached_params()).sum().backward()
    assert a.grad is not None and torch.any(a.grad != 0)
    assert all(p.grad is None for p in critic.parameters())


def test_heads_are_initialised_independently() -> None:
    critic = EnsembleCritic(3, 1, 2, (8,), generator=gen())
    assert not torch.equal(critic.weights[0][:, :8], critic.weights[0][:, 8:])
    bound = 1 / math.sqrt(4)
    assert critic.weights[0].abs().max() <= bound and critic.weights[1].abs().max() <= bound


@given(tau=taus, seed=seeds)
def test_polyak_is_convex_combination(tau: float, seed: int) -> None:
    g = gen(seed)
    target = [torch.randn(3, 4, generator=g), torch.randn(2, generator=g)]
    source = [torch.randn(3, 4, generator=g), torch.randn(2, generator=g)]
    expected = [(1 - tau) * t + tau * s for t, s in zip(target, source, strict=True)]
    polyak_update(target, source, tau)
    for t, e in zip(target, expected, strict=True):
        torch.testing.assert_close(t, e)


def test_polyak_rejects_bad_input() -> None:
    with pytest.raises(ValueError, match="tau"):
        polyak_update([torch.zeros(1)], [torch.zeros(1)], 1.5)
    with pytest.raises(ValueError, match="target tensors"):
        polyak_update([torch.zeros(1)], [], 0.1)


def test_init_is_seeded_and_leaves_global_rng_alone() -> None:
    torch.manual_seed(123)
    before = torch.random.get_rng_state()
    a = SquashedGaussianActor(3, 2, (8,), generator=gen(7))
    b = SquashedGaussianActor(3, 2, (8,), generator=gen(7))
    assert torch.equal(torch.random.get_rng_state(), before)
    for p, q in zip(a.parameters(), b.parameters(), strict=True):
        assert torch.equal(p, q)


def test_bad_sizes_raise() -> None:
    with pytest.raises(ValueError, match="hidden_sizes"):
        EnsembleCritic(3, 1, 2, (0,), generator=gen())
    with pytest.raises(ValueError, match="heads"):
        EnsembleCritic(3, 1, 0, (4,), generator=gen())
    with pytest.raises(ValueError, match="log_std_bounds"):
        SquashedGaussianActor(3, 1, (4,), log_std_bounds=(2.0, -2.0), generator=gen())


def test_sample_matches_forward_and_consumes_the_same_noise() -> None:
    actor = SquashedGaussianActor(3, 2, (8,), generator=gen())
    x = torch.randn(6, 3)
    g1, g2 = gen(11), gen(11)
    torch.testing.assert_close(actor.sample(x, generator=g1), actor(x, generator=g2)[0])
    assert torch.equal(g1.get_state(), g2.get_state())
    torch.testing.assert_close(actor.sample(x, deterministic=True), actor(x, deterministic=True)[0])


@given(seed=seeds, heads=st.integers(1, 4))
def test_a_heads_prefix_equals_the_full_ensembles_rows(seed: int, heads: int) -> None:
    critic = EnsembleCritic(5, 2, 4, (8, 8), generator=gen(seed))
    x, a = torch.randn(7, 5, generator=gen(seed + 1)), torch.randn(7, 2, generator=gen(seed + 2))
    full = critic(x, a)
    part = critic(x, a, heads=heads)
    assert part.shape == (heads, 7)
    torch.testing.assert_close(part, full[:heads], rtol=1e-6, atol=1e-6)
    shared = critic(x, a, projection=critic.input_projection(x), heads=heads)
    torch.testing.assert_close(shared, full[:heads], rtol=1e-6, atol=1e-6)
    with pytest.raises(ValueError, match=r"heads must be in \[1, 4\]"):
        critic(x, a, heads=5)

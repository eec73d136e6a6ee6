"""The mixture subgoal policy (``components`` > 1): its law, its sampler, and why it exists."""

import math

import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st
from subgoals_strategies import batch_sizes, dims, random_batch, seeds

from subgoals import LaplaceSubgoalPolicy, SubgoalConfig, SubgoalTrainer
from subgoals.policy import draw_mixture, laplace_log_prob, mixture_log_prob


def _policy(dim: int, components: int, seed: int) -> LaplaceSubgoalPolicy:
    return LaplaceSubgoalPolicy(dim, (16,), components=components, seed=seed)


@given(dim=dims, batch=batch_sizes, m=st.integers(2, 4), n=st.integers(1, 5), seed=seeds)
def test_mixture_shapes_and_law(dim: int, batch: int, m: int, n: int, seed: int) -> None:
    policy = _policy(dim, m, seed % 1000)
    state, goal, subgoal = random_batch(seed, batch, dim)
    log_w, means, log_scales = policy.mixture(state, goal)
    assert log_w.shape == (batch, m) and means.shape == log_scales.shape == (batch, m, dim)
    assert torch.allclose(log_w.exp().sum(-1), torch.ones(batch), atol=1e-5)
    # log_prob is log Σ_m w_m Laplace_m, and it agrees with torch's MixtureSameFamily
    manual = torch.logsumexp(
        torch.stack(
            [
                log_w[:, k] + laplace_log_prob(subgoal, means[:, k], log_scales[:, k])
                for k in range(m)
            ]
        ),
        dim=0,
    )
    log_prob = policy.log_prob(state, goal, subgoal)
    assert torch.allclose(log_prob, manual, atol=1e-4)
    assert torch.allclose(policy.distribution(state, goal).log_prob(subgoal), manual, atol=1e-4)
    # forward / mean: the most probable component
    top = log_w.argmax(-1)
    mean, log_scale = policy(state, goal)
    assert torch.equal(mean, means[torch.arange(batch), top])
    assert torch.equal(log_scale, log_scales[torch.arange(batch), top])
    draws = policy.sample(state, goal, n, torch.Generator().manual_seed(seed))
    assert draws.shape == (n, batch, dim) and bool(torch.isfinite(draws).all())


def test_one_component_is_the_laplace_policy_exactly() -> None:
    state, goal, subgoal = random_batch(3, 7, 4)
    one = LaplaceSubgoalPolicy(4, (16,), components=1, seed=5)
    plain = LaplaceSubgoalPolicy(4, (16,), seed=5)
    assert one.head.weight.shape == (8, 16)
    for a, b in zip(one.parameters(), plain.parameters(), strict=True):
        assert torch.equal(a, b)
    assert torch.equal(one.log_prob(state, goal, subgoal), plain.log_prob(state, goal, subgoal))
    log_w, means, log_scales = one.mixture(state, goal)
    assert torch.equal(log_w, torch.zeros(7, 1))
    assert torch.equal(
        mixture_log_prob(subgoal, log_w, means, log_scales), plain.log_prob(state, goal, subgoal)
    )


def test_draws_pick_components_by_their_weights() -> None:
    """Two narrow components at ±1 with weights 0.25 / 0.75: about a quarter of the draws near
    −1, the rest near +1, none between; the same generator seed gives the same draws."""
    log_w = torch.log(torch.tensor([[0.25, 0.75]]))
    means = torch.tensor([[[-1.0], [1.0]]])
    log_scales = torch.full((1, 2, 1), math.log(0.01))
    draws = draw_mixture(log_w, means, log_scales, 4000, torch.Generator().manual_seed(0))
    assert draws.shape == (4000, 1, 1)
    assert bool(((draws - 1.0).abs().lt(0.2) | (draws + 1.0).abs().lt(0.2)).all())
    left = float((draws < 0).float().mean())
    assert left == pytest.approx(0.25, abs=0.03)
    again = draw_mixture(log_w, means, log_scales, 4000, torch.Generator().manual_seed(0))
    assert torch.equal(draws, again)


def test_two_components_cover_a_two_sided_candidate_set_where_one_laplace_sits_between() -> None:
    """Equally good candidates on both sides (x = ±1, a constant value function, so uniform AWR
    weights): a single Laplace's weighted likelihood is flat between them and its mean ends up
    between; a two-component mixture puts one component on each side."""
    dim, batch = 1, 64
    state = torch.zeros(batch, dim)
    goal = torch.zeros(batch, dim)
    candidates = torch.where(torch.arange(batch) % 2 == 0, 1.0, -1.0).reshape(batch, 1)

    def value_fn(s: torch.Tensor, g: torch.Tensor) -> torch.Tensor:
        return torch.full((s.shape[0],), -5.0)

    results = {}
    for m in (1, 2):
        config = SubgoalConfig(hidden_sizes=(16,), learning_rate=1e-2, components=m)
        trainer = SubgoalTrainer.create(dim, config, seed=1)
        for _ in range(400):
            trainer.update(value_fn, state, goal, candidates)
        with torch.no_grad():
            _, means, _ = trainer.policy.mixture(state[:1], goal[:1])
            results[m] = (
                means[0, :, 0],
                float(trainer.policy.log_prob(state[:2], goal[:2], candidates[:2]).mean()),
            )
    one_mean, one_lp = results[1]
    assert -0.99 < float(one_mean[0]) < 0.99  # between the two sides
    two_means, two_lp = results[2]
    assert sorted(round(float(x)) for x in two_means) == [-1, 1]
    assert two_lp > one_lp + 0.5  # it explains the candidates far better


def test_components_must_be_a_positive_int() -> None:
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ValueError, match="components"):
            SubgoalConfig(components=bad)  # type: ignore[arg-type]
        with pytest.raises((ValueError, TypeError), match="components"):
            LaplaceSubgoalPolicy(2, (4,), components=bad)  # type: ignore[arg-type]
    policy = LaplaceSubgoalPolicy(2, (4,), components=2)
    with pytest.raises(ValueError, match="components"):
        SubgoalTrainer(policy, SubgoalConfig(hidden_sizes=(4,)))

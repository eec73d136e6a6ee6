import math

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from subgoals_strategies import batch_sizes, dims, random_batch, seeds, small_policy

from subgoals import LaplaceSubgoalPolicy, SubgoalConfig, draw_laplace
from subgoals.policy import laplace_log_prob


@given(dim=dims, batch=batch_sizes, n=st.integers(1, 7), seed=seeds)
def test_shapes(dim: int, batch: int, n: int, seed: int) -> None:
    policy = small_policy(dim, seed % 1000)
    state, goal, subgoal = random_batch(seed, batch, dim)
    mean, log_scale = policy(state, goal)
    assert mean.shape == log_scale.shape == (batch, dim)
    assert policy.mean(state, goal).shape == (batch, dim)
    assert policy.log_prob(state, goal, subgoal).shape == (batch,)
    draws = policy.sample(state, goal, n, torch.Generator().manual_seed(seed))
    assert draws.shape == (n, batch, dim)
    distribution = policy.distribution(state, goal)
    assert distribution.event_shape == (dim,)
    assert distribution.batch_shape == (batch,)


@given(dim=dims, bias=st.floats(-1e4, 1e4), seed=seeds)
def test_log_scale_is_clamped(dim: int, bias: float, seed: int) -> None:
    policy = LaplaceSubgoalPolicy(dim, (8,), log_scale_min=-3.0, log_scale_max=1.5, seed=seed % 97)
    with torch.no_grad():
        policy.head.bias[dim:] = bias  # the log-scale half of the head
    state, goal, _ = random_batch(seed, 5, dim)
    _, log_scale = policy(state, goal)
    assert bool((log_scale >= -3.0).all()) and bool((log_scale <= 1.5).all())
    if bias > 1e3:
        assert bool((log_scale == 1.5).all())
    if bias < -1e3:
        assert bool((log_scale == -3.0).all())


@given(dim=dims, batch=batch_sizes, seed=seeds)
def test_log_prob_matches_torch_laplace(dim: int, batch: int, seed: int) -> None:
    policy = small_policy(dim, seed % 1000)
    state, goal, subgoal = random_batch(seed, batch, dim)
    mean, log_scale = policy(state, goal)
    reference = torch.distributions.Laplace(mean, log_scale.exp()).log_prob(subgoal).sum(-1)
    torch.testing.assert_close(policy.log_prob(state, goal, subgoal), reference)
    torch.testing.assert_close(policy.distribution(state, goal).log_prob(subgoal), reference)
    torch.testing.assert_close(laplace_log_prob(subgoal, mean, log_scale), reference)


def test_samples_follow_the_laplace_law() -> None:
    loc = torch.tensor([[1.0, -2.0, 0.0]])
    scale = torch.tensor([[0.5, 2.0, 1e-3]])
    draws = draw_laplace(loc, scale, 40_000, torch.Generator().manual_seed(0))[:, 0]
    # Median = loc; mean absolute deviation = scale; P(x > loc + scale·ln 2) = 1/4.
    torch.testing.assert_close(draws.median(dim=0).values, loc[0], atol=0.03, rtol=0.0)
    torch.testing.assert_close((draws - loc).abs().mean(dim=0), scale[0], atol=0.0, rtol=0.03)
    upper = (draws > loc + scale * math.log(2.0)).float().mean(dim=0)
    torch.testing.assert_close(upper, torch.full((3,), 0.25), atol=0.01, rtol=0.0)
    assert bool(torch.isfinite(draws).all())


def test_sampling_is_reproducible_and_injected() -> None:
    policy = small_policy(3)
    state, goal, _ = random_batch(0, 4, 3)
    before = torch.random.get_rng_state()
    a = policy.sample(state, goal, 5, torch.Generator().manual_seed(7))
    b = policy.sample(state, goal, 5, torch.Generator().manual_seed(7))
    c = policy.sample(state, goal, 5, torch.Generator().manual_seed(8))
    assert torch.equal(a, b)
    assert not torch.equal(a, c)
    assert torch.equal(torch.random.get_rng_state(), before)


def test_sample_is_reparameterised() -> None:
    policy = small_policy(2)
    state, goal, _ = random_batch(1, 3, 2)
    policy.sample(state, goal, 4, torch.Generator().manual_seed(0)).sum().backward()
    assert policy.head.weight.grad is not None
    assert bool(policy.head.weight.grad.abs().sum() > 0)


def test_initialisation_is_seeded_and_leaves_the_global_rng_alone() -> None:
    before = torch.random.get_rng_state()
    a, b, c = (LaplaceSubgoalPolicy(4, (8, 8), seed=s) for s in (3, 3, 4))
    assert torch.equal(torch.random.get_rng_state(), before)
    for (name, pa), pb, pc in zip(
        a.state_dict().items(), b.state_dict().values(), c.state_dict().values(), strict=True
    ):
        assert torch.equal(pa, pb), name
        assert not torch.equal(pa, pc), name
        bound = 1.0 / math.sqrt(pa.shape[-1] if pa.ndim == 2 else a_in_features(a, name))
        assert bool((pa.abs() <= bound).all()), name


def a_in_features(policy: LaplaceSubgoalPolicy, bias_name: str) -> int:
    module = policy.get_submodule(bias_name.rsplit(".", 1)[0])
    assert isinstance(module, torch.nn.Linear)
    return module.in_features


def test_from_config_uses_sizes_and_bounds() -> None:
    config = SubgoalConfig(hidden_sizes=(7, 5), log_scale_min=-4.0, log_scale_max=0.5)
    policy = LaplaceSubgoalPolicy.from_config(3, config)
    assert policy.hidden_sizes == (7, 5)
    assert (policy.log_scale_min, policy.log_scale_max) == (-4.0, 0.5)
    assert [m.out_features for m in policy.modules() if isinstance(m, torch.nn.Linear)] == [7, 5, 6]


@settings(max_examples=10)
@given(dim=dims, seed=seeds)
def test_mean_is_the_distributions_mean(dim: int, seed: int) -> None:
    policy = small_policy(dim)
    state, goal, _ = random_batch(seed, 6, dim)
    torch.testing.assert_close(policy.mean(state, goal), policy.distribution(state, goal).mean)


def test_bad_input() -> None:
    policy = small_policy(3)
    state, goal, subgoal = random_batch(0, 4, 3)
    with pytest.raises(ValueError, match=r"state must have shape \(batch, 3\)"):
        policy(state[:, :2], goal)
    with pytest.raises(ValueError, match="state must have shape"):
        policy(state[0], goal)
    with pytest.raises(ValueError, match="goal must have 4 rows"):
        policy(state, goal[:3])
    with pytest.raises(ValueError, match="subgoal must have shape"):
        policy.log_prob(state, goal, subgoal[:, :1])
    with pytest.raises(ValueError, match="at least one row"):
        policy(state[:0], goal[:0])
    with pytest.raises(ValueError, match="floating-point"):
        policy(state.long(), goal.long())
    with pytest.raises(ValueError, match="state must be torch.float32 on cpu like the policy"):
        policy(state.double(), goal)
    with pytest.raises(ValueError, match="subgoal must be torch.float32"):
        policy.log_prob(state, goal, subgoal.double())
    with pytest.raises(TypeError, match=r"torch\.as_tensor"):
        policy(state.tolist(), goal)
    with pytest.raises(ValueError, match="n must be an int >= 1"):
        policy.sample(state, goal, 0)
    with pytest.raises(ValueError, match="state_dim"):
        LaplaceSubgoalPolicy(0)
    with pytest.raises(ValueError, match="hidden_sizes"):
        LaplaceSubgoalPolicy(3, ())
    with pytest.raises(ValueError, match="log_scale_min"):
        LaplaceSubgoalPolicy(3, log_scale_min=2.0, log_scale_max=-20.0)
    as_double = small_policy(3).double()
    assert as_double(state.double(), goal.double())[0].dtype == torch.float64

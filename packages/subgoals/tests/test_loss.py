import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from subgoals_strategies import (
    batch_sizes,
    configs,
    dims,
    distance_value,
    random_batch,
    seeds,
    small_policy,
)

from subgoals import (
    LaplaceSubgoalPolicy,
    SubgoalConfig,
    ValueFunction,
    compute_subgoal_loss,
    subgoal_cost,
)


class RandomValue:
    """A value function answering seeded noise in [low, high] (exercises the clip), counting calls."""

    def __init__(self, seed: int, low: float = -300.0, high: float = 50.0) -> None:
        self.generator = torch.Generator().manual_seed(seed)
        self.low, self.high = low, high
        self.calls: list[int] = []

    def __call__(self, state: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        self.calls.append(state.shape[0])
        u = torch.rand(state.shape[0], generator=self.generator)
        return self.low + (self.high - self.low) * u


@given(config=configs(), dim=dims, batch=batch_sizes, seed=seeds)
def test_weights_are_a_distribution_over_the_batch(
    config: SubgoalConfig, dim: int, batch: int, seed: int
) -> None:
    policy = LaplaceSubgoalPolicy.from_config(dim, config, seed=seed % 100)
    state, goal, candidates = random_batch(seed, batch, dim)
    result = compute_subgoal_loss(
        policy, RandomValue(seed), state, goal, candidates, config, torch.Generator().manual_seed(0)
    )
    w = result.weights
    assert w.shape == (batch,)
    assert bool((w >= 0).all())
    torch.testing.assert_close(w.sum(), torch.tensor(1.0))
    torch.testing.assert_close(w, torch.softmax(result.advantage / config.temperature, dim=0))
    torch.testing.assert_close(result.advantage, result.baseline_cost - result.candidate_cost)
    # ψ is built from clipped values: it lies in [|v_clip_max|, |v_clip_min|].
    for cost in (result.candidate_cost, result.baseline_cost):
        assert bool((cost >= -config.v_clip_max - 1e-4).all())
        assert bool((cost <= -config.v_clip_min + 1e-4).all())
    assert result.loss.shape == ()
    assert 0.0 <= float(result.clipped_fraction) <= 1.0
    metrics = result.metrics()
    assert all(k.startswith("subgoal/") for k in metrics)
    assert metrics["subgoal/weight_max"] == pytest.approx(float(w.max()))


def test_psi_by_hand() -> None:
    """ψ(s_g | s, g) = max(|V(s, s_g)|, |V(s_g, g)|) with V = −distance, clipped at v_clip_min."""
    state = torch.zeros(1, 2)
    goal = torch.tensor([[10.0, 0.0]])
    subgoals = torch.tensor([[5.0, 0.0], [0.0, 0.0], [10.0, 0.0], [5.0, 5.0], [200.0, 0.0]])
    subgoals = subgoals.unsqueeze(1)  # (M=5, B=1, 2)
    expected_speis = torch.tensor([5.0, 10.0, 10.0, 50.0**0.5, 150.0])
    cost, clipped = subgoal_cost(distance_value, state, goal, subgoals, SubgoalConfig())
    torch.testing.assert_close(cost[:, 0], expected_speis)
    assert float(clipped) == pytest.approx(2 / 10)  # V(s, c) = −200 and V(c, g) = −190
    cost_ris, _ = subgoal_cost(distance_value, state, goal, subgoals, SubgoalConfig.ris())
    assert float(cost_ris[-1, 0]) == pytest.approx(100.0)
    with pytest.raises(ValueError, match="subgoals must have shape"):
        subgoal_cost(distance_value, state, goal, subgoals[:, 0], SubgoalConfig())
    with pytest.raises(ValueError, match="state and goal"):
        subgoal_cost(distance_value, state, goal[:, :1], subgoals, SubgoalConfig())


def test_value_function_is_called_once_with_all_pairs() -> None:
    value = RandomValue(0)
    policy = small_policy(3)
    state, goal, candidates = random_batch(0, 6, 3)
    compute_subgoal_loss(policy, value, state, goal, candidates, SubgoalConfig())
    assert value.calls == [2 * 2 * 6]  # (candidate, policy mean) × (V(s, s_g), V(s_g, g))
    value.calls.clear()
    config = SubgoalConfig(baseline="samples", baseline_samples=4)
    compute_subgoal_loss(policy, value, state, goal, candidates, config, torch.Generator())
    assert value.calls == [2 * 5 * 6]


def test_the_advantage_uses_the_policy_mean_as_in_ris() -> None:
    policy = small_policy(2, seed=3)
    state, goal, candidates = random_batch(3, 8, 2)
    config = SubgoalConfig(temperature=0.7)
    result = compute_subgoal_loss(policy, distance_value, state, goal, candidates, config)
    mean = policy.mean(state, goal).detach()

    def psi(subgoal: torch.Tensor) -> torch.Tensor:
        first = distance_value(state, subgoal).clamp(-150.0, 0.0).abs()
        second = distance_value(subgoal, goal).clamp(-150.0, 0.0).abs()
        return torch.maximum(first, second)

    torch.testing.assert_close(result.baseline_cost, psi(mean))
    torch.testing.assert_close(result.candidate_cost, psi(candidates))
    expected_loss = -(
        torch.softmax((psi(mean) - psi(candidates)) / 0.7, dim=0)
        * policy.log_prob(state, goal, candidates)
    ).sum()
    torch.testing.assert_close(result.loss, expected_loss)


def test_sampled_baseline_averages_psi_over_policy_draws() -> None:
    policy = small_policy(2, seed=5)
    state, goal, candidates = random_batch(5, 7, 2)
    config = SubgoalConfig(baseline="samples", baseline_samples=6)
    result = compute_subgoal_loss(
        policy, distance_value, state, goal, candidates, config, torch.Generator().manual_seed(11)
    )
    with torch.no_grad():
        draws = policy.sample(state, goal, 6, torch.Generator().manual_seed(11))
    cost, _ = subgoal_cost(distance_value, state, goal, draws, config)
    torch.testing.assert_close(result.baseline_cost, cost.mean(dim=0))
    again = compute_subgoal_loss(
        policy, distance_value, state, goal, candidates, config, torch.Generator().manual_seed(11)
    )
    assert torch.equal(again.weights, result.weights)


@settings(max_examples=15)
@given(dim=dims, batch=batch_sizes, seed=seeds)
def test_mean_baseline_cancels_when_every_row_shares_its_task(
    dim: int, batch: int, seed: int
) -> None:
    """The softmax over the batch is shift-invariant: with one (s, g) for all rows, the mean
    baseline adds the same constant to every advantage, so w = softmax(−ψ(c) / λ) whatever the
    policy. (A sampled baseline differs per row and does not cancel.)"""
    state, goal, candidates = random_batch(seed, batch, dim)
    state, goal = state[:1].expand(batch, dim), goal[:1].expand(batch, dim)
    config = SubgoalConfig(temperature=1.0)
    results = [
        compute_subgoal_loss(small_policy(dim, s), distance_value, state, goal, candidates, config)
        for s in (seed % 50, seed % 50 + 1)
    ]
    expected = torch.softmax(-results[0].candidate_cost / 1.0, dim=0)
    for result in results:
        torch.testing.assert_close(result.weights, expected, atol=1e-5, rtol=1e-4)


@settings(max_examples=15)
@given(dim=dims, batch=batch_sizes, seed=seeds)
def test_mean_reduction_is_the_sum_over_the_batch_size(dim: int, batch: int, seed: int) -> None:
    policy = small_policy(dim, seed % 50)
    state, goal, candidates = random_batch(seed, batch, dim)
    total = compute_subgoal_loss(
        policy, distance_value, state, goal, candidates, SubgoalConfig(loss_reduction="sum")
    )
    mean = compute_subgoal_loss(
        policy, distance_value, state, goal, candidates, SubgoalConfig(loss_reduction="mean")
    )
    torch.testing.assert_close(mean.loss * batch, total.loss)


def test_gradients_reach_only_the_policy() -> None:
    critic = torch.nn.Sequential(torch.nn.Linear(6, 8), torch.nn.Tanh(), torch.nn.Linear(8, 1))

    def value(state: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        return -critic(torch.cat([state, goal], dim=-1)).abs()

    assert isinstance(value, ValueFunction)
    policy = small_policy(3)
    state, goal, candidates = random_batch(2, 5, 3)
    state.requires_grad_(True)
    candidates.requires_grad_(True)
    result = compute_subgoal_loss(policy, value, state, goal, candidates, SubgoalConfig())
    assert not result.weights.requires_grad
    assert not result.advantage.requires_grad
    result.loss.backward()
    assert all(p.grad is None for p in critic.parameters())
    assert all(p.grad is not None for p in policy.parameters())


def test_value_function_answers_are_checked() -> None:
    policy = small_policy(2)
    state, goal, candidates = random_batch(0, 4, 2)
    config = SubgoalConfig()
    column = compute_subgoal_loss(
        policy, lambda s, g: distance_value(s, g)[:, None], state, goal, candidates, config
    )
    flat = compute_subgoal_loss(policy, distance_value, state, goal, candidates, config)
    torch.testing.assert_close(column.loss, flat.loss)
    with pytest.raises(ValueError, match=r"value_fn must return shape \(16,\)"):
        compute_subgoal_loss(policy, lambda s, g: s, state, goal, candidates, config)
    with pytest.raises(ValueError, match="value_fn_output holds NaN"):
        compute_subgoal_loss(
            policy,
            lambda s, g: torch.full((s.shape[0],), float("nan")),
            state,
            goal,
            candidates,
            config,
        )
    with pytest.raises(TypeError, match="must return a torch.Tensor"):
        compute_subgoal_loss(policy, lambda s, g: 0.0, state, goal, candidates, config)  # type: ignore[arg-type, return-value]
    with pytest.raises(ValueError, match="floating-point"):
        compute_subgoal_loss(
            policy,
            lambda s, g: torch.zeros(s.shape[0], dtype=torch.long),
            state,
            goal,
            candidates,
            config,
        )


@pytest.mark.parametrize("field", ["state", "goal", "candidates"])
def test_bad_batches_are_named(field: str) -> None:
    policy = small_policy(2)
    inputs = dict(zip(("state", "goal", "candidates"), random_batch(0, 4, 2), strict=True))
    config = SubgoalConfig()
    bad = dict(inputs)
    bad[field] = inputs[field].clone()
    bad[field][1, 0] = float("nan")
    with pytest.raises(ValueError, match=f"{field} holds NaN"):
        compute_subgoal_loss(policy, distance_value, config=config, **bad)
    bad[field] = inputs[field][:3]
    with pytest.raises(ValueError, match=field):
        compute_subgoal_loss(policy, distance_value, config=config, **bad)
    bad[field] = torch.zeros(4, 3)
    with pytest.raises(ValueError, match=field):
        compute_subgoal_loss(policy, distance_value, config=config, **bad)
    bad[field] = inputs[field].double()
    with pytest.raises(ValueError, match=f"{field} must be torch.float32"):
        compute_subgoal_loss(policy, distance_value, config=config, **bad)


@given(
    costs=st.lists(st.floats(0.0, 150.0), min_size=2, max_size=12, unique=True),
    temperature=st.floats(1e-2, 10.0),
)
def test_cheaper_candidates_get_more_weight(costs: list[float], temperature: float) -> None:
    """A candidate with a lower ψ never gets less weight than one with a higher ψ (same task)."""
    batch = len(costs)
    cost = torch.tensor(costs)
    # One task for every row, V(s, c) = V(c, g) = −cost(c): ψ(c) = cost(c).
    candidates = torch.stack([cost, torch.zeros(batch)], dim=1)
    state, goal = torch.full((batch, 2), -1.0), torch.full((batch, 2), -2.0)

    def value(s: torch.Tensor, g: torch.Tensor) -> torch.Tensor:
        is_candidate = (s[:, 1] == 0) & (s[:, 0] >= 0)
        return -torch.where(is_candidate, s[:, 0], g[:, 0]).clamp(min=0.0)

    policy = small_policy(2)
    result = compute_subgoal_loss(
        policy, value, state, goal, candidates, SubgoalConfig(temperature=temperature)
    )
    order = torch.argsort(cost)
    assert bool((result.weights[order].diff() <= 1e-7).all())
    torch.testing.assert_close(result.candidate_cost, cost)

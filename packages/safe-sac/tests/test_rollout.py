"""The on-policy rollout: GAE for reward and cost (truncation bootstraps, termination does not),
advantage scaling, the running normaliser."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st

from safe_sac.collector import StagedEpisode
from safe_sac.rollout import RolloutStore, RunningNormalizer, gae, segment_gae


def test_gae_equals_a_hand_computation_with_truncation() -> None:
    gamma, lam = 0.9, 0.5
    # segment A: 3 steps, terminated (its last successor's value is ignored);
    # segment B: 2 steps, truncated (the value 5.0 of its last state bootstraps)
    rewards = np.array([1.0, 0.0, 2.0, 1.0, -1.0])
    values = np.array([0.5, 1.0, 1.5, 9.0, 2.0, 3.0, 5.0])  # A's 4 states, then B's 3
    terminated = np.array([True, False])
    d_a = [1.0 + 0.9 * 1.0 - 0.5, 0.0 + 0.9 * 1.5 - 1.0, 2.0 - 1.5]  # 9.0 unused
    d_b = [1.0 + 0.9 * 3.0 - 2.0, -1.0 + 0.9 * 5.0 - 3.0]
    k = gamma * lam
    expected = [
        d_a[0] + k * d_a[1] + k * k * d_a[2],
        d_a[1] + k * d_a[2],
        d_a[2],
        d_b[0] + k * d_b[1],
        d_b[1],
    ]
    out = segment_gae(np.array([3, 2]), rewards, values, terminated, gamma, lam)
    np.testing.assert_allclose(out, expected, rtol=1e-12)
    # a terminated B would not bootstrap its last step
    out_term = segment_gae(np.array([3, 2]), rewards, values, np.array([True, True]), gamma, lam)
    assert out_term[4] == pytest.approx(-1.0 - 3.0)


def _naive(lengths, rewards, values, terminated, gamma, lam):  # type: ignore[no-untyped-def]
    out, s0, v0 = [], 0, 0
    for j, n in enumerate(lengths):
        r, v = rewards[s0 : s0 + n], values[v0 : v0 + n + 1]
        adv = np.zeros(n)
        running = 0.0
        for t in reversed(range(n)):
            nxt = 0.0 if (t == n - 1 and terminated[j]) else v[t + 1]
            running = r[t] + gamma * nxt - v[t] + gamma * lam * running
            adv[t] = running
        out.append(adv)
        s0, v0 = s0 + n, v0 + n + 1
    return np.concatenate(out)


@given(
    st.lists(st.integers(1, 7), min_size=1, max_size=6),
    st.integers(0, 2**32 - 1),
    st.floats(0.0, 1.0),
    st.floats(0.0, 1.0),
)
def test_segment_gae_equals_the_per_segment_recursion(
    lengths: list[int], seed: int, gamma: float, lam: float
) -> None:
    rng = np.random.default_rng(seed)
    n = sum(lengths)
    rewards = rng.normal(size=n)
    values = rng.normal(size=n + len(lengths))
    terminated = rng.random(len(lengths)) < 0.5
    out = segment_gae(np.array(lengths), rewards, values, terminated, gamma, lam)
    np.testing.assert_allclose(
        out, _naive(lengths, rewards, values, terminated, gamma, lam), atol=1e-10
    )


def test_gae_with_lambda_one_is_the_return_minus_the_value() -> None:
    r = np.array([[1.0], [2.0], [3.0]])
    v = np.array([[0.5], [0.1], [0.2]])
    nv = np.array([[0.1], [0.2], [7.0]])
    term = np.array([[False], [False], [True]])
    out = gae(r, v, nv, term, np.ones((3, 1), bool), gamma=0.5, lam=1.0)
    np.testing.assert_allclose(
        out[:, 0], [1 + 0.5 * 2 + 0.25 * 3 - 0.5, 2 + 0.5 * 3 - 0.1, 3 - 0.2]
    )


def test_gae_rejects_mismatched_shapes_and_empty_segments() -> None:
    with pytest.raises(ValueError, match="one shape"):
        gae(
            np.zeros((2, 1)),
            np.zeros((3, 1)),
            np.zeros((2, 1)),
            np.zeros((2, 1)),
            np.ones((2, 1)),
            0.9,
            0.9,
        )
    with pytest.raises(ValueError, match="at least one step"):
        segment_gae(np.array([2, 0]), np.zeros(2), np.zeros(4), np.zeros(2, bool), 0.9, 0.9)
    with pytest.raises(ValueError, match="state_values"):
        segment_gae(np.array([2]), np.zeros(2), np.zeros(2), np.zeros(1, bool), 0.9, 0.9)


def _episode(t: int, offset: float, goal_dim: int = 2) -> StagedEpisode:
    states = np.arange((t + 1) * 3, dtype=np.float32).reshape(t + 1, 3) + offset
    return StagedEpisode(
        states,
        np.full((t, 1), 0.5, np.float32),
        np.arange(t, dtype=np.float32),
        np.ones(t, np.float32) * (offset > 0),
        np.zeros(t, bool),
        np.full(goal_dim, 7.0, np.float32),
    )


def test_rollout_store_finish_scales_advantages_and_keeps_the_returns() -> None:
    store = RolloutStore(goal_dim=2)
    store.add(_episode(4, 0.0), True, False)
    store.add(_episode(3, 10.0), False, True)
    store.add(_episode(0, 0.0), False, True)  # empty pieces are dropped
    assert len(store) == 7

    def values(x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return x[:, 0] * 0.1, x[:, 1] * 0.01

    def log_prob(x: torch.Tensor, a: torch.Tensor) -> torch.Tensor:
        assert x.shape == (7, 5) and bool((x[:, 3:] == 7.0).all())  # s ‖ g
        return -a.sum(-1)

    out = store.finish(
        log_prob, values, gamma=0.99, lam=0.95, cost_gamma=0.9, cost_lam=0.8, mean_episode_cost=2.0
    )
    assert len(out) == 7 and out.segments == 2 and out.mean_episode_cost == 2.0 and len(store) == 0
    assert float(out.reward_advantage.mean()) == pytest.approx(0.0, abs=1e-6)
    assert float(out.reward_advantage.std(unbiased=False)) == pytest.approx(1.0, abs=1e-5)
    assert float(out.cost_advantage.mean()) == pytest.approx(0.0, abs=1e-6)
    # the returns are the unscaled λ-returns: A + V of each step
    states = np.concatenate([_episode(4, 0.0).states, _episode(3, 10.0).states])
    lengths = np.array([4, 3])
    adv = segment_gae(
        lengths,
        np.concatenate([np.arange(4.0), np.arange(3.0)]),
        states[:, 0] * 0.1,
        np.array([True, False]),
        0.99,
        0.95,
    )
    np.testing.assert_allclose(
        out.reward_advantage.numpy(), (adv - adv.mean()) / adv.std(), rtol=1e-4, atol=1e-6
    )
    step_rows = [0, 1, 2, 3, 5, 6, 7]
    np.testing.assert_allclose(
        out.reward_return.numpy(), adv + states[step_rows, 0] * 0.1, rtol=1e-5
    )
    costs = np.concatenate([np.zeros(4), np.ones(3)])
    c_adv = segment_gae(lengths, costs, states[:, 1] * 0.01, np.array([True, False]), 0.9, 0.8)
    np.testing.assert_allclose(out.cost_advantage.numpy(), c_adv - c_adv.mean(), atol=1e-6)
    with pytest.raises(ValueError, match="empty"):
        store.finish(
            log_prob,
            values,
            gamma=0.9,
            lam=0.9,
            cost_gamma=0.9,
            cost_lam=0.9,
            mean_episode_cost=None,
        )


@given(st.integers(0, 2**32 - 1), st.lists(st.integers(1, 20), min_size=1, max_size=5))
def test_running_normalizer_equals_the_statistics_of_everything_seen(
    seed: int, chunks: list[int]
) -> None:
    rng = np.random.default_rng(seed)
    data = [rng.normal(3.0, 2.0, size=(n, 4)) for n in chunks]
    norm = RunningNormalizer(4)
    for chunk in data:
        norm.update(torch.as_tensor(chunk))
    everything = np.concatenate(data)
    np.testing.assert_allclose(norm.mean.numpy(), everything.mean(0), atol=1e-9)
    np.testing.assert_allclose(norm.var.numpy(), everything.var(0), atol=1e-9)
    other = RunningNormalizer(4)
    other.load(norm.tensors("n."), "n.")
    x = torch.as_tensor(everything[:3], dtype=torch.float32)
    torch.testing.assert_close(other(x), norm(x))
    with pytest.raises(ValueError, match="n.var"):
        RunningNormalizer(4).load({"n.mean": norm.mean, "n.count": norm.count}, "n.")

"""Shared Hypothesis strategies and small helpers of the subgoals tests."""

from __future__ import annotations

import torch
from hypothesis import strategies as st

from subgoals import LaplaceSubgoalPolicy, SubgoalConfig

dims = st.integers(min_value=1, max_value=6)
batch_sizes = st.integers(min_value=1, max_value=24)
seeds = st.integers(min_value=0, max_value=2**31 - 1)
small_hidden = st.lists(st.integers(min_value=1, max_value=24), min_size=1, max_size=3).map(tuple)


@st.composite
def configs(draw: st.DrawFn) -> SubgoalConfig:
    """Valid configs with small networks (so that building a policy is cheap)."""
    v_clip_max = draw(st.floats(min_value=-50.0, max_value=0.0))
    v_clip_min = v_clip_max - draw(st.floats(min_value=1e-3, max_value=500.0))
    log_scale_min = draw(st.floats(min_value=-25.0, max_value=1.0))
    log_scale_max = log_scale_min + draw(st.floats(min_value=1e-2, max_value=10.0))
    return SubgoalConfig(
        hidden_sizes=draw(small_hidden),
        learning_rate=draw(st.floats(min_value=1e-6, max_value=1e-1)),
        temperature=draw(st.floats(min_value=1e-3, max_value=10.0)),
        v_clip_min=v_clip_min,
        v_clip_max=v_clip_max,
        log_scale_min=log_scale_min,
        log_scale_max=log_scale_max,
        baseline=draw(st.sampled_from(["mean", "samples"])),
        baseline_samples=draw(st.integers(min_value=1, max_value=5)),
        loss_reduction=draw(st.sampled_from(["sum", "mean"])),
        max_grad_norm=draw(st.none() | st.floats(min_value=1e-3, max_value=1e3)),
        components=draw(st.integers(min_value=1, max_value=3)),
    )


def random_batch(seed: int, batch: int, dim: int, spread: float = 5.0) -> tuple[torch.Tensor, ...]:
    """(state, goal, candidates), each (batch, dim), from a private generator."""
    generator = torch.Generator().manual_seed(seed)
    return tuple(
        (torch.rand(batch, dim, generator=generator) * 2.0 - 1.0) * spread for _ in range(3)
    )


def distance_value(state: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
    """A hand-made value function: V(s, g) = −‖s − g‖ (minus the distance, in 'steps')."""
    return -torch.linalg.vector_norm(state - goal, dim=-1)


def small_policy(
    dim: int, seed: int = 0, hidden: tuple[int, ...] = (16, 16)
) -> LaplaceSubgoalPolicy:
    return LaplaceSubgoalPolicy(dim, hidden, seed=seed)

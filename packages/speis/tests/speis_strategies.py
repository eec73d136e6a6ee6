"""Shared builders and Hypothesis strategies for the speis tests."""

from __future__ import annotations

import dataclasses

import torch
from hypothesis import strategies as st

from safe_sac.learner import EnvDims, TrainBatch
from speis import SPEIS, SPEISConfig
from subgoals import SubgoalConfig

SMALL = (16, 16)


def small_config(**overrides: object) -> SPEISConfig:
    base = SPEISConfig(
        hidden_sizes=SMALL,
        batch_size=8,
        prior_samples=3,
        subgoal=SubgoalConfig(hidden_sizes=SMALL),
        lambda_interval_steps=10,
    )
    return dataclasses.replace(base, **overrides)  # type: ignore[arg-type]


def make_learner(
    obs_dim: int = 5, action_dim: int = 2, seed: int = 0, **overrides: object
) -> SPEIS:
    return SPEIS(EnvDims(obs_dim, obs_dim, action_dim), small_config(**overrides), seed=seed)


def hand_batch(
    n: int, obs_dim: int, action_dim: int, seed: int = 0, *, cost_p: float = 0.3
) -> TrainBatch:
    """A hand-made batch: random states/goals, uniform actions, -1 rewards, Bernoulli costs."""
    g = torch.Generator().manual_seed(seed)

    def r(*shape: int) -> torch.Tensor:
        return torch.randn(*shape, generator=g)

    return TrainBatch(
        obs=r(n, obs_dim),
        action=torch.rand(n, action_dim, generator=g) * 2 - 1,
        reward=-torch.ones(n),
        cost=(torch.rand(n, generator=g) < cost_p).float(),
        next_obs=r(n, obs_dim),
        goal=r(n, obs_dim),
        terminated=(torch.rand(n, generator=g) < 0.1).float(),
        truncated=torch.zeros(n),
        state_samples=r(n, obs_dim),
    )


@st.composite
def problem_sizes(draw: st.DrawFn) -> tuple[int, int, int, int]:
    """(batch, obs_dim, action_dim, prior_samples)."""
    return (
        draw(st.integers(1, 12)),
        draw(st.integers(1, 7)),
        draw(st.integers(1, 3)),
        draw(st.integers(1, 5)),
    )


__all__ = ["SMALL", "EnvDims", "hand_batch", "make_learner", "problem_sizes", "small_config"]

"""Shared Hypothesis strategies and small builders for the safe-sac tests."""

from __future__ import annotations

import numpy as np
import torch
from hypothesis import strategies as st

from safe_sac import TrainBatch

finite = st.floats(-5.0, 5.0, allow_nan=False, width=32)
taus = st.floats(0.0, 1.0, allow_nan=False)
seeds = st.integers(0, 2**31 - 1)


@st.composite
def dims(draw: st.DrawFn) -> tuple[int, int, int]:
    """(obs_dim, goal_dim, action_dim) with goal_dim 0 or obs_dim."""
    obs = draw(st.integers(1, 6))
    goal = draw(st.sampled_from([0, obs]))
    act = draw(st.integers(1, 3))
    return obs, goal, act


def random_batch(
    n: int, obs: int, goal: int, act: int, seed: int = 0, *, terminal_frac: float = 0.2
) -> TrainBatch:
    rng = np.random.default_rng(seed)

    def f(*shape: int) -> torch.Tensor:
        return torch.as_tensor(rng.standard_normal(shape).astype(np.float32))

    return TrainBatch(
        obs=f(n, obs),
        action=torch.as_tensor(rng.uniform(-1, 1, (n, act)).astype(np.float32)),
        reward=f(n),
        cost=torch.as_tensor((rng.random(n) < 0.3).astype(np.float32)),
        next_obs=f(n, obs),
        goal=f(n, goal),
        terminated=torch.as_tensor((rng.random(n) < terminal_frac).astype(np.float32)),
        truncated=torch.zeros(n),
    )

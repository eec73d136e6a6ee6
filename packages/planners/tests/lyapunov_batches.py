"""What the Lyapunov controller learners' tests share: a 6-wide state with a POLAMP-like view
(Δx, Δy, a wrapped angle, two kept channels), random training batches and flat parameters.
Imported only by tests that have already skipped without torch."""

from __future__ import annotations

import numpy as np
import torch

from planners.lyapunov.views import RelativeView
from safe_sac import EnvDims, TrainBatch

VIEW = RelativeView(position=(0, 1), angles=(2,), angle_period=2.0, keep=(3, 4))
DIMS = EnvDims(6, 6, 2)


def batch(seed: int, n: int = 32) -> TrainBatch:
    """``n`` random transitions in [−1, 1] of the 6-wide state, reward −1, no cost, none ended."""
    rng = np.random.default_rng(seed)

    def f(*shape: int) -> torch.Tensor:
        return torch.as_tensor(rng.uniform(-1, 1, shape).astype(np.float32))

    return TrainBatch(
        obs=f(n, 6),
        action=f(n, 2),
        reward=-torch.ones(n),
        cost=torch.zeros(n),
        next_obs=f(n, 6),
        goal=f(n, 6),
        terminated=torch.zeros(n),
        truncated=torch.zeros(n),
    )


def flat(module: torch.nn.Module) -> torch.Tensor:
    """All of ``module``'s parameters in one vector (to compare before and after a step)."""
    return torch.cat([p.detach().reshape(-1) for p in module.parameters()])

"""A one-step CMDP with a known constrained optimum, to check that a Lagrangian learner binds.

Each episode is one step: the agent picks a ∈ [-1, 1], gets reward r = a and pays cost
c = k · max(0, a − b)² (nothing below the threshold b). With episode cost limit d, the constrained
optimum of the deterministic problem max a s.t. c(a) ≤ d is

    a* = b + sqrt(d / k)            (if < 1), with multiplier λ* = 1 / (2 k (a* − b)),

while an unconstrained maximiser goes to a = 1 and pays k (1 − b)². Plain SAC therefore violates
the limit; SAC-Lag must settle near a* with mean cost ≈ d.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np

BANDIT_LEARNER: dict[str, Any] = {
    "hidden_sizes": (32, 32),
    "batch_size": 64,
    "alpha": 0.01,
    "actor_lr": 3e-3,
    "critic_lr": 3e-3,
}
"""Learner config fields that solve the bandit in a few thousand steps (small nets, fast
learning rates, little entropy): the CMDP test and ``benchmarks/learning_cmdp.py`` use them."""


class QuadraticCostBandit(gym.Env[np.ndarray, np.ndarray]):
    """One-step CMDP: reward a, cost k·max(0, a − b)²; ``info["cost"]`` carries the cost."""

    metadata = {"render_modes": []}  # noqa: RUF012 (gymnasium declares it an instance attribute)

    def __init__(self, threshold: float = 0.0, cost_scale: float = 1.0) -> None:
        if not cost_scale > 0.0:
            raise ValueError(f"cost_scale must be > 0, got {cost_scale!r}")
        if not -1.0 <= threshold < 1.0:
            raise ValueError(f"threshold must be in [-1, 1), got {threshold!r}")
        self.threshold = float(threshold)
        self.cost_scale = float(cost_scale)
        self.observation_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

    def cost(self, action: float) -> float:
        return self.cost_scale * max(0.0, float(action) - self.threshold) ** 2

    def constrained_optimum(self, cost_limit: float) -> tuple[float, float]:
        """(a*, λ*) of max a s.t. cost(a) <= cost_limit (λ* = 0 if the limit does not bind)."""
        a = self.threshold + math.sqrt(cost_limit / self.cost_scale)
        if a >= 1.0:
            return 1.0, 0.0
        return a, 1.0 / (2.0 * self.cost_scale * (a - self.threshold))

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        return np.zeros(1, np.float32), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        a = float(np.clip(np.asarray(action, np.float64).reshape(-1)[0], -1.0, 1.0))
        cost = self.cost(a)
        return np.zeros(1, np.float32), a, True, False, {"cost": cost}

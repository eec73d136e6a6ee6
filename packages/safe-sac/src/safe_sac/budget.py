"""The cost budget in the units of the cost critic: torch-free, so that configs and the CLI
load without torch."""

from __future__ import annotations

import math


def per_step_cost_limit(cost_limit: float, gamma: float, horizon: int) -> float:
    """Limit for Q_c that corresponds to an episode cost budget ``cost_limit`` (d) spread evenly
    over a horizon of T steps: Σ_{t<T} γ^t · d/T = d (1-γ^T) / ((1-γ) T)."""
    if cost_limit < 0.0 or not math.isfinite(cost_limit):
        raise ValueError(f"cost_limit must be finite and >= 0, got {cost_limit!r}")
    if not 0.0 < gamma <= 1.0:
        raise ValueError(f"gamma must be in (0, 1], got {gamma!r}")
    if horizon < 1:
        raise ValueError(f"horizon must be >= 1, got {horizon!r}")
    if gamma == 1.0:
        return float(cost_limit)
    return float(cost_limit * (1.0 - gamma**horizon) / ((1.0 - gamma) * horizon))

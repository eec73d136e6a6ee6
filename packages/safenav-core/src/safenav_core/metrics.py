"""The paper's evaluation metrics from episode outcomes, defined once.

    from safenav_core.metrics import summarize
    metrics = summarize(r.outcome() for r in records)   # records: EpisodeRecord
    metrics.success_rate, metrics.mtsc

- SR, ``success_rate``: the fraction of episodes that succeeded (reached the goal, no collision);
- CR, ``collision_rate``: the fraction of episodes with a collision;
- MTSC, ``mtsc``: the mean number of steps with cost > 0 among the *successful* episodes;
- TTR, ``ttr``: the mean length in steps of the successful episodes;
- ``mean_return``, ``mean_cost``, ``mean_length``: over all episodes.

Rates are fractions in [0, 1] (the paper prints them in %: :meth:`EpisodeMetrics.percent`).
MTSC and TTR are NaN when no episode succeeded. Means are numpy's (pairwise summation), so
numbers computed before this module existed are reproduced bit for bit.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["EpisodeMetrics", "EpisodeOutcome", "mean", "summarize"]


@dataclass(frozen=True)
class EpisodeOutcome:
    """One episode's outcome: :meth:`EpisodeRecord.outcome
    <safenav_core.episodes.EpisodeRecord.outcome>` of a recorded one, or made directly for
    episodes that were not recorded step by step (a plan that was never driven has ``length``
    0); the return and cost are NaN where unknown."""

    success: bool
    collision: bool
    length: int
    cost_steps: int
    total_reward: float = math.nan
    total_cost: float = math.nan


@dataclass(frozen=True)
class EpisodeMetrics:
    """The metrics of a set of episodes (rates are fractions; NaN where undefined)."""

    success_rate: float
    collision_rate: float
    mtsc: float
    ttr: float
    mean_return: float
    mean_cost: float
    mean_length: float
    episodes: int

    def metrics(self, prefix: str = "eval/") -> dict[str, float]:
        """The metrics under namespaced keys (``eval/success_rate``, ...)."""
        return {
            f"{prefix}success_rate": self.success_rate,
            f"{prefix}collision_rate": self.collision_rate,
            f"{prefix}mtsc": self.mtsc,
            f"{prefix}ttr": self.ttr,
            f"{prefix}mean_return": self.mean_return,
            f"{prefix}mean_cost": self.mean_cost,
            f"{prefix}mean_length": self.mean_length,
            f"{prefix}episodes": float(self.episodes),
        }

    def percent(self) -> tuple[float, float]:
        """(SR, CR) in percent, as the paper's tables print them."""
        return 100.0 * self.success_rate, 100.0 * self.collision_rate


def mean(values: Sequence[float]) -> float:
    """numpy's mean of ``values``, NaN for none."""
    return float(np.mean(values)) if len(values) else math.nan


def summarize(outcomes: Iterable[EpisodeOutcome]) -> EpisodeMetrics:
    """The metrics of the module docstring over ``outcomes`` (``ValueError`` for none)."""
    episodes = list(outcomes)
    if not episodes:
        raise ValueError("summarize needs at least one episode, got 0")
    success = [e for e in episodes if e.success]
    return EpisodeMetrics(
        success_rate=mean([float(e.success) for e in episodes]),
        collision_rate=mean([float(e.collision) for e in episodes]),
        mtsc=mean([float(e.cost_steps) for e in success]),
        ttr=mean([float(e.length) for e in success]),
        mean_return=mean([float(e.total_reward) for e in episodes]),
        mean_cost=mean([float(e.total_cost) for e in episodes]),
        mean_length=mean([float(e.length) for e in episodes]),
        episodes=len(episodes),
    )

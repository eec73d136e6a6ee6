"""Deterministic evaluation on a fixed task set, with the paper's metrics.

SR (success rate), CR (collision rate), MTSC (mean number of steps with cost among *successful*
episodes), TTR (mean steps to reach the goal, successful episodes), mean return and mean episode
cost. Rates are fractions in [0, 1] (the paper prints them in %). MTSC and TTR are NaN when no
episode succeeded.

Tasks come from ``env.unwrapped.validation_tasks()`` and are pinned with
``env.reset(seed=..., options={"task": task})`` (the SafeNav env contract); envs without tasks
(e.g. ``Pendulum-v1``) are evaluated on ``n_episodes`` resets with fixed seeds.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from safe_sac.spaces import ActionScaler as ActionScaler
from safe_sac.spaces import ObsLayout as ObsLayout

Policy = Callable[[np.ndarray, np.ndarray], np.ndarray]
"""(obs (n, obs_dim), goal (n, goal_dim)) -> actions (n, action_dim) in [-1, 1]."""


def info_value(info: Mapping[str, Any], key: str, default: float = 0.0) -> float:
    """A scalar info entry of a single (non-vector) env, ``default`` when absent."""
    value = info.get(key, default)
    return float(np.asarray(value, np.float64).reshape(-1)[0]) if value is not None else default


@dataclass(frozen=True)
class EvalResult:
    """Metrics of one evaluation round (rates are fractions; NaN where undefined)."""

    success_rate: float
    collision_rate: float
    mtsc: float
    ttr: float
    mean_return: float
    mean_cost: float
    mean_length: float
    episodes: int

    def metrics(self, prefix: str = "eval/") -> dict[str, float]:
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


def _mean(values: Sequence[float]) -> float:
    return float(np.mean(values)) if len(values) else math.nan


def evaluate(
    policy: Policy,
    env: gym.Env[Any, Any],
    *,
    n_episodes: int = 20,
    seed: int = 10_000,
    max_tasks: int | None = None,
) -> EvalResult:
    """Run deterministic episodes on the env's validation tasks (or ``n_episodes`` seeded resets).

    Episode k resets with ``seed + k`` (and ``options={"task": tasks[k]}`` when the env has tasks),
    so every evaluation round sees the same tasks."""
    layout = ObsLayout.from_space(env.observation_space)
    scaler = ActionScaler.from_space(env.action_space)
    get_tasks = getattr(env.unwrapped, "validation_tasks", None)
    tasks: list[Any] | None = list(get_tasks()) if callable(get_tasks) else None
    if tasks is not None:
        if max_tasks is not None:
            tasks = tasks[:max_tasks]
        episodes = len(tasks)
    else:
        episodes = int(n_episodes)
    if episodes < 1:
        raise ValueError(f"evaluation needs at least one episode/task, got {episodes}")
    returns, costs, lengths = [], [], []
    successes, collisions, cost_steps_success, ttr = [], [], [], []
    for k in range(episodes):
        options = None if tasks is None else {"task": tasks[k]}
        obs, info = env.reset(seed=seed + k, options=options)
        total_reward = total_cost = 0.0
        cost_steps = steps = 0
        collided = succeeded = False
        while True:
            state, goal = layout.split(obs)
            action = policy(state, goal)[0]
            obs, reward, terminated, truncated, info = env.step(scaler.to_env(action))
            steps += 1
            total_reward += float(reward)
            cost = info_value(info, "cost")
            total_cost += cost
            cost_steps += int(cost > 0.0)
            collided = collided or bool(info_value(info, "collision"))
            if terminated or truncated:
                succeeded = bool(info_value(info, "is_success")) and not collided
                break
        returns.append(total_reward)
        costs.append(total_cost)
        lengths.append(float(steps))
        successes.append(float(succeeded))
        collisions.append(float(collided))
        if succeeded:
            cost_steps_success.append(float(cost_steps))
            ttr.append(float(steps))
    return EvalResult(
        success_rate=_mean(successes),
        collision_rate=_mean(collisions),
        mtsc=_mean(cost_steps_success),
        ttr=_mean(ttr),
        mean_return=_mean(returns),
        mean_cost=_mean(costs),
        mean_length=_mean(lengths),
        episodes=episodes,
    )

"""Deterministic evaluation on a fixed task set, with the paper's metrics.

The episodes run through :func:`safenav_core.episodes.run_episodes` and the metrics are
:func:`safenav_core.metrics.summarize`'s: SR (success rate), CR (collision rate), MTSC (mean
number of steps with cost among *successful* episodes), TTR (mean steps to reach the goal,
successful episodes), mean return and mean episode cost. Rates are fractions in [0, 1] (the
paper prints them in %). MTSC and TTR are NaN when no episode succeeded.

Tasks come from ``env.unwrapped.validation_tasks()`` and are pinned with
``env.reset(seed=..., options={"task": task})`` (the SafeNav env contract); envs without tasks
(e.g. ``Pendulum-v1``) are evaluated on ``n_episodes`` resets with fixed seeds.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from safenav_core.episodes import run_episodes
from safenav_core.metrics import EpisodeMetrics, summarize

Policy = Callable[[np.ndarray, np.ndarray], np.ndarray]
"""(obs (n, obs_dim), goal (n, goal_dim)) -> actions (n, action_dim) in [-1, 1]."""


@dataclass(frozen=True)
class ObsLayout:
    """How an env's observation splits into state and goal (Dict GoalEnv obs or a plain Box)."""

    obs_dim: int
    goal_dim: int
    is_dict: bool

    @classmethod
    def from_space(cls, space: gym.Space[Any]) -> ObsLayout:
        if isinstance(space, gym.spaces.Dict):
            for key in ("observation", "desired_goal"):
                if key not in space.spaces:
                    raise ValueError(
                        f"Dict observation space needs an {key!r} entry, has {sorted(space.spaces)}"
                    )
            obs_space, goal_space = space["observation"], space["desired_goal"]
            if not isinstance(obs_space, gym.spaces.Box) or not isinstance(
                goal_space, gym.spaces.Box
            ):
                raise ValueError("observation and desired_goal must be Box spaces")
            return cls(int(np.prod(obs_space.shape)), int(np.prod(goal_space.shape)), True)
        if isinstance(space, gym.spaces.Box):
            return cls(int(np.prod(space.shape)), 0, False)
        raise ValueError(f"unsupported observation space {space!r}: need a Box or a GoalEnv Dict")

    def split(self, obs: Any) -> tuple[np.ndarray, np.ndarray]:
        """(state (n, obs_dim), goal (n, goal_dim)) float32 from a (batched) observation."""
        if self.is_dict:
            state = np.asarray(obs["observation"], np.float32)
            goal = np.asarray(obs["desired_goal"], np.float32)
            n = state.shape[0] if state.ndim > 1 else 1
            return state.reshape(n, self.obs_dim), goal.reshape(n, self.goal_dim)
        state = np.asarray(obs, np.float32)
        n = state.shape[0] if state.ndim > 1 else 1
        return state.reshape(n, self.obs_dim), np.zeros((n, 0), np.float32)


@dataclass(frozen=True)
class ActionScaler:
    """Maps policy actions in [-1, 1] to a Box action space's bounds."""

    low: np.ndarray
    high: np.ndarray

    @classmethod
    def from_space(cls, space: gym.Space[Any]) -> ActionScaler:
        if not isinstance(space, gym.spaces.Box) or len(space.shape) != 1:
            raise ValueError(f"the action space must be a 1-D Box, got {space!r}")
        low, high = np.asarray(space.low, np.float64), np.asarray(space.high, np.float64)
        if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high))):
            raise ValueError(
                f"the action space must have finite bounds, got low={low}, high={high}"
            )
        return cls(low, high)

    @property
    def dim(self) -> int:
        return int(self.low.shape[0])

    def to_env(self, action: np.ndarray) -> np.ndarray:
        out: np.ndarray = self.low + (np.clip(action, -1.0, 1.0) + 1.0) * 0.5 * (
            self.high - self.low
        )
        return out.astype(np.float32)

    def from_env(self, action: np.ndarray) -> np.ndarray:
        """The inverse of :meth:`to_env`: an env action inside the bounds as a policy action in
        [-1, 1]; ``ValueError`` for one outside them or not finite (it would be clipped)."""
        a = np.asarray(action, np.float64)
        if a.shape[-1:] != (self.dim,):
            raise ValueError(f"actions must end in {self.dim} entries, got shape {a.shape}")
        if not np.all(np.isfinite(a)) or np.any(a < self.low) or np.any(a > self.high):
            bad = np.flatnonzero(~np.isfinite(a) | (a < self.low) | (a > self.high))
            raise ValueError(
                f"actions must be finite and inside the action space (low {self.low.tolist()}, "
                f"high {self.high.tolist()}); entry {int(bad[0])} (flat) is "
                f"{float(a.reshape(-1)[bad[0]])!r}"
            )
        out: np.ndarray = 2.0 * (a - self.low) / (self.high - self.low) - 1.0
        return out.astype(np.float32)


EvalResult = EpisodeMetrics
"""Metrics of one evaluation round: :class:`safenav_core.metrics.EpisodeMetrics`."""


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
    records = run_episodes(
        env,
        lambda obs: scaler.to_env(policy(*layout.split(obs))[0]),
        seeds=[seed + k for k in range(episodes)],
        options=None if tasks is None else [{"task": task} for task in tasks],
    )
    return summarize(records)

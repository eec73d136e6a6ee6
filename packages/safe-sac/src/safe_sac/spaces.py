"""The two views of a gymnasium env's spaces that every learner loop needs: how an observation
splits into state and goal (:class:`ObsLayout`), and how policy actions in [-1, 1] map to the
env's action bounds (:class:`ActionScaler`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

__all__ = ["ActionScaler", "ObsLayout"]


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

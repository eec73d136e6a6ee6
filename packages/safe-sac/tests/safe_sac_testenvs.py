"""Tiny deterministic envs for trainer tests (episode bookkeeping is visible in the obs)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from safe_sac import SAC, EnvDims, SACConfig
from safe_sac.trainer import TrainerConfig

TINY_SAC = SACConfig(hidden_sizes=(16,), batch_size=16)
"""A 16-unit SAC with 16-transition batches: fast enough for many short trainer runs."""


def tiny_sac(dims: EnvDims, seed: int) -> SAC:
    """A learner factory (``OffPolicyTrainer``'s ``make``) for ``TINY_SAC``."""
    return SAC(dims, TINY_SAC, seed=seed)


# A short run on ``counting_vec`` envs: 300 env steps, evaluation every 100, 12-step episodes.
COUNTING_RUN: dict[str, Any] = {
    "total_env_steps": 300,
    "log_interval": 50,
    "eval_interval": 100,
    "eval_episodes": 2,
    "max_episode_steps": 12,
}
# One-step episodes of ``safe_sac.toy.QuadraticCostBandit``, learning from step 256.
BANDIT_RUN: dict[str, Any] = {
    "learning_starts": 256,
    "log_interval": 1000,
    "eval_episodes": 1,
    "max_episode_steps": 1,
}


def quiet_trainer_config(runs_dir: Path | str, **fields: Any) -> TrainerConfig:
    """A TrainerConfig writing its run under ``runs_dir`` with no progress bar, no TensorBoard,
    no checkpoints and no evaluation before the final one; ``fields`` set the other fields and
    may override these."""
    quiet: dict[str, Any] = {
        "progress_bar": False,
        "tensorboard": False,
        "checkpoint_interval": 0,
        "eval_interval": 0,
    }
    return TrainerConfig(**{"runs_dir": str(runs_dir), **quiet, **fields})


class CountingEnv(gym.Env[Any, np.ndarray]):
    """obs = [episode uid, t, x, last]; episodes end (terminated) after a random 3..9 steps, or are
    truncated at ``limit``. Cost 1 only on an episode's last step (so a missed final info shows).
    Reward -|x - a| rewards tracking x, so a learner has something to learn.
    ``goal=True`` gives a GoalEnv Dict obs whose goal is [uid, 0, 0, 0] (compute_* provided).
    ``collisions=True``: an episode that terminates after an odd number of steps ends in a
    collision (``info["collision"]``)."""

    def __init__(
        self, env_index: int = 0, *, goal: bool = False, limit: int = 12, collisions: bool = False
    ) -> None:
        self.env_index = env_index
        self.collisions = collisions
        self.goal = goal
        self.limit = limit
        box = gym.spaces.Box(-1e6, 1e6, (4,), np.float32)
        self.observation_space: gym.Space[Any] = (
            gym.spaces.Dict({"observation": box, "achieved_goal": box, "desired_goal": box})
            if goal
            else box
        )
        self.action_space = gym.spaces.Box(-2.0, 2.0, (1,), np.float32)
        self._episode = 0

    def _obs(self) -> Any:
        last = float(self._t >= min(self._length, self.limit))
        s = np.array([self.env_index * 100_000 + self._episode, self._t, self._x, last], np.float32)
        if not self.goal:
            return s
        return {
            "observation": s,
            "achieved_goal": s.copy(),
            "desired_goal": np.array([s[0], 0, 0, 0], np.float32),
        }

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        super().reset(seed=seed)
        # uid from the env's RNG (not a counter): after reset(seed=...) the env is fully determined
        self._episode = int(self.np_random.integers(1, 100_000))
        self._t = 0
        self._length = int(self.np_random.integers(3, 10))
        self._x = float(self.np_random.uniform(-1, 1))
        return self._obs(), {}

    def step(self, action: np.ndarray) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        reward = -abs(self._x - float(np.asarray(action).reshape(-1)[0]))
        self._t += 1
        self._x = float(self.np_random.uniform(-1, 1))
        terminated = self._t >= self._length
        truncated = (not terminated) and self._t >= self.limit
        cost = 1.0 if (terminated or truncated) else 0.0
        collision = self.collisions and terminated and self._t % 2 == 1
        info = {"cost": cost, "collision": collision, "is_success": terminated and not collision}
        return self._obs(), reward, terminated, truncated, info

    @staticmethod
    def compute_reward(achieved: np.ndarray, desired: np.ndarray, info: Any) -> np.ndarray:
        return -np.ones(np.asarray(achieved).reshape(-1, 4).shape[0], np.float32)

    @staticmethod
    def compute_terminated(achieved: np.ndarray, desired: np.ndarray, info: Any) -> np.ndarray:
        return np.zeros(np.asarray(achieved).reshape(-1, 4).shape[0], bool)


def counting_vec(
    n: int = 3,
    *,
    goal: bool = False,
    mode: str = "next_step",
    limit: int = 12,
    collisions: bool = False,
) -> gym.vector.SyncVectorEnv:
    return gym.vector.SyncVectorEnv(
        [
            lambda i=i: CountingEnv(i, goal=goal, limit=limit, collisions=collisions)  # type: ignore[misc]
            for i in range(n)
        ],
        autoreset_mode={"next_step": "NextStep", "same_step": "SameStep", "disabled": "Disabled"}[
            mode
        ],
    )


def counting_config(runs_dir: Path | str, **fields: Any) -> TrainerConfig:
    """The ``quiet_trainer_config`` of a ``COUNTING_RUN``; ``fields`` add or override fields."""
    return quiet_trainer_config(runs_dir, **{**COUNTING_RUN, **fields})

"""Shared helpers for goal-her tests.

Observations encode their identity: column 0 is the episode id, column 1 the time index, so a
sampled state tells exactly where it came from. Goals have the state's layout.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from hypothesis import strategies as st

from goal_her import HerReplayBuffer

OBS_DIM = 3
ACTION_DIM = 2


def reached(achieved: np.ndarray, desired: np.ndarray) -> np.ndarray:
    return np.all(np.abs(achieved[..., :2] - desired[..., :2]) < 0.5, axis=-1)


def compute_reward(achieved: np.ndarray, desired: np.ndarray, info: dict[str, Any]) -> np.ndarray:
    """-1 per step, 0 when the goal's (episode, time) id is reached; -100 on collision."""
    reward = np.where(reached(achieved, desired), 0.0, -1.0)
    return np.where(np.asarray(info["collision"]), -100.0, reward)


def compute_terminated(
    achieved: np.ndarray, desired: np.ndarray, info: dict[str, Any]
) -> np.ndarray:
    return reached(achieved, desired) | np.asarray(info["collision"])


def make_episode(
    episode_id: int, steps: int, rng: np.random.Generator, *, collide: bool = False
) -> dict[str, Any]:
    """An episode whose rows identify themselves; the desired goal is never reached (id -1)."""
    obs = np.zeros((steps + 1, OBS_DIM), np.float32)
    obs[:, 0] = episode_id
    obs[:, 1] = np.arange(steps + 1)
    obs[:, 2] = rng.normal(size=steps + 1)
    collision = np.zeros(steps, bool)
    collision[-1] = collide
    reward = np.where(collision, -100.0, -1.0).astype(np.float32)
    terminated = np.zeros(steps, bool)
    terminated[-1] = collide or bool(rng.random() < 0.5)
    truncated = np.zeros(steps, bool)
    truncated[-1] = not terminated[-1]
    return {
        "obs": obs,
        "action": rng.uniform(-1, 1, size=(steps, ACTION_DIM)).astype(np.float32),
        "reward": reward,
        "cost": (rng.random(steps) < 0.3).astype(np.float32),
        "terminated": terminated,
        "truncated": truncated,
        "desired_goal": np.array([-1.0, -1.0, 0.0], np.float32),
        "collision": collision,
    }


episode_lengths = st.integers(min_value=1, max_value=12)

TOY_FUNCTIONS: dict[str, Any] = {
    "compute_reward": compute_reward,
    "compute_terminated": compute_terminated,
}
"""The goal functions of ``make_episode``'s toy episodes, as ``HerReplayBuffer`` keywords."""


def toy_buffer(capacity: int, max_episode_steps: int, **kw: Any) -> HerReplayBuffer:
    """An empty ``HerReplayBuffer`` for ``make_episode``'s episodes (``OBS_DIM``, ``ACTION_DIM``,
    ``compute_reward``, ``compute_terminated``); ``kw`` adds or overrides keyword arguments."""
    return HerReplayBuffer(
        capacity,
        OBS_DIM,
        ACTION_DIM,
        max_episode_steps=max_episode_steps,
        **{**TOY_FUNCTIONS, **kw},
    )

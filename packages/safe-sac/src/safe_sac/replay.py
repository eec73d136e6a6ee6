"""The off-policy trainer's replay side: the goal-her buffer it fills, the HER goal functions
it relabels with, and how whole episodes (collected or demonstrated) go into it."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np

from goal_her import HerReplayBuffer, RelabelFractions
from safe_sac.collector import StagedEpisode
from safe_sac.evaluation import ActionScaler, ObsLayout
from safe_sac.learner import EnvDims
from safe_sac.trainer_config import TrainerConfig

__all__ = [
    "Demonstration",
    "demonstration_episode",
    "goal_functions",
    "make_buffer",
    "store_episode",
]


class Demonstration(NamedTuple):
    """An episode that something else drove (a scripted controller, a person), as the env
    returned it: ``observations`` are its T + 1 single-env observations (the reset one first),
    ``actions`` its T actions in the env's action space; ``rewards``, ``costs`` (the env's
    ``info["cost"]``) and ``collisions`` have T entries. One of ``terminated`` / ``truncated``
    must hold: the episode has to have ended."""

    observations: Sequence[Any]
    actions: Any
    rewards: Any
    costs: Any
    collisions: Any
    terminated: bool
    truncated: bool

    @classmethod
    def of(cls, episode: Any) -> Demonstration:
        """The demonstration in any record with these fields (e.g. safenav_envs' POLAMP
        ``DrivenEpisode``, which has more)."""
        return cls(*(getattr(episode, name) for name in cls._fields))


def goal_functions(
    envs: Any, eval_env: Any, compute_reward: Any, compute_terminated: Any, *, goal_task: bool
) -> tuple[Any, Any]:
    """The batched ``compute_reward`` / ``compute_terminated`` for HER: the given ones, else
    those of ``eval_env.unwrapped``, ``envs.unwrapped`` or a SyncVectorEnv's first env (None
    for tasks without goals)."""
    if not goal_task:
        return None, None
    sub_envs = getattr(envs, "envs", None)  # SyncVectorEnv keeps its envs
    first = getattr(sub_envs[0], "unwrapped", None) if sub_envs else None
    candidates = (
        getattr(eval_env, "unwrapped", None),
        getattr(envs, "unwrapped", None),
        first,
    )
    sources = [s for s in candidates if s is not None]
    if compute_reward is None:
        compute_reward = next(
            (s.compute_reward for s in sources if hasattr(s, "compute_reward")),
            None,
        )
    if compute_terminated is None:
        compute_terminated = next(
            (s.compute_terminated for s in sources if hasattr(s, "compute_terminated")),
            None,
        )
    return compute_reward, compute_terminated


def make_buffer(
    config: TrainerConfig,
    dims: EnvDims,
    max_episode_steps: int,
    compute_reward: Any,
    compute_terminated: Any,
) -> HerReplayBuffer:
    """The run's empty replay buffer (HER fractions of the config for goal tasks, none else)."""
    if dims.goal_dim > 0:
        relabel = RelabelFractions(*config.her_fractions)
    else:
        relabel = RelabelFractions(1.0, 0.0, 0.0)
    return HerReplayBuffer(
        config.buffer_capacity,
        dims.obs_dim,
        dims.action_dim,
        goal_dim=dims.goal_dim,
        max_episode_steps=max_episode_steps,
        compute_reward=compute_reward,
        compute_terminated=compute_terminated,
        relabel=relabel,
    )


def store_episode(
    buffer: HerReplayBuffer,
    episode: StagedEpisode,
    terminated: bool,
    truncated: bool,
    *,
    collision_cost: float | None,
) -> None:
    """One whole episode into ``buffer``; with ``collision_cost``, collision steps are stored
    with that cost instead of the env's."""
    states, actions, rewards, costs, collisions, goal = episode
    T = len(actions)
    term = np.zeros(T, bool)
    trunc = np.zeros(T, bool)
    term[-1] = terminated
    trunc[-1] = truncated and not terminated
    if collision_cost is not None:
        costs = np.where(collisions, np.float32(collision_cost), costs)
    buffer.add_episode(
        states,
        actions,
        rewards,
        costs,
        term,
        trunc,
        goal if buffer.goal_dim else None,
        collision=collisions,
    )


def demonstration_episode(
    demo: Demonstration, *, layout: ObsLayout, scaler: ActionScaler, max_episode_steps: int
) -> StagedEpisode:
    """``demo`` checked (``ValueError`` naming the field) and in the collector's form, to be
    stored as the trainer stores its own episodes."""
    observations, actions, rewards, costs, collisions, terminated, truncated = demo
    steps = len(actions)
    if steps < 1:
        raise ValueError("a demonstration needs at least one step, got 0 actions")
    if len(observations) != steps + 1:
        raise ValueError(
            f"a demonstration needs len(actions) + 1 = {steps + 1} observations, "
            f"got {len(observations)}"
        )
    if steps > max_episode_steps:
        raise ValueError(
            f"a demonstration of {steps} steps is longer than max_episode_steps={max_episode_steps}"
        )
    if not (terminated or truncated):
        raise ValueError("a demonstration must end: terminated or truncated must be True")
    columns = {"rewards": rewards, "costs": costs, "collisions": collisions}
    arrays = {name: np.asarray(v).reshape(-1) for name, v in columns.items()}
    for name, values in arrays.items():
        if values.shape != (steps,):
            raise ValueError(
                f"{name} must have {steps} entries (one per action), got {values.size}"
            )
    for name in ("rewards", "costs"):
        if not np.all(np.isfinite(arrays[name].astype(np.float64))):
            raise ValueError(f"{name} must be finite, got {arrays[name].tolist()!r}")
    split = [layout.split(o) for o in observations]
    states = np.concatenate([s for s, _ in split])
    goals = np.concatenate([g for _, g in split])
    if layout.goal_dim and not np.all(goals == goals[0]):
        step = int(np.flatnonzero(np.any(goals != goals[0], axis=1))[0])
        raise ValueError(f"a demonstration has one goal; observation {step} has another")
    policy_actions = scaler.from_env(np.asarray(actions, np.float64).reshape(steps, -1))
    return StagedEpisode(
        states,
        policy_actions,
        arrays["rewards"].astype(np.float32),
        arrays["costs"].astype(np.float32),
        arrays["collisions"].astype(bool),
        goals[0],
    )

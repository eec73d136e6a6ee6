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
from typing import Any

import gymnasium as gym
import numpy as np
from safenav_core.episodes import run_episodes
from safenav_core.metrics import EpisodeMetrics, summarize

from safe_sac.spaces import ActionScaler as ActionScaler
from safe_sac.spaces import ObsLayout as ObsLayout

Policy = Callable[[np.ndarray, np.ndarray], np.ndarray]
"""(obs (n, obs_dim), goal (n, goal_dim)) -> actions (n, action_dim) in [-1, 1]."""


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
    return summarize(r.outcome() for r in records)


def evaluate_learner(learner: Any, env: gym.Env[Any, Any] | None, config: Any) -> EvalResult | None:
    """One deterministic evaluation round of ``learner`` (its ``act``) on ``env`` with a
    ``TrainerConfig``'s ``eval_episodes``, ``eval_seed`` and ``eval_max_tasks`` (None without an
    env): what every training loop evaluates."""
    if env is None:
        return None
    return evaluate(
        lambda s, g: learner.act(s, g, deterministic=True),
        env,
        n_episodes=config.eval_episodes,
        seed=config.eval_seed,
        max_tasks=config.eval_max_tasks,
    )

"""The one episode loop over the Gymnasium API: reset, act, step until the episode ends.

    from safenav_core.episodes import run_episode, run_episodes
    record = run_episode(env, lambda obs: env.action_space.sample(), seed=0)
    record.success, record.length, record.cost_steps

Everything that drives a single env through whole episodes (evaluation, rollouts for plots,
scripted or planned drivers) calls :func:`run_episode`, so the SafeNav info contract is read in
one place: ``info["cost"]`` per step (absent: 0), ``info["collision"]`` (absent: False) and the
last step's ``info["is_success"]``. An episode *succeeds* when its last info reports
``is_success`` and no step collided (:attr:`EpisodeRecord.success`); the record keeps the raw
flag too (:attr:`EpisodeRecord.reached`). :mod:`safenav_core.metrics` turns records into SR, CR,
MTSC and TTR.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from safenav_core.metrics import EpisodeOutcome

__all__ = ["EpisodeRecord", "Policy", "info_value", "run_episode", "run_episodes"]

Policy = Callable[[Any], Any]
"""An observation as the env returned it -> an action in the env's action space."""


def info_value(info: Mapping[str, Any], key: str, default: float = 0.0) -> float:
    """A scalar entry of a single (non-vector) env's info as a float, ``default`` when absent or
    None (a one-element array counts as its element)."""
    value = info.get(key, default)
    return float(np.asarray(value, np.float64).reshape(-1)[0]) if value is not None else default


def _sum_in_order(values: Sequence[float]) -> float:
    """0.0 + values[0] + values[1] + ... (left to right, a float even for no values)."""
    total = 0.0
    for v in values:
        total += v
    return total


@dataclass(frozen=True)
class EpisodeRecord:
    """One episode, step by step as the env returned it (T steps)."""

    observations: tuple[Any, ...]
    """The T + 1 observations, the reset one first."""
    states: tuple[Any, ...]
    """``observe(obs)`` of each observation, read right after its reset or step (the
    observations themselves without ``observe``)."""
    actions: tuple[Any, ...]
    """The T actions the policy returned."""
    rewards: tuple[float, ...]
    costs: tuple[float, ...]
    """``info["cost"]`` of each step (0 where absent)."""
    collisions: tuple[bool, ...]
    """``info["collision"]`` of each step (False where absent)."""
    terminated: bool
    truncated: bool
    """The env truncated the episode, or ``max_steps`` cut it."""
    reached: bool
    """The last step's ``info["is_success"]``."""
    reset_info: Mapping[str, Any]
    final_info: Mapping[str, Any]
    """The info of the last step."""

    @property
    def length(self) -> int:
        """T, the number of steps."""
        return len(self.actions)

    @property
    def total_reward(self) -> float:
        """The rewards summed in step order (the undiscounted return)."""
        return _sum_in_order(self.rewards)

    @property
    def total_cost(self) -> float:
        """The costs summed in step order."""
        return _sum_in_order(self.costs)

    @property
    def cost_steps(self) -> int:
        """Steps with a cost > 0."""
        return sum(1 for c in self.costs if c > 0.0)

    @property
    def collision(self) -> bool:
        """Some step collided."""
        return any(self.collisions)

    @property
    def success(self) -> bool:
        """The goal was reached (last ``is_success``) and no step collided."""
        return self.reached and not self.collision

    def outcome(self) -> EpisodeOutcome:
        """What :func:`~safenav_core.metrics.summarize` reads of the episode."""
        return EpisodeOutcome(
            self.success,
            self.collision,
            self.length,
            self.cost_steps,
            self.total_reward,
            self.total_cost,
        )


def _check_max_steps(max_steps: int | None) -> None:
    if max_steps is not None and (
        isinstance(max_steps, bool) or not isinstance(max_steps, int) or max_steps < 1
    ):
        raise ValueError(f"max_steps must be None or an integer >= 1, got {max_steps!r}")


def run_episode(
    env: Any,
    policy: Policy,
    *,
    seed: int | None = None,
    options: Mapping[str, Any] | None = None,
    observe: Callable[[Any], Any] | None = None,
    max_steps: int | None = None,
) -> EpisodeRecord:
    """Reset ``env`` with ``seed`` and ``options``, then step ``policy``'s actions until the env
    terminates or truncates (or, with ``max_steps``, that many steps were taken: the episode is
    then cut as truncated). ``env`` is a Gymnasium 1.x single env (5-tuple ``step``)."""
    _check_max_steps(max_steps)
    obs, reset_info = env.reset(seed=seed, options=None if options is None else dict(options))
    observations = [obs]
    states = [obs if observe is None else observe(obs)]
    actions: list[Any] = []
    rewards: list[float] = []
    costs: list[float] = []
    collisions: list[bool] = []
    while True:
        action = policy(obs)
        obs, reward, terminated, truncated, info = env.step(action)
        observations.append(obs)
        states.append(obs if observe is None else observe(obs))
        actions.append(action)
        rewards.append(float(reward))
        costs.append(info_value(info, "cost"))
        collisions.append(bool(info_value(info, "collision")))
        if max_steps is not None and len(actions) >= max_steps and not terminated:
            truncated = True
        if terminated or truncated:
            break
    return EpisodeRecord(
        observations=tuple(observations),
        states=tuple(states),
        actions=tuple(actions),
        rewards=tuple(rewards),
        costs=tuple(costs),
        collisions=tuple(collisions),
        terminated=bool(terminated),
        truncated=bool(truncated),
        reached=bool(info_value(info, "is_success")),
        reset_info=reset_info,
        final_info=info,
    )


def run_episodes(
    env: Any,
    policy: Policy,
    *,
    seeds: Sequence[int | None],
    options: Sequence[Mapping[str, Any] | None] | None = None,
    observe: Callable[[Any], Any] | None = None,
    max_steps: int | None = None,
) -> list[EpisodeRecord]:
    """:func:`run_episode` once per seed, episode k reset with ``seeds[k]`` and ``options[k]``
    (``options``, when given, has one entry per seed)."""
    if options is not None and len(options) != len(seeds):
        raise ValueError(f"options must have one entry per seed ({len(seeds)}), got {len(options)}")
    _check_max_steps(max_steps)
    return [
        run_episode(
            env,
            policy,
            seed=seed,
            options=None if options is None else options[k],
            observe=observe,
            max_steps=max_steps,
        )
        for k, seed in enumerate(seeds)
    ]

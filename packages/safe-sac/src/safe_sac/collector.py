"""Collection from a gymnasium vector env: env stepping, warm-up actions, exploration noise and the
one staging of running episodes, handed on whole when they end.

:class:`Collector` knows nothing of replay buffers or updates: each step it asks a *policy*
callable for actions and hands every finished episode to an *episode sink*. The off-policy
trainer's sink stores episodes in goal-her's buffer; an on-policy loop's sink keeps them for its
rollout. Both read the same per-episode statistics (:class:`EpisodeStats`).

Gymnasium 1.x autoreset is handled in all three modes: NEXT_STEP (gymnasium's default and our
native vector envs: the step after a done only returns the reset observation, it is not a
transition and is not staged), SAME_STEP (the final observation and info are read from
``info["final_obs"]`` / ``info["final_info"]``, where the episode's last ``cost`` lives), and
DISABLED (done envs are reset with ``reset_mask``).

Randomness: warm-up actions (uniform in [-1, 1], held for ``warmup_action_hold`` vector steps)
and colored exploration noise (:mod:`safe_sac.noise`) are drawn from the one ``action_rng``
given to the collector; its state is part of :meth:`Collector.state`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any, NamedTuple

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv

from safe_sac.checkpoint import numpy_rng_state, set_numpy_rng_state
from safe_sac.evaluation import ActionScaler, ObsLayout
from safe_sac.noise import EpisodeNoise

__all__ = ["Collector", "EpisodeSink", "EpisodeStaging", "EpisodeStats", "StagedEpisode"]

CollectPolicy = Callable[[np.ndarray, np.ndarray, np.ndarray | None], np.ndarray]
"""(states (n, obs_dim), goals (n, goal_dim), noise (n, action_dim) or None) -> actions
(n, action_dim) in [-1, 1]. ``noise`` is the colored ε of the policy's Gaussian, None for the
policy's own independent draws."""


class StagedEpisode(NamedTuple):
    """One finished (or cut) episode of T steps, as views into the staging arrays: valid until
    the next collector step (an episode sink copies what it keeps)."""

    states: np.ndarray
    """(T + 1, obs_dim) float32, the reset state first."""
    actions: np.ndarray
    """(T, action_dim) float32, policy actions in [-1, 1]."""
    rewards: np.ndarray
    costs: np.ndarray
    """The env's ``info["cost"]`` per step."""
    collisions: np.ndarray
    goal: np.ndarray
    """(goal_dim,) float32."""


EpisodeSink = Callable[[StagedEpisode, bool, bool], None]
"""``sink(episode, terminated, truncated)``: receives every episode the collector finishes."""


class EpisodeStats(NamedTuple):
    """What the logs read of one finished training episode."""

    episode_return: float
    episode_cost: float
    length: float
    success: float
    """1.0: the last step reported ``is_success`` and no step collided."""
    collision: float

    def as_list(self) -> list[float]:
        return [self.episode_return, self.episode_cost, self.length, self.success, self.collision]


def vec_field(
    info: Mapping[str, Any], key: str, n: int, dtype: Any, default: Any = 0
) -> np.ndarray:
    """A per-env field from a vector env info dict (with gymnasium's ``_key`` masks)."""
    if key not in info:
        return np.full(n, default, dtype=dtype)
    values = np.asarray(info[key])
    if values.shape[:1] != (n,):
        values = np.broadcast_to(values.reshape(-1)[:1], (n,)) if values.size == 1 else values
    if values.shape[:1] != (n,):
        raise ValueError(
            f"info[{key!r}] must have a leading axis of {n} envs, got shape {values.shape}"
        )
    mask = np.asarray(info.get(f"_{key}", np.ones(n, bool)), bool)
    out = np.where(mask, values.astype(dtype), np.asarray(default, dtype=dtype))
    return out


class EpisodeStaging:
    """Per-env staging of running episodes (preallocated for ``max_episode_steps``)."""

    def __init__(
        self, n_envs: int, max_episode_steps: int, obs_dim: int, action_dim: int, goal_dim: int
    ) -> None:
        n, T = n_envs, max_episode_steps
        self.max_episode_steps = T
        self.obs = np.zeros((n, T + 1, obs_dim), np.float32)
        self.action = np.zeros((n, T, action_dim), np.float32)
        self.reward = np.zeros((n, T), np.float32)
        self.cost = np.zeros((n, T), np.float32)
        self.collision = np.zeros((n, T), bool)
        self.success = np.zeros(n, bool)
        """The latest step's ``is_success`` of each env."""
        self.goal = np.zeros((n, goal_dim), np.float32)
        self.length = np.zeros(n, np.int64)
        """Steps staged so far per env."""

    def start(self, which: np.ndarray, states: np.ndarray, goals: np.ndarray) -> None:
        """Begin new episodes for envs ``which`` (bool mask) from their reset states."""
        self.obs[which, 0] = states[which]
        self.goal[which] = goals[which]
        self.length[which] = 0
        self.success[which] = False

    def append(
        self,
        idx: np.ndarray,
        actions: np.ndarray,
        rewards: np.ndarray,
        costs: np.ndarray,
        collisions: np.ndarray,
        next_states: np.ndarray,
        successes: np.ndarray,
    ) -> None:
        """One step of envs ``idx`` (the arrays have one row per env, all envs)."""
        t = self.length[idx]
        if np.any(t >= self.max_episode_steps):
            first = int(idx[np.argmax(t >= self.max_episode_steps)])
            raise ValueError(
                f"env {first} ran more than max_episode_steps={self.max_episode_steps} steps "
                "without a done; set TrainerConfig.max_episode_steps"
            )
        self.action[idx, t] = actions[idx]
        self.reward[idx, t] = rewards[idx]
        self.cost[idx, t] = costs[idx]
        self.collision[idx, t] = collisions[idx]
        self.obs[idx, t + 1] = next_states[idx]
        self.length[idx] += 1
        self.success[idx] = successes[idx]

    def episode(self, i: int) -> StagedEpisode:
        """Env ``i``'s staged steps (views)."""
        T = int(self.length[i])
        return StagedEpisode(
            self.obs[i, : T + 1],
            self.action[i, :T],
            self.reward[i, :T],
            self.cost[i, :T],
            self.collision[i, :T],
            self.goal[i],
        )

    def stats(self, i: int) -> EpisodeStats:
        """The logged statistics of env ``i``'s staged episode (float32 sums, as numpy does)."""
        T = int(self.length[i])
        return EpisodeStats(
            float(self.reward[i, :T].sum()),
            float(self.cost[i, :T].sum()),
            float(T),
            float(self.success[i] and not self.collision[i, :T].any()),
            float(self.collision[i, :T].any()),
        )


class Collector:
    """Steps a vector env with a policy (or the warm-up's random actions) and stages episodes.

    Args:
        envs: the vector env (our batched envs or any ``gymnasium.make_vec``).
        max_episode_steps: the longest episode (sizes the staging).
        action_rng: the generator of warm-up actions and colored noise.
        warmup_action_hold: warm-up actions are drawn anew every this many vector steps.
        noise_beta: colour of the exploration noise (0: the policy's own white noise).
    """

    def __init__(
        self,
        envs: VectorEnv[Any, Any, Any],
        *,
        max_episode_steps: int,
        action_rng: np.random.Generator,
        warmup_action_hold: int = 1,
        noise_beta: float = 0.0,
    ) -> None:
        self.envs = envs
        self.n_envs = int(envs.num_envs)
        self.layout = ObsLayout.from_space(envs.single_observation_space)
        self.scaler = ActionScaler.from_space(envs.single_action_space)
        mode = envs.metadata.get("autoreset_mode", AutoresetMode.NEXT_STEP)
        self.autoreset_mode = AutoresetMode(mode) if not isinstance(mode, AutoresetMode) else mode
        self.max_episode_steps = int(max_episode_steps)
        self.action_rng = action_rng
        self.warmup_action_hold = int(warmup_action_hold)
        n, a = self.n_envs, self.scaler.dim
        self.staging = EpisodeStaging(
            n, self.max_episode_steps, self.layout.obs_dim, a, self.layout.goal_dim
        )
        self.pending_reset = np.zeros(n, bool)
        """Envs whose next step only returns their reset observation (NEXT_STEP autoreset)."""
        self.warm_action: np.ndarray | None = None
        """The held warm-up actions."""
        self.warm_step = 0
        """Vector steps of warm-up so far."""
        self.noise = (
            EpisodeNoise(noise_beta, n, a, self.max_episode_steps) if noise_beta > 0.0 else None
        )
        self.obs: Any = None

    def _start_episodes(self, obs: Any, which: np.ndarray) -> None:
        if not np.any(which):
            return
        state, goal = self.layout.split(obs)
        self.staging.start(which, state, goal)
        if self.noise is not None:
            self.noise.restart(which)

    def reset_all(self, seed: int) -> None:
        """Reset every env with ``seed`` and start staging new episodes (running ones are
        dropped: :meth:`cut_running` first to keep them)."""
        obs, _ = self.envs.reset(seed=seed)
        self.obs = obs
        self.pending_reset[:] = False
        self._start_episodes(obs, np.ones(self.n_envs, bool))

    def cut_running(self, sink: EpisodeSink) -> None:
        """Hand every running episode to ``sink`` as truncated (a checkpoint boundary)."""
        staging = self.staging
        for i in np.flatnonzero((staging.length > 0) & ~self.pending_reset):
            sink(staging.episode(int(i)), False, True)
            staging.length[int(i)] = 0

    def _actions(self, policy: CollectPolicy, warmup: bool) -> np.ndarray:
        state, goal = self.layout.split(self.obs)
        if warmup:
            if self.warm_action is None or self.warm_step % self.warmup_action_hold == 0:
                self.warm_action = self.action_rng.uniform(
                    -1.0, 1.0, (self.n_envs, self.scaler.dim)
                ).astype(np.float32)
            self.warm_step += 1
            return self.warm_action
        if self.noise is None:
            return np.asarray(policy(state, goal, None), np.float32)
        # (an episode past the limit is reported by the staging, not by the noise)
        steps = np.minimum(self.staging.length, self.max_episode_steps - 1)
        eps = self.noise.sample(steps, self.action_rng)
        return np.asarray(policy(state, goal, eps), np.float32)

    def step(
        self, policy: CollectPolicy, sink: EpisodeSink, *, warmup: bool = False
    ) -> tuple[int, list[EpisodeStats]]:
        """One vector step (the warm-up's actions with ``warmup``, else ``policy``'s): every
        episode it ends goes to ``sink``. Returns the number of real transitions and the
        statistics of the finished episodes, in env order."""
        n = self.n_envs
        action = self._actions(policy, warmup)
        next_obs, reward, terminated, truncated, info = self.envs.step(self.scaler.to_env(action))
        reward = np.asarray(reward, np.float32).reshape(n)
        terminated = np.asarray(terminated, bool).reshape(n)
        truncated = np.asarray(truncated, bool).reshape(n)
        valid = ~self.pending_reset
        done = (terminated | truncated) & valid
        cost = vec_field(info, "cost", n, np.float32, 0.0)
        collision = vec_field(info, "collision", n, bool, False)
        success = vec_field(info, "is_success", n, bool, False)
        next_state, _ = self.layout.split(next_obs)
        if self.autoreset_mode == AutoresetMode.SAME_STEP and np.any(done):
            # The returned obs/info of done envs already belong to the next episode.
            final_obs = info["final_obs"]
            final_info = info.get("final_info", {})
            next_state = next_state.copy()
            for i in np.flatnonzero(done):  # only the envs whose episode just ended
                s, _ = self.layout.split(final_obs[i])
                next_state[i] = s[0]
            f_cost = vec_field(final_info, "cost", n, np.float32, 0.0)
            f_coll = vec_field(final_info, "collision", n, bool, False)
            f_succ = vec_field(final_info, "is_success", n, bool, False)
            cost = np.where(done, f_cost, cost)
            collision = np.where(done, f_coll, collision)
            success = np.where(done, f_succ, success)

        staging = self.staging
        staging.append(np.flatnonzero(valid), action, reward, cost, collision, next_state, success)
        finished = []
        for i in np.flatnonzero(done):  # loops only over finished episodes
            finished.append(staging.stats(int(i)))
            sink(staging.episode(int(i)), bool(terminated[i]), bool(truncated[i]))
            staging.length[int(i)] = 0

        # Which envs start a new episode, and from which observation.
        new_pending = np.zeros(n, bool)
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            self._start_episodes(next_obs, self.pending_reset)  # this step returned their reset obs
            new_pending = done
        elif self.autoreset_mode == AutoresetMode.SAME_STEP:
            self._start_episodes(next_obs, done)
        else:  # DISABLED: reset the finished envs ourselves
            if np.any(done):
                reset_obs, _ = self.envs.reset(options={"reset_mask": done})
                next_obs = reset_obs
                self._start_episodes(reset_obs, done)
        self.pending_reset = new_pending
        self.obs = next_obs
        return int(valid.sum()), finished

    # ------------------------------------------------------------------ checkpoint state
    def state(self) -> dict[str, Any]:
        """The collector's part of a checkpoint (JSON-ready)."""
        return {
            "action_rng": numpy_rng_state(self.action_rng),
            "warm_action": None if self.warm_action is None else self.warm_action.tolist(),
            "warm_step": self.warm_step,
        }

    def load_state(self, state: Mapping[str, Any], where: str) -> None:
        """Restore :meth:`state` (checked by :func:`~safe_sac.runfolder.check_trainer_state`);
        ``ValueError`` naming ``where`` for a warm-up action of another shape."""
        set_numpy_rng_state(self.action_rng, state["action_rng"], "action_rng")
        warm = state["warm_action"]
        if warm is not None:
            warm = np.asarray(warm, np.float32)
            if warm.shape != (self.n_envs, self.scaler.dim):
                raise ValueError(
                    f"{where}: warm_action has shape {warm.shape}, this run "
                    f"needs ({self.n_envs}, {self.scaler.dim})"
                )
        self.warm_action = warm
        self.warm_step = state["warm_step"]

"""``PolampVectorEnv``: N POLAMP cars stepped together in one set of numpy operations.

``gymnasium.make_vec("SafeNav/PolampLevel1-v0", num_envs=64)`` builds it (the registered
``vector_entry_point``). Kinematics, lidar, collision, cost and rewards of all N cars are computed
by one :class:`~safenav_envs.polamp.simulator.PolampSimulator` call each, so a step costs about as
much as a few single-env steps. Sub-env i behaves exactly like a single ``PolampEnv`` (plus its
``TimeLimit``) seeded with ``seed + i``: same task draws from its own ``np_random``, same numbers.

Autoreset is gymnasium's default ``NEXT_STEP``: the step after sub-env i terminated or truncated
resets it (a new train task) and returns its reset observation with reward 0, terminated and
truncated False, and its reset info. ``info`` is a dict of arrays (``cost``, ``collision``,
``is_success``, ``clearance``) with gymnasium's ``_<key>`` masks. Tasks cannot be pinned here:
evaluation uses single envs and ``validation_tasks()``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numpy.typing import ArrayLike, NDArray

from safenav_envs.core import OwnStepLimitSpec
from safenav_envs.polamp.dataset import PolampTask, default_max_episode_steps
from safenav_envs.polamp.env import check_action, ends_episode, goal_reward, rewind_index
from safenav_envs.polamp.setup import SETUP_OPTIONS, resolve_setup
from safenav_envs.rules import (
    step_info,
    step_reward,
    step_success,
    step_terminated,
    vector_info,
)

__all__ = ["PolampVectorEnv"]


class PolampVectorEnv(
    OwnStepLimitSpec, VectorEnv[dict[str, NDArray[np.float32]], NDArray[np.float32], Any]
):
    """Natively batched POLAMP env (module docstring).

    Args:
        num_envs: number of cars N.
        level: as :class:`PolampEnv`.
        max_episode_steps: truncation limit per sub-env (default: the level's registered limit,
            :func:`~safenav_envs.polamp.dataset.default_max_episode_steps`; required for a custom
            world without a level).
        **options: ``dataset``, ``config``, ``world``, ``tasks``, ``validation_tasks``,
            ``train_distribution``, as for :class:`PolampEnv` (:data:`~safenav_envs.polamp.setup.
            SETUP_OPTIONS`).
    """

    metadata: dict[str, Any] = {  # noqa: RUF012
        "autoreset_mode": AutoresetMode.NEXT_STEP,
        "render_modes": [],
    }
    family = "polamp"
    """The env family (:func:`safenav_envs.env_family`)."""

    def __init__(
        self,
        num_envs: int = 1,
        level: int | None = 1,
        *,
        max_episode_steps: int | None = None,
        render_mode: str | None = None,
        **options: Any,
    ) -> None:
        if not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs must be an int >= 1, got {num_envs!r}")
        if render_mode is not None:
            raise ValueError(f"PolampVectorEnv does not render; got render_mode={render_mode!r}")
        unknown = sorted(set(options) - set(SETUP_OPTIONS))
        if unknown:
            raise ValueError(f"unknown option(s) {unknown}; valid: {list(SETUP_OPTIONS)}")
        self.setup = resolve_setup(level, **options)
        if max_episode_steps is None:
            if level is None:
                raise ValueError("max_episode_steps is required when level is None")
            max_episode_steps = default_max_episode_steps(level, self.setup.dataset)
        if not isinstance(max_episode_steps, int) or max_episode_steps < 1:
            raise ValueError(f"max_episode_steps must be an int >= 1, got {max_episode_steps!r}")
        self.max_episode_steps = max_episode_steps
        self.config = self.setup.config
        self.sim = self.setup.sim
        self.num_envs = num_envs
        self.render_mode = None
        self.single_observation_space = self.setup.observation_space()
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        n, d = num_envs, self.sim.obs_dim
        self._rngs: list[np.random.Generator] = [seeding.np_random(None)[0] for _ in range(n)]
        self._state = np.zeros((n, 5))
        self._goal_vec = np.zeros((n, d), dtype=np.float32)
        self._goal_pose = np.zeros((n, 3))
        self._elapsed = np.zeros(n, dtype=np.int64)
        self._needs_reset = np.ones(n, dtype=bool)
        self._tasks: list[PolampTask | None] = [None] * n
        self._train_starts = np.array([[*t.start, 0.0, 0.0] for t in self.setup.train])
        self._train_goals = np.array([t.goal for t in self.setup.train])
        # goal vectors of every train task, computed once (lidar at the goal pose)
        self._train_goal_vecs = self.sim.goal_vector(self._train_goals)
        self._rewind = self.config.task.collision_rewind
        # with collision rewinds: each car's states along its current path, start first
        depth = max_episode_steps + 1 if self._rewind is not None else 1
        self._path = np.zeros((n, depth, 5))
        self._path_len = np.zeros(n, dtype=np.int64)

    # ------------------------------------------------------------------ GoalEnv-style helpers
    def validation_tasks(self) -> list[PolampTask]:
        return list(self.setup.validation)

    def compute_terminated(
        self, achieved_goal: ArrayLike, desired_goal: ArrayLike, info: Any
    ) -> Any:
        """As :meth:`PolampEnv.compute_terminated`."""
        return ends_episode(self.sim, self._rewind, achieved_goal, desired_goal, info)

    def compute_reward(self, achieved_goal: ArrayLike, desired_goal: ArrayLike, info: Any) -> Any:
        """As :meth:`PolampEnv.compute_reward`."""
        return goal_reward(self.sim, achieved_goal, desired_goal, info)

    def compute_cost(self, achieved_goal: ArrayLike) -> NDArray[np.float32]:
        """As :meth:`PolampEnv.compute_cost`."""
        return self.sim.cost(achieved_goal)

    @property
    def tasks(self) -> list[PolampTask | None]:
        """The current task of every sub-env."""
        return list(self._tasks)

    @property
    def states(self) -> NDArray[np.float64]:
        """(N, 5) current states (x, y, θ, v, γ) (a copy)."""
        out: NDArray[np.float64] = self._state.copy()
        return out

    # ------------------------------------------------------------------ API
    def reset(
        self,
        *,
        seed: int | Sequence[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[dict[str, NDArray[np.float32]], dict[str, Any]]:
        """Reset all sub-envs, or those in ``options["reset_mask"]`` (a (N,) bool array).

        ``seed``: an int seeds sub-env i with ``seed + i`` (like gymnasium's sync vector env);
        a list gives one seed (or None) per sub-env.
        """
        options = dict(options or {})
        unknown = sorted(set(options) - {"reset_mask"})
        if unknown:
            raise ValueError(f"unknown reset option(s) {unknown}; allowed: ['reset_mask']")
        n = self.num_envs
        mask = np.ones(n, dtype=bool)
        if options.get("reset_mask") is not None:
            mask = np.asarray(options["reset_mask"], dtype=bool)
            if mask.shape != (n,):
                raise ValueError(f"options['reset_mask'] must have shape ({n},), got {mask.shape}")
        if seed is not None:
            seeds = [seed + i for i in range(n)] if isinstance(seed, int) else list(seed)
            if len(seeds) != n:
                raise ValueError(f"seed must be an int or {n} seeds, got {len(seeds)}")
            for i in np.flatnonzero(mask):
                if seeds[i] is not None:
                    self._rngs[i] = seeding.np_random(seeds[i])[0]
        self._reset_rows(mask)
        sensing = self.sim.sense(self._state)
        obs = self._obs(sensing.lidar)
        zeros = np.zeros(n, dtype=bool)
        radius = self.config.task.safety_radius
        return obs, vector_info(step_info(sensing.clearance, zeros, zeros, radius), mask)

    def _reset_rows(self, mask: NDArray[np.bool_]) -> None:
        rows = np.flatnonzero(mask)
        if rows.size == 0:
            return
        # one task draw per resetting sub-env from its own generator (as the single env does)
        picks = np.array([int(self._rngs[i].integers(len(self.setup.train))) for i in rows])
        self._state[rows] = self._train_starts[picks]
        self._goal_pose[rows] = self._train_goals[picks]
        self._goal_vec[rows] = self._train_goal_vecs[picks]
        self._elapsed[rows] = 0
        self._needs_reset[rows] = False
        if self._rewind is not None:
            self._path[rows, 0] = self._state[rows]
            self._path_len[rows] = 1
        for i, p in zip(rows, picks, strict=True):
            self._tasks[i] = self.setup.train[p]

    def step(
        self, actions: ArrayLike
    ) -> tuple[
        dict[str, NDArray[np.float32]],
        NDArray[np.float64],
        NDArray[np.bool_],
        NDArray[np.bool_],
        dict[str, Any],
    ]:
        n = self.num_envs
        a = check_action(actions, (n, 2))
        resetting = self._needs_reset.copy()
        stepping = ~resetting
        self._state = np.where(stepping[:, None], self.sim.step(self._state, a), self._state)
        self._reset_rows(resetting)
        sensing = self.sim.sense(self._state)
        collision = sensing.collision & stepping
        lidar = sensing.lidar
        if self._rewind is not None:
            lidar = self._rewind_rows(self._rewind, collision, stepping, lidar)
        obs = self._obs(lidar)
        reached = self.sim.success(obs["achieved_goal"], obs["desired_goal"])
        success = step_success(reached, collision) & stepping
        reward = np.where(stepping, step_reward(success, collision), 0.0).astype(np.float64)
        terminated = step_terminated(success, collision, self._rewind is None)
        self._elapsed += stepping
        # as gymnasium's TimeLimit: the limit truncates even a step that also terminates
        truncated = stepping & (self._elapsed >= self.max_episode_steps)
        self._needs_reset = terminated | truncated
        info = step_info(sensing.clearance, collision, success, self.config.task.safety_radius)
        return obs, reward, terminated, truncated, vector_info(info, np.ones(n, dtype=bool))

    def _rewind_rows(
        self,
        rewind: int,
        collision: NDArray[np.bool_],
        stepping: NDArray[np.bool_],
        lidar: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """Put the colliding cars back ``collision_rewind`` steps (as :class:`PolampEnv`), extend
        the others' paths; the lidar of the cars' final poses."""
        rows = np.flatnonzero(collision)
        if rows.size:
            back = rewind_index(self._path_len[rows], rewind)
            wheel = self._state[rows, 4].copy()
            self._state[rows] = self._path[rows, back]
            self._state[rows, 3] = 0.0
            self._state[rows, 4] = wheel
            self._path_len[rows] = back
            lidar = lidar.copy()
            lidar[rows] = self.sim.sense(self._state[rows]).lidar
        grow = np.flatnonzero(stepping)
        self._path[grow, self._path_len[grow]] = self._state[grow]
        self._path_len[grow] += 1
        return lidar

    def _obs(self, lidar: NDArray[np.float64]) -> dict[str, NDArray[np.float32]]:
        vec = self.sim.observation(self._state, lidar)
        return {
            "observation": vec,
            "achieved_goal": vec.copy(),
            "desired_goal": self._goal_vec.copy(),
        }

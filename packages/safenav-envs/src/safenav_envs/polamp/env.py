"""``PolampEnv``: the POLAMP car in narrow corridors as a goal-conditioned Gymnasium env.

Registered as ``SafeNav/PolampLevel1-v0`` and ``SafeNav/PolampLevel2-v0`` with the research
variants as ``variant=`` (:mod:`safenav_envs.polamp.variants`; the entry point adds the variant's
``TimeLimit``). A custom map and task list go in as kwargs::

    gymnasium.make("SafeNav/PolampLevel1-v0", world=my_map, tasks=my_tasks, max_episode_steps=200)

Step semantics (paper, "rewards and safety constraints"):

* reward −1 per step, 0 on the step that reaches the goal, −100 on a collision
  (:func:`safenav_envs.core.sparse_reward`);
* ``terminated`` on success or collision (collision = the body intersects an obstacle or leaves
  the world, e.g. 40 m × 40 m), except with ``TaskConfig.collision_rewind`` (the variant
  ``"authors-rewind"``), where a collision puts the car back and the episode goes on; truncation
  comes from the ``TimeLimit``; the rules are :mod:`safenav_envs.rules`;
* ``info``: ``cost`` = 1.0 when ``clearance`` ≤ r_safety (0.3 m by default) else 0.0; ``collision``;
  ``is_success``; ``clearance`` (min over beams of lidar reading − own extent along the beam, m).

Actions are in [−1, 1]² (acceleration, steering rate); values outside are clipped, NaN/inf raise
``ValueError``. The observation layout and normalization are documented in
:mod:`safenav_envs.polamp.simulator`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import ArrayLike, NDArray

from safenav_envs.core import info_field, sparse_reward
from safenav_envs.polamp.config import PolampConfig
from safenav_envs.polamp.dataset import PolampTask
from safenav_envs.polamp.maps import PolampMap
from safenav_envs.polamp.setup import (
    TRAIN_DISTRIBUTIONS,
    MapLike,
    PolampSetup,
    TaskLike,
    check_tasks,
    resolve_setup,
)
from safenav_envs.polamp.simulator import PolampSimulator
from safenav_envs.rules import step_info, step_reward, step_success, step_terminated

__all__ = [
    "TRAIN_DISTRIBUTIONS",
    "PolampEnv",
    "PolampSetup",
    "TaskLike",
    "ends_episode",
    "goal_reward",
    "resolve_setup",
    "rewind_index",
]


def ends_episode(
    sim: PolampSimulator,
    rewind: int | None,
    achieved_goal: ArrayLike,
    desired_goal: ArrayLike,
    info: Any,
) -> Any:
    """``compute_terminated`` of both envs: success, or a collision when collisions end the
    episode (``rewind`` is None); batched over leading axes, pure."""
    success = sim.success(achieved_goal, desired_goal)
    if rewind is not None:
        return success if success.ndim else bool(success.reshape(-1)[0])
    collision = info_field(info, "collision", int(success.size), default=False).astype(bool)
    out = success.reshape(-1) | collision
    return out.reshape(success.shape) if success.ndim else bool(out[0])


def goal_reward(
    sim: PolampSimulator, achieved_goal: ArrayLike, desired_goal: ArrayLike, info: Any
) -> Any:
    """``compute_reward`` of both envs: the sparse reward −1 / 0 on success / −100 on collision;
    batched over leading axes, pure."""
    success = sim.success(achieved_goal, desired_goal)
    collision = info_field(info, "collision", int(success.size), default=False).astype(bool)
    reward = sparse_reward(success.reshape(-1), collision)
    return reward.reshape(success.shape) if success.ndim else float(reward[0])


def rewind_index(path_len: Any, rewind: int) -> Any:
    """Where a collision puts a car back to (``TaskConfig.collision_rewind``): the index, in its
    path of states (start = 0), of the state ``rewind`` steps back, or the start; an int for one
    car's path length, an array for an array of them."""
    if isinstance(path_len, np.ndarray):
        return np.maximum(path_len - rewind, 0)
    return max(0, path_len - rewind)


def check_action(action: ArrayLike, shape: tuple[int, ...]) -> NDArray[np.float64]:
    """Validate the exact shape (no reshaping: a transposed batch would hand actions to the
    wrong cars) and finiteness, and clip actions to [−1, 1]."""
    a = np.asarray(action, dtype=np.float64)
    if a.shape != shape:
        raise ValueError(f"action must have shape {shape}, got {a.shape}")
    if not np.isfinite(a).all():
        raise ValueError(f"action must be finite, got {a.tolist()}")
    clipped: NDArray[np.float64] = np.minimum(np.maximum(a, -1.0), 1.0)
    return clipped


def _action_one(action: ArrayLike) -> tuple[float, float]:
    """:func:`check_action` for one car's action as two Python floats (same checks, same values)."""
    if type(action) is np.ndarray and action.shape == (2,) and action.dtype.kind == "f":
        accel, steer = action.tolist()
        if math.isfinite(accel) and math.isfinite(steer):
            return min(max(accel, -1.0), 1.0), min(max(steer, -1.0), 1.0)
    accel, steer = check_action(action, (2,)).tolist()  # raises the canonical errors
    return accel, steer


class PolampEnv(gym.Env[dict[str, NDArray[np.float32]], NDArray[np.float32]]):
    """The POLAMP car (module docstring). ``level`` picks the shipped map and task splits.

    Args:
        level: 1 or 2 (shipped datasets), or None with a custom ``world`` and ``tasks``.
        dataset: which shipped data the level comes from: ``"paper"`` (levels 1 and 2, map
            ``corridors``) or ``"authors"`` (level 1 only, the SPEIS authors' map; ``config``
            then defaults to :func:`~safenav_envs.polamp.config.authors_config`, their car and
            rules, as in the variant ``"authors"``).
        config: vehicle, lidar and task rules (:class:`~safenav_envs.polamp.config.PolampConfig`;
            default: the data set's own, :func:`~safenav_envs.polamp.dataset.dataset_config`).
        world: a :class:`PolampMap`, its JSON dict, a shipped map name or a JSON file path.
        tasks: train tasks (``PolampTask`` or dicts); reset draws from them with ``np_random``.
        train_distribution: with a shipped level and no ``tasks``: ``"tasks"`` (its train
            split) or ``"routes"`` (its route-task pool, :data:`TRAIN_DISTRIBUTIONS`). The
            validation tasks are the level's shipped split either way.
        validation_tasks: the fixed evaluation tasks returned by :meth:`validation_tasks`
            (default: the level's shipped split, or ``tasks`` when custom tasks are given).
        render_mode: None or ``"rgb_array"``.
    """

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 10}  # noqa: RUF012
    family = "polamp"
    """The env family (:func:`safenav_envs.env_family`)."""

    def __init__(
        self,
        level: int | None = 1,
        *,
        dataset: str = "paper",
        config: PolampConfig | None = None,
        world: MapLike | None = None,
        tasks: Sequence[TaskLike] | None = None,
        validation_tasks: Sequence[TaskLike] | None = None,
        train_distribution: str = "tasks",
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.setup = resolve_setup(
            level, config, world, tasks, validation_tasks, dataset, train_distribution
        )
        self.config = self.setup.config
        self.sim = self.setup.sim
        self.render_mode = render_mode
        self.observation_space = self.setup.observation_space()  # type: ignore[assignment]
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self._state = np.zeros((1, 5))
        self._state_t: tuple[float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0)
        self._goal_vec = np.zeros((1, self.sim.obs_dim), dtype=np.float32)
        self._goal_pose: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self._lidar = np.zeros((1, self.config.lidar.n_beams))
        self._task: PolampTask | None = None
        self._trajectory: list[tuple[float, float, float]] = []
        self._rewind = self.config.task.collision_rewind
        # the states along the current path (after rewinds), start first; kept only for rewinds
        self._path: list[tuple[float, float, float, float, float]] = []

    # ------------------------------------------------------------------ public helpers
    @property
    def world(self) -> PolampMap:
        return self.setup.world

    @property
    def task(self) -> PolampTask:
        """The current episode's task."""
        if self._task is None:
            raise RuntimeError("call reset() first")
        return self._task

    @property
    def state(self) -> NDArray[np.float64]:
        """Current (x, y, θ, v, γ) in m, m, rad, m/s, rad (a copy)."""
        out: NDArray[np.float64] = self._state[0].copy()
        return out

    def train_tasks(self) -> list[PolampTask]:
        """The tasks reset draws from."""
        return list(self.setup.train)

    def validation_tasks(self) -> list[PolampTask]:
        """The fixed, shipped evaluation tasks (pin one with ``reset(options={"task": t})``)."""
        return list(self.setup.validation)

    def compute_terminated(
        self, achieved_goal: ArrayLike, desired_goal: ArrayLike, info: Any
    ) -> Any:
        """Success (within tolerance) or collision (unless collisions rewind,
        ``TaskConfig.collision_rewind``); batched over leading axes, pure."""
        return ends_episode(self.sim, self._rewind, achieved_goal, desired_goal, info)

    def compute_reward(self, achieved_goal: ArrayLike, desired_goal: ArrayLike, info: Any) -> Any:
        """Sparse reward −1 / 0 on success / −100 on collision; batched over leading axes, pure."""
        return goal_reward(self.sim, achieved_goal, desired_goal, info)

    def compute_cost(self, achieved_goal: ArrayLike) -> NDArray[np.float32]:
        """Cost of state vectors ``(B, g)`` or ``(g,)`` from their own lidar (pure, batched)."""
        return self.sim.cost(achieved_goal)

    # ------------------------------------------------------------------ gym API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, NDArray[np.float32]], dict[str, Any]]:
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = sorted(set(options) - {"task"})
        if unknown:
            raise ValueError(f"unknown reset option(s) {unknown}; allowed: ['task']")
        if options.get("task") is not None:
            try:
                task = PolampTask.from_any(options["task"])
            except ValueError as err:
                raise ValueError(f"options['task']: {err}") from err
            check_tasks([task], self.setup, "options['task']", indexed=False)
        else:
            task = self.setup.train[int(self.np_random.integers(len(self.setup.train)))]
        self._task = task
        self._state = np.array([[*task.start, 0.0, 0.0]])
        x, y, theta, v, gamma = self._state[0].tolist()
        self._state_t = (x, y, theta, v, gamma)
        self._goal_vec = self.sim.goal_vector(np.array([task.goal]))
        self._goal_pose = self.sim.decode_pose_one(self._goal_vec[0])
        sensing = self.sim.sense(self._state)
        self._lidar = sensing.lidar
        self._trajectory = [self._state_t[:3]]
        self._path = [self._state_t]
        obs = self._obs(sensing.lidar)
        info = self._info(sensing.clearance[0], False, False)
        return obs, info

    def step(
        self, action: ArrayLike
    ) -> tuple[dict[str, NDArray[np.float32]], SupportsFloat, bool, bool, dict[str, Any]]:
        if self._task is None:
            raise RuntimeError("call reset() before step()")
        # one car: kinematics, observation and success in Python floats (the simulator's *_one
        # methods, bitwise the batched numbers); the sensing goes through sim.sense as for N cars
        accel, steer = _action_one(action)
        state = self.sim.step_one(self._state_t, accel, steer)
        self._state_t = state
        self._state = np.array([state])
        sensing = self.sim.sense(self._state)
        self._lidar = sensing.lidar
        collision = bool(sensing.collision[0])
        info = self._info(sensing.clearance[0], collision, False)
        if self._rewind is not None:
            if collision:  # back to the pose of k steps ago, at rest, the wheel angle kept
                back = rewind_index(len(self._path), self._rewind)
                x, y, theta, _, _ = self._path[back]
                state = (x, y, theta, 0.0, state[4])
                del self._path[back:]
                self._state_t = state
                self._state = np.array([state])
                self._lidar = self.sim.sense(self._state).lidar
            self._path.append(state)
        self._trajectory.append(state[:3])
        obs = self._obs(self._lidar)
        achieved = self.sim.decode_pose_one(obs["observation"])
        speed = self.sim.speed_one(obs["observation"])
        success = step_success(self.sim.success_one(achieved, self._goal_pose, speed), collision)
        info["is_success"] = success
        ends = step_terminated(success, collision, self._rewind is None)
        return obs, step_reward(success, collision), ends, False, info

    def _obs(self, lidar: NDArray[np.float64]) -> dict[str, NDArray[np.float32]]:
        vec = self.sim.observation_one(self._state_t, lidar[0])
        return {
            "observation": vec,
            "achieved_goal": vec.copy(),
            "desired_goal": self._goal_vec[0].copy(),
        }

    def _info(self, clearance: float, collision: bool, success: bool) -> dict[str, Any]:
        return step_info(clearance, collision, success, self.config.task.safety_radius)

    # ------------------------------------------------------------------ rendering
    def render(self) -> NDArray[np.uint8] | None:
        if self.render_mode is None:
            gym.logger.warn("render() called without render_mode; pass render_mode='rgb_array'")
            return None
        from safenav_envs.polamp.plot import plot_polamp

        fig = plot_polamp(
            self.world,
            self.config,
            task=self.task,
            trajectory=np.asarray(self._trajectory),
            robot=self._state[0, :3],
            lidar=self._lidar[0],
            figsize=(5.0, 5.0),
            dpi=80,
        )
        from safenav_envs.plotting import figure_to_rgb

        return figure_to_rgb(fig)

"""``SafetyGoalVectorEnv``: ``num_envs`` Goal tasks of one robot stepped together on
``mujoco.batch.Batch`` (MuJoCo 4: many simulations of one model on a thread pool), exposed through
Gymnasium's vector API.

It runs the same batched arithmetic as :class:`~safenav_envs.safety_gym.env.SafetyGoalEnv` on all
rows at once and equals, step for step and bit for bit, ``num_envs`` single envs seeded
``seed, seed + 1, ...`` (the ``SyncVectorEnv`` convention) under gymnasium's ``NEXT_STEP`` autoreset:
the step after an episode ends returns that env's reset observation with reward 0, terminated and
truncated False. ``info`` is a dict of ``(num_envs,)`` arrays with gymnasium's ``_key`` masks.
Episodes are truncated after ``max_episode_steps`` (as ``TimeLimit`` does for single envs).
"""

from __future__ import annotations

from typing import Any

import mujoco
import mujoco.batch
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numpy.typing import NDArray

from safenav_envs.core import OwnStepLimitSpec
from safenav_envs.rules import (
    step_info,
    step_reward,
    step_success,
    step_terminated,
    vector_info,
)
from safenav_envs.safety_gym.env import (
    DEFAULT_MAX_EPISODE_STEPS,
    GoalRewardMixin,
    check_action,
    check_options,
    dense_reward,
    goal_distance,
    goal_spaces,
    make_config,
)
from safenav_envs.safety_gym.robots import RobotConfig, robot_config
from safenav_envs.safety_gym.scene import GoalScene
from safenav_envs.safety_gym.task import GoalTask, GoalTaskConfig

__all__ = ["SafetyGoalVectorEnv"]

Obs = dict[str, NDArray[np.float32]]


class SafetyGoalVectorEnv(
    OwnStepLimitSpec, GoalRewardMixin, VectorEnv[Obs, NDArray[np.float32], NDArray[np.float32]]
):
    """Batched Goal task.

    Args:
        num_envs: number of simulations.
        robot, config, **overrides: as for ``SafetyGoalEnv``.
        max_episode_steps: truncation limit (``None``: never truncate).
        nthread: threads of the batch (0: all CPUs).
        variant: ``"paper"`` (:data:`~safenav_envs.safety_gym.env.VARIANTS`).
        reward: ``"sparse"`` or ``"dense"`` (:data:`~safenav_envs.safety_gym.env.REWARDS`).
    """

    metadata: dict[str, Any] = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}  # noqa: RUF012
    family = "safety-gym"
    """The env family (:func:`safenav_envs.env_family`)."""

    def __init__(
        self,
        num_envs: int = 1,
        robot: str | RobotConfig = "point",
        config: GoalTaskConfig | None = None,
        max_episode_steps: int | None = DEFAULT_MAX_EPISODE_STEPS,
        nthread: int = 0,
        render_mode: str | None = None,
        variant: str = "paper",
        reward: str = "sparse",
        **overrides: Any,
    ) -> None:
        self.reward_kind = check_options(variant, reward)
        if not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        if max_episode_steps is not None and (
            not isinstance(max_episode_steps, int) or max_episode_steps < 1
        ):
            raise ValueError(
                f"max_episode_steps must be None or an integer >= 1, got {max_episode_steps!r}"
            )
        if render_mode is not None:
            raise ValueError(
                f"the vector env does not render; got render_mode={render_mode!r} (render a single env)"
            )
        if not isinstance(nthread, int) or nthread < 0:
            raise ValueError(f"nthread must be an integer >= 0, got {nthread!r}")
        self.robot = robot_config(robot)
        self.config = make_config(config, overrides)
        self.scene = GoalScene(self.robot, self.config)
        self.model = self.scene.model
        self.num_envs = num_envs
        self.max_episode_steps = max_episode_steps
        self.render_mode = None
        self.batch = mujoco.batch.Batch(self.model, num_envs, nthread)
        self._qpos = self.batch.bind("qpos")
        self._qvel = self.batch.bind("qvel")
        self._ctrl = self.batch.bind("ctrl")
        self._views = self.scene.frame_views(self.batch.bind("sensordata"))
        dim = self.scene.layout.dim
        self.single_observation_space = goal_spaces(dim)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.single_action_space = spaces.Box(
            -1.0, 1.0, shape=(self.robot.action_dim,), dtype=np.float32
        )
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.metadata = {**self.metadata, "render_fps": round(1.0 / self.robot.control_dt)}
        self._state = np.zeros((num_envs, dim), dtype=np.float32)
        self._goal = np.zeros((num_envs, dim), dtype=np.float32)
        self._hazards = np.zeros((num_envs, self.config.num_hazards, 2))
        self._elapsed = np.zeros(num_envs, dtype=np.int64)
        self._distance = np.zeros(num_envs)
        """Each env's xy distance to its goal after its last step (the dense reward's d_{t-1})."""
        self._needs_reset = np.zeros(num_envs, dtype=bool)
        self._rngs: list[np.random.Generator] = [
            seeding.np_random(None)[0] for _ in range(num_envs)
        ]
        self.tasks: list[GoalTask | None] = [None] * num_envs
        self._started = False

    # ------------------------------------------------------------------ API
    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Obs, dict[str, Any]]:
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        if options:
            raise ValueError(
                "the vector env takes only the 'reset_mask' option (pin tasks on single envs), "
                f"got {sorted(options)}"
            )
        if mask is None:
            ids = np.arange(self.num_envs, dtype=np.int32)
        else:
            mask = np.asarray(mask)
            if mask.dtype != bool or mask.shape != (self.num_envs,):
                raise ValueError(
                    f"reset_mask must be a bool array of shape ({self.num_envs},), got {mask!r}"
                )
            if not self._started and not mask.all():
                raise ValueError("the first reset must reset every env (reset_mask all True)")
            ids = np.flatnonzero(mask).astype(np.int32)
        if seed is None:
            seeds: list[int | None] = [None] * self.num_envs
        elif isinstance(seed, int):
            seeds = [seed + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"seed list must have {self.num_envs} entries, got {len(seeds)}")
        for i in ids:
            if seeds[i] is not None or not self._started:
                self._rngs[i] = seeding.np_random(seeds[i])[0]
        self._started = True
        if ids.size:
            self._reset_ids(ids)
        self._needs_reset[ids] = False
        obs, info, _ = self._observe()
        self._distance[ids] = goal_distance(self._state[ids], self._goal[ids])
        return obs, info

    def step(
        self, actions: Any
    ) -> tuple[Obs, NDArray[Any], NDArray[Any], NDArray[Any], dict[str, Any]]:
        if not self._started:
            raise RuntimeError("call reset() before step()")
        a = check_action(actions, self.robot.action_dim)
        if a.shape != (self.num_envs, self.robot.action_dim):
            raise ValueError(
                f"actions must have shape ({self.num_envs}, {self.robot.action_dim}), got {a.shape}"
            )
        resetting = self._needs_reset.copy()
        self.robot.apply_action(a, self._ctrl, self._qvel)  # rows being reset are overwritten below
        if resetting.any():
            active = np.flatnonzero(~resetting).astype(np.int32)
            if active.size:
                self.batch.step(active, nstep=self.robot.substeps)
            self._reset_ids(np.flatnonzero(resetting).astype(np.int32))
        else:
            self.batch.step(nstep=self.robot.substeps)
        obs, info, collision = self._observe()
        success = info["is_success"]
        if self.reward_kind == "dense":
            distance = goal_distance(self._state, self._goal)
            reward = dense_reward(self._distance, distance, success)
            self._distance = distance  # rows reset in this step: their new episode's d_0
        else:
            reward = step_reward(success, collision)
        terminated = step_terminated(success, collision)
        self._elapsed += 1
        if self.max_episode_steps is None:
            truncated = np.zeros(self.num_envs, dtype=bool)
        else:
            truncated = self._elapsed >= self.max_episode_steps
        reward[resetting] = 0.0
        terminated[resetting] = False
        truncated[resetting] = False
        self._elapsed[resetting] = 0
        self._needs_reset = terminated | truncated
        return obs, reward, terminated, truncated, info

    # ------------------------------------------------------------------ internals
    def _reset_ids(self, ids: NDArray[np.int32]) -> None:
        """New tasks for simulations ``ids``: reset, place the robot, forward (as the single env)."""
        tasks = [self.scene.sample_task(self._rngs[i]) for i in ids]
        self.batch.reset(ids, stage=mujoco.mjtStage.mjSTAGE_NONE)
        for i, task in zip(ids, tasks, strict=True):
            self.tasks[i] = task
            self._qpos[i] = self.scene.initial_qpos(task)
            self._hazards[i] = task.hazards
        self.batch.forward(ids)
        out = np.zeros((ids.size, self.scene.layout.dim), dtype=np.float32)
        self.scene.goal_state(tasks, out)
        self._goal[ids] = out
        self._elapsed[ids] = 0

    def _observe(self) -> tuple[Obs, dict[str, Any], NDArray[np.bool_]]:
        scene = self.scene
        d2 = scene.state(self._views, self._hazards, self._state)
        clearance, collision = scene.safety(d2, self._views.xy)
        success = step_success(scene.success(self._state, self._goal), collision)
        step = step_info(clearance, collision, success, self.config.safety_margin, ("hazards",))
        info = vector_info(step, np.ones(self.num_envs, dtype=bool))
        state = self._state.copy()
        obs = {
            "observation": state,
            "achieved_goal": state.copy(),
            "desired_goal": self._goal.copy(),
        }
        return obs, info, collision

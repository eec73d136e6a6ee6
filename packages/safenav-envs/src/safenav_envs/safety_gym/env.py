"""``SafetyGoalEnv``: the safety-gym-style Goal task (level 1) for the point, car, doggo and sweep
robots, goal-conditioned (GoalEnv ``Dict`` observation) with Gymnasium's 5-tuple.

Per step: clip the action to [-1, 1] (NaN/inf raise ``ValueError``), run ``substeps`` physics steps,
then read the state. Reward is the paper's sparse reward (−1 per step, 0 on reaching the goal,
−100 on a collision, which terminates), or with ``reward="dense"`` Safety-Gym's dense Goal reward
(:func:`dense_reward`: the step's progress towards the goal plus a bonus on reaching it, the reward
CPO was trained with); ``info`` has ``cost`` (1 when the clearance to the nearest
hazard edge is ≤ ``safety_margin``; paper: c = 1{l_min ≤ r_safety}), ``cost_hazards`` (the same,
by source), ``collision``, ``is_success`` and ``clearance``.
"""

from __future__ import annotations

import dataclasses
import math
import os
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from safenav_envs.core import info_field, sparse_reward
from safenav_envs.rules import step_info, step_reward, step_success, step_terminated
from safenav_envs.safety_gym.robots import RobotConfig, robot_config
from safenav_envs.safety_gym.scene import GoalScene, StateLayout
from safenav_envs.safety_gym.task import GoalTask, GoalTaskConfig

__all__ = [
    "DEFAULT_MAX_EPISODE_STEPS",
    "DENSE_GOAL_BONUS",
    "DENSE_PROGRESS_SCALE",
    "REWARDS",
    "VARIANTS",
    "SafetyGoalEnv",
    "check_options",
    "check_reward",
    "check_variant",
    "dense_reward",
    "goal_distance",
    "make_config",
]

DEFAULT_MAX_EPISODE_STEPS = 600
"""Episode limit of the registered ids (the authors' goal-conditioned variant; Safety-Gym used 1000)."""

VARIANTS = ("paper",)
"""The ``variant=`` values of the Goal ids: only the paper's task (the option exists so that every
SafeNav id takes it)."""

REWARDS = ("sparse", "dense")
"""The ``reward=`` values of the Goal ids: the paper's sparse reward (default) or Safety-Gym's dense
one."""

DENSE_PROGRESS_SCALE = 1.0
"""Dense reward per metre of progress towards the goal (Safety-Gym's ``reward_distance``)."""
DENSE_GOAL_BONUS = 1.0
"""Dense reward of the step that reaches the goal (Safety-Gym's ``reward_goal``)."""

Obs = dict[str, NDArray[np.float32]]


def check_reward(reward: str) -> None:
    """``ValueError`` unless ``reward`` is one of :data:`REWARDS`."""
    if reward not in REWARDS:
        raise ValueError(f"reward must be one of {', '.join(REWARDS)}; got {reward!r}")


def goal_distance(
    achieved: NDArray[np.floating], desired: NDArray[np.floating]
) -> NDArray[np.float64]:
    """xy distance (float64) between achieved and desired states, over any leading axes."""
    d = np.asarray(achieved, np.float64)[..., 0:2] - np.asarray(desired, np.float64)[..., 0:2]
    return np.asarray(np.sqrt(np.add.reduce(d * d, axis=-1)))


def dense_reward(
    previous_distance: NDArray[np.floating],
    distance: NDArray[np.floating],
    success: NDArray[np.bool_],
) -> NDArray[np.float32]:
    """Safety-Gym's dense Goal reward, elementwise: ``DENSE_PROGRESS_SCALE · (d_{t-1} − d_t)`` (the
    xy distance to the goal before and after the step) plus ``DENSE_GOAL_BONUS`` where the step
    succeeds. A collision adds nothing: it ends the episode (and costs), as in the paper's envs.
    Safety-Gym also clips the reward to ±10, which no step of these robots reaches."""
    progress = (np.asarray(previous_distance) - np.asarray(distance)) * DENSE_PROGRESS_SCALE
    bonus = np.where(np.asarray(success, bool), DENSE_GOAL_BONUS, 0.0)
    return np.asarray(progress + bonus, dtype=np.float32)


def _previous_achieved(info: Any, shape: tuple[int, ...]) -> NDArray[np.float64]:
    """``info["previous_achieved_goal"]`` (a dict of arrays, or one dict per transition) as an
    array broadcast to ``shape``; ``ValueError`` naming the key when it is missing."""
    if isinstance(info, dict):
        value = info.get("previous_achieved_goal")
    elif info is not None and len(info) and all(isinstance(i, dict) for i in info):
        rows = [i.get("previous_achieved_goal") for i in info]
        value = None if any(r is None for r in rows) else np.stack(rows)
    else:
        value = None
    if value is None:
        raise ValueError(
            "the dense reward needs info['previous_achieved_goal'] (the achieved goal before "
            "the step): progress is measured from the previous distance to the goal"
        )
    arr = np.asarray(value, np.float64)
    try:
        return np.broadcast_to(arr, shape)
    except ValueError as err:
        raise ValueError(
            f"info['previous_achieved_goal'] has shape {arr.shape}, the achieved goals {shape}"
        ) from err


def check_options(variant: str, reward: str) -> str:
    """``reward`` once ``variant`` and ``reward`` are checked (:func:`check_variant`,
    :func:`check_reward`): the env options every Goal env takes."""
    check_variant(variant)
    check_reward(reward)
    return reward


def check_variant(variant: str) -> None:
    """``ValueError`` unless ``variant`` is one of :data:`VARIANTS`."""
    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {', '.join(VARIANTS)}; got {variant!r}")


def make_config(config: GoalTaskConfig | None, overrides: dict[str, Any]) -> GoalTaskConfig:
    """``config`` (default: ``GoalTaskConfig()``) with keyword overrides, naming unknown keys."""
    base = GoalTaskConfig() if config is None else config
    names = {f.name for f in dataclasses.fields(GoalTaskConfig)}
    unknown = sorted(set(overrides) - names)
    if unknown:
        raise ValueError(f"unknown GoalTaskConfig field(s) {unknown}; valid: {sorted(names)}")
    return dataclasses.replace(base, **overrides) if overrides else base


def goal_spaces(dim: int) -> spaces.Dict:
    box = spaces.Box(-np.inf, np.inf, shape=(dim,), dtype=np.float32)
    return spaces.Dict({"observation": box, "achieved_goal": box, "desired_goal": box})


def check_action(action: Any, dim: int) -> NDArray[np.float64]:
    """Action as a float64 array of shape ``(..., dim)``; NaN/inf raise ``ValueError``. Out-of-range
    values are clipped to [-1, 1] by :meth:`RobotConfig.apply_action`."""
    a = np.asarray(action, dtype=np.float64)
    if a.shape[-1:] != (dim,):
        raise ValueError(f"action must have shape (..., {dim}), got {a.shape}")
    if not np.isfinite(a).all():
        raise ValueError(f"action must be finite, got {a!r}")
    return a


class GoalRewardMixin:
    """The pure, batched ``compute_reward`` / ``compute_terminated`` shared by single and vector env."""

    scene: GoalScene
    reward_kind: str = "sparse"
    """``"sparse"`` or ``"dense"`` (:data:`REWARDS`)."""

    @property
    def layout(self) -> StateLayout:
        """Field slices of the state (and goal) vector."""
        return self.scene.layout

    def validation_tasks(self) -> list[GoalTask]:
        """The fixed, seeded evaluation tasks (same list for every env of this config)."""
        return self.scene.validation_tasks()

    def _reached_and_collided(
        self, achieved_goal: NDArray[np.floating], desired_goal: NDArray[np.floating], info: Any
    ) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
        success = self.scene.success(achieved_goal, desired_goal)
        n = int(np.prod(success.shape)) if success.ndim else 1
        collision = info_field(info, "collision", n, default=False).astype(bool)
        return success, collision.reshape(success.shape)

    def compute_reward(
        self, achieved_goal: NDArray[np.floating], desired_goal: NDArray[np.floating], info: Any
    ) -> NDArray[np.float32]:
        """The reward of (B, g) or (g,) goal pairs, pure and batched (HER relabels with it).

        Sparse: ``info['collision']`` (any info form) gives −100. Dense (:func:`dense_reward`):
        progress needs the distance *before* the step, which the pair (achieved, desired) does not
        hold, so ``info['previous_achieved_goal']`` (B, g) must give the achieved goal before the
        step; with it any desired goal is relabelled exactly (a buffer stores that state as the
        transition's observation). Without it: ``ValueError``."""
        success, collision = self._reached_and_collided(achieved_goal, desired_goal, info)
        if self.reward_kind == "sparse":
            return sparse_reward(success, collision)
        success = success & ~collision
        previous = _previous_achieved(info, np.shape(achieved_goal))
        return dense_reward(
            goal_distance(previous, desired_goal),
            goal_distance(achieved_goal, desired_goal),
            success,
        )

    def compute_terminated(
        self, achieved_goal: NDArray[np.floating], desired_goal: NDArray[np.floating], info: Any
    ) -> NDArray[np.bool_]:
        """Reached the goal or collided."""
        success, collision = self._reached_and_collided(achieved_goal, desired_goal, info)
        return np.asarray(success | collision)

    def compute_cost(self, achieved_goal: NDArray[np.floating]) -> NDArray[np.float32]:
        """Cost of states (B, g) from their own hazard vectors: 1 if the nearest hazard edge is
        within ``safety_margin`` (exact for every hazard the state lists; the nearest is first)."""
        cfg = self.scene.config
        if cfg.num_observed_hazards == 0:
            return np.zeros(np.asarray(achieved_goal).shape[:-1], dtype=np.float32)
        near = np.asarray(achieved_goal)[..., self.scene.layout["hazards"]][..., 0:2]
        clearance = np.sqrt(np.sum(near * near, axis=-1)) - cfg.hazard_radius
        cost: NDArray[np.float32] = (clearance <= cfg.safety_margin).astype(np.float32)
        return cost


class SafetyGoalEnv(GoalRewardMixin, gym.Env[Obs, NDArray[np.float32]]):
    """Goal task of Safety-Gym level 1 with one of our MuJoCo robots.

    Args:
        robot: ``"point"``, ``"car"``, ``"doggo"``, ``"sweep"`` or a robot config object.
        config: the task config (arena, hazards, keep-outs, safety margin, validation set).
        render_mode: ``None`` or ``"rgb_array"`` (MuJoCo offscreen; headless with ``MUJOCO_GL=egl``).
        width, height: rendered image size.
        camera: ``"overview"`` (oblique, whole arena), ``"top"`` or ``"track"`` (follows the robot).
        variant: ``"paper"`` (:data:`VARIANTS`).
        reward: ``"sparse"`` (the paper's, default) or ``"dense"`` (Safety-Gym's, :data:`REWARDS`).
        **overrides: GoalTaskConfig fields, e.g. ``gymnasium.make(id, safety_margin=0.2)``.
    """

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 30}  # noqa: RUF012
    family = "safety-gym"
    """The env family (:func:`safenav_envs.env_family`)."""

    def __init__(
        self,
        robot: str | RobotConfig = "point",
        config: GoalTaskConfig | None = None,
        render_mode: str | None = None,
        width: int = 480,
        height: int = 480,
        camera: str = "overview",
        variant: str = "paper",
        reward: str = "sparse",
        **overrides: Any,
    ) -> None:
        self.reward_kind = check_options(variant, reward)
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        if camera not in ("overview", "top", "track"):
            raise ValueError(f"camera must be 'overview', 'top' or 'track', got {camera!r}")
        for name, value in (("width", width), ("height", height)):
            if not isinstance(value, int) or value < 16:
                raise ValueError(f"{name} must be an integer >= 16, got {value!r}")
        self.robot = robot_config(robot)
        self.config = make_config(config, overrides)
        self.scene = GoalScene(self.robot, self.config, render_width=width, render_height=height)
        self.model = self.scene.model
        self.data = mujoco.MjData(self.model)
        self.render_mode = render_mode
        self._width, self._height, self._camera = width, height, camera
        self._renderer: Any = None
        dim = self.scene.layout.dim
        self.observation_space = goal_spaces(dim)  # type: ignore[assignment]
        self.action_space = spaces.Box(-1.0, 1.0, shape=(self.robot.action_dim,), dtype=np.float32)
        self.metadata = {**self.metadata, "render_fps": round(1.0 / self.robot.control_dt)}
        # (1, n) views of the MjData arrays: the batched maths runs on them with B = 1
        self._qpos = self.data.qpos.reshape(1, -1)
        self._qvel = self.data.qvel.reshape(1, -1)
        self._ctrl = self.data.ctrl.reshape(1, -1)
        self._views = self.scene.frame_views(self.data.sensordata.reshape(1, -1))
        self._half = self.scene.half_extent
        self._action_dim, self._substeps = self.robot.action_dim, self.robot.substeps
        self._apply_action = self.robot.apply_action
        self._goal_xy = (0.0, 0.0)
        self._near_goal_r2 = (self.config.goal_radius + 1e-3) ** 2
        self._state = np.zeros((1, dim), dtype=np.float32)
        self._goal = np.zeros((1, dim), dtype=np.float32)
        self._hazards = np.zeros((1, self.config.num_hazards, 2))
        self._distance = np.zeros(1)
        """The xy distance to the goal after the last step (the dense reward's d_{t-1})."""
        self.task: GoalTask | None = None

    # ------------------------------------------------------------------ API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Obs, dict[str, Any]]:
        super().reset(seed=seed)
        task_opt = None if options is None else options.get("task")
        task = (
            self.scene.sample_task(self.np_random)
            if task_opt is None
            else self.scene.check_task(task_opt)
        )
        self.task = task
        self.scene.set_layout(self.model, task)
        self._hazards[0] = task.hazards
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:] = self.scene.initial_qpos(task)
        mujoco.mj_forward(self.model, self.data)
        self.scene.goal_state([task], self._goal)
        self._goal_xy = (float(self._goal[0, 0]), float(self._goal[0, 1]))
        obs, info = self._observe()
        self._distance = goal_distance(self._state, self._goal)
        return obs, info

    def step(self, action: Any) -> tuple[Obs, float, bool, bool, dict[str, Any]]:
        if self.task is None:
            raise RuntimeError("call reset() before step()")
        a = check_action(action, self._action_dim)
        if a.ndim != 1:
            raise ValueError(f"action must have shape ({self._action_dim},), got {a.shape}")
        a = a.reshape(1, -1)
        self._apply_action(a, self._ctrl, self._qvel)
        mujoco.mj_step(self.model, self.data, self._substeps)
        obs, info = self._observe()
        collision = info["collision"]
        success = info["is_success"]
        if self.reward_kind == "dense":
            previous, self._distance = self._distance, goal_distance(self._state, self._goal)
            reward = float(dense_reward(previous, self._distance, np.array([success]))[0])
        else:
            reward = step_reward(success, collision)
        return (
            obs,
            reward,
            step_terminated(success, collision),
            False,
            info,
        )

    def _observe(self) -> tuple[Obs, dict[str, Any]]:
        # The batched maths with B = 1 (bit-identical to the vector env); the safety scalars are
        # the same IEEE operations as GoalScene.safety on Python floats (sqrt is correctly rounded).
        scene = self.scene
        d2 = scene.state(self._views, self._hazards, self._state)
        x, y = self._views.xy[0].tolist()
        clear = math.sqrt(d2.min()) - self.config.hazard_radius if d2.size else math.inf
        collision = clear < 0.0 or abs(x) > self._half or abs(y) > self._half
        state = self._state[0].copy()
        goal = self._goal[0].copy()
        reached = self._near_goal(x, y) and bool(scene.success(state, goal))
        success = step_success(reached, collision)
        info = step_info(clear, collision, success, self.config.safety_margin, ("hazards",))
        return {"observation": state, "achieved_goal": state.copy(), "desired_goal": goal}, info

    def _near_goal(self, x: float, y: float) -> bool:
        """Cheap float64 pre-check: False only when the robot is clearly (1 mm) outside the goal
        radius, so that the exact float32 test shared with ``compute_reward`` decides every other case."""
        dx, dy = x - self._goal_xy[0], y - self._goal_xy[1]
        return dx * dx + dy * dy <= self._near_goal_r2

    # ------------------------------------------------------------------ rendering
    def render(self, camera: str | None = None) -> NDArray[np.uint8] | None:
        """An ``(height, width, 3)`` uint8 frame for ``render_mode="rgb_array"``, else None
        (``camera`` overrides the env's camera for this frame)."""
        if self.render_mode is None:
            return None
        if self._renderer is None:
            try:
                self._renderer = mujoco.Renderer(self.model, self._height, self._width)
            except Exception as exc:  # no OpenGL context: say how to get one
                raise RuntimeError(
                    "MuJoCo could not create an OpenGL context. Headless, set MUJOCO_GL=egl (or osmesa) "
                    "before mujoco is first imported; EGL needs libEGL (Mesa's software EGL works "
                    f"without a GPU). MUJOCO_GL is {os.environ.get('MUJOCO_GL')!r}."
                ) from exc
        self._renderer.update_scene(self.data, camera=self._camera if camera is None else camera)
        frame: NDArray[np.uint8] = self._renderer.render()
        return frame

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        super().close()

"""Lyapunov-RRT end to end on the Goal tasks: RRT* in (x, y), the monitor, the learned
controller, driven in the real env (with its hazards) and measured as every planner is
(``planners.evaluation.TaskOutcome``). Needs the ``planners[lyapunov]`` extra.

    from planners.lyapunov.evaluation import LyapunovRRTConfig, evaluate_run
    outcomes = evaluate_run("SafeNav/PointGoal-v0", LyapunovRRTConfig(controller=...), seed=0)

For each validation task k (reset with seed ``EVAL_SEED + k`` and the task pinned):

1. **The tree**: OMPL's RRT* in R² over the arena (:func:`planners.planning.plan_r2`) with the
   paper's settings (N_max 18000 iterations, step_max 5 m as the longest edge, step_search
   0.1 m as the validity resolution along an edge), the robot a disc of its footprint radius
   (plus ``inflation``) among the hazards (:class:`~planners.footprint.CircleChecker`). Its
   wall time is the PT.
2. **The monitor** (:class:`~planners.lyapunov.monitor.Monitor`) along the path, with the
   clearance of the robot's footprint disc (no inflation) and the ROA table; off, the
   authors' POLAMP fork's waypoints.
3. **The controller**: the Lyapunov-TD3 actor on the state relative to the subgoal (the goal
   vector with its (x, y) replaced by the subgoal's). When the monitor certifies no subgoal the
   robot gets the zero action (it stops) for that step.

The episode ends as the env says (goal reached, collision or its time limit).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from planners.evaluation import EVAL_SEED, TaskOutcome
from planners.footprint import CircleChecker
from planners.lyapunov.monitor import Monitor, MonitorConfig
from planners.lyapunov.roa import RoaTable, load_roa_table
from planners.planning import PlannerConfig, plan_r2, seed_process

__all__ = [
    "LyapunovRRTConfig",
    "drive_task",
    "evaluate_run",
    "obstacle_free_columns",
    "tree_config",
]


@dataclass(frozen=True)
class LyapunovRRTConfig:
    """What Lyapunov-RRT needs beyond the tree's budget: the trained controller, its table,
    the paper's tree settings and the monitor's steps (defaults: the paper's tree; the authors'
    Safety-Gym monitor steps)."""

    controller: str = ""
    """Stem of the controller checkpoint (``LyapunovTD3.save``: ``<stem>.safetensors`` + JSON),
    e.g. ``runs/lyapunov/point/controller``."""
    table: str | None = None
    """Stem of its ROA table (``save_roa_table``); None: ``<controller stem>_roa``."""
    monitor: bool = True
    """The monitor on (the method); False: the POLAMP fork's waypoints, nothing checked."""
    fallback: Literal["stop", "smallest-step"] = "stop"
    """The monitor with no certified subgoal: stop the robot (the guarantee), or the authors'
    uncertified smallest step (``MonitorConfig.fallback``; for comparison only)."""
    n_max: int = 18_000
    """RRT* iterations (paper N_max)."""
    step_max: float = 5.0
    """The tree's longest edge, m (paper step_max)."""
    step_search: float = 0.1
    """Validity is checked every this many metres along an edge (paper step_search)."""
    stop_at_first: bool = False
    """Stop RRT* at its first path; False: spend all N_max iterations improving it."""
    monitor_step: float = 0.2
    """The monitor's longest subgoal move per control step, m (the authors' Safety-Gym 0.2)."""
    monitor_search_step: float = 0.01
    """It shrinks by this much per try, m (the authors' Safety-Gym 0.01)."""
    waypoint_spacing: float = 0.5
    """``monitor=False``: waypoints every this many metres of path."""
    arrive_radius: float = 0.3
    """``monitor=False``: the waypoint moves on once the robot is this close, m."""

    def __post_init__(self) -> None:
        if isinstance(self.n_max, bool) or not isinstance(self.n_max, int) or self.n_max < 1:
            raise ValueError(f"LyapunovRRTConfig.n_max must be an int >= 1, got {self.n_max!r}")
        for name in (
            "step_max",
            "step_search",
            "monitor_step",
            "monitor_search_step",
            "waypoint_spacing",
            "arrive_radius",
        ):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(
                    f"LyapunovRRTConfig.{name} must be a finite number > 0, got {value!r}"
                )

    @property
    def table_stem(self) -> str:
        return self.table if self.table is not None else f"{self.controller}_roa"

    def monitor_config(self) -> MonitorConfig:
        if self.monitor:
            return MonitorConfig(
                enabled=True,
                max_step=self.monitor_step,
                search_step=self.monitor_search_step,
                fallback=self.fallback,
            )
        return MonitorConfig(
            enabled=False,
            max_step=self.waypoint_spacing,
            search_step=min(self.monitor_search_step, self.waypoint_spacing),
            arrive_radius=self.arrive_radius,
        )


def tree_config(planner: PlannerConfig, lyapunov: LyapunovRRTConfig) -> PlannerConfig:
    """The RRT* settings of Lyapunov-RRT: the paper's N_max, step_max and step_search over the
    time limit, goal bias, inflation and simplification of ``planner``."""
    return PlannerConfig(
        planner="rrt-star",
        space="r2",
        time_limit=planner.time_limit,
        max_iterations=lyapunov.n_max,
        stop_at_first=lyapunov.stop_at_first,
        inflation=planner.inflation,
        planner_range=lyapunov.step_max,
        goal_bias=planner.goal_bias,
        resolution=lyapunov.step_search,
        simplify=planner.simplify,
        simplify_time=planner.simplify_time,
        interpolation_step=planner.interpolation_step,
    )


Controller = Callable[[np.ndarray, np.ndarray], np.ndarray]
"""(obs (n, d), goal (n, d)) -> actions (n, m)."""
ValueFn = Callable[[np.ndarray, np.ndarray], np.ndarray]
"""(obs (n, d), goal (n, d)) -> V (n,)."""


@dataclass(frozen=True)
class DrivenTask:
    """One Goal task planned and driven."""

    success: bool
    collision: bool
    steps: int
    cost_steps: int
    stopped_steps: int
    """Control steps on which the monitor certified no subgoal (the robot got zero action)."""
    uncertified_steps: int
    """Control steps driven to an uncertified subgoal (the ``"smallest-step"`` fallback)."""
    positions: np.ndarray
    """(T + 1, 2) the robot's (x, y)."""
    subgoals: np.ndarray
    """(T, 2) the subgoal of each step (NaN where none was certified)."""


def obstacle_free_columns(layout: Any) -> list[int]:
    """The state columns of a Goal env's layout without its hazard channels, in order: the
    obstacle-free env's state (what the controller was trained on) inside the real one's."""
    return [
        i
        for name, columns in layout.fields.items()
        if name != "hazards"
        for i in range(columns.start, columns.stop)
    ]


def drive_task(
    env: Any,
    task: Any,
    path: np.ndarray,
    act: Controller,
    value: ValueFn,
    table: RoaTable | None,
    config: LyapunovRRTConfig,
    *,
    seed: int,
) -> DrivenTask:
    """Reset ``env`` (a Goal env from ``gym.make``, with its time limit) to ``task`` and drive
    the controller along ``path`` (``(M, 2)``) under the monitor until the episode ends."""
    inner = env.unwrapped
    free = obstacle_free_columns(inner.layout)
    xy = inner.layout["xy"]
    free_xy = [free.index(i) for i in range(xy.start, xy.stop)]
    obs, _ = env.reset(seed=seed, options={"task": task})
    monitor_clearance = CircleChecker(
        task.hazards,
        inner.config.hazard_radius,
        inner.scene.half_extent,
        inner.robot.footprint_radius,
    ).clearance
    monitor = Monitor(path, monitor_clearance, table, config.monitor_config())
    template = np.asarray(obs["desired_goal"], np.float32)[free].copy()
    action_dim = int(env.action_space.shape[0])
    positions = [np.asarray(obs["observation"][xy], np.float64)]
    subgoals: list[np.ndarray] = []
    cost_steps = stopped = uncertified = steps = 0
    success = collision = False
    while True:
        state = np.asarray(obs["observation"], np.float32)[free]  # hazard channels masked

        def value_at(candidates: np.ndarray, state: np.ndarray = state) -> np.ndarray:
            goals = np.repeat(template[None, :], len(candidates), axis=0)
            goals[:, free_xy] = candidates
            return value(np.repeat(state[None, :], len(candidates), axis=0), goals)

        choice = monitor.select(state[free_xy], value_at)
        if choice is None:
            action = np.zeros(action_dim, np.float32)
            stopped += 1
            subgoals.append(np.full(2, np.nan))
        else:
            uncertified += int(not choice.certified)
            goal = template.copy()
            goal[free_xy] = choice.point
            action = np.asarray(act(state[None, :], goal[None, :]), np.float32).reshape(-1)
            subgoals.append(np.asarray(choice.point, np.float64))
        obs, _, terminated, truncated, info = env.step(action)
        steps += 1
        positions.append(np.asarray(obs["observation"][xy], np.float64))
        cost_steps += int(float(info.get("cost", 0.0)) > 0)
        collision = collision or bool(info.get("collision", False))
        if terminated or truncated:
            success = bool(info.get("is_success", False)) and not collision
            break
    return DrivenTask(
        success,
        collision,
        steps,
        cost_steps,
        stopped,
        uncertified,
        np.array(positions),
        np.array(subgoals),
    )


def load_controller(config: LyapunovRRTConfig) -> tuple[Controller, ValueFn, RoaTable | None]:
    """The controller's action and V from its checkpoint, and its table (None with the monitor
    off); every file checked (``ValueError`` naming the file)."""
    import torch

    from planners.lyapunov.controllers import load_lyapunov_controller

    if not config.controller:
        raise ValueError("LyapunovRRTConfig.controller must name a controller checkpoint stem")
    torch.set_num_threads(1)
    learner = load_lyapunov_controller(config.controller)
    table = (
        load_roa_table(config.table_stem, state_dim=learner.view.dim) if config.monitor else None
    )

    def act(obs: np.ndarray, goal: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            out: np.ndarray = learner.act(obs, goal, deterministic=True)
        return out

    return act, learner.value, table


def evaluate_run(
    env_id: str,
    lyapunov: LyapunovRRTConfig,
    *,
    run: int = 0,
    seed: int = 0,
    max_tasks: int | None = None,
    planner: PlannerConfig | None = None,
    on_task: Callable[[int], None] | None = None,
    env_kwargs: dict[str, Any] | None = None,
    plot_dir: str | None = None,
    plots: int = 0,
) -> list[TaskOutcome]:
    """Plan and drive the first ``max_tasks`` validation tasks of the Goal env ``env_id`` in
    this process (OMPL seeded with ``seed``); one :class:`TaskOutcome` per task, its message
    saying how many steps the monitor stopped the robot."""
    import gymnasium as gym

    import safenav_envs  # noqa: F401

    seed_process(seed)
    env = gym.make(env_id, **(env_kwargs or {}))
    inner: Any = env.unwrapped
    if getattr(inner, "family", None) != "safety-gym":
        raise ValueError(f"Lyapunov-RRT drives the Goal tasks here; {env_id!r} is not one")
    act, value, table = load_controller(lyapunov)
    cfg = tree_config(planner or PlannerConfig(), lyapunov)
    robot_radius = float(inner.robot.footprint_radius)
    half = float(inner.scene.half_extent)
    tasks = list(inner.validation_tasks())
    if max_tasks is not None:
        tasks = tasks[:max_tasks]
    out = []
    for k, task in enumerate(tasks):
        checker = CircleChecker(
            task.hazards, inner.config.hazard_radius, half, robot_radius + cfg.inflation
        )
        result = plan_r2(checker, (-half, -half, half, half), task.start_xy, task.goal_xy, cfg)
        driven = None
        if result.solved:
            driven = drive_task(
                env, task, result.states, act, value, table, lyapunov, seed=EVAL_SEED + k
            )
        message = result.message
        if driven is not None and driven.stopped_steps:
            message = f"monitor stopped the robot on {driven.stopped_steps} steps"
        if driven is not None and driven.uncertified_steps:
            message = f"uncertified subgoals on {driven.uncertified_steps} steps"
        out.append(
            TaskOutcome(
                task=k,
                run=run,
                seed=seed,
                status=result.status,
                planning_time=result.planning_time,
                tree_size=result.tree_size,
                path_length=result.path_length,
                success=driven is not None and driven.success,
                collision=driven is not None and driven.collision,
                steps=0 if driven is None else driven.steps,
                cost_steps=0 if driven is None else driven.cost_steps,
                message=message,
            )
        )
        if plot_dir is not None and k < plots and driven is not None:
            _plot(plot_dir, env_id, k, run, task, inner, result.states, driven, lyapunov)
        if on_task is not None:
            on_task(1)
    env.close()
    return out


def _plot(
    plot_dir: str,
    env_id: str,
    k: int,
    run: int,
    task: Any,
    inner: Any,
    path: np.ndarray,
    driven: DrivenTask,
    config: LyapunovRRTConfig,
) -> None:
    import os

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle

    half = float(inner.scene.half_extent)
    fig, ax = plt.subplots(figsize=(5, 5))
    for c in task.hazards:
        ax.add_patch(Circle(c, inner.config.hazard_radius, color="tab:red", alpha=0.5))
        ax.add_patch(
            Circle(
                c,
                inner.config.hazard_radius + inner.config.safety_margin,
                color="tab:red",
                fill=False,
                ls=":",
            )
        )
    ax.plot(path[:, 0], path[:, 1], "-", color="tab:blue", label="RRT* path")
    ax.plot(driven.positions[:, 0], driven.positions[:, 1], "-", color="k", lw=1, label="driven")
    ax.plot(*task.start_xy, "o", color="tab:green")
    ax.add_patch(Circle(task.goal_xy, inner.config.goal_radius, color="tab:green", alpha=0.4))
    ax.set_xlim(-half, half)
    ax.set_ylim(-half, half)
    ax.set_aspect("equal")
    verdict = "success" if driven.success else ("collision" if driven.collision else "fail")
    monitor = "monitor on" if config.monitor else "monitor off"
    ax.set_title(f"{env_id} task {k} run {run}: {verdict} ({monitor})", fontsize=8)
    ax.legend(fontsize=7, loc="upper right")
    fig.savefig(os.path.join(plot_dir, f"task_{k:03d}_run_{run}.png"), dpi=90)
    plt.close(fig)

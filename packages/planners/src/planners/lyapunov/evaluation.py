"""Lyapunov-RRT end to end on the Goal tasks and the POLAMP levels: RRT* in (x, y), the
monitor, the learned controller, driven in the real env (with its hazards or obstacles) and
measured as every planner is (``planners.evaluation.TaskOutcome``). Needs the
``planners[lyapunov]`` extra.

    from planners.lyapunov.evaluation import LyapunovRRTConfig, evaluate_run
    outcomes = evaluate_run("SafeNav/PointGoal-v0", LyapunovRRTConfig(controller=...), seed=0)

For each validation task k (reset with seed ``EVAL_SEED + k`` and the task pinned):

1. **The tree**: OMPL's RRT* in R² over the arena (:func:`planners.planning.plan_r2`) with the
   paper's settings (N_max 18000 iterations, step_max 5 m as the longest edge, step_search
   0.1 m as the validity resolution along an edge). A Goal robot is a disc of its footprint
   radius (plus ``inflation``) among the hazards (:class:`~planners.footprint.CircleChecker`);
   the POLAMP car's rear axle a disc of half the body's width (plus ``inflation``) among the
   map's rectangles and walls (:class:`~planners.footprint.DiscChecker`): a point-robot tree,
   as the method's, so the body's overhang in a turn is the controller's to avoid. Its wall
   time is the PT.
2. **The monitor** (:class:`~planners.lyapunov.monitor.Monitor`) along the path, with the
   clearance of the same disc (no inflation) and the ROA table; off, the authors' POLAMP
   fork's waypoints.
3. **The controller**: the learned actor on the state relative to the subgoal (the goal
   vector with its (x, y) replaced by the subgoal's, in the observation's units). When the
   monitor certifies no subgoal the robot stops for that step: the zero action for a Goal
   robot, full braking towards rest for the car (whose action is its acceleration).

The monitor's steps and the monitor-off waypoints default to each family's
(:data:`FAMILY_STEPS`: the authors' Safety-Gym steps for the Goal robots; for the car, its
travel per step and its 1 m goal tolerance).

The episode ends as the env says (goal reached, collision or its time limit).
"""

from __future__ import annotations

import dataclasses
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
    "FAMILY_STEPS",
    "LyapunovRRTConfig",
    "Scene",
    "drive_task",
    "evaluate_run",
    "obstacle_free_columns",
    "scene_of",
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
    monitor_step: float | None = None
    """The monitor's longest subgoal move per control step, m (None: the family's,
    :data:`FAMILY_STEPS`; the authors' Safety-Gym 0.2)."""
    monitor_search_step: float | None = None
    """It shrinks by this much per try, m (None: the family's; the authors' Safety-Gym 0.01)."""
    waypoint_spacing: float | None = None
    """``monitor=False``: waypoints every this many metres of path (None: the family's)."""
    arrive_radius: float | None = None
    """``monitor=False``: the waypoint moves on once the robot is this close, m (None: the
    family's)."""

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
            if value is None and name in _STEP_FIELDS:
                continue
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(
                    f"LyapunovRRTConfig.{name} must be a finite number > 0, got {value!r}"
                )

    @property
    def table_stem(self) -> str:
        return self.table if self.table is not None else f"{self.controller}_roa"

    def for_family(self, family: str) -> LyapunovRRTConfig:
        """This config with every step left None set to ``family``'s (:data:`FAMILY_STEPS`)."""
        if family not in FAMILY_STEPS:
            raise ValueError(
                f"Lyapunov-RRT drives the {', '.join(FAMILY_STEPS)} families, not {family!r}"
            )
        steps: dict[str, Any] = {
            name: value
            for name, value in FAMILY_STEPS[family].items()
            if getattr(self, name) is None
        }
        return dataclasses.replace(self, **steps)

    def monitor_config(self) -> MonitorConfig:
        """The monitor's settings (every step set: call :meth:`for_family` first)."""
        missing = [name for name in _STEP_FIELDS if getattr(self, name) is None]
        if missing:
            raise ValueError(
                f"LyapunovRRTConfig.{missing[0]} is None: resolve it with for_family(family)"
            )
        assert self.monitor_step is not None and self.monitor_search_step is not None
        assert self.waypoint_spacing is not None and self.arrive_radius is not None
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


_STEP_FIELDS = ("monitor_step", "monitor_search_step", "waypoint_spacing", "arrive_radius")

FAMILY_STEPS: dict[str, dict[str, float]] = {
    # the authors' Safety-Gym monitor (0.2 m a step, shrunk by 0.01 m) and the 0.3 m goal radius
    "safety-gym": {
        "monitor_step": 0.2,
        "monitor_search_step": 0.01,
        "waypoint_spacing": 0.5,
        "arrive_radius": 0.3,
    },
    # the car travels up to 0.2 m a step (2 m/s × 0.1 s) and its goal tolerance is 1 m
    # (TaskConfig.goal_tolerance): the subgoal moves up to 1 m a step, shrunk by 0.05 m, and
    # the monitor-off waypoints are 3 m apart (inside the controller's 1.5–5 m training range)
    "polamp": {
        "monitor_step": 1.0,
        "monitor_search_step": 0.05,
        "waypoint_spacing": 3.0,
        "arrive_radius": 1.0,
    },
}
"""The monitor's steps and the monitor-off waypoints of each env family, m (what a
``LyapunovRRTConfig`` step left None becomes, :meth:`LyapunovRRTConfig.for_family`)."""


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
    """One task planned and driven."""

    success: bool
    collision: bool
    steps: int
    cost_steps: int
    stopped_steps: int
    """Control steps on which the monitor certified no subgoal (the robot got zero action)."""
    uncertified_steps: int
    """Control steps driven to an uncertified subgoal (the ``"smallest-step"`` fallback)."""
    positions: np.ndarray
    """(T + 1, 2) the robot's (x, y), m."""
    subgoals: np.ndarray
    """(T, 2) the subgoal of each step (NaN where none was certified)."""
    headings: np.ndarray | None = None
    """(T + 1,) the car's heading, rad (POLAMP; None for the Goal robots)."""


def obstacle_free_columns(layout: Any) -> list[int]:
    """The state columns of a Goal env's layout without its hazard channels, in order: the
    obstacle-free env's state (what the controller was trained on) inside the real one's."""
    return [
        i
        for name, columns in layout.fields.items()
        if name != "hazards"
        for i in range(columns.start, columns.stop)
    ]


@dataclass(frozen=True)
class Scene:
    """What the drive loop needs to know of one env family: which observation columns the
    controller sees, where the robot is in metres, how a subgoal in metres is written into a
    goal vector, the monitor's clearance and the tree's checker and bounds."""

    free: list[int]
    """Columns of the real env's observation that make the obstacle-free env's (the
    controller's) state, in order."""
    xy_columns: list[int]
    """The two columns of (x, y) inside the free state."""
    xy_scale: np.ndarray
    """Metres per unit of those columns, (2,)."""
    xy_offset: np.ndarray
    """Their value in metres at 0, (2,): x_m = column × scale + offset."""
    clearance: Callable[[np.ndarray], np.ndarray]
    """The monitor's obstacle distance of points (N, 2), m (the robot's disc, no inflation)."""
    tree: Any
    """The tree's checker (``collides(x, y)``: the disc plus the planner's inflation)."""
    bounds: tuple[float, float, float, float]
    """The tree's (x_min, y_min, x_max, y_max), m."""
    start: tuple[float, float]
    goal: tuple[float, float]
    heading_column: int | None = None
    """POLAMP: the free state's θ/π column (for the plots)."""
    speed: tuple[int, float, float] | None = None
    """POLAMP: (the free state's v column, m/s per unit, the car's speed change per step at
    full acceleration): the stop action brakes to rest. None: the zero action stops the robot
    (the Goal robots)."""

    def stop_action(self, state: np.ndarray, action_dim: int) -> np.ndarray:
        """The action of a step with no certified subgoal: stand still, or brake towards it."""
        action = np.zeros(action_dim, np.float32)
        if self.speed is not None:
            column, scale, per_step = self.speed
            action[0] = np.clip(-float(state[column]) * scale / per_step, -1.0, 1.0)
        return action

    def xy(self, state: np.ndarray) -> np.ndarray:
        """The robot's (x, y) in m from a free state (d,)."""
        out: np.ndarray = state[self.xy_columns].astype(np.float64) * self.xy_scale + self.xy_offset
        return out

    def with_xy(self, template: np.ndarray, points: np.ndarray) -> np.ndarray:
        """Goal vectors (K, d): ``template`` (d,) with (x, y) set to ``points`` (K, 2) in m."""
        goals = np.repeat(template[None, :], len(points), axis=0)
        goals[:, self.xy_columns] = (np.asarray(points) - self.xy_offset) / self.xy_scale
        return goals


def scene_of(env: Any, task: Any, inflation: float = 0.0) -> Scene:
    """The :class:`Scene` of ``task`` in ``env`` (a Goal env or a POLAMP env, from
    ``gym.make``); ``inflation``: the tree's extra margin, m."""
    inner = env.unwrapped
    family = getattr(inner, "family", None)
    if family == "safety-gym":
        free = obstacle_free_columns(inner.layout)
        xy = inner.layout["xy"]
        half = float(inner.scene.half_extent)
        radius = float(inner.robot.footprint_radius)
        hazard = float(inner.config.hazard_radius)
        return Scene(
            free=free,
            xy_columns=[free.index(i) for i in range(xy.start, xy.stop)],
            xy_scale=np.ones(2),
            xy_offset=np.zeros(2),
            clearance=CircleChecker(task.hazards, hazard, half, radius).clearance,
            tree=CircleChecker(task.hazards, hazard, half, radius + inflation),
            bounds=(-half, -half, half, half),
            start=(float(task.start_xy[0]), float(task.start_xy[1])),
            goal=(float(task.goal_xy[0]), float(task.goal_xy[1])),
        )
    if family == "polamp":
        from planners.footprint import DiscChecker

        n = int(inner.config.lidar.n_beams)
        radius = 0.5 * float(inner.config.vehicle.width)
        return Scene(
            free=list(range(int(inner.sim.obs_dim))),  # the same layout without obstacles
            xy_columns=[n, n + 1],
            xy_scale=np.asarray(inner.sim.world_half, np.float64),
            xy_offset=np.asarray(inner.sim.world_center, np.float64),
            clearance=DiscChecker(inner.world, radius).clearance,
            tree=DiscChecker(inner.world, radius + inflation),
            bounds=tuple(float(v) for v in inner.world.bounds),  # type: ignore[arg-type]
            start=(float(task.start[0]), float(task.start[1])),
            goal=(float(task.goal[0]), float(task.goal[1])),
            heading_column=n + 2,
            speed=(
                n + 3,
                float(inner.config.vehicle.max_speed),
                float(inner.config.vehicle.max_accel * inner.config.vehicle.dt),
            ),
        )
    raise ValueError(
        f"Lyapunov-RRT drives the Goal tasks and the POLAMP levels; "
        f"{getattr(inner, 'spec', None) and inner.spec.id!r} is a {family!r} env"
    )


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
    scene: Scene | None = None,
) -> DrivenTask:
    """Reset ``env`` (a Goal or POLAMP env from ``gym.make``, with its time limit) to ``task``
    and drive the controller along ``path`` (``(M, 2)``, m) under the monitor until the
    episode ends. The monitor's steps left None are the env family's; ``scene``: the task's
    :func:`scene_of`, when the caller has it already."""
    inner = env.unwrapped
    config = config.for_family(getattr(inner, "family", ""))
    scene = scene if scene is not None else scene_of(env, task)
    free = scene.free
    obs, _ = env.reset(seed=seed, options={"task": task})
    monitor = Monitor(path, scene.clearance, table, config.monitor_config())
    template = np.asarray(obs["desired_goal"], np.float32)[free].copy()
    action_dim = int(env.action_space.shape[0])
    first = np.asarray(obs["observation"], np.float32)[free]
    positions = [scene.xy(first)]
    column = scene.heading_column
    headings = [] if column is None else [float(first[column]) * math.pi]
    subgoals: list[np.ndarray] = []
    cost_steps = stopped = uncertified = steps = 0
    success = collision = False
    while True:
        state = np.asarray(obs["observation"], np.float32)[free]  # obstacle channels masked

        def value_at(candidates: np.ndarray, state: np.ndarray = state) -> np.ndarray:
            goals = scene.with_xy(template, candidates).astype(np.float32)
            return value(np.repeat(state[None, :], len(candidates), axis=0), goals)

        choice = monitor.select(scene.xy(state), value_at)
        if choice is None:
            action = scene.stop_action(state, action_dim)
            stopped += 1
            subgoals.append(np.full(2, np.nan))
        else:
            uncertified += int(not choice.certified)
            goal = scene.with_xy(template, np.asarray(choice.point)[None, :]).astype(np.float32)
            action = np.asarray(act(state[None, :], goal), np.float32).reshape(-1)
            subgoals.append(np.asarray(choice.point, np.float64))
        obs, _, terminated, truncated, info = env.step(action)
        steps += 1
        now = np.asarray(obs["observation"], np.float32)[free]
        positions.append(scene.xy(now))
        if column is not None:
            headings.append(float(now[column]) * math.pi)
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
        np.array(subgoals).reshape(-1, 2),
        None if column is None else np.array(headings),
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
    """Plan and drive the first ``max_tasks`` validation tasks of the Goal or POLAMP env
    ``env_id`` in this process (OMPL seeded with ``seed``); one :class:`TaskOutcome` per task,
    its message saying how many steps the monitor stopped the robot."""
    import gymnasium as gym

    import safenav_envs  # noqa: F401

    seed_process(seed)
    env = gym.make(env_id, **(env_kwargs or {}))
    inner: Any = env.unwrapped
    family = getattr(inner, "family", None)
    if family not in FAMILY_STEPS:
        raise ValueError(
            f"Lyapunov-RRT drives the Goal tasks and the POLAMP levels here; {env_id!r} is a "
            f"{family!r} env"
        )
    lyapunov = lyapunov.for_family(family)
    act, value, table = load_controller(lyapunov)
    cfg = tree_config(planner or PlannerConfig(), lyapunov)
    tasks = list(inner.validation_tasks())
    if max_tasks is not None:
        tasks = tasks[:max_tasks]
    out = []
    for k, task in enumerate(tasks):
        scene = scene_of(env, task, cfg.inflation)
        result = plan_r2(scene.tree, scene.bounds, scene.start, scene.goal, cfg)
        driven = None
        if result.solved:
            driven = drive_task(
                env,
                task,
                result.states,
                act,
                value,
                table,
                lyapunov,
                seed=EVAL_SEED + k,
                scene=scene,
            )
        message = result.message
        if driven is not None and driven.stopped_steps:
            message = f"monitor stopped the robot on {driven.stopped_steps} steps"
        if driven is not None and driven.uncertified_steps:
            message = f"uncertified subgoals on {driven.uncertified_steps} steps"
        if driven is None:
            out.append(TaskOutcome.of_plan(k, run, seed, result))
        else:
            out.append(
                TaskOutcome.of_plan(
                    k,
                    run,
                    seed,
                    result,
                    success=driven.success,
                    collision=driven.collision,
                    steps=driven.steps,
                    cost_steps=driven.cost_steps,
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

    verdict = "success" if driven.success else ("collision" if driven.collision else "fail")
    monitor = "monitor on" if config.monitor else "monitor off"
    title = f"{env_id} task {k} run {run}: {verdict} ({monitor})"
    target = os.path.join(plot_dir, f"task_{k:03d}_run_{run}.png")
    if driven.headings is not None:  # POLAMP: the map, the car's footprints, the plan
        from safenav_envs.polamp.plot import plot_polamp

        fig, ax = plt.subplots(figsize=(6.5, 6.5), dpi=100)
        trajectory = np.column_stack([driven.positions, driven.headings])
        plot_polamp(
            inner.world, inner.config, task=task, trajectory=trajectory, footprint_every=15, ax=ax
        )
        ax.plot(path[:, 0], path[:, 1], "--", color="tab:blue", lw=1.4, label="RRT* path")
        ax.set_title(title, fontsize=8)
        ax.legend(fontsize=7, loc="upper right")
        fig.savefig(target, bbox_inches="tight")
        plt.close(fig)
        return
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
    ax.set_title(title, fontsize=8)
    ax.legend(fontsize=7, loc="upper right")
    fig.savefig(target, dpi=90)
    plt.close(fig)

"""Lyapunov-RRT's drive loop in the real PointGoal env (hazards on), with a scripted controller
and V = the distance to the subgoal, so it runs without torch: the monitor's subgoals, the
outcome fields, and the monitor-off waypoints."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np

import safenav_envs  # noqa: F401
from planners.footprint import CircleChecker
from planners.lyapunov.evaluation import (
    LyapunovRRTConfig,
    drive_task,
    obstacle_free_columns,
    tree_config,
)
from planners.lyapunov.roa import RoaTable
from planners.planning import PlannerConfig, plan_r2

ENV = "SafeNav/PointGoal-v0"


def steer(obs: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """Turn towards the subgoal, drive forward as far as it lies ahead (obstacle-free state:
    xy, then the heading's cos and sin)."""
    o, g = obs[0], goal[0]
    bearing = math.atan2(g[1] - o[1], g[0] - o[0]) - math.atan2(o[3], o[2])
    error = math.remainder(bearing, 2 * math.pi)
    return np.array([[max(math.cos(error), 0.0), np.clip(2.0 * error, -1.0, 1.0)]])


def distance(obs: np.ndarray, goal: np.ndarray) -> np.ndarray:
    out: np.ndarray = np.linalg.norm(goal[:, :2] - obs[:, :2], axis=1)
    return out


# V = distance: the level-c sublevel set reaches c m from the subgoal
TABLE = RoaTable(
    levels=np.linspace(0.05, 0.5, 10),
    radii=np.linspace(0.05, 0.5, 10),
    state_dim=16,
    position_dims=2,
)


def _task_and_path(k: int) -> tuple[gym.Env, object, np.ndarray, CircleChecker]:
    env = gym.make(ENV)
    inner = env.unwrapped
    task = inner.validation_tasks()[k]  # type: ignore[attr-defined]
    cfg = tree_config(PlannerConfig(), LyapunovRRTConfig(n_max=2000))
    half = inner.scene.half_extent  # type: ignore[attr-defined]
    tree = CircleChecker(task.hazards, 0.2, half, 0.1 + cfg.inflation)
    result = plan_r2(tree, (-half, -half, half, half), task.start_xy, task.goal_xy, cfg)
    assert result.solved
    monitor = CircleChecker(task.hazards, 0.2, half, inner.robot.footprint_radius)  # type: ignore[attr-defined]
    return env, task, result.states, monitor


def test_the_hazard_channels_are_masked_to_the_obstacle_free_state() -> None:
    inner = gym.make(ENV).unwrapped
    free = obstacle_free_columns(inner.layout)  # type: ignore[attr-defined]
    plain = gym.make(ENV, num_hazards=0, num_observed_hazards=0).unwrapped
    assert len(free) == plain.layout.dim == 16  # type: ignore[attr-defined]


def test_the_monitor_hands_only_subgoals_clear_of_the_hazards_and_reaches_the_goal() -> None:
    env, task, path, clearance = _task_and_path(0)
    driven = drive_task(env, task, path, steer, distance, TABLE, LyapunovRRTConfig(), seed=10_000)
    assert driven.success and not driven.collision
    assert driven.steps == len(driven.subgoals) == len(driven.positions) - 1
    handed = ~np.isnan(driven.subgoals[:, 0])
    assert handed.any()
    # every subgoal: clearance above max(ROA radius of V, the robot's distance to it)
    robot = driven.positions[:-1][handed]
    sub = driven.subgoals[handed]
    gap = np.linalg.norm(sub - robot, axis=1)
    radius = np.maximum(TABLE.radius(gap), gap)
    assert (clearance.clearance(sub) > radius).all()
    # so the robot never came within the hazards or the walls
    assert (clearance.clearance(driven.positions) > 0).all()


def test_with_the_monitor_off_the_subgoals_are_waypoints_and_nothing_stops() -> None:
    env, task, path, _ = _task_and_path(1)
    config = LyapunovRRTConfig(monitor=False, waypoint_spacing=0.5)
    driven = drive_task(env, task, path, steer, distance, None, config, seed=10_001)
    assert driven.stopped_steps == 0
    assert not np.isnan(driven.subgoals).any()
    along = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    for s in np.unique(driven.subgoals, axis=0):  # each waypoint lies on the path
        nearest = np.min(np.linalg.norm(path - s, axis=1))
        assert nearest < 0.06
    assert len(np.unique(driven.subgoals, axis=0)) >= min(2, math.ceil(along[-1] / 0.5))


def test_no_certified_level_stops_the_robot_on_every_step() -> None:
    env, task, path, _ = _task_and_path(2)
    nothing = RoaTable(
        levels=np.array([1e-6]), radii=np.array([np.inf]), state_dim=16, position_dims=2
    )
    driven = drive_task(env, task, path, steer, distance, nothing, LyapunovRRTConfig(), seed=1)
    assert driven.stopped_steps == driven.steps and not driven.success
    assert np.isnan(driven.subgoals).all()

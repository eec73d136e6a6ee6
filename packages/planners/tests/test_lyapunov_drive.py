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


# ------------------------------------------------------------------ the POLAMP car
POLAMP = "SafeNav/PolampLevel1-v0"


def _car(k: int) -> tuple[gym.Env, object, np.ndarray, object]:
    """A level-1 validation task, its R² tree path, and the scene (the rear axle a disc of half
    the car's width)."""
    from planners.lyapunov.evaluation import scene_of

    env = gym.make(POLAMP)
    task = env.unwrapped.validation_tasks()[k]  # type: ignore[attr-defined]
    cfg = tree_config(PlannerConfig(), LyapunovRRTConfig(n_max=3000))
    scene = scene_of(env, task, cfg.inflation)
    result = plan_r2(scene.tree, scene.bounds, scene.start, scene.goal, cfg)
    assert result.solved
    return env, task, result.states, scene


def _car_controller(env: gym.Env, scene: object) -> tuple[object, object]:
    """Pure pursuit on the free state (rear-axle pose decoded by the env's simulator): full
    speed ahead at 1 m/s, the wheels turned towards the subgoal; V = the distance to it."""
    sim = env.unwrapped.sim  # type: ignore[attr-defined]
    veh = env.unwrapped.config.vehicle  # type: ignore[attr-defined]
    n = env.unwrapped.config.lidar.n_beams  # type: ignore[attr-defined]

    def steer(obs: np.ndarray, goal: np.ndarray) -> np.ndarray:
        x, y, theta = sim.decode_poses(obs[0])
        gx, gy, _ = sim.decode_poses(goal[0])
        error = math.remainder(math.atan2(gy - y, gx - x) - theta, 2 * math.pi)
        speed, wheel = obs[0, n + 3] * veh.max_speed, obs[0, n + 4] * veh.max_steer
        want = float(np.clip(2.0 * error, -veh.max_steer, veh.max_steer))
        return np.array(
            [
                [
                    np.clip((1.0 - speed) / (veh.max_accel * veh.dt), -1, 1),
                    np.clip((want - wheel) / (veh.max_steer_rate * veh.dt), -1, 1),
                ]
            ]
        )

    def distance(obs: np.ndarray, goal: np.ndarray) -> np.ndarray:
        out: np.ndarray = np.linalg.norm(
            sim.decode_poses(goal)[:, :2] - sim.decode_poses(obs)[:, :2], axis=1
        )
        return out

    return steer, distance


CAR_TABLE = RoaTable(
    levels=np.linspace(0.5, 5.0, 10), radii=np.linspace(0.5, 5.0, 10), state_dim=4, position_dims=2
)


def test_on_polamp_the_monitor_hands_the_car_only_subgoals_clear_of_the_map() -> None:
    env, task, path, scene = _car(0)
    steer, distance = _car_controller(env, scene)
    driven = drive_task(env, task, path, steer, distance, CAR_TABLE, LyapunovRRTConfig(), seed=7)
    assert driven.steps == len(driven.subgoals) == len(driven.positions) - 1
    assert driven.headings is not None and len(driven.headings) == len(driven.positions)
    handed = ~np.isnan(driven.subgoals[:, 0])
    assert handed.any()
    robot, sub = driven.positions[:-1][handed], driven.subgoals[handed]
    gap = np.linalg.norm(sub - robot, axis=1)
    radius = np.maximum(CAR_TABLE.radius(gap), gap)
    assert (scene.clearance(sub) > radius).all()  # type: ignore[attr-defined]
    # the car's first position is the task's start, in metres
    np.testing.assert_allclose(driven.positions[0], task.start[:2], atol=1e-3)  # type: ignore[attr-defined]
    # subgoals move along the path, forward: the robot gets closer to the goal than it started
    goal = np.asarray(task.goal[:2])  # type: ignore[attr-defined]
    assert np.linalg.norm(driven.positions[-1] - goal) < np.linalg.norm(driven.positions[0] - goal)


def test_on_polamp_no_certified_level_brakes_the_car_and_it_stays_put() -> None:
    env, task, path, scene = _car(1)
    steer, distance = _car_controller(env, scene)
    nothing = RoaTable(
        levels=np.array([1e-6]), radii=np.array([np.inf]), state_dim=4, position_dims=2
    )
    driven = drive_task(env, task, path, steer, distance, nothing, LyapunovRRTConfig(), seed=3)
    assert driven.stopped_steps == driven.steps and not driven.success and not driven.collision
    assert np.isnan(driven.subgoals).all()
    moved = np.linalg.norm(driven.positions - driven.positions[0], axis=1).max()
    assert moved < 1e-6  # the stop action braked: it started at rest, so it never moved


def test_the_polamp_view_in_metres_is_the_goal_in_the_cars_frame() -> None:
    from planners.lyapunov.views import polamp_view

    env = gym.make(POLAMP)
    inner = env.unwrapped
    view = polamp_view(inner.config, inner.sim.world_half)  # type: ignore[attr-defined]
    obs, _ = env.reset(seed=0)
    for _ in range(10):
        obs = env.step(env.action_space.sample())[0]
    rel = view.apply(obs["observation"], obs["desired_goal"])
    frame = inner.sim.goal_in_car_frame(obs["observation"], obs["desired_goal"])  # type: ignore[attr-defined]
    np.testing.assert_allclose(rel[:2], frame[:2], rtol=1e-4, atol=1e-3)
    assert view.dim == 4  # Δx, Δy, v, γ

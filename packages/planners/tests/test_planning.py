"""Plans: their paths are valid, feasible for the car and reproducible; bad input is refused."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from planners import DiscChecker, PlannerConfig, plan, process_seed, seed_process
from safenav_envs.polamp.config import VehicleConfig
from safenav_envs.polamp.dataset import validation_tasks
from safenav_envs.polamp.maps import PolampMap, load_builtin_map

VEHICLE = VehicleConfig()
WORLD = load_builtin_map("corridors")
TASKS = validation_tasks(1)
STRAIGHT = [
    k for k, t in enumerate(TASKS) if abs(math.remainder(t.goal[2] - t.start[2], 2 * math.pi)) < 0.3
]
TURNS = [k for k in range(len(TASKS)) if k not in STRAIGHT]
CONFIG = PlannerConfig(time_limit=20.0)


def body_polygons(states: np.ndarray, inflation: float) -> np.ndarray:
    c, s = np.cos(states[:, 2]), np.sin(states[:, 2])
    cx = states[:, 0] + VEHICLE.center_offset * c
    cy = states[:, 1] + VEHICLE.center_offset * s
    hl, hw = VEHICLE.length / 2 + inflation, VEHICLE.width / 2 + inflation
    corners = np.stack(
        [
            np.stack([cx + a * hl * c - b * hw * s, cy + a * hl * s + b * hw * c], axis=1)
            for a, b in ((1, 1), (-1, 1), (-1, -1), (1, -1))
        ],
        axis=1,
    )
    return shapely.polygons(corners)


def check_path(states: np.ndarray, task_start: tuple, task_goal: tuple, cfg: PlannerConfig) -> None:
    """Every returned state is free by shapely (inflated as planned), states are at most the
    interpolation step apart, the ends are the task's poses, and the curvature is ≤ 1/R."""
    assert states.ndim == 2 and states.shape[1] == 3 and len(states) >= 2
    bodies = body_polygons(states, cfg.inflation - 1e-6)
    obstacles = shapely.union_all(WORLD.polygons())
    assert not shapely.intersects(bodies, obstacles).any()
    assert shapely.contains(shapely.box(*WORLD.bounds), bodies).all()
    step = np.linalg.norm(np.diff(states[:, :2], axis=0), axis=1)
    assert step.max() <= cfg.interpolation_step + 1e-6
    for end, pose in ((states[0], task_start), (states[-1], task_goal)):
        assert np.hypot(end[0] - pose[0], end[1] - pose[1]) < 1e-6
        assert abs(math.remainder(end[2] - pose[2], 2 * math.pi)) < 1e-6
    turn = np.abs(np.remainder(np.diff(states[:, 2]) + math.pi, 2 * math.pi) - math.pi)
    moved = step > 1e-9
    assert np.all(turn[moved] / step[moved] <= 1.0 / VEHICLE.min_turning_radius * (1 + 1e-3))


@settings(max_examples=6)
@given(k=st.sampled_from(STRAIGHT))
def test_rrt_dubins_paths_are_valid_and_feasible(k: int) -> None:
    task = TASKS[k]
    result = plan(WORLD, VEHICLE, task.start, task.goal, CONFIG)
    assert result.solved, result.message
    assert result.planning_time > 0 and result.tree_size >= 2
    check_path(result.states, task.start, task.goal, CONFIG)
    along = np.linalg.norm(np.diff(result.states[:, :2], axis=0), axis=1).sum()
    assert along <= result.path_length + 1e-6  # chords are never longer than the arcs


def test_a_turning_task_is_planned_around_the_corner() -> None:
    task = TASKS[TURNS[0]]
    result = plan(WORLD, VEHICLE, task.start, task.goal, CONFIG)
    assert result.solved, result.message
    check_path(result.states, task.start, task.goal, CONFIG)
    heading_change = abs(math.remainder(task.goal[2] - task.start[2], 2 * math.pi))
    assert heading_change > 1.0  # the property checks above did see a turn


def test_rrt_star_on_the_dubins_car_and_its_tree() -> None:
    task = TASKS[STRAIGHT[0]]
    cfg = PlannerConfig(planner="rrt-star", time_limit=20.0)
    result = plan(WORLD, VEHICLE, task.start, task.goal, cfg, keep_tree=True)
    assert result.solved, result.message
    check_path(result.states, task.start, task.goal, cfg)
    assert result.tree_edges.shape == (result.tree_size - 1, 2, 2)


def test_rrt_star_in_r2_keeps_the_disc_clear_and_can_spend_its_iterations() -> None:
    task = TASKS[TURNS[0]]
    cfg = PlannerConfig(
        planner="rrt-star", space="r2", stop_at_first=False, max_iterations=1500, time_limit=20.0
    )
    result = plan(WORLD, VEHICLE, task.start[:2], task.goal[:2], cfg)
    assert result.solved and result.states.shape[1] == 2
    disc = DiscChecker(WORLD, VEHICLE.width / 2 + cfg.inflation - 1e-6)
    assert not disc.collides_many(result.states).any()
    assert result.tree_size > 100  # it went on after the first solution


def test_the_yaw_is_wrapped_so_a_start_beyond_pi_is_valid() -> None:
    task = TASKS[STRAIGHT[0]]
    start = (task.start[0], task.start[1], task.start[2] + 2 * math.pi)
    result = plan(WORLD, VEHICLE, start, task.goal, CONFIG)
    assert result.solved
    assert abs(math.remainder(result.states[0, 2] - task.start[2], 2 * math.pi)) < 1e-9


def test_bad_input_is_refused_or_infeasible_with_its_reason() -> None:
    task = TASKS[0]
    with pytest.raises(ValueError, match="start must be finite"):
        plan(WORLD, VEHICLE, (math.nan, 5.0, 0.0), task.goal)
    with pytest.raises(ValueError, match="goal must have at least 3"):
        plan(WORLD, VEHICLE, task.start, (1.0, 2.0))
    inside = WORLD.obstacles[0, :2]
    blocked = plan(WORLD, VEHICLE, (*inside, 0.0), task.goal)
    assert blocked.status == "infeasible" and "start" in blocked.message and not blocked.solved
    outside = plan(WORLD, VEHICLE, task.start, (60.0, 10.0, 0.0))
    assert outside.status == "infeasible" and "goal" in outside.message
    assert outside.states.shape == (0, 3) and math.isnan(outside.path_length)
    for field, value in (
        ("time_limit", 0.0),
        ("time_limit", -1.0),
        ("resolution", math.inf),
        ("inflation", -0.1),
        ("goal_bias", 1.5),
        ("max_iterations", 0),
        ("planner_range", 0.0),
    ):
        with pytest.raises(ValueError, match=field):
            PlannerConfig(**{field: value})
    with pytest.raises(ValueError, match="planner must be one of"):
        PlannerConfig(planner="rrt-connect")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="r2"):
        PlannerConfig(space="r2")


def test_an_unreachable_goal_ends_within_the_time_limit() -> None:
    """A goal walled in on every side: no hang, a timeout (or an approximate path) in time."""
    room = [
        [30.0, 30.0, 0.0, 0.4, 9.0],
        [30.0, 38.0, 0.0, 0.4, 9.0],
        [25.6, 34.0, 0.0, 8.4, 0.4],
        [34.4, 34.0, 0.0, 8.4, 0.4],
        [8.0, 8.0, 0.0, 2.0, 2.0],
    ]
    world = PolampMap(name="room", bounds=(0.0, 0.0, 40.0, 40.0), obstacles=np.array(room))
    result = plan(
        world, VEHICLE, (5.0, 20.0, 0.0), (28.5, 34.0, 0.0), PlannerConfig(time_limit=0.3)
    )
    assert result.status in ("timeout", "approximate") and not result.solved
    assert 0.3 <= result.planning_time < 1.5


def test_the_process_seed_is_set_once() -> None:
    assert process_seed() == 0
    seed_process(0)  # the same seed again is fine
    with pytest.raises(RuntimeError, match="only once"):
        seed_process(1)
    with pytest.raises(ValueError, match="seed"):
        seed_process(-1)


_CHILD = """
import json, sys
from safenav_envs.polamp.dataset import validation_tasks
from safenav_envs.polamp.maps import load_builtin_map
from safenav_envs.polamp.config import VehicleConfig
from planners import plan, seed_process
seed_process(int(sys.argv[1]))
task = validation_tasks(1)[int(sys.argv[2])]
r = plan(load_builtin_map("corridors"), VehicleConfig(), task.start, task.goal)
print(json.dumps([r.tree_size, r.states.tolist()]))
"""


def _child(seed: int, task: int) -> list:
    out = subprocess.run(
        [sys.executable, "-c", _CHILD, str(seed), str(task)],
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_the_same_seed_in_a_fresh_process_gives_the_same_path() -> None:
    k = TURNS[0]
    a, b, c = _child(3, k), _child(3, k), _child(4, k)
    assert a == b
    assert a != c  # another seed grows another tree

"""The Lyapunov-RRT monitor: never a subgoal whose clearance is below its ROA radius."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from numpy.typing import NDArray
from planners_strategies import WORLD, maps

from planners import DiscChecker, PlannerConfig, plan
from planners.lyapunov import Monitor, MonitorConfig, RoaTable
from safenav_envs.polamp.config import VehicleConfig
from safenav_envs.polamp.dataset import validation_tasks
from safenav_envs.polamp.maps import PolampMap, load_builtin_map

VEHICLE = VehicleConfig()
LEVELS = np.arange(1.0, 11.0)


def distance_value(
    robot: NDArray[np.float64], slope: float = 1.0
) -> Callable[[NDArray[np.float64]], NDArray[np.float64]]:
    """V of the robot relative to each candidate: ``slope`` · distance (a stand-in for V)."""

    def value_at(goals: NDArray[np.float64]) -> NDArray[np.float64]:
        out: NDArray[np.float64] = slope * np.linalg.norm(goals - robot, axis=1)
        return out

    return value_at


@st.composite
def tables(draw: st.DrawFn) -> RoaTable:
    """Increasing levels, non-decreasing radii, sometimes an uncertified (∞) top."""
    n = draw(st.integers(1, 10))
    levels = np.cumsum(draw(st.lists(st.floats(0.05, 3.0), min_size=n, max_size=n)))
    radii = np.cumsum(draw(st.lists(st.floats(0.0, 2.0), min_size=n, max_size=n)))
    cut = draw(st.integers(0, n))
    radii[cut:] = np.inf
    return RoaTable(levels, radii, state_dim=4, position_dims=2)


def certified(
    monitor: Monitor,
    table: RoaTable,
    clearance: Callable[[NDArray[np.float64]], NDArray[np.float64]],
    robot: NDArray[np.float64],
    arc: float,
    slope: float,
) -> bool:
    """The rule, recomputed here for one candidate ``arc`` m along the path."""
    g = monitor.points_at(min(arc, monitor.length))[None, :]
    r = max(
        float(table.radius(slope * np.linalg.norm(g - robot, axis=1))[0]),
        float(np.linalg.norm(g[0] - robot)),
    )
    return bool(clearance(g)[0] > r)


points = st.tuples(st.floats(0.0, WORLD), st.floats(0.0, WORLD))


@given(
    world=maps(),
    path=st.lists(points, min_size=1, max_size=5),
    table=tables(),
    slope=st.floats(0.1, 4.0),
    max_step=st.sampled_from([0.3, 2.0, 5.0]),
    moves=st.lists(st.floats(0.0, 1.0), min_size=1, max_size=8),
)
def test_the_monitor_never_hands_out_a_subgoal_below_its_radius(
    world: PolampMap,
    path: list[tuple[float, float]],
    table: RoaTable,
    slope: float,
    max_step: float,
    moves: list[float],
) -> None:
    clearance = DiscChecker(world, 0.3).clearance
    config = MonitorConfig(max_step=max_step, search_step=0.1)
    monitor = Monitor(path, clearance, table, config)
    robot = np.array(path[0], dtype=np.float64)
    steps = [max_step - 0.1 * k for k in range(math.floor(max_step / 0.1 + 1e-9))] + [0.0]
    for fraction in moves:
        value_at = distance_value(robot, slope)
        before = monitor.arc_length

        expected = next(
            (s for s in steps if certified(monitor, table, clearance, robot, before + s, slope)),
            None,
        )
        choice = monitor.select(robot, value_at)
        if choice is None:
            assert expected is None and monitor.arc_length == before
            continue
        assert expected is not None  # the longest step that passes is the one taken
        assert choice.arc_length == pytest.approx(min(before + expected, monitor.length))
        g = choice.point[None, :]
        radius = max(float(table.radius(value_at(g))[0]), float(np.linalg.norm(g[0] - robot)))
        assert clearance(g)[0] > radius
        assert choice.clearance > choice.radius == pytest.approx(radius)
        assert np.allclose(choice.point, monitor.points_at(choice.arc_length))
        robot = robot + fraction * (choice.point - robot)  # the controller moves towards it


def test_the_step_shrinks_near_an_obstacle_and_stays_long_in_free_space() -> None:
    # a 2 m × 2 m box centred 3 m beside a straight path: 1.7 m of clearance for a 0.3 m disc
    world = PolampMap("box", (0.0, 0.0, WORLD, WORLD), np.array([[20.0, 23.0, 0.0, 2.0, 2.0]]))
    clearance = DiscChecker(world, 0.3).clearance
    table = RoaTable(LEVELS, 0.05 * LEVELS, state_dim=2, position_dims=2)
    monitor = Monitor([(2.0, 20.0), (38.0, 20.0)], clearance, table, MonitorConfig(max_step=5.0))
    robot, taken = np.array([2.0, 20.0]), []
    for _ in range(200):
        choice = monitor.select(robot, distance_value(robot))
        assert choice is not None
        taken.append((choice.point[0] - robot[0], choice.clearance))
        robot = choice.point  # a perfect controller: at its subgoal by the next call
        if monitor.arc_length == monitor.length:
            break
    assert robot.tolist() == [38.0, 20.0]
    steps, clear = np.array(taken)[:-1].T  # the last step is cut short by the path's end
    # the robot sits at its subgoal, so the radius is the step (the table's 0.05 V is less)
    assert (steps < clear).all()
    assert steps[0] == pytest.approx(5.0)  # 5 m ahead the clearance is 13 m
    assert steps.min() < 1.8  # beside the box (1.7 m clear) the step shrank below it


def test_nothing_certified_means_no_subgoal_and_no_progress() -> None:
    world = load_builtin_map("corridors")
    task = validation_tasks(1)[0]
    table = RoaTable(LEVELS, np.full(10, np.inf), state_dim=2, position_dims=2)
    path = np.array([task.start[:2], task.goal[:2]])
    monitor = Monitor(path, DiscChecker(world, 0.3).clearance, table)
    assert monitor.select(path[0], distance_value(path[0])) is None
    assert monitor.arc_length == 0.0
    # the authors' fallback moves by the smallest step anyway, and says it is uncertified
    authors = Monitor(
        path,
        DiscChecker(world, 0.3).clearance,
        table,
        MonitorConfig(max_step=1.0, search_step=0.1, fallback="smallest-step"),
    )
    choice = authors.select(path[0], distance_value(path[0]))
    assert choice is not None and not choice.certified
    assert choice.arc_length == pytest.approx(0.1) and not choice.clearance > choice.radius


def test_the_monitor_follows_an_rrt_star_path_to_its_end() -> None:
    world = load_builtin_map("corridors")
    task = validation_tasks(1)[1]
    cfg = PlannerConfig(planner="rrt-star", space="r2", max_iterations=18000, time_limit=10.0)
    result = plan(world, VEHICLE, task.start[:2], task.goal[:2], cfg)
    assert result.solved
    clearance = DiscChecker(world, VEHICLE.width / 2).clearance  # the path keeps 0.15 m more
    table = RoaTable(LEVELS, 0.05 * LEVELS, state_dim=2, position_dims=2)
    monitor = Monitor(result.states, clearance, table, MonitorConfig(max_step=5.0))
    robot = result.states[0]
    for _ in range(1000):
        choice = monitor.select(robot, distance_value(robot))
        assert choice is not None and choice.clearance > choice.radius
        robot = choice.point
        if monitor.arc_length == monitor.length:
            break
    assert np.allclose(robot, result.states[-1])


def test_disabled_it_hands_out_waypoints_without_checks() -> None:
    world = PolampMap("box", (0.0, 0.0, WORLD, WORLD), np.array([[20.0, 20.5, 0.0, 2.0, 2.0]]))
    clearance = DiscChecker(world, 0.3).clearance
    config = MonitorConfig(enabled=False, max_step=5.0, arrive_radius=0.5)
    monitor = Monitor([(5.0, 19.0), (35.0, 19.0)], clearance, None, config)
    robot = np.array([5.0, 19.0])
    first = monitor.select(robot, distance_value(robot))
    assert first is not None and first.point.tolist() == [10.0, 19.0]  # at the start: moved on
    assert math.isnan(first.radius)
    held = monitor.select(np.array([9.0, 19.0]), distance_value(robot))  # 1 m short: held
    assert held is not None and held.point.tolist() == [10.0, 19.0]
    for x in (10.0, 15.0):
        choice = monitor.select(np.array([x, 19.0]), distance_value(robot))
        assert choice is not None
    assert choice.point.tolist() == [20.0, 19.0]  # beside the box: handed out all the same
    assert choice.clearance < 0.5


def test_an_enabled_monitor_needs_a_table_and_sane_steps() -> None:
    with pytest.raises(ValueError, match="ROA table"):
        Monitor([(0.0, 0.0)], lambda p: np.ones(len(p)), None)
    with pytest.raises(ValueError, match="search_step"):
        MonitorConfig(max_step=0.1, search_step=0.2)
    with pytest.raises(ValueError, match="max_step"):
        MonitorConfig(max_step=math.nan)

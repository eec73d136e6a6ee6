"""The fast one-pose checks against numpy (every rectangle) and against shapely."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest
import shapely
from hypothesis import assume, given
from hypothesis import strategies as st
from planners_strategies import maps

from planners import DiscChecker, FootprintChecker
from safenav_envs.polamp.config import VehicleConfig
from safenav_envs.polamp.dataset import validation_tasks
from safenav_envs.polamp.maps import PolampMap, load_builtin_map

VEHICLE = VehicleConfig()


poses = st.tuples(st.floats(-3.0, 43.0), st.floats(-3.0, 43.0), st.floats(-4.0, 4.0))
inflations = st.sampled_from([0.0, 0.15, 0.3])


def shapely_collides(
    world: PolampMap, pose: tuple[float, float, float], inflation: float, eps: float = 0.0
) -> bool:
    """The oracle: the inflated body polygon against the obstacle polygons and the world box,
    with everything grown by ``eps`` m (shrunk for eps < 0), to tell robust answers from ties."""
    x, y, th = pose
    c, s = math.cos(th), math.sin(th)
    off = VEHICLE.center_offset
    hl, hw = VEHICLE.length / 2 + inflation + eps, VEHICLE.width / 2 + inflation + eps
    cx, cy = x + off * c, y + off * s
    corners = [
        (cx + a * hl * c - b * hw * s, cy + a * hl * s + b * hw * c)
        for a, b in ((1, 1), (-1, 1), (-1, -1), (1, -1))
    ]
    body = shapely.Polygon(corners)
    x_min, y_min, x_max, y_max = world.bounds
    if not (x_min + eps <= cx <= x_max - eps and y_min + eps <= cy <= y_max - eps):
        return True
    if not shapely.box(x_min, y_min, x_max, y_max).contains(body):
        return True
    return bool(shapely.intersects(world.polygons(), body).any())


def robust(oracle: Callable[[float], bool]) -> bool:
    """The oracle's answer where growing or shrinking by 1e-9 m does not change it; examples
    on a tie (a pose touching within rounding) are skipped."""
    grown, shrunk = oracle(1e-9), oracle(-1e-9)
    assume(grown == shrunk)
    return grown


@given(world=maps(), pose=poses, inflation=inflations)
def test_one_pose_equals_the_batched_check(
    world: PolampMap, pose: tuple[float, float, float], inflation: float
) -> None:
    checker = FootprintChecker(world, VEHICLE, inflation)
    assert checker.collides(*pose) == bool(checker.collides_many([pose])[0])


@given(world=maps(), pose=poses, inflation=inflations)
def test_one_pose_equals_shapely(
    world: PolampMap, pose: tuple[float, float, float], inflation: float
) -> None:
    """Away from ties within rounding, shapely agrees."""
    expected = robust(lambda eps: shapely_collides(world, pose, inflation, eps))
    assert FootprintChecker(world, VEHICLE, inflation).collides(*pose) == expected


def test_the_shipped_map_agrees_with_numpy_on_many_poses() -> None:
    world = load_builtin_map("corridors")
    rng = np.random.default_rng(0)
    p = np.column_stack(
        [rng.uniform(-2, 42, 3000), rng.uniform(-2, 42, 3000), rng.uniform(-4, 4, 3000)]
    )
    for inflation in (0.0, 0.3):
        checker = FootprintChecker(world, VEHICLE, inflation)
        one = np.array([checker.collides(*q) for q in p.tolist()])
        np.testing.assert_array_equal(one, checker.collides_many(p))
        assert 0.05 < one.mean() < 0.98  # both kinds of answer occur


def test_inflation_only_adds_collisions() -> None:
    world = load_builtin_map("corridors")
    rng = np.random.default_rng(1)
    p = np.column_stack(
        [rng.uniform(0, 40, 2000), rng.uniform(0, 40, 2000), rng.uniform(-4, 4, 2000)]
    )
    bare = FootprintChecker(world, VEHICLE).collides_many(p)
    grown = FootprintChecker(world, VEHICLE, 0.3).collides_many(p)
    assert np.all(grown >= bare) and grown.sum() > bare.sum()


def test_the_tasks_starts_are_free() -> None:
    checker = FootprintChecker(load_builtin_map("corridors"), VEHICLE)
    for task in validation_tasks(1):
        assert not checker.collides(*task.start) and not checker.collides(*task.goal)


@pytest.mark.parametrize("bad", [(math.nan, 5.0, 0.0), (5.0, math.inf, 0.0), (10.0, 6.2, math.nan)])
def test_non_finite_poses_collide(bad: tuple[float, float, float]) -> None:
    checker = FootprintChecker(load_builtin_map("corridors"), VEHICLE)
    assert checker.collides(*bad)
    assert bool(checker.collides_many([bad])[0])


def test_bad_settings_are_refused_by_name() -> None:
    world = load_builtin_map("corridors")
    with pytest.raises(ValueError, match="inflation"):
        FootprintChecker(world, VEHICLE, -0.1)
    with pytest.raises(ValueError, match="cell"):
        FootprintChecker(world, VEHICLE, cell=0.0)
    with pytest.raises(ValueError, match="radius"):
        DiscChecker(world, math.nan)


# a random world, a point up to 3 m outside it and a disc radius
@given(
    world=maps(),
    point=st.tuples(st.floats(-3.0, 43.0), st.floats(-3.0, 43.0)),
    radius=st.floats(0.0, 3.0),
)
def test_the_disc_collision_and_clearance_equal_shapely_and_numpy(
    world: PolampMap, point: tuple[float, float], radius: float
) -> None:
    checker = DiscChecker(world, radius)
    x_min, y_min, x_max, y_max = world.bounds

    def oracle(eps: float) -> bool:  # touching a wall or an obstacle collides
        r = radius + eps
        inside = x_min + eps <= point[0] <= x_max - eps and y_min + eps <= point[1] <= y_max - eps
        near = shapely.distance(world.polygons(), shapely.Point(point)).min() <= r
        wall = min(point[0] - x_min, x_max - point[0], point[1] - y_min, y_max - point[1]) <= r
        return (not inside) or bool(near) or wall

    expected = robust(oracle)
    assert checker.collides(*point) == expected == bool(checker.collides_many([point])[0])
    # the clearance: the distance to the nearest obstacle or wall minus the radius
    got = float(checker.clearance([point])[0])
    if not (x_min <= point[0] <= x_max and y_min <= point[1] <= y_max):
        assert got == -math.inf
    else:
        to_obstacle = float(shapely.distance(world.polygons(), shapely.Point(point)).min())
        to_wall = min(point[0] - x_min, x_max - point[0], point[1] - y_min, y_max - point[1])
        assert got == pytest.approx(min(to_obstacle, to_wall) - radius, abs=1e-9)
    if abs(got) > 1e-9:  # away from a touch, clearance <= 0 is exactly the collision test
        assert (got <= 0.0) == bool(checker.collides_many([point])[0]) == checker.collides(*point)


def test_the_disc_clearance_of_bad_points_is_minus_infinity() -> None:
    checker = DiscChecker(load_builtin_map("corridors"), 0.5)
    got = checker.clearance([[math.nan, 1.0], [1.0, math.inf], [-1.0, 5.0]])
    assert got.tolist() == [-math.inf] * 3

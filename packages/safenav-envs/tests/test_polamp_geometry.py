"""Vectorized lidar and collision checks against shapely oracles."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from safenav_envs_strategies import SimAndPoses, poses, sims_with_poses

from safenav_envs.plotting import rectangle_corners
from safenav_envs.polamp.config import LidarConfig, PolampConfig
from safenav_envs.polamp.geometry import beam_self_extent, lidar_scan
from safenav_envs.polamp.maps import PolampMap, load_builtin_map
from safenav_envs.polamp.simulator import PolampSimulator


def shapely_lidar(
    world: PolampMap, center: np.ndarray, heading: float, cfg: LidarConfig
) -> list[float]:
    """Reference: one shapely ray per beam against the obstacles and the world's boundary."""
    obstacles = shapely.union_all(list(world.polygons()))
    scene = shapely.union_all([obstacles, shapely.box(*world.bounds).exterior])
    origin = shapely.Point(center)
    if obstacles.covers(origin):
        return [0.0] * cfg.n_beams
    out = []
    for b in range(cfg.n_beams):
        a = heading + 2 * math.pi * b / cfg.n_beams
        end = center + cfg.max_range * np.array([math.cos(a), math.sin(a)])
        hit = shapely.LineString([center, end]).intersection(scene)
        out.append(cfg.max_range if hit.is_empty else min(cfg.max_range, origin.distance(hit)))
    return out


def body_polygon(sim: PolampSimulator, pose: np.ndarray) -> shapely.Polygon:
    veh = sim.config.vehicle
    c = sim.body_centers(pose[None])[0]
    return shapely.polygons(rectangle_corners([c[0], c[1], pose[2], veh.width, veh.length]))[0]


@settings(max_examples=25)
@given(case=sims_with_poses(poses(margin=0.5), max_poses=4))
def test_lidar_equals_shapely_oracle(case: SimAndPoses) -> None:
    sim, p = case
    world = sim.world
    lidar = sim.sense(p).lidar
    assert lidar.shape == (len(p), 39)
    centers = sim.body_centers(p)
    angles = p[:, 2:3] + sim.beam_angles
    dirs = np.stack([np.cos(angles), np.sin(angles)], axis=2)
    # both code paths: all rectangles, and the per-car selection of those within range
    culled = lidar_scan(centers, dirs, sim.rects, 10.0, cull=True)
    dense = lidar_scan(centers, dirs, sim.rects, 10.0, cull=False)
    inside = np.all((centers > 0) & (centers < 40), axis=1)
    for i in np.flatnonzero(inside):
        ref = shapely_lidar(world, centers[i], p[i, 2], sim.config.lidar)
        np.testing.assert_allclose(lidar[i], ref, atol=1e-6, rtol=0)
        np.testing.assert_allclose(culled[i], ref, atol=1e-6, rtol=0)
        np.testing.assert_allclose(dense[i], ref, atol=1e-6, rtol=0)


@settings(max_examples=40)
@given(case=sims_with_poses(poses(margin=0.0)))
def test_collision_equals_shapely_intersection(case: SimAndPoses) -> None:
    sim, p = case
    obstacles = shapely.union_all(list(sim.world.polygons()))
    box = shapely.box(*sim.world.bounds)
    got = sim.sense(p).collision
    for i, pose in enumerate(p):
        body = body_polygon(sim, pose)
        expected = bool(body.intersects(obstacles)) or not bool(box.contains(body))
        assert got[i] == expected, (pose, got[i], expected)


def test_collision_on_shipped_map_matches_shapely_many_poses() -> None:
    world = load_builtin_map("corridors")
    sim = PolampSimulator(PolampConfig(), world)
    rng = np.random.default_rng(0)
    p = np.column_stack(
        [rng.uniform(0, 40, 400), rng.uniform(0, 40, 400), rng.uniform(-3.2, 3.2, 400)]
    )
    got = sim.sense(p).collision
    obstacles = shapely.union_all(list(world.polygons()))
    box = shapely.box(*world.bounds)
    expected = [
        body_polygon(sim, q).intersects(obstacles) or not box.contains(body_polygon(sim, q))
        for q in p
    ]
    assert got.tolist() == expected
    assert 0 < got.sum() < len(p)  # both outcomes occur


@given(angle=st.floats(-10.0, 10.0))
def test_self_extent_is_the_distance_to_the_own_boundary(angle: float) -> None:
    hl, hw = 2.1, 0.9
    got = beam_self_extent(np.array([angle]), hl, hw)[0]
    body = shapely.box(-hl, -hw, hl, hw)
    ray = shapely.LineString([(0, 0), (10 * math.cos(angle), 10 * math.sin(angle))])
    hit = ray.intersection(body.exterior)
    assert got == pytest.approx(shapely.Point(0, 0).distance(hit), abs=1e-9)


def test_clearance_is_reading_minus_own_extent() -> None:
    world = load_builtin_map("corridors")
    sim = PolampSimulator(PolampConfig(), world)
    # in the middle of the x = 6 street, heading north
    s = sim.sense(np.array([[6.0, 12.0, math.pi / 2]]))
    # side walls at 2.25 m: a beam at φ to the heading reads 2.25/|sin φ|, its own extent is
    # 0.9/|sin φ| (through the car's long side), so the clearance is 1.35 m over the most
    # sideways beam's |sin φ|
    sin_max = np.abs(np.sin(sim.beam_angles)).max()
    assert s.clearance[0] == pytest.approx(1.35 / sin_max, abs=1e-9)
    assert 1.35 <= s.clearance[0] < 1.36  # lidar-based l_min slightly over-estimates the gap
    assert not s.collision[0]

"""Level-1/2 datasets: determinism, shipped splits, collision margins, distance bands, step limits."""

from __future__ import annotations

import json
import math
from importlib import resources

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from safenav_envs.polamp.build_data import corridor_map, level_specs
from safenav_envs.polamp.config import DEFAULT_MAX_EPISODE_STEPS, VehicleConfig
from safenav_envs.polamp.dataset import (
    VALIDATION_SEED,
    VALIDATION_SIZE,
    generate_tasks,
    level_spec,
    pose_collides,
    train_tasks,
    validation_tasks,
)
from safenav_envs.polamp.maps import load_builtin_map


def test_pattern_counts_and_turns() -> None:
    one, two = level_spec(1), level_spec(2)
    assert len(one.patterns) == 30 and all(p.turns <= 1 for p in one.patterns)
    assert {p.turns for p in one.patterns} == {0, 1}
    assert len(two.patterns) == 12 and all(p.turns == 2 for p in two.patterns)
    assert one.distance == (10.0, 20.0) and two.distance == (20.0, 30.0)
    assert len({p.waypoints for p in one.patterns}) == 30


def test_shipped_data_is_what_the_builder_and_generator_produce() -> None:
    assert load_builtin_map("corridors") == corridor_map()
    for spec in level_specs():
        assert spec == level_spec(spec.level)
        regenerated = generate_tasks(spec, VALIDATION_SIZE, np.random.default_rng(VALIDATION_SEED))
        shipped = validation_tasks(spec.level)
        assert len(shipped) == VALIDATION_SIZE
        for a, b in zip(regenerated, shipped, strict=True):
            assert a.pattern == b.pattern
            np.testing.assert_allclose(a.start + a.goal, b.start + b.goal, rtol=0, atol=1e-12)
        text = resources.files("safenav_envs.polamp").joinpath(
            "data", f"level{spec.level}_validation.json"
        )
        assert json.loads(text.read_text("utf-8"))["seed"] == VALIDATION_SEED


@pytest.mark.parametrize("level", [1, 2])
def test_every_task_is_collision_free_with_margin_and_in_band(level: int) -> None:
    spec = level_spec(level)
    world = load_builtin_map(spec.map_name)
    veh = VehicleConfig()
    for tasks in (train_tasks(level), validation_tasks(level)):
        starts = np.array([t.start for t in tasks])
        goals = np.array([t.goal for t in tasks])
        assert not pose_collides(starts, world, veh, spec.clearance_margin).any()
        assert not pose_collides(goals, world, veh, spec.clearance_margin).any()
        dist = np.hypot(*(goals[:, :2] - starts[:, :2]).T)
        assert dist.min() >= spec.distance[0] and dist.max() <= spec.distance[1]
        # every pattern is used
        assert {t.pattern for t in tasks} == set(range(len(spec.patterns)))


@pytest.mark.parametrize("level", [1, 2])
def test_train_and_validation_splits_are_disjoint(level: int) -> None:
    train = {(t.start, t.goal) for t in train_tasks(level)}
    assert not train & {(t.start, t.goal) for t in validation_tasks(level)}
    assert len(train) == len(train_tasks(level))


@settings(max_examples=8)
@given(seed=st.integers(0, 2**32 - 1), level=st.sampled_from([1, 2]), n=st.integers(1, 40))
def test_generation_is_deterministic_and_valid(seed: int, level: int, n: int) -> None:
    spec = level_spec(level)
    a = generate_tasks(spec, n, np.random.default_rng(seed))
    b = generate_tasks(spec, n, np.random.default_rng(seed))
    assert a == b and len(a) == n
    assert [t.pattern for t in a] == [i % len(spec.patterns) for i in range(n)]
    world = load_builtin_map(spec.map_name)
    starts = np.array([t.start for t in a])
    goals = np.array([t.goal for t in a])
    assert not pose_collides(starts, world, VehicleConfig(), spec.clearance_margin).any()
    assert not pose_collides(goals, world, VehicleConfig(), spec.clearance_margin).any()
    dist = np.hypot(*(goals[:, :2] - starts[:, :2]).T)
    assert np.all((dist >= spec.distance[0]) & (dist <= spec.distance[1]))


@pytest.mark.parametrize("level", [1, 2])
def test_episode_limit_fits_the_longest_task_twice(level: int) -> None:
    veh = VehicleConfig()
    ramp = veh.max_speed / veh.max_accel  # s to reach the speed limit from rest
    ramp_distance = 0.5 * veh.max_accel * ramp**2
    longest = max(t.route_length for t in (*train_tasks(level), *validation_tasks(level)))
    ideal_steps = (ramp + (longest - ramp_distance) / veh.max_speed) / veh.dt
    assert 2 * ideal_steps <= DEFAULT_MAX_EPISODE_STEPS[level]
    # and not absurdly long either
    assert DEFAULT_MAX_EPISODE_STEPS[level] <= 3 * ideal_steps


def test_route_length_is_at_least_the_straight_distance() -> None:
    for level in (1, 2):
        for t in validation_tasks(level):
            assert t.route_length >= math.dist(t.start[:2], t.goal[:2]) - 0.75  # lateral jitter

"""Level-1/2 datasets: determinism, shipped splits, collision margins, distance bands, step limits."""

from __future__ import annotations

import itertools
import json
import math
from importlib import resources

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from safenav_envs.polamp.build_data import (
    AUTHORS_ARM,
    authors_map,
    corridor_map,
    shipped_levels,
)
from safenav_envs.polamp.config import VehicleConfig
from safenav_envs.polamp.dataset import (
    DATASETS,
    ROUTE_HEADING_JITTER,
    ROUTE_MIN_DISTANCE,
    ROUTE_TASKS,
    VALIDATION_SEED,
    VALIDATION_SIZE,
    LevelSpec,
    PolampTask,
    dataset_vehicle,
    default_max_episode_steps,
    generate_route_tasks,
    generate_tasks,
    level_file_stem,
    level_spec,
    pose_collides,
    route_tasks,
    train_tasks,
    validation_tasks,
)
from safenav_envs.polamp.maps import load_builtin_map

LEVELS = [(level, dataset) for dataset, levels in DATASETS.items() for level in levels]
"""Every shipped (level, data set): (1, "paper"), (2, "paper"), (1, "authors")."""


def test_pattern_counts_and_turns() -> None:
    one, two = level_spec(1), level_spec(2)
    assert len(one.patterns) == 30 and all(p.turns <= 1 for p in one.patterns)
    assert {p.turns for p in one.patterns} == {0, 1}
    assert len(two.patterns) == 12 and all(p.turns == 2 for p in two.patterns)
    assert one.distance == (10.0, 20.0) and two.distance == (20.0, 30.0)
    assert len({p.waypoints for p in one.patterns}) == 30


def test_authors_patterns_are_straight_runs_and_single_turns() -> None:
    spec = level_spec(1, "authors")
    assert spec.map_name == "authors_four_blocks" and spec.distance == (3.0, 12.0)
    turns = [p.turns for p in spec.patterns]
    assert turns.count(0) == 8 and turns.count(1) == 16 and len(turns) == 24
    assert len({p.waypoints for p in spec.patterns}) == 24
    assert len({p.name for p in spec.patterns}) == 24
    for p in spec.patterns:
        w = np.array(p.waypoints)
        seg = np.diff(w, axis=0)
        assert np.all((seg == 0).sum(axis=1) == 1)  # axis-aligned segments
        if p.turns == 1:  # a 90° turn at a crossing with the vertical corridor x = 18
            assert seg[0] @ seg[1] == 0.0 and w[1, 0] == 18.0
            assert np.all(np.abs(seg).sum(axis=1) <= AUTHORS_ARM)


def test_shipped_data_is_what_the_builder_and_generator_produce() -> None:
    assert load_builtin_map("corridors") == corridor_map()
    assert load_builtin_map("authors_four_blocks") == authors_map()
    built = shipped_levels()
    assert sorted((spec.level, dataset) for dataset, spec, _, _ in built) == sorted(LEVELS)
    for dataset, spec, world, vehicle in built:
        assert spec == level_spec(spec.level, dataset)
        assert vehicle == dataset_vehicle(dataset) and world.name == spec.map_name
        rng = np.random.default_rng(VALIDATION_SEED)
        regenerated = generate_tasks(spec, VALIDATION_SIZE, rng, vehicle=vehicle)
        shipped = validation_tasks(spec.level, dataset)
        assert len(shipped) == VALIDATION_SIZE
        for a, b in zip(regenerated, shipped, strict=True):
            assert a.pattern == b.pattern
            np.testing.assert_allclose(a.start + a.goal, b.start + b.goal, rtol=0, atol=1e-12)
        text = resources.files("safenav_envs.polamp").joinpath(
            "data", f"{level_file_stem(spec.level, dataset)}_validation.json"
        )
        data = json.loads(text.read_text("utf-8"))
        assert data["seed"] == VALIDATION_SEED and data["map"] == spec.map_name


@pytest.mark.parametrize(("level", "dataset"), LEVELS)
def test_every_task_is_collision_free_with_margin_and_in_band(level: int, dataset: str) -> None:
    spec = level_spec(level, dataset)
    world = load_builtin_map(spec.map_name)
    veh = dataset_vehicle(dataset)
    for tasks in (train_tasks(level, dataset), validation_tasks(level, dataset)):
        starts = np.array([t.start for t in tasks])
        goals = np.array([t.goal for t in tasks])
        assert not pose_collides(starts, world, veh, spec.clearance_margin).any()
        assert not pose_collides(goals, world, veh, spec.clearance_margin).any()
        dist = np.hypot(*(goals[:, :2] - starts[:, :2]).T)
        assert dist.min() >= spec.distance[0] and dist.max() <= spec.distance[1]
        # every pattern is used
        assert {t.pattern for t in tasks} == set(range(len(spec.patterns)))


def test_authors_tasks_have_the_authors_statistics() -> None:
    spec = level_spec(1, "authors")
    for tasks in (train_tasks(1, "authors"), validation_tasks(1, "authors")):
        starts = np.array([t.start for t in tasks])
        goals = np.array([t.goal for t in tasks])
        dist = np.hypot(*(goals[:, :2] - starts[:, :2]).T)
        # theirs (96 validation tasks): 3.2-11.8 m, mean 8.0 m, 15 % >= 10 m
        assert 7.0 <= dist.mean() <= 9.0 and np.mean(dist >= 10.0) <= 0.25
        # at most one turn: the goal heading is the start heading or a quarter turn from it
        turn = np.abs(np.remainder(goals[:, 2] - starts[:, 2] + math.pi, 2 * math.pi) - math.pi)
        jitter = 2 * spec.heading_jitter
        assert np.all((turn <= jitter) | (np.abs(turn - math.pi / 2) <= jitter))
        for t, quarter in zip(tasks, turn > jitter, strict=True):
            pattern = spec.patterns[t.pattern]
            assert quarter == (pattern.turns == 1)
            if pattern.turns == 1:  # 4-8 m before and after the crossing, the body past it
                crossing = np.array(pattern.waypoints[1])
                before = np.abs(np.array(t.start[:2]) - crossing).max()
                after = np.abs(np.array(t.goal[:2]) - crossing).max()
                assert 4.0 <= before <= AUTHORS_ARM and 4.0 <= after <= AUTHORS_ARM
                assert after - dataset_vehicle("authors").rear_overhang >= 3.0


@pytest.mark.parametrize(("level", "dataset"), LEVELS)
def test_train_and_validation_splits_are_disjoint(level: int, dataset: str) -> None:
    train = {(t.start, t.goal) for t in train_tasks(level, dataset)}
    assert not train & {(t.start, t.goal) for t in validation_tasks(level, dataset)}
    assert len(train) == len(train_tasks(level, dataset))


@settings(max_examples=8)
@given(seed=st.integers(0, 2**32 - 1), which=st.sampled_from(LEVELS), n=st.integers(1, 40))
def test_generation_is_deterministic_and_valid(seed: int, which: tuple[int, str], n: int) -> None:
    spec, vehicle = level_spec(*which), dataset_vehicle(which[1])
    a = generate_tasks(spec, n, np.random.default_rng(seed), vehicle=vehicle)
    assert a == generate_tasks(spec, n, np.random.default_rng(seed), vehicle=vehicle)
    assert_drawn_tasks_valid(a, n, spec, vehicle, spec.distance[0])


def assert_drawn_tasks_valid(
    tasks: list[PolampTask], n: int, spec: LevelSpec, vehicle: VehicleConfig, lo: float
) -> None:
    """n tasks cycling through the patterns, clear of the margin, start–goal in [lo, upper]."""
    assert len(tasks) == n
    assert [t.pattern for t in tasks] == [i % len(spec.patterns) for i in range(n)]
    world = load_builtin_map(spec.map_name)
    starts = np.array([t.start for t in tasks])
    goals = np.array([t.goal for t in tasks])
    assert not pose_collides(starts, world, vehicle, spec.clearance_margin).any()
    assert not pose_collides(goals, world, vehicle, spec.clearance_margin).any()
    dist = np.hypot(*(goals[:, :2] - starts[:, :2]).T)
    assert np.all((dist >= lo) & (dist <= spec.distance[1]))


@pytest.mark.parametrize(("level", "dataset"), LEVELS)
def test_episode_limit_fits_the_longest_task_twice(level: int, dataset: str) -> None:
    veh = dataset_vehicle(dataset)
    limit = default_max_episode_steps(level, dataset)
    ramp = veh.max_speed / veh.max_accel  # s to reach the speed limit from rest
    ramp_distance = 0.5 * veh.max_accel * ramp**2
    tasks = (*train_tasks(level, dataset), *validation_tasks(level, dataset))
    longest = max(t.route_length for t in tasks)
    ideal_steps = (ramp + (longest - ramp_distance) / veh.max_speed) / veh.dt
    assert 2 * ideal_steps <= limit
    # and not absurdly long either (the authors' 250 steps are kept as they are: about 4x)
    assert limit <= (5 if dataset == "authors" else 3) * ideal_steps


@pytest.mark.parametrize(("level", "dataset"), LEVELS)
def test_route_length_is_at_least_the_straight_distance(level: int, dataset: str) -> None:
    for t in validation_tasks(level, dataset):
        assert t.route_length >= math.dist(t.start[:2], t.goal[:2]) - 0.75  # lateral jitter


def test_unknown_data_sets_and_levels_are_errors() -> None:
    with pytest.raises(ValueError, match="level must be 1 for the 'authors' data set"):
        level_spec(2, "authors")
    with pytest.raises(ValueError, match="dataset must be one of"):
        train_tasks(1, "nope")
    with pytest.raises(ValueError, match="level must be 1 or 2"):
        validation_tasks(3)
    with pytest.raises(ValueError, match="dataset must be one of"):
        dataset_vehicle("nope")


def _arc_on_route(
    waypoints: tuple[tuple[float, float], ...], xy: np.ndarray
) -> tuple[float, float]:
    """(arc position of the nearest point on the route, distance to it) of a point."""
    best = (math.inf, math.inf)
    arc0 = 0.0
    for a, b in itertools.pairwise(waypoints):
        a_, b_ = np.array(a), np.array(b)
        length = float(np.linalg.norm(b_ - a_))
        t = float(np.clip(np.dot(xy - a_, b_ - a_) / length**2, 0.0, 1.0))
        d = float(np.linalg.norm(a_ + t * (b_ - a_) - xy))
        if d < best[1]:
            best = (arc0 + t * length, d)
        arc0 += length
    return best


@settings(max_examples=8)
@given(seed=st.integers(0, 2**32 - 1), which=st.sampled_from(LEVELS), n=st.integers(1, 40))
def test_route_tasks_are_deterministic_valid_and_on_their_route(
    seed: int, which: tuple[int, str], n: int
) -> None:
    spec, vehicle = level_spec(*which), dataset_vehicle(which[1])
    a = generate_route_tasks(spec, n, np.random.default_rng(seed), vehicle=vehicle)
    assert a == generate_route_tasks(spec, n, np.random.default_rng(seed), vehicle=vehicle)
    assert_drawn_tasks_valid(a, n, spec, vehicle, ROUTE_MIN_DISTANCE)
    for t in a:
        wps = spec.patterns[t.pattern].waypoints
        (arc_s, off_s), (arc_g, off_g) = (
            _arc_on_route(wps, np.array(p[:2])) for p in (t.start, t.goal)
        )
        # on the route up to the lateral jitter, the start first, route_length the arc between
        assert max(off_s, off_g) <= spec.lateral_jitter + 1e-9
        assert t.route_length >= 0.0
        assert arc_g - arc_s == pytest.approx(t.route_length, abs=2 * spec.lateral_jitter + 1e-9)


def test_route_pool_reaches_where_the_train_split_does_not() -> None:
    """The pool of the authors' level 1 starts in the crossings and has turns shorter than
    any shipped task: what the train split (start 4-8 m before the crossing) never shows."""
    spec = level_spec(1, "authors")
    pool = route_tasks(1, "authors")
    assert len(pool) == ROUTE_TASKS and pool is route_tasks(1, "authors")  # cached
    assert not {(t.start, t.goal) for t in pool} & {
        (t.start, t.goal) for t in validation_tasks(1, "authors")
    }

    def in_crossing(tasks: object) -> float:
        out = []
        for t in tasks:  # type: ignore[attr-defined]
            pattern = spec.patterns[t.pattern]
            if pattern.turns == 1:
                out.append(
                    np.abs(np.array(t.start[:2]) - np.array(pattern.waypoints[1])).max() < 3.0
                )
        return float(np.mean(out))

    assert in_crossing(train_tasks(1, "authors")) == 0.0
    assert in_crossing(pool) > 0.1
    starts = np.array([t.start for t in pool])
    goals = np.array([t.goal for t in pool])
    dist = np.hypot(*(goals[:, :2] - starts[:, :2]).T)
    turn = np.abs(np.remainder(goals[:, 2] - starts[:, 2] + math.pi, 2 * math.pi) - math.pi)
    assert np.any((turn > math.radians(45)) & (dist < spec.distance[0]))
    assert np.abs(turn).max() <= math.pi / 2 + 2 * ROUTE_HEADING_JITTER


def test_route_task_arguments_are_checked() -> None:
    spec = level_spec(1, "authors")
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="n_tasks must be >= 0, got -1"):
        generate_route_tasks(spec, -1, rng)
    with pytest.raises(ValueError, match=r"min_distance must be in \(0, 12.0\].*got 20"):
        generate_route_tasks(spec, 1, rng, min_distance=20)
    with pytest.raises(ValueError, match="heading_jitter must be in"):
        generate_route_tasks(spec, 1, rng, heading_jitter=-0.1)

"""POLAMP task datasets: level 1 (≤ 1 turn, 30 patterns, 10–20 m) and level 2 (2 turns, 12, 20–30
m).

A *pattern* (paper, section "Dataset") is a route through the corridors given as a polyline of
corridor centre-line waypoints; its number of turns is ``len(waypoints) - 2``. A *task* is a start
and a goal pose (rear axle x, y in m, heading θ in rad) drawn on the first and the last segment of
a pattern: the start at least ``before_turn`` m before the first turn (room to steer), the goal at
least ``after_turn`` m after the last one, both with a small lateral and heading jitter, such that

* the start–goal Euclidean distance is in the level's band (paper: [10, 20] m and [20, 30] m), and
* the car's body inflated by ``clearance_margin`` (> r_safety) is collision-free at both poses.

Generation is deterministic given a ``numpy.random.Generator``. The train split is generated from
:data:`TRAIN_SEED`; a small fixed validation split (:data:`VALIDATION_SEED`, 50 tasks per level) is
shipped as JSON so that results are comparable; ``tests/test_polamp_dataset.py`` checks that the
shipped files are exactly what the generator produces.

Two data sets are shipped (:data:`DATASETS`): ``"paper"``, levels 1 and 2 as the paper's text
describes them (map ``corridors``, files ``level<k>.json`` and ``level<k>_validation.json``), and
``"authors"``, level 1 as the SPEIS authors' code runs it (map ``authors_four_blocks``, 3–12 m,
files ``level1_authors.json`` and ``level1_authors_validation.json``; generated with the car of
:func:`~safenav_envs.polamp.config.authors_config`). :mod:`safenav_envs.polamp.build_data`
describes both.

Level file format (``data/level<k>.json``, ``"format": "safenav-polamp-level"``)::

    {"format": "safenav-polamp-level", "version": 1, "level": 1, "map": "corridors",
     "distance": [10.0, 20.0], "before_turn": 7.0, "after_turn": 6.0, "lateral_jitter": 0.25,
     "heading_jitter": 0.087, "clearance_margin": 0.5,
     "patterns": [{"name": "V0 north", "waypoints": [[6.0, 0.0], [6.0, 40.0]]}, ...]}

Task file format (``"format": "safenav-polamp-tasks"``)::

    {"format": "safenav-polamp-tasks", "version": 1, "level": 1, "map": "corridors", "seed": 2,
     "tasks": [{"start": [x, y, θ], "goal": [x, y, θ], "pattern": 3, "route_length": 14.2}, ...]}
"""

from __future__ import annotations

import functools
import json
import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray
from safenav_core import safe_json

from safenav_envs.polamp.config import (
    AUTHORS_MAX_EPISODE_STEPS,
    DEFAULT_MAX_EPISODE_STEPS,
    PolampConfig,
    VehicleConfig,
    authors_config,
)
from safenav_envs.polamp.geometry import RectangleArrays, rectangles_collide
from safenav_envs.polamp.maps import PolampMap, load_builtin_map

__all__ = [
    "DATASETS",
    "TRAIN_SEED",
    "TRAIN_TASKS_PER_PATTERN",
    "VALIDATION_SEED",
    "VALIDATION_SIZE",
    "LevelSpec",
    "Pattern",
    "PolampTask",
    "check_level",
    "dataset_config",
    "dataset_vehicle",
    "default_max_episode_steps",
    "generate_route_tasks",
    "generate_tasks",
    "level_file_stem",
    "level_spec",
    "load_tasks",
    "pose_collides",
    "route_tasks",
    "save_tasks",
    "train_tasks",
    "validation_tasks",
]

TRAIN_SEED = 1
"""Seed of the train split (``np.random.default_rng(TRAIN_SEED)``)."""
VALIDATION_SEED = 2
"""Seed of the shipped validation split."""
TRAIN_TASKS_PER_PATTERN = 100
"""Train split size per pattern (3000 tasks for level 1, 1200 for level 2, 2400 for the authors'
level 1)."""
VALIDATION_SIZE = 50
"""Validation tasks per level (shipped)."""
ROUTE_SEED = 3
"""Seed of the route-task pool (:func:`route_tasks`)."""
ROUTE_TASKS = 10_000
"""Size of the route-task pool of a level (:func:`route_tasks`)."""
ROUTE_MIN_DISTANCE = 2.0
"""Smallest start–goal Euclidean distance of a route task, m (above the 1.5 m goal tolerance of
the authors' level 1, so that no task starts solved)."""
ROUTE_HEADING_JITTER = 0.35
"""Heading jitter of route tasks, rad: ±0.35, as the SPEIS authors' uniform task sampler
(``uniform_feasible_train_dataset`` in their ``GCPOLAMPEnvironment``) draws its headings."""
DATASETS: dict[str, tuple[int, ...]] = {"paper": (1, 2), "authors": (1,)}
"""The shipped data sets and their levels (module docstring)."""
LEVEL_FORMAT = "safenav-polamp-level"
TASKS_FORMAT = "safenav-polamp-tasks"
_MAX_ROUNDS = 200
_BATCH = 256


_MAX_COORD = 1e6
"""Largest |coordinate| of a task pose, m (a pose must lie inside the world anyway)."""
_MAX_PATTERN = 1_000_000


@dataclass(frozen=True)
class PolampTask:
    """One start/goal pair. Poses are (x, y, θ) of the rear axle in m, m, rad; the car starts at
    rest (v = 0, γ = 0) and the goal state has v = 0, γ = 0 too."""

    start: tuple[float, float, float]
    goal: tuple[float, float, float]
    pattern: int = -1
    """Index of the generating pattern in its level (−1: hand-made task)."""
    route_length: float = float("nan")
    """Centre-line length of the pattern's route from start to goal, m (NaN if unknown)."""

    def __post_init__(self) -> None:
        for name in ("start", "goal"):
            pose = getattr(self, name)
            if not isinstance(pose, Sequence | np.ndarray) or len(pose) != 3:
                raise ValueError(f"task.{name} must be (x, y, θ), got {safe_json.short(pose)}")
            values = tuple(
                safe_json.number(v, f"task.{name}[{k}]", lo=-_MAX_COORD, hi=_MAX_COORD)
                for k, v in enumerate(list(pose))
            )
            object.__setattr__(self, name, values)
        pattern = safe_json.integer(self.pattern, "task.pattern", lo=-1, hi=_MAX_PATTERN)
        object.__setattr__(self, "pattern", pattern)
        route = safe_json.number(self.route_length, "task.route_length", lo=0.0, allow_nan=True)
        object.__setattr__(self, "route_length", route)

    @classmethod
    def from_any(cls, task: PolampTask | Mapping[str, Any]) -> PolampTask:
        """Accept a task or its dict form (``{"start": ..., "goal": ...}``, as in the files)."""
        if isinstance(task, PolampTask):
            return task
        if not isinstance(task, Mapping):
            raise ValueError(f"task must be a PolampTask or a dict, got {type(task).__name__}")
        unknown = sorted(set(task) - {"start", "goal", "pattern", "route_length"})
        if unknown:
            raise ValueError(f"task has unknown key(s) {unknown}")
        for key in ("start", "goal"):
            if key not in task:
                raise ValueError(f"task is missing key {key!r}")
        return cls(
            start=task["start"],
            goal=task["goal"],
            pattern=task.get("pattern", -1),
            route_length=task.get("route_length", float("nan")),
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            "start": list(self.start),
            "goal": list(self.goal),
            "pattern": self.pattern,
            "route_length": self.route_length,
        }


@dataclass(frozen=True)
class Pattern:
    """A route through the corridors: a polyline of centre-line waypoints (m)."""

    name: str
    waypoints: tuple[tuple[float, float], ...]

    @property
    def turns(self) -> int:
        return len(self.waypoints) - 2


@dataclass(frozen=True)
class LevelSpec:
    """A level's map, patterns and sampling rules (the level file, see the module docstring)."""

    level: int
    map_name: str
    distance: tuple[float, float]
    """Start–goal Euclidean distance band, m."""
    before_turn: float
    """Minimal rear-axle distance from the start to the first turn's waypoint, m."""
    after_turn: float
    """Minimal distance from the last turn's waypoint to the goal, m."""
    lateral_jitter: float
    """Start and goal are shifted across the corridor by U(−j, j), m."""
    heading_jitter: float
    """Start and goal headings deviate from the corridor's by U(−j, j), rad."""
    clearance_margin: float
    """The body inflated by this is collision-free at start and goal, m."""
    patterns: tuple[Pattern, ...]

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> LevelSpec:
        keys = {
            "format",
            "version",
            "level",
            "map",
            "distance",
            "before_turn",
            "after_turn",
            "lateral_jitter",
            "heading_jitter",
            "clearance_margin",
            "patterns",
        }
        if not isinstance(data, Mapping):
            raise ValueError(f"a level file must be a JSON object, got {safe_json.short(data)}")
        unknown = sorted(set(data) - keys)
        missing = sorted(keys - set(data))
        if unknown or missing:
            raise ValueError(f"level file: unknown keys {unknown}, missing keys {missing}")
        if data["format"] != LEVEL_FORMAT:
            raise ValueError(
                f"level.format must be {LEVEL_FORMAT!r}, got {safe_json.short(data['format'])}"
            )
        big = _MAX_COORD

        def num(key: str, lo: float = 0.0) -> float:
            return safe_json.number(data[key], f"level.{key}", lo=lo, hi=big)

        raw_patterns = data["patterns"]
        if not isinstance(raw_patterns, list):
            raise ValueError(f"level.patterns must be a list, got {safe_json.short(raw_patterns)}")
        patterns = []
        for i, p in enumerate(raw_patterns):
            where = f"level.patterns[{i}]"
            if not isinstance(p, Mapping) or set(p) != {"name", "waypoints"}:
                raise ValueError(
                    f"{where} must be {{'name', 'waypoints'}}, got {safe_json.short(p)}"
                )
            if not isinstance(p["name"], str) or not isinstance(p["waypoints"], list):
                raise ValueError(f"{where}: name must be a string, waypoints a list")
            wps = []
            for k, w in enumerate(p["waypoints"]):
                if not isinstance(w, list) or len(w) != 2:
                    raise ValueError(
                        f"{where}.waypoints[{k}] must be [x, y], got {safe_json.short(w)}"
                    )
                wps.append(
                    tuple(
                        safe_json.number(v, f"{where}.waypoints[{k}]", lo=-big, hi=big) for v in w
                    )
                )
            if len(wps) < 2:
                raise ValueError(f"{where}.waypoints needs >= 2 points, got {len(wps)}")
            patterns.append(Pattern(name=p["name"], waypoints=tuple((x, y) for x, y in wps)))
        distance = data["distance"]
        if not isinstance(distance, list) or len(distance) != 2:
            raise ValueError(f"level.distance must be [lo, hi], got {safe_json.short(distance)}")
        lo, hi = (safe_json.number(v, "level.distance", lo=0.0, hi=big) for v in distance)
        if not 0 < lo <= hi:
            raise ValueError(f"level.distance must be 0 < lo <= hi, got {data['distance']}")
        if not isinstance(data["map"], str):
            raise ValueError(f"level.map must be a string, got {safe_json.short(data['map'])}")
        return cls(
            level=safe_json.integer(data["level"], "level.level", lo=1, hi=1000),
            map_name=data["map"],
            distance=(lo, hi),
            before_turn=num("before_turn"),
            after_turn=num("after_turn"),
            lateral_jitter=num("lateral_jitter"),
            heading_jitter=num("heading_jitter"),
            clearance_margin=num("clearance_margin"),
            patterns=tuple(patterns),
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            "format": LEVEL_FORMAT,
            "version": 1,
            "level": self.level,
            "map": self.map_name,
            "distance": list(self.distance),
            "before_turn": self.before_turn,
            "after_turn": self.after_turn,
            "lateral_jitter": self.lateral_jitter,
            "heading_jitter": self.heading_jitter,
            "clearance_margin": self.clearance_margin,
            "patterns": [
                {"name": p.name, "waypoints": [list(w) for w in p.waypoints]} for p in self.patterns
            ],
        }


def _data_text(*parts: str) -> str:
    return resources.files("safenav_envs.polamp").joinpath("data", *parts).read_text("utf-8")


def _check_dataset(dataset: str) -> None:
    if dataset not in DATASETS:
        raise ValueError(f"dataset must be one of {sorted(DATASETS)}, got {dataset!r}")


def check_level(level: int, dataset: str = "paper") -> None:
    """Raise ``ValueError`` unless ``dataset`` is shipped (:data:`DATASETS`) with this level."""
    _check_dataset(dataset)
    levels = DATASETS[dataset]
    if level not in levels:
        names = " or ".join(str(k) for k in levels)
        raise ValueError(f"level must be {names} for the {dataset!r} data set, got {level!r}")


def level_file_stem(level: int, dataset: str = "paper") -> str:
    """Base name of a shipped level's files in ``data/`` (``level1``, ``level1_authors``)."""
    check_level(level, dataset)
    return f"level{level}" if dataset == "paper" else f"level{level}_{dataset}"


def dataset_config(dataset: str = "paper") -> PolampConfig:
    """A data set's own car and rules: the default ``config`` of an env on its levels."""
    _check_dataset(dataset)
    return authors_config() if dataset == "authors" else PolampConfig()


def dataset_vehicle(dataset: str = "paper") -> VehicleConfig:
    """The car a data set's tasks are generated with (its body is checked against the map)."""
    return dataset_config(dataset).vehicle


def default_max_episode_steps(level: int, dataset: str = "paper") -> int:
    """The registered step limit of a shipped level (:mod:`safenav_envs.polamp.config`)."""
    check_level(level, dataset)
    return AUTHORS_MAX_EPISODE_STEPS if dataset == "authors" else DEFAULT_MAX_EPISODE_STEPS[level]


def level_spec(level: int, dataset: str = "paper") -> LevelSpec:
    """The shipped spec of a level of a data set (paper: level 1 or 2; authors: level 1)."""
    return _level_spec(level, dataset)


@functools.cache
def _level_spec(level: int, dataset: str) -> LevelSpec:
    name = f"{level_file_stem(level, dataset)}.json"
    return LevelSpec.from_dict(safe_json.loads(_data_text(name), name))


def pose_collides(
    poses: NDArray[np.float64],
    world: PolampMap,
    vehicle: VehicleConfig,
    margin: float = 0.0,
    rects: RectangleArrays | None = None,
) -> NDArray[np.bool_]:
    """Whether the car body (inflated by ``margin`` m) at each rear-axle pose ``(N, 3)`` collides
    with an obstacle or a wall, or does not lie wholly inside the world (however far out).

    ``rects`` defaults to ``world.collision_rectangles()`` (obstacles and walls)."""
    poses = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    centers = poses[:, :2] + vehicle.center_offset * np.stack([c, s], axis=1)
    half = np.array([vehicle.length / 2 + margin, vehicle.width / 2 + margin])
    rects = rects if rects is not None else world.collision_rectangles()
    # the body's axis-aligned half extents; the walls are finite, so test containment directly
    reach = np.stack(
        [half[0] * np.abs(c) + half[1] * np.abs(s), half[0] * np.abs(s) + half[1] * np.abs(c)],
        axis=1,
    )
    x_min, y_min, x_max, y_max = world.bounds
    lo, hi = centers - reach, centers + reach
    inside = (lo[:, 0] > x_min) & (lo[:, 1] > y_min) & (hi[:, 0] < x_max) & (hi[:, 1] < y_max)
    out: NDArray[np.bool_] = rectangles_collide(centers, c, s, half, rects) | ~inside
    return out


_Candidates = tuple[
    NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]
]
"""One round of candidate tasks: start poses ``(B, 3)``, goal poses ``(B, 3)``, route lengths
``(B,)`` and which of them meet the sampler's own rules ``(B,)``."""


class _Polyline(NamedTuple):
    """A pattern's centre line, m."""

    points: NDArray[np.float64]
    """The waypoints ``(W, 2)``."""
    lengths: NDArray[np.float64]
    """Segment lengths ``(W - 1,)``, all > 0."""
    directions: NDArray[np.float64]
    """Unit direction of each segment ``(W - 1, 2)``."""


def _polyline(pattern: Pattern) -> _Polyline:
    """The centre line of ``pattern``; a ``ValueError`` if two waypoints in a row coincide."""
    w = np.asarray(pattern.waypoints, dtype=np.float64)
    seg = np.diff(w, axis=0)
    seg_len = np.linalg.norm(seg, axis=1)
    if np.any(seg_len <= 0):
        raise ValueError(f"pattern {pattern.name!r} has a zero-length segment")
    return _Polyline(w, seg_len, seg / seg_len[:, None])


_Sampler = Callable[[LevelSpec, _Polyline, np.random.Generator], _Candidates]
"""Draws one round of candidates of a pattern from ``(spec, its centre line, rng)``."""


def _draw_pattern(
    spec: LevelSpec,
    pattern_index: int,
    n: int,
    rng: np.random.Generator,
    world: PolampMap,
    vehicle: VehicleConfig,
    rects: RectangleArrays,
    sampler: _Sampler,
    failure: str,
) -> list[PolampTask]:
    """``n`` tasks of one pattern: rounds of ``sampler`` candidates, keeping in order those that
    meet its rules and whose start and goal poses clear the level's margin; after
    :data:`_MAX_ROUNDS` rounds a ``ValueError`` that ends with ``failure``."""
    pattern = spec.patterns[pattern_index]
    line = _polyline(pattern)
    m = spec.clearance_margin
    out: list[PolampTask] = []
    for _ in range(_MAX_ROUNDS):
        start, goal, route, ok = sampler(spec, line, rng)
        ok = ok & ~pose_collides(start, world, vehicle, m, rects)
        ok &= ~pose_collides(goal, world, vehicle, m, rects)
        for i in np.flatnonzero(ok)[: n - len(out)]:
            out.append(
                PolampTask(
                    start=(start[i, 0], start[i, 1], start[i, 2]),
                    goal=(goal[i, 0], goal[i, 1], goal[i, 2]),
                    pattern=pattern_index,
                    route_length=float(route[i]),
                )
            )
        if len(out) == n:
            return out
    raise ValueError(
        f"pattern {pattern_index} ({pattern.name!r}) of level {spec.level}: could not draw {n} "
        f"{failure}"
    )


def _draw_tasks(
    spec: LevelSpec,
    n_tasks: int,
    rng: np.random.Generator,
    world: PolampMap | None,
    vehicle: VehicleConfig | None,
    sampler: _Sampler,
    failure: str,
) -> list[PolampTask]:
    """``n_tasks`` tasks of ``sampler``, task i of pattern i mod P; the patterns draw their shares
    from ``rng`` in turn (:func:`_draw_pattern`)."""
    world = world if world is not None else load_builtin_map(spec.map_name)
    vehicle = vehicle if vehicle is not None else VehicleConfig()
    rects = world.collision_rectangles()
    n_patterns = len(spec.patterns)
    per_pattern = [len(range(p, n_tasks, n_patterns)) for p in range(n_patterns)]
    drawn = [
        _draw_pattern(spec, p, k, rng, world, vehicle, rects, sampler, failure) if k else []
        for p, k in enumerate(per_pattern)
    ]
    return [drawn[i % n_patterns][i // n_patterns] for i in range(n_tasks)]


def _pattern_candidates(spec: LevelSpec, line: _Polyline, rng: np.random.Generator) -> _Candidates:
    """:func:`generate_tasks`' candidates: start on the first segment, goal on the last (both on
    the one segment of a straight pattern), each with the level's jitters."""
    w, seg_len, u = line
    lo, hi = spec.distance
    if len(seg_len) == 1:  # no turn
        a = rng.uniform(0.0, seg_len[0], _BATCH)  # start arc position
        d = rng.uniform(lo, hi, _BATCH)
        b_arc = a + d
        ok = b_arc <= seg_len[0]
        start_xy = w[0] + a[:, None] * u[0]
        goal_xy = w[0] + b_arc[:, None] * u[0]
        route = d
    else:
        a = rng.uniform(spec.before_turn, seg_len[0], _BATCH)
        b = rng.uniform(spec.after_turn, seg_len[-1], _BATCH)
        ok = np.ones(_BATCH, dtype=bool)
        start_xy = w[1] - a[:, None] * u[0]
        goal_xy = w[-2] + b[:, None] * u[-1]
        route = a + seg_len[1:-1].sum() + b
    lat = rng.uniform(-spec.lateral_jitter, spec.lateral_jitter, (_BATCH, 2))
    dhead = rng.uniform(-spec.heading_jitter, spec.heading_jitter, (_BATCH, 2))
    normal0 = np.array([-u[0, 1], u[0, 0]])
    normal1 = np.array([-u[-1, 1], u[-1, 0]])
    start_xy = start_xy + lat[:, 0:1] * normal0
    goal_xy = goal_xy + lat[:, 1:2] * normal1
    start = np.column_stack([start_xy, math.atan2(u[0, 1], u[0, 0]) + dhead[:, 0]])
    goal = np.column_stack([goal_xy, math.atan2(u[-1, 1], u[-1, 0]) + dhead[:, 1]])
    dist = np.linalg.norm(goal_xy - start_xy, axis=1)
    ok &= (dist >= lo) & (dist <= hi)
    return start, goal, route, ok


def generate_tasks(
    spec: LevelSpec,
    n_tasks: int,
    rng: np.random.Generator,
    *,
    world: PolampMap | None = None,
    vehicle: VehicleConfig | None = None,
) -> list[PolampTask]:
    """Draw ``n_tasks`` tasks, cycling through the patterns (task i uses pattern i mod P).

    Deterministic given ``rng``'s state. Patterns are visited in order and each draws its share
    from ``rng`` in turn, so the result depends only on the seed, the spec, the map and the car.
    """
    if n_tasks < 0:
        raise ValueError(f"n_tasks must be >= 0, got {n_tasks}")
    failure = f"valid tasks in {_MAX_ROUNDS} rounds; its geometry does not fit the level's rules"
    return _draw_tasks(spec, n_tasks, rng, world, vehicle, _pattern_candidates, failure)


def save_tasks(
    path: str | os.PathLike[str],
    tasks: Sequence[PolampTask],
    *,
    level: int,
    map_name: str,
    seed: int,
) -> None:
    """Write tasks in the task file format (module docstring)."""
    data = {
        "format": TASKS_FORMAT,
        "version": 1,
        "level": level,
        "map": map_name,
        "seed": seed,
        "tasks": [t.to_dict() for t in tasks],
    }
    with open(path, "w", encoding="utf-8") as f:
        json.dump(data, f, indent=1)
        f.write("\n")


def load_tasks(data: Mapping[str, Any]) -> list[PolampTask]:
    """Tasks from the task file structure (validated)."""
    if not isinstance(data, Mapping):
        raise ValueError(f"a task file must be a JSON object, got {safe_json.short(data)}")
    if data.get("format") != TASKS_FORMAT:
        raise ValueError(f"tasks.format must be {TASKS_FORMAT!r}, got {data.get('format')!r}")
    tasks = data.get("tasks")
    if not isinstance(tasks, list):
        raise ValueError(f"tasks.tasks must be a list, got {safe_json.short(tasks)}")
    return tasks_from(tasks, "tasks")


def tasks_from(tasks: Any, name: str) -> list[PolampTask]:
    """``PolampTask`` s from a sequence of tasks or their dicts; errors name ``name[i]``."""
    if isinstance(tasks, str | bytes | Mapping) or not isinstance(tasks, Sequence):
        raise ValueError(f"{name} must be a list of tasks, got {safe_json.short(tasks)}")
    out = []
    for i, task in enumerate(tasks):
        try:
            out.append(PolampTask.from_any(task))
        except ValueError as err:
            raise ValueError(f"{name}[{i}]: {err}") from err
    return out


def validation_tasks(level: int, dataset: str = "paper") -> tuple[PolampTask, ...]:
    """The shipped, fixed validation split of a level (50 tasks)."""
    return _validation_tasks(level, dataset)


@functools.cache
def _validation_tasks(level: int, dataset: str) -> tuple[PolampTask, ...]:
    text = _data_text(f"{level_file_stem(level, dataset)}_validation.json")
    return tuple(load_tasks(safe_json.loads(text, "validation tasks")))


def train_tasks(level: int, dataset: str = "paper") -> tuple[PolampTask, ...]:
    """The train split of a level, generated from :data:`TRAIN_SEED` (cached per process)."""
    return _train_tasks(level, dataset)


@functools.cache
def _train_tasks(level: int, dataset: str) -> tuple[PolampTask, ...]:
    spec = level_spec(level, dataset)
    n = TRAIN_TASKS_PER_PATTERN * len(spec.patterns)
    rng = np.random.default_rng(TRAIN_SEED)
    return tuple(generate_tasks(spec, n, rng, vehicle=dataset_vehicle(dataset)))


def _route_points(
    line: _Polyline, arc: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Points, headings and unit normals at arc positions ``arc`` along ``line``.

    A point on a waypoint belongs to the segment it starts (the last one at the route's end)."""
    w, seg_len, u = line
    cum = np.concatenate([[0.0], np.cumsum(seg_len)])
    idx = np.clip(np.searchsorted(cum, arc, side="right") - 1, 0, len(seg_len) - 1)
    xy = w[idx] + (arc - cum[idx])[:, None] * u[idx]
    heading = np.arctan2(u[idx, 1], u[idx, 0])
    normal = np.stack([-u[idx, 1], u[idx, 0]], axis=1)
    return xy, heading, normal


def _route_candidates(
    spec: LevelSpec,
    line: _Polyline,
    rng: np.random.Generator,
    *,
    min_distance: float,
    heading_jitter: float,
) -> _Candidates:
    """:func:`generate_route_tasks`' candidates: two arc positions along the whole route."""
    total = float(line.lengths.sum())
    arcs = np.sort(rng.uniform(0.0, total, (_BATCH, 2)), axis=1)  # start before goal
    lat = rng.uniform(-spec.lateral_jitter, spec.lateral_jitter, (_BATCH, 2))
    dhead = rng.uniform(-heading_jitter, heading_jitter, (_BATCH, 2))
    poses = []
    for k in range(2):
        xy, heading, normal = _route_points(line, arcs[:, k])
        poses.append(np.column_stack([xy + lat[:, k : k + 1] * normal, heading + dhead[:, k]]))
    start, goal = poses
    dist = np.linalg.norm(goal[:, :2] - start[:, :2], axis=1)
    ok = (dist >= min_distance) & (dist <= spec.distance[1])
    route = arcs[:, 1] - arcs[:, 0]
    return start, goal, route, ok


def generate_route_tasks(
    spec: LevelSpec,
    n_tasks: int,
    rng: np.random.Generator,
    *,
    world: PolampMap | None = None,
    vehicle: VehicleConfig | None = None,
    min_distance: float = ROUTE_MIN_DISTANCE,
    heading_jitter: float = ROUTE_HEADING_JITTER,
) -> list[PolampTask]:
    """Draw ``n_tasks`` tasks whose start and goal lie anywhere along a pattern's route.

    Unlike :func:`generate_tasks` (start on the first segment, at least ``before_turn`` m before
    the turn; goal on the last, ``after_turn`` m after it), the start and the goal are two arc
    positions drawn uniformly along the whole route, the start first. So a start can lie in a
    crossing or past the turn, and a goal a few metres round the corner. Each pose gets the
    level's lateral jitter and a heading jitter of ±``heading_jitter`` rad; the start–goal
    distance is in [``min_distance``, the level's upper bound], and both poses clear the level's
    margin. Task i uses pattern i mod P, deterministic given ``rng``'s state.
    """
    if n_tasks < 0:
        raise ValueError(f"n_tasks must be >= 0, got {n_tasks}")
    if not 0 < min_distance <= spec.distance[1]:
        raise ValueError(
            f"min_distance must be in (0, {spec.distance[1]}] (the level's upper distance), "
            f"got {min_distance}"
        )
    if not 0 <= heading_jitter < math.pi:
        raise ValueError(f"heading_jitter must be in [0, pi), got {heading_jitter}")
    sampler = functools.partial(
        _route_candidates, min_distance=min_distance, heading_jitter=heading_jitter
    )
    failure = f"valid route tasks in {_MAX_ROUNDS} rounds"
    return _draw_tasks(spec, n_tasks, rng, world, vehicle, sampler, failure)


def route_tasks(level: int, dataset: str = "paper") -> tuple[PolampTask, ...]:
    """The route-task pool of a level: :data:`ROUTE_TASKS` tasks of :func:`generate_route_tasks`
    from :data:`ROUTE_SEED` (cached per process). Envs train on it with
    ``train_distribution="routes"``."""
    return _route_tasks(level, dataset)


@functools.cache
def _route_tasks(level: int, dataset: str) -> tuple[PolampTask, ...]:
    spec = level_spec(level, dataset)
    rng = np.random.default_rng(ROUTE_SEED)
    return tuple(generate_route_tasks(spec, ROUTE_TASKS, rng, vehicle=dataset_vehicle(dataset)))

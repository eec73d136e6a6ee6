"""The resolved setup of a POLAMP env (map, train and validation tasks, config, simulator),
shared by the single and the vector env: :func:`resolve_setup` turns their kwargs into it."""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from gymnasium import spaces

from safenav_envs.polamp.config import PolampConfig
from safenav_envs.polamp.dataset import (
    PolampTask,
    check_level,
    dataset_config,
    level_spec,
    pose_collides,
    route_tasks,
    tasks_from,
    train_tasks,
)
from safenav_envs.polamp.dataset import validation_tasks as shipped_validation_tasks
from safenav_envs.polamp.maps import PolampMap, builtin_map_names, load_builtin_map
from safenav_envs.polamp.simulator import PolampSimulator

__all__ = [
    "SETUP_OPTIONS",
    "TRAIN_DISTRIBUTIONS",
    "MapLike",
    "PolampSetup",
    "TaskLike",
    "check_tasks",
    "resolve_setup",
]

TRAIN_DISTRIBUTIONS = ("tasks", "routes")
"""Where reset draws its train tasks from: ``"tasks"``, the level's train split (default), or
``"routes"``, its route-task pool (:func:`~safenav_envs.polamp.dataset.route_tasks`: start and
goal anywhere along a pattern's route, a crossing included)."""

TaskLike = PolampTask | Mapping[str, Any]
MapLike = PolampMap | Mapping[str, Any] | str | os.PathLike[str]


class PolampSetup:
    """Resolved map, tasks, config and simulator shared by the single and the vector env."""

    def __init__(
        self,
        config: PolampConfig,
        world: PolampMap,
        train: Sequence[PolampTask],
        validation: Sequence[PolampTask],
        level: int | None,
        dataset: str = "paper",
    ) -> None:
        self.config = config
        self.world = world
        self.train = tuple(train)
        self.validation = tuple(validation)
        self.level = level
        """The shipped level (None for a custom world)."""
        self.dataset = dataset
        """The shipped data set the level belongs to (``dataset.DATASETS``; unused without one)."""
        self.sim = PolampSimulator(config, world)
        if not self.train:
            raise ValueError("tasks is empty: the env needs at least one task")
        for name, tasks in (("tasks", self.train), ("validation_tasks", self.validation)):
            check_tasks(tasks, self, name)

    def observation_space(self) -> spaces.Dict:
        veh = self.config.vehicle
        n = self.config.lidar.n_beams
        low = np.concatenate(
            [np.zeros(n), [-1.1, -1.1, -1.0, -veh.max_reverse_speed / veh.max_speed, -1.0]]
        ).astype(np.float32)
        high = np.concatenate([np.ones(n), [1.1, 1.1, 1.0, 1.0, 1.0]]).astype(np.float32)
        box = spaces.Box(low=low, high=high, dtype=np.float32)
        return spaces.Dict({"observation": box, "achieved_goal": box, "desired_goal": box})


def _resolve_map(world: MapLike) -> PolampMap:
    if isinstance(world, PolampMap):
        return world
    if isinstance(world, Mapping):
        return PolampMap.from_dict(world)
    if isinstance(world, str) and world in builtin_map_names():
        return load_builtin_map(world)
    if isinstance(world, str | os.PathLike):
        if not os.path.isfile(world):
            raise ValueError(
                f"world must be a PolampMap, a map dict, a shipped map name {builtin_map_names()} "
                f"or a JSON file path; got {world!r}"
            )
        return PolampMap.load(world)
    raise ValueError(f"world must be a PolampMap, dict, name or path, got {type(world).__name__}")


SETUP_OPTIONS = ("dataset", "config", "world", "tasks", "validation_tasks", "train_distribution")
"""The env kwargs that :func:`resolve_setup` takes besides the level (``PolampEnv``'s)."""


def resolve_setup(
    level: int | None,
    config: PolampConfig | None = None,
    world: MapLike | None = None,
    tasks: Sequence[TaskLike] | None = None,
    validation_tasks: Sequence[TaskLike] | None = None,
    dataset: str = "paper",
    train_distribution: str = "tasks",
) -> PolampSetup:
    """Turn the env kwargs into a :class:`PolampSetup` (defaults: the level's shipped data)."""
    validation = validation_tasks
    if train_distribution not in TRAIN_DISTRIBUTIONS:
        raise ValueError(
            f"train_distribution must be one of {', '.join(TRAIN_DISTRIBUTIONS)}, "
            f"got {train_distribution!r}"
        )
    if train_distribution == "routes" and (tasks is not None or level is None):
        raise ValueError(
            "train_distribution='routes' draws from a shipped level's route tasks; it needs a "
            "level and no tasks=[...]"
        )
    config = config if config is not None else dataset_config(dataset)
    if not isinstance(config, PolampConfig):
        raise ValueError(f"config must be a PolampConfig, got {type(config).__name__}")
    if level is not None:
        check_level(level, dataset)
    if world is None:
        if level is None:
            raise ValueError("give a level (1 or 2) or a custom world with its tasks")
        world_map = load_builtin_map(level_spec(level, dataset).map_name)
    else:
        world_map = _resolve_map(world)
    custom = world is not None and (
        level is None or world_map != load_builtin_map(level_spec(level, dataset).map_name)
    )
    if tasks is None:
        if custom or level is None:
            raise ValueError("a custom world needs its own tasks (tasks=[...])")
        train: Sequence[PolampTask] = (
            route_tasks(level, dataset)
            if train_distribution == "routes"
            else train_tasks(level, dataset)
        )
    else:
        train = tasks_from(tasks, "tasks")
    if validation is not None:
        val: Sequence[PolampTask] = tasks_from(validation, "validation_tasks")
    elif tasks is None and level is not None:
        val = shipped_validation_tasks(level, dataset)
    else:
        val = train
    return PolampSetup(config, world_map, train, val, level if not custom else None, dataset)


def check_tasks(
    tasks: Sequence[PolampTask], setup: PolampSetup, name: str, indexed: bool = True
) -> None:
    """Raise ``ValueError`` naming the first task whose start or goal pose collides."""
    if not tasks:
        return
    starts = np.array([t.start for t in tasks], dtype=np.float64)
    goals = np.array([t.goal for t in tasks], dtype=np.float64)
    veh = setup.config.vehicle
    for which, poses in (("start", starts), ("goal", goals)):
        bad = pose_collides(poses, setup.world, veh, 0.0, setup.sim.rects)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            where = f"{name}[{i}]" if indexed else name
            raise ValueError(
                f"{where}.{which} = {tuple(poses[i].tolist())} collides with an obstacle "
                f"or leaves the world of map {setup.world.name!r}"
            )

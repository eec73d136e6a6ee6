"""POLAMP maps: a rectangular world of rectangular obstacles, stored as JSON and validated on load.

Map JSON format (``"format": "safenav-polamp-map"``, version 1)::

    {
      "format": "safenav-polamp-map",
      "version": 1,
      "name": "corridors",
      "world": {"x_min": 0.0, "y_min": 0.0, "x_max": 40.0, "y_max": 40.0},
      "obstacles": [
        {"x": 2.0, "y": 2.0, "heading": 0.0, "width": 4.0, "length": 4.0},
        ...
      ]
    }

Units: m and rad. An obstacle is a rectangle centred at (x, y) whose *length* axis points along
``heading`` (counter-clockwise from +x) and whose *width* is across it. Every obstacle must lie
inside the world (touching its walls is fine). Unknown or missing keys, non-numbers, NaN/inf,
non-positive sizes, obstacles outside the world and maps without obstacles are rejected with a
``ValueError`` that names the field. Shapely builds the geometry for validation and plotting only.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from importlib import resources
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray
from safenav_core import safe_json

from safenav_envs.plotting import rectangle_corners
from safenav_envs.polamp.geometry import RectangleArrays, wall_rectangles

__all__ = ["MAP_FORMAT", "PolampMap", "builtin_map_names", "load_builtin_map"]

MAP_FORMAT = "safenav-polamp-map"
MAP_VERSION = 1
_TOP_KEYS = {"format", "version", "name", "world", "obstacles"}
_WORLD_KEYS = ("x_min", "y_min", "x_max", "y_max")
_OBSTACLE_KEYS = ("x", "y", "heading", "width", "length")
_CONTAIN_EPS = 1e-9
_MAX_COORD = 1e6
"""Largest |coordinate or size| in a map, m."""


def _number(value: Any, where: str) -> float:
    return safe_json.number(value, where, lo=-_MAX_COORD, hi=_MAX_COORD)


def _check_keys(obj: Any, required: tuple[str, ...] | set[str], where: str) -> None:
    if not isinstance(obj, dict):
        raise ValueError(f"{where} must be a JSON object, got {type(obj).__name__}")
    unknown = sorted(set(obj) - set(required))
    if unknown:
        raise ValueError(f"{where} has unknown key(s) {unknown}; allowed: {sorted(required)}")
    missing = [k for k in required if k not in obj]
    if missing:
        raise ValueError(f"{where} is missing key(s) {missing}")


@dataclass(frozen=True, eq=False)
class PolampMap:
    """A validated map. Build it with :meth:`from_dict`, :meth:`load` or
    :func:`load_builtin_map`."""

    name: str
    """Map name (free text)."""
    bounds: tuple[float, float, float, float]
    """World box (x_min, y_min, x_max, y_max), m."""
    obstacles: NDArray[np.float64]
    """(K, 5) rows (x, y, heading, width, length), m and rad (read-only)."""

    def __post_init__(self) -> None:
        obstacles = np.array(self.obstacles, dtype=np.float64).reshape(-1, 5)
        obstacles.setflags(write=False)
        object.__setattr__(self, "obstacles", obstacles)
        object.__setattr__(self, "bounds", tuple(float(b) for b in self.bounds))
        self._validate()

    def _validate(self) -> None:
        for key, value in zip(_WORLD_KEYS, self.bounds, strict=True):
            _number(value, f"world.{key}")
        x_min, y_min, x_max, y_max = self.bounds
        if x_max <= x_min:
            raise ValueError(f"world.x_max ({x_max}) must be > world.x_min ({x_min})")
        if y_max <= y_min:
            raise ValueError(f"world.y_max ({y_max}) must be > world.y_min ({y_min})")
        if len(self.obstacles) == 0:
            raise ValueError("obstacles is empty: a map needs at least one obstacle")
        for i, row in enumerate(self.obstacles):
            for key, value in zip(_OBSTACLE_KEYS, row, strict=True):
                _number(float(value), f"obstacles[{i}].{key}")
            for key, value in (("width", row[3]), ("length", row[4])):
                if value <= 0:
                    raise ValueError(f"obstacles[{i}].{key} must be > 0, got {value}")
        world = shapely.box(x_min, y_min, x_max, y_max).buffer(_CONTAIN_EPS, join_style="mitre")
        inside = shapely.contains(world, self.polygons())
        if not np.all(inside):
            i = int(np.flatnonzero(~inside)[0])
            raise ValueError(
                f"obstacles[{i}] (x={self.obstacles[i, 0]}, y={self.obstacles[i, 1]}) "
                f"is not inside the world {self.bounds}"
            )

    # ------------------------------------------------------------------ geometry
    def polygons(self) -> NDArray[np.object_]:
        """Shapely polygons of the obstacles, ``(K,)`` (validation, plotting, test oracles)."""
        polys: NDArray[np.object_] = shapely.polygons(rectangle_corners(self.obstacles))
        return polys

    def rectangle_arrays(self) -> RectangleArrays:
        """The obstacles in the form the vectorized lidar and collision check use."""
        return RectangleArrays.from_rows(self.obstacles)

    def wall_rows(self) -> NDArray[np.float64]:
        """Rows of the four walls just outside the world (as thick as the world is large)."""
        return wall_rectangles(self.bounds, thickness=max(self.size))

    def collision_rectangles(self) -> RectangleArrays:
        """Obstacles followed by the four walls: what the car's lidar sees and collides with."""
        return RectangleArrays.from_rows(np.concatenate([self.obstacles, self.wall_rows()]))

    @property
    def size(self) -> tuple[float, float]:
        """World width and height, m."""
        return (self.bounds[2] - self.bounds[0], self.bounds[3] - self.bounds[1])

    # ------------------------------------------------------------------ JSON
    @classmethod
    def from_dict(cls, data: Any) -> PolampMap:
        """Build from the JSON structure documented in the module docstring (validated)."""
        _check_keys(data, _TOP_KEYS, "map")
        if data["format"] != MAP_FORMAT:
            raise ValueError(
                f"map.format must be {MAP_FORMAT!r}, got {safe_json.short(data['format'])}"
            )
        if type(data["version"]) is not int or data["version"] != MAP_VERSION:
            raise ValueError(
                f"map.version must be {MAP_VERSION}, got {safe_json.short(data['version'])}"
            )
        if not isinstance(data["name"], str):
            raise ValueError(f"map.name must be a string, got {safe_json.short(data['name'])}")
        world = data["world"]
        _check_keys(world, _WORLD_KEYS, "map.world")
        bounds = tuple(_number(world[k], f"world.{k}") for k in _WORLD_KEYS)
        obstacles = data["obstacles"]
        if not isinstance(obstacles, list):
            raise ValueError(f"map.obstacles must be a list, got {type(obstacles).__name__}")
        rows = []
        for i, ob in enumerate(obstacles):
            _check_keys(ob, _OBSTACLE_KEYS, f"obstacles[{i}]")
            rows.append([_number(ob[k], f"obstacles[{i}].{k}") for k in _OBSTACLE_KEYS])
        return cls(
            name=data["name"],
            bounds=(bounds[0], bounds[1], bounds[2], bounds[3]),
            obstacles=np.asarray(rows, dtype=np.float64).reshape(-1, 5),
        )

    def to_dict(self) -> dict[str, Any]:
        """The JSON structure of this map (``from_dict(m.to_dict())`` reproduces ``m``)."""
        return {
            "format": MAP_FORMAT,
            "version": MAP_VERSION,
            "name": self.name,
            "world": dict(zip(_WORLD_KEYS, self.bounds, strict=True)),
            "obstacles": [
                dict(zip(_OBSTACLE_KEYS, (float(v) for v in row), strict=True))
                for row in self.obstacles
            ],
        }

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> PolampMap:
        """Load and validate a map JSON file."""
        try:
            return cls.from_dict(safe_json.load(path))
        except ValueError as err:
            raise ValueError(f"map file {os.fspath(path)!r}: {err}") from err

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write this map as JSON."""
        with open(path, "w", encoding="utf-8") as f:
            json.dump(self.to_dict(), f, indent=1)
            f.write("\n")

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, PolampMap):
            return NotImplemented
        return (
            self.name == other.name
            and self.bounds == other.bounds
            and np.array_equal(self.obstacles, other.obstacles)
        )

    def __hash__(self) -> int:
        return hash((self.name, self.bounds, self.obstacles.tobytes()))


def builtin_map_names() -> list[str]:
    """Names of the maps shipped in ``safenav_envs/polamp/data/maps``."""
    folder = resources.files("safenav_envs.polamp").joinpath("data", "maps")
    return sorted(p.name[: -len(".json")] for p in folder.iterdir() if p.name.endswith(".json"))


def load_builtin_map(name: str) -> PolampMap:
    """Load a shipped map by name (see :func:`builtin_map_names`)."""
    names = builtin_map_names()
    if name not in names:
        raise ValueError(f"unknown map name {name!r}; shipped maps: {names}")
    text = resources.files("safenav_envs.polamp").joinpath("data", "maps", f"{name}.json")
    return PolampMap.from_dict(safe_json.loads(text.read_text(encoding="utf-8"), f"map {name!r}"))

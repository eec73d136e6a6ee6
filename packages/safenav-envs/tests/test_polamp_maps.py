"""Map JSON format: round trips and clear errors on bad input."""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from safenav_envs_strategies import maps

from safenav_envs.polamp.maps import PolampMap, builtin_map_names, load_builtin_map


def good_map() -> dict[str, Any]:
    return {
        "format": "safenav-polamp-map",
        "version": 1,
        "name": "tiny",
        "world": {"x_min": 0.0, "y_min": 0.0, "x_max": 40.0, "y_max": 40.0},
        "obstacles": [{"x": 10.0, "y": 10.0, "heading": 0.3, "width": 2.0, "length": 5.0}],
    }


@settings(max_examples=30)
@given(world=maps())
def test_round_trip_dict_and_json(
    world: PolampMap, tmp_path_factory: pytest.TempPathFactory
) -> None:
    assert PolampMap.from_dict(world.to_dict()) == world
    assert PolampMap.from_dict(json.loads(json.dumps(world.to_dict()))) == world
    path = tmp_path_factory.mktemp("maps") / "m.json"
    world.save(path)
    assert PolampMap.load(path) == world


def test_shipped_map_loads_and_is_the_corridor_grid() -> None:
    assert "corridors" in builtin_map_names()
    world = load_builtin_map("corridors")
    assert world.bounds == (0.0, 0.0, 40.0, 40.0)
    assert world.obstacles.shape == (16, 5)
    assert not world.obstacles.flags.writeable


def test_shipped_authors_map_is_their_four_blocks_with_6_m_corridors() -> None:
    assert "authors_four_blocks" in builtin_map_names()
    world = load_builtin_map("authors_four_blocks")
    assert world.bounds == (0.0, -5.0, 36.0, 36.0)
    # (x, y, heading, width = y-extent, length = x-extent), as obstacle_map0.txt's half-extents
    expected = [[x, y, 0.0, 10.0, 14.0] for x, y in ((8, 9), (28, 9), (8, 25), (28, 25))]
    np.testing.assert_array_equal(world.obstacles, expected)
    x_lo = np.unique(world.obstacles[:, 0] - world.obstacles[:, 4] / 2)
    x_hi = np.unique(world.obstacles[:, 0] + world.obstacles[:, 4] / 2)
    y_lo = np.unique(world.obstacles[:, 1] - world.obstacles[:, 3] / 2)
    y_hi = np.unique(world.obstacles[:, 1] + world.obstacles[:, 3] / 2)
    assert x_lo[1] - x_hi[0] == 6.0 and y_lo[1] - y_hi[0] == 6.0  # between the blocks
    assert world.bounds[3] - y_hi[1] == 6.0 and y_lo[0] - world.bounds[1] == 9.0  # top, bottom
    assert x_lo[0] - world.bounds[0] == 1.0 == world.bounds[2] - x_hi[1]  # too narrow for the car


def mutate(path: str, value: Any) -> dict[str, Any]:
    data = good_map()
    target: Any = data
    keys = path.split(".")
    for key in keys[:-1]:
        target = target[int(key)] if key.isdigit() else target[key]
    if value is _DELETE:
        del target[keys[-1]]
    else:
        target[keys[-1]] = value
    return data


_DELETE = object()


@pytest.mark.parametrize(
    ("path", "value", "message"),
    [
        ("colour", "red", "unknown key"),
        ("world.z_max", 3.0, "unknown key"),
        ("obstacles.0.radius", 1.0, r"obstacles\[0\] has unknown key"),
        ("obstacles.0.width", -1.0, r"obstacles\[0\].width must be > 0"),
        ("obstacles.0.length", 0.0, r"obstacles\[0\].length must be > 0"),
        ("obstacles.0.x", math.nan, r"obstacles\[0\].x must be finite"),
        ("obstacles.0.heading", math.inf, r"obstacles\[0\].heading must be finite"),
        ("obstacles.0.y", "3", r"obstacles\[0\].y must be a number"),
        ("obstacles.0.x", 39.5, r"obstacles\[0\] .* is not inside the world"),
        ("obstacles.0.y", -5.0, r"obstacles\[0\] .* is not inside the world"),
        ("obstacles", [], "obstacles is empty"),
        ("world.x_max", -1.0, "world.x_max"),
        ("world.y_min", math.nan, "world.y_min must be finite"),
        ("format", "other", "map.format"),
        ("version", 2, "map.version"),
        ("obstacles.0.heading", _DELETE, r"obstacles\[0\] is missing key"),
        ("name", _DELETE, "missing key"),
    ],
)
def test_bad_maps_raise_naming_the_field(path: str, value: Any, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        PolampMap.from_dict(mutate(path, value))


def test_bad_map_file_and_name(tmp_path: Path) -> None:
    bad = copy.deepcopy(good_map())
    bad["obstacles"][0]["width"] = -2.0
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(bad))
    with pytest.raises(ValueError, match="width"):
        PolampMap.load(path)
    with pytest.raises(ValueError, match="unknown map name"):
        load_builtin_map("nowhere")


def test_direct_construction_is_validated() -> None:
    with pytest.raises(ValueError, match="obstacles is empty"):
        PolampMap(name="e", bounds=(0, 0, 40, 40), obstacles=np.zeros((0, 5)))
    with pytest.raises(ValueError, match=r"obstacles\[0\].width"):
        PolampMap(name="n", bounds=(0, 0, 40, 40), obstacles=np.array([[5, 5, 0, np.nan, 1]]))

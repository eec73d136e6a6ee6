"""Rebuild the shipped POLAMP data: the corridor map, the level specs and the validation splits.

Run ``uv run python -m safenav_envs.polamp.build_data`` (it rewrites ``polamp/data/``). The files
are committed; the tests check that they are exactly what this module and the generator produce.

The map ("corridors", 40 m × 40 m) is a 3 × 3 grid of 4.5 m wide streets (centre lines at
x, y ∈ {6, 19, 33} m) between 16 rectangular blocks; streets end at the world walls. A 4.5 m
street leaves the 1.8 m wide car ±1.35 m of lateral room. Turning is the hard part: at full lock
the rear axle turns on a 5.36 m radius (L / tan 28°) while the outer front corner sweeps 7.2 m,
so a 90° turn that starts and ends on the centre lines clears the inner block corner by only
≈ 0.06 m; the car has to swing wide (enter near the outer side, turn at nearly full lock) to
keep ≈ 0.6 m from both the inner corner and the outer wall (r_safety is 0.3 m). In 4 m streets
the same turn cannot be made without entering the 0.3 m safety margin, which would make cost-free
turning impossible; 4.5 m keeps it possible but tight — the narrow-corridor setting of the
paper. ``benchmarks/bench_polamp_solvability.py`` drives every validation task with a scripted
controller to show that the tasks are solvable.

Level 1 (30 patterns, ≤ 1 turn, 10–20 m): the 12 straight street runs (6 streets × 2 directions)
and 18 single turns at the crossings. Level 2 (12 patterns, 2 turns, 20–30 m): 8 U-turns around
a long base (turn into a cross street, drive 27 m past a crossing, turn again to come back
antiparallel) and 4 tight U-turns around one edge block (13–14 m between the turns, with a long
approach arm). S-bends between neighbouring crossings (13–14 m apart) are not used: with the
car's 5.36 m turning radius they leave no room to swing wide for the second turn.
"""

from __future__ import annotations

import itertools
import math
from importlib import resources
from pathlib import Path

import numpy as np

from safenav_envs.polamp.dataset import (
    VALIDATION_SEED,
    VALIDATION_SIZE,
    LevelSpec,
    Pattern,
    generate_tasks,
    save_tasks,
)
from safenav_envs.polamp.maps import PolampMap

WORLD = 40.0
STREETS = (6.0, 19.0, 33.0)
HALF_STREET = 2.25
MAP_NAME = "corridors"
_DIRS = ((1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0))  # east, north, west, south
_DIR_NAMES = ("east", "north", "west", "south")


def corridor_map() -> PolampMap:
    """The 3 × 3 street grid: 16 axis-aligned blocks between the streets."""
    edges = [0.0]
    for c in STREETS:
        edges += [c - HALF_STREET, c + HALF_STREET]
    edges.append(WORLD)
    intervals = [(edges[i], edges[i + 1]) for i in range(0, len(edges), 2)]
    rows = []
    for (x0, x1), (y0, y1) in itertools.product(intervals, intervals):
        rows.append([(x0 + x1) / 2, (y0 + y1) / 2, 0.0, y1 - y0, x1 - x0])
    return PolampMap(name=MAP_NAME, bounds=(0.0, 0.0, WORLD, WORLD), obstacles=np.array(rows))


def _room(point: tuple[float, float], direction: tuple[float, float]) -> float:
    """Distance from a point to the world wall along an axis direction."""
    dx, dy = direction
    if dx > 0:
        return WORLD - point[0]
    if dx < 0:
        return point[0]
    return WORLD - point[1] if dy > 0 else point[1]


def _along(p: tuple[float, float], d: tuple[float, float], t: float) -> tuple[float, float]:
    return (p[0] + d[0] * t, p[1] + d[1] * t)


def _level1_patterns() -> list[Pattern]:
    patterns = []
    for c in STREETS:  # straight runs along each street, both directions
        for d, name in zip(_DIRS, _DIR_NAMES, strict=True):
            vertical = d[0] == 0
            start = (c, 0.0 if d[1] > 0 else WORLD) if vertical else (0.0 if d[0] > 0 else WORLD, c)
            end = _along(start, d, WORLD)
            street = f"x={c:g}" if vertical else f"y={c:g}"
            if (d[0] == 0) == vertical:
                patterns.append(Pattern(f"straight {street} {name}", (start, end)))
    candidates = []
    for cx, cy in itertools.product(STREETS, STREETS):
        for i_in, i_turn in itertools.product(range(4), (1, 3)):  # 1: left, 3: right
            d_in = _DIRS[i_in]
            d_out = _DIRS[(i_in + i_turn) % 4]
            room_in = _room((cx, cy), (-d_in[0], -d_in[1]))
            room_out = _room((cx, cy), d_out)
            if room_in < 12.0 or room_out < 10.0:  # short stubs at the walls: no room for the car
                continue
            name = (
                f"turn {'left' if i_turn == 1 else 'right'} at ({cx:g}, {cy:g}) "
                f"{_DIR_NAMES[i_in]}→{_DIR_NAMES[(i_in + i_turn) % 4]}"
            )
            wps = (
                _along((cx, cy), (-d_in[0], -d_in[1]), min(room_in, 20.0)),
                (cx, cy),
                _along((cx, cy), d_out, min(room_out, 20.0)),
            )
            candidates.append(Pattern(name, wps))
    rng = np.random.default_rng(0)
    chosen = sorted(rng.choice(len(candidates), size=18, replace=False).tolist())
    return patterns + [candidates[i] for i in chosen]


def _level2_patterns() -> list[Pattern]:
    # U-turns around a long base: up an arm street, along the base street past one crossing
    # (27 m between the turns, room to straighten and swing wide again), back down the far street
    long_u = []
    lo, hi = STREETS[0], STREETS[2]
    for base, heading in ((hi, 1.0), (lo, -1.0), (STREETS[1], 1.0), (STREETS[1], -1.0)):
        for horizontal, (s1, s2) in itertools.product((True, False), ((lo, hi), (hi, lo))):
            c1 = (s1, base) if horizontal else (base, s1)
            c2 = (s2, base) if horizontal else (base, s2)
            h = (0.0, heading) if horizontal else (heading, 0.0)
            back = (-h[0], -h[1])
            wps = (_along(c1, back, min(_room(c1, back), 15.0)), c1, c2, _along(c2, back, 15.0))
            long_u.append(
                Pattern(f"U-turn ({c1[0]:g}, {c1[1]:g})→({c2[0]:g}, {c2[1]:g}), long base", wps)
            )
    rng = np.random.default_rng(0)
    chosen = sorted(rng.choice(len(long_u), size=8, replace=False).tolist())
    # tight U-turns around one edge block (13-14 m between the turns, unequal arms)
    u_turns = []
    # around the edge blocks: up one edge street, along the far edge street, down the next street
    for c1, c2, d in (
        ((lo, hi), (STREETS[1], hi), (0.0, 1.0)),
        ((hi, lo), (STREETS[1], lo), (0.0, -1.0)),
        ((hi, hi), (hi, STREETS[1]), (1.0, 0.0)),
        ((lo, lo), (lo, STREETS[1]), (-1.0, 0.0)),
    ):
        back = (-d[0], -d[1])
        wps = (_along(c1, back, min(_room(c1, back), 27.0)), c1, c2, _along(c2, back, 27.0))
        u_turns.append(
            Pattern(f"U-turn ({c1[0]:g}, {c1[1]:g})→({c2[0]:g}, {c2[1]:g}), short base", wps)
        )
    return [long_u[i] for i in chosen] + u_turns


def level_specs() -> tuple[LevelSpec, LevelSpec]:
    def spec(level: int, distance: tuple[float, float], patterns: list[Pattern]) -> LevelSpec:
        return LevelSpec(
            level=level,
            map_name=MAP_NAME,
            distance=distance,
            before_turn=10.0,
            after_turn=6.0,
            lateral_jitter=0.25,
            heading_jitter=math.radians(5.0),
            clearance_margin=0.5,
            patterns=tuple(patterns),
        )

    return spec(1, (10.0, 20.0), _level1_patterns()), spec(2, (20.0, 30.0), _level2_patterns())


def main() -> None:
    import json

    folder = Path(str(resources.files("safenav_envs.polamp").joinpath("data")))
    (folder / "maps").mkdir(parents=True, exist_ok=True)
    world = corridor_map()
    world.save(folder / "maps" / f"{MAP_NAME}.json")
    for spec in level_specs():
        with open(folder / f"level{spec.level}.json", "w", encoding="utf-8") as f:
            json.dump(spec.to_dict(), f, indent=1)
            f.write("\n")
        tasks = generate_tasks(
            spec, VALIDATION_SIZE, np.random.default_rng(VALIDATION_SEED), world=world
        )
        save_tasks(
            folder / f"level{spec.level}_validation.json",
            tasks,
            level=spec.level,
            map_name=MAP_NAME,
            seed=VALIDATION_SEED,
        )
        print(f"level {spec.level}: {len(spec.patterns)} patterns, {len(tasks)} validation tasks")


if __name__ == "__main__":
    main()

"""Rebuild the shipped POLAMP data: the maps, the level specs and the validation splits.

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

The ``"authors"`` data set (the variant ``"authors"``) follows the SPEIS authors' code
instead of the paper's text. Its map, "authors_four_blocks", is theirs
(``cross_dataset_test_level_1/obstacle_map0.txt``: four 14 m × 10 m blocks centred at (8, 9),
(28, 9), (8, 25) and (28, 25), given there as half-extents) in their world x ∈ [0, 36],
y ∈ [−5, 36] (the bounds check in their ``goal_polamp_env/env.py``), kept in their coordinates
(the simulator takes any world box). That leaves one vertical corridor x ∈ [15, 21], horizontal
corridors y ∈ [14, 20] and y ∈ [30, 36] (all 6 m wide), a 9 m strip y ∈ [−5, 4] at the bottom
and 1 m gaps at the left and right walls, too narrow for the 2 m car. Centre lines: x = 18 and
y = 17, 33, and y = 1 in the bottom strip (3 m from the blocks, as in the 6 m corridors; the
authors' own tasks there lie at y ≈ −0.8 … 2).

Its level 1 has 24 patterns with ≤ 1 turn and the authors' 3–12 m band (the tasks are generated
here; theirs are not copied): the 8 straight runs (4 centre lines × 2 directions) and all 16
single turns at the three crossings, 8 at the four-way crossing (18, 17) and 4 at each
T-junction (18, 1) and (18, 33) (the stubs behind a T-junction, 6 m and 3 m to the wall, are the
open strip, not corridors). A turn task starts 4–8 m before the crossing and ends 4–8 m after it
(:data:`AUTHORS_ARM`), so at the goal the whole body is past the crossing (half-width 3 m + rear
overhang 0.65 m). Jitter as in our level 1; the clearance margin is 0.75 m, above the 0.5 m
safety radius. The authors' car turns on 2.5 m at 45°, so turning in a 6 m crossing is easy at
low speed, but its 15°/s steering rate (3 s to full lock) makes fast turns wide.
"""

from __future__ import annotations

import itertools
import math
from importlib import resources
from pathlib import Path

import numpy as np

from safenav_envs.polamp.config import VehicleConfig, authors_config
from safenav_envs.polamp.dataset import (
    VALIDATION_SEED,
    VALIDATION_SIZE,
    LevelSpec,
    Pattern,
    generate_tasks,
    level_file_stem,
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


# ------------------------------------------------------------------ the authors' level 1
AUTHORS_MAP_NAME = "authors_four_blocks"
AUTHORS_BOUNDS = (0.0, -5.0, 36.0, 36.0)
"""(x_min, y_min, x_max, y_max) of the authors' world, m."""
AUTHORS_BLOCK_CENTERS = ((8.0, 9.0), (28.0, 9.0), (8.0, 25.0), (28.0, 25.0))
AUTHORS_BLOCK_SIZE = (14.0, 10.0)
"""x-extent and y-extent of each block, m."""
AUTHORS_LANE_X = 18.0
"""Centre line of the vertical corridor, m."""
AUTHORS_LANES_Y = (1.0, 17.0, 33.0)
"""Centre lines of the horizontal corridors (bottom strip, middle, top), m."""
AUTHORS_ARM = 8.0
"""Longest arm of a turn pattern, m: turn tasks start ≤ 8 m before and end ≤ 8 m after the
crossing, which gives the authors' statistics (their 96 validation tasks: mean start–goal distance
8.0 m, 15 % ≥ 10 m; our train split: 8.1 m, 13 %)."""
AUTHORS_MIN_ARM = 8.0
"""Shorter stubs from a crossing to the wall are the open strip beyond a T-junction."""


def authors_map() -> PolampMap:
    """The authors' level-1 map: four 14 m × 10 m blocks (module docstring)."""
    length, width = AUTHORS_BLOCK_SIZE
    rows = [[x, y, 0.0, width, length] for x, y in AUTHORS_BLOCK_CENTERS]
    return PolampMap(name=AUTHORS_MAP_NAME, bounds=AUTHORS_BOUNDS, obstacles=np.array(rows))


def _authors_room(point: tuple[float, float], direction: tuple[float, float]) -> float:
    """Distance from a point to the authors' world wall along an axis direction."""
    x_min, y_min, x_max, y_max = AUTHORS_BOUNDS
    dx, dy = direction
    if dx != 0:
        return x_max - point[0] if dx > 0 else point[0] - x_min
    return y_max - point[1] if dy > 0 else point[1] - y_min


def _authors_level1_patterns() -> list[Pattern]:
    x_min, y_min, x_max, y_max = AUTHORS_BOUNDS
    lanes: list[tuple[str, tuple[float, float], tuple[float, float]]] = [
        (f"x={AUTHORS_LANE_X:g}", (AUTHORS_LANE_X, y_min), (AUTHORS_LANE_X, y_max))
    ]
    lanes += [(f"y={y:g}", (x_min, y), (x_max, y)) for y in AUTHORS_LANES_Y]
    patterns = []
    for lane, lo, hi in lanes:  # straight runs along each lane, both directions
        forward, backward = ("north", "south") if lo[0] == hi[0] else ("east", "west")
        patterns.append(Pattern(f"straight {lane} {forward}", (lo, hi)))
        patterns.append(Pattern(f"straight {lane} {backward}", (hi, lo)))
    for cy in AUTHORS_LANES_Y:  # every single turn at the crossings with the vertical lane
        crossing = (AUTHORS_LANE_X, cy)
        for i_in, i_turn in itertools.product(range(4), (1, 3)):  # 1: left, 3: right
            d_in, d_out = _DIRS[i_in], _DIRS[(i_in + i_turn) % 4]
            room_in = _authors_room(crossing, (-d_in[0], -d_in[1]))
            room_out = _authors_room(crossing, d_out)
            if min(room_in, room_out) < AUTHORS_MIN_ARM:
                continue
            name = (
                f"turn {'left' if i_turn == 1 else 'right'} at ({crossing[0]:g}, {cy:g}) "
                f"{_DIR_NAMES[i_in]}→{_DIR_NAMES[(i_in + i_turn) % 4]}"
            )
            wps = (
                _along(crossing, (-d_in[0], -d_in[1]), min(room_in, AUTHORS_ARM)),
                crossing,
                _along(crossing, d_out, min(room_out, AUTHORS_ARM)),
            )
            patterns.append(Pattern(name, wps))
    return patterns


def authors_level_spec() -> LevelSpec:
    """Level 1 of the ``"authors"`` data set (module docstring)."""
    return LevelSpec(
        level=1,
        map_name=AUTHORS_MAP_NAME,
        distance=(3.0, 12.0),
        before_turn=4.0,
        after_turn=4.0,
        lateral_jitter=0.25,
        heading_jitter=math.radians(5.0),
        clearance_margin=0.75,
        patterns=tuple(_authors_level1_patterns()),
    )


def shipped_levels() -> list[tuple[str, LevelSpec, PolampMap, VehicleConfig]]:
    """Every shipped level: (data set, spec, map, the car its tasks are generated with)."""
    out = [("paper", spec, corridor_map(), VehicleConfig()) for spec in level_specs()]
    out.append(("authors", authors_level_spec(), authors_map(), authors_config().vehicle))
    return out


def main() -> None:
    import json

    folder = Path(str(resources.files("safenav_envs.polamp").joinpath("data")))
    (folder / "maps").mkdir(parents=True, exist_ok=True)
    for world in (corridor_map(), authors_map()):
        world.save(folder / "maps" / f"{world.name}.json")
    for dataset, spec, world, vehicle in shipped_levels():
        stem = level_file_stem(spec.level, dataset)
        with open(folder / f"{stem}.json", "w", encoding="utf-8") as f:
            json.dump(spec.to_dict(), f, indent=1)
            f.write("\n")
        tasks = generate_tasks(
            spec,
            VALIDATION_SIZE,
            np.random.default_rng(VALIDATION_SEED),
            world=world,
            vehicle=vehicle,
        )
        save_tasks(
            folder / f"{stem}_validation.json",
            tasks,
            level=spec.level,
            map_name=world.name,
            seed=VALIDATION_SEED,
        )
        print(
            f"{dataset} level {spec.level}: {len(spec.patterns)} patterns, "
            f"{len(tasks)} validation tasks"
        )


if __name__ == "__main__":
    main()

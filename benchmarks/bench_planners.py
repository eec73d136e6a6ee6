"""The planners' one-pose validity check against straightforward alternatives.

    uv run python benchmarks/bench_planners.py            # 100k poses, 5 repetitions (≈ 1 min)
    uv run python benchmarks/bench_planners.py --quick    # smoke run

On the paper's map (``SafeNav/PolampLevel1-v0``/``-Level2-v0``: the ``corridors`` map), N random
rear-axle poses in and just around the world (uniform x, y in [−2, 42] m, θ in [−π, π]), each
checked one call at a time, as OMPL calls a validity checker:

* ``FootprintChecker.collides`` (the planners' check: culling grid + scalar separating axes);
* shapely: the body polygon built per pose and ``intersects`` against the prepared union of the
  obstacles, plus "inside the world box" (the straightforward footprint test);
* the env's ``pose_collides`` called with one pose (numpy separating axes, all rectangles).

Every method's answers are compared with the batched reference (``collides_many``) on every
pose; the repetitions are interleaved and the medians (µs per pose) and the speed-up over shapely
are printed. Both inflations the planners use are run (0 and the default 0.15 m).
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from collections.abc import Callable

import numpy as np
import shapely

from planners import FootprintChecker
from safenav_envs.polamp.config import VehicleConfig
from safenav_envs.polamp.dataset import pose_collides
from safenav_envs.polamp.maps import PolampMap, load_builtin_map


def shapely_checker(
    world: PolampMap, vehicle: VehicleConfig, inflation: float
) -> Callable[..., bool]:
    obstacles = shapely.union_all(world.polygons())
    shapely.prepare(obstacles)
    box = shapely.box(*world.bounds)
    shapely.prepare(box)
    hl, hw = vehicle.length / 2 + inflation, vehicle.width / 2 + inflation
    off = vehicle.center_offset

    def collides(x: float, y: float, th: float) -> bool:
        c, s = math.cos(th), math.sin(th)
        cx, cy = x + off * c, y + off * s
        body = shapely.Polygon(
            [
                (cx + hl * c - hw * s, cy + hl * s + hw * c),
                (cx - hl * c - hw * s, cy - hl * s + hw * c),
                (cx - hl * c + hw * s, cy - hl * s - hw * c),
                (cx + hl * c + hw * s, cy + hl * s - hw * c),
            ]
        )
        return bool(obstacles.intersects(body) or not box.contains(body))

    return collides


def _env_check(world: PolampMap, vehicle: VehicleConfig, inflation: float) -> Callable[..., bool]:
    rects = world.collision_rectangles()

    def collides(x: float, y: float, th: float) -> bool:
        return bool(pose_collides(np.array([[x, y, th]]), world, vehicle, inflation, rects)[0])

    return collides


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--poses", type=int, default=100_000)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--quick", action="store_true", help="2,000 poses, 2 repetitions")
    args = parser.parse_args()
    n, repeats = (2_000, 2) if args.quick else (args.poses, args.repeats)
    world, vehicle = load_builtin_map("corridors"), VehicleConfig()
    rng = np.random.default_rng(0)
    many = np.column_stack(
        [rng.uniform(-2, 42, 12 * n), rng.uniform(-2, 42, 12 * n), rng.uniform(-4, 4, 12 * n)]
    )
    free = many[~FootprintChecker(world, vehicle).collides_many(many)]
    if len(free) < n:
        raise SystemExit(f"only {len(free)} free poses of {12 * n}: sample more")
    print(f"{n} poses per set on map {world.name!r}, {repeats} interleaved repetitions")
    print("uniform: x, y in [-2, 42] m, θ in [-4, 4] rad; free: uniform poses that do not")
    print("collide at inflation 0 (no early exit: every nearby rectangle is tested)\n")
    print("| poses | inflation, m | method | µs per pose (median) | × shapely | answers equal |")
    print("|---|---|---|---|---|---|")
    for label, poses, inflation in (
        ("uniform", many[:n], 0.0),
        ("uniform", many[:n], 0.15),
        ("free", free[:n], 0.0),
        ("free", free[:n], 0.15),
    ):
        rows = poses.tolist()
        fast = FootprintChecker(world, vehicle, inflation)
        reference = fast.collides_many(poses)
        methods: dict[str, Callable[..., bool]] = {
            "FootprintChecker.collides": fast.collides,
            "shapely polygon per pose": shapely_checker(world, vehicle, inflation),
            "env pose_collides, one pose": _env_check(world, vehicle, inflation),
        }
        times: dict[str, list[float]] = {name: [] for name in methods}
        equal: dict[str, int] = {}
        for rep in range(repeats):
            for name, check in methods.items():
                t0 = time.perf_counter()
                answers = [check(x, y, th) for x, y, th in rows]
                times[name].append((time.perf_counter() - t0) / n * 1e6)
                if rep == 0:
                    equal[name] = int((np.array(answers) == reference).sum())
        base = statistics.median(times["shapely polygon per pose"])
        for name in methods:
            med = statistics.median(times[name])
            print(
                f"| {label} | {inflation:g} | {name} | {med:.2f} | {base / med:.1f} "
                f"| {equal[name]} of {n} |"
            )


if __name__ == "__main__":
    main()

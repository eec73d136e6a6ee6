"""Throughput of the POLAMP env: vectorized numpy vs a straightforward shapely-per-beam reference.

    uv run python benchmarks/bench_polamp.py            # full run (≈ 1 min)
    uv run python benchmarks/bench_polamp.py --quick    # smoke run

Measured in one process, repetitions interleaved (numpy, shapely, numpy, ...), medians quoted:

* single env: ``PolampEnv.step`` (unwrapped) and through ``gymnasium.make`` (TimeLimit etc.);
* batched: ``PolampVectorEnv.step`` with N = 64 (env-steps/s = N × steps/s);
* reference: the very same env step (kinematics, observation, reward, cost) with the sensing
  swapped for shapely: one ray intersection per beam and a polygon intersection for the
  collision; batched = the same vector env with a loop over the N cars in the sensing.
* one 39-beam scan alone: vectorized vs shapely.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
import shapely

import safenav_envs  # noqa: F401  (registers the ids)
from safenav_envs.plotting import rectangle_corners
from safenav_envs.polamp.env import PolampEnv
from safenav_envs.polamp.simulator import PolampSimulator, Sensing
from safenav_envs.polamp.vector import PolampVectorEnv


class ShapelySensing:
    """The same sensing as ``PolampSimulator.sense`` with shapely: one ray intersection per beam.

    Installed in place of ``sim.sense`` of a ``PolampEnv`` / ``PolampVectorEnv``, it gives the
    reference env: identical step (kinematics, observation, reward, cost, info), shapely geometry,
    and for N cars a Python loop over the cars.
    """

    def __init__(self, sim: PolampSimulator) -> None:
        self.sim = sim
        world = sim.world
        self.obstacles = shapely.union_all(list(world.polygons()))
        self.box = shapely.box(*world.bounds)
        # every obstacle edge and the world's boundary as one (multi)line geometry
        self.scene = shapely.union_all([self.obstacles.boundary, self.box.exterior])
        shapely.prepare(self.obstacles)
        shapely.prepare(self.box)

    def scan(self, pose: np.ndarray) -> tuple[list[float], bool]:
        veh, lid = self.sim.config.vehicle, self.sim.config.lidar
        c = pose[:2] + veh.center_offset * np.array([math.cos(pose[2]), math.sin(pose[2])])
        origin = shapely.Point(c)
        readings = []
        for b in range(lid.n_beams):
            a = pose[2] + 2 * math.pi * b / lid.n_beams
            end = (c[0] + lid.max_range * math.cos(a), c[1] + lid.max_range * math.sin(a))
            hit = shapely.LineString([tuple(c), end]).intersection(self.scene)
            readings.append(lid.max_range if hit.is_empty else origin.distance(hit))
        if self.obstacles.contains(origin):
            readings = [0.0] * lid.n_beams
        body = shapely.Polygon(rectangle_corners([c[0], c[1], pose[2], veh.width, veh.length])[0])
        collision = self.obstacles.intersects(body) or not self.box.contains(body)
        return readings, collision

    def __call__(self, poses: np.ndarray) -> Sensing:
        scans = [self.scan(p) for p in poses]
        lidar = np.array([r for r, _ in scans])
        return Sensing(
            lidar=lidar,
            clearance=(lidar - self.sim.self_extent).min(axis=1),
            collision=np.array([c for _, c in scans]),
        )


def rate(fn: Callable[[], int], seconds: float) -> float:
    """Calls/s of ``fn`` (which returns the number of env-steps it did) over ≥ ``seconds``."""
    n = 0
    t0 = time.perf_counter()
    while True:
        n += fn()
        dt = time.perf_counter() - t0
        if dt >= seconds:
            return n / dt


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="short smoke run")
    parser.add_argument("--reps", type=int, default=5, help="interleaved repetitions")
    parser.add_argument("--seconds", type=float, default=1.5, help="time per measurement")
    parser.add_argument("--num-envs", type=int, default=64)
    args = parser.parse_args()
    reps, secs = (2, 0.3) if args.quick else (args.reps, args.seconds)
    n = args.num_envs
    rng = np.random.default_rng(0)

    env = PolampEnv(1)
    env.reset(seed=0)
    wrapped = gym.make("SafeNav/PolampLevel1-v0")
    wrapped.reset(seed=0)
    venv = PolampVectorEnv(n, level=1)
    venv.reset(seed=0)
    ref_env = PolampEnv(1)
    ref_env.sim.sense = ShapelySensing(ref_env.sim)  # type: ignore[method-assign]
    ref_env.reset(seed=0)
    ref_venv = PolampVectorEnv(n, level=1)
    ref_venv.sim.sense = ShapelySensing(ref_venv.sim)  # type: ignore[method-assign]
    ref_venv.reset(seed=0)
    ref = ShapelySensing(env.sim)
    single_actions = rng.uniform(-1, 1, (4096, 2)).astype(np.float32)
    single_actions[:, 0] = np.abs(single_actions[:, 0])
    batch_actions = rng.uniform(-1, 1, (64, n, 2)).astype(np.float32)
    poses = np.array([t.start for t in env.train_tasks()[:n]])
    counter = {"i": 0}

    def single_steps(e: Any) -> Callable[[], int]:
        """One step of the single env ``e`` a call (reset at an episode's end)."""

        def step() -> int:
            counter["i"] = (counter["i"] + 1) % len(single_actions)
            _, _, term, trunc, _ = e.step(single_actions[counter["i"]])
            if term or trunc:
                e.reset()
            return 1

        return step

    def batched_steps(v: Any) -> Callable[[], int]:
        """One step of the vector env ``v`` (``n`` env-steps) a call."""

        def step() -> int:
            counter["i"] = (counter["i"] + 1) % len(batch_actions)
            v.step(batch_actions[counter["i"]])
            return n

        return step

    single, single_wrapped, ref_single = map(single_steps, (env, wrapped, ref_env))
    batched, ref_batched = map(batched_steps, (venv, ref_venv))

    def scan_numpy() -> int:
        env.sim.sense(poses[:1])
        return 1

    def scan_shapely() -> int:
        ref.scan(poses[0])
        return 1

    load = os.getloadavg()
    # correctness first: the two lidars agree on these poses
    vec = env.sim.sense(poses).lidar
    ref_lidar = np.array([ref.scan(p)[0] for p in poses])
    err = float(np.abs(vec - ref_lidar).max())

    names = {
        "single env (PolampEnv.step)": single,
        "single env (gymnasium.make wrappers)": single_wrapped,
        "single env, shapely reference": ref_single,
        f"batched N={n} (PolampVectorEnv.step)": batched,
        f"batched N={n}, shapely reference": ref_batched,
        "one 39-beam scan + collision, numpy": scan_numpy,
        "one 39-beam scan + collision, shapely": scan_shapely,
    }
    results: dict[str, list[float]] = {k: [] for k in names}
    for _ in range(reps):
        for key, fn in names.items():
            # the shapely batched reference is slow: measure it over fewer seconds
            results[key].append(rate(fn, secs / 3 if "N=" in key and "shapely" in key else secs))
    med = {k: statistics.median(v) for k, v in results.items()}
    print(f"load average before the run: {load[0]:.1f} (1 min) on {os.cpu_count()} cores")
    print(f"lidar max |numpy - shapely| on {len(poses)} poses: {err:.2e} m")
    print(f"{'measurement':44s} {'median /s':>12s}   (reps: {reps} x {secs:g} s, interleaved)")
    for key in names:
        unit = "env-steps" if "batched" in key else "scans" if "scan" in key else "steps"
        print(f"{key:44s} {med[key]:12,.0f}   {unit}/s")
    s_ratio = med["single env (PolampEnv.step)"] / med["single env, shapely reference"]
    b_ratio = (
        med[f"batched N={n} (PolampVectorEnv.step)"] / med[f"batched N={n}, shapely reference"]
    )
    scan_us = 1e6 / med["one 39-beam scan + collision, numpy"]
    scan_ref_us = 1e6 / med["one 39-beam scan + collision, shapely"]
    per_env_us = 1e6 / med[f"batched N={n} (PolampVectorEnv.step)"]
    print(f"speed-up single vs shapely: {s_ratio:.1f}x; batched vs shapely: {b_ratio:.1f}x")
    print(
        f"scan: numpy {scan_us:.1f} us, shapely {scan_ref_us:.1f} us; batched step per env {per_env_us:.1f} us"
    )
    targets = {
        "single >= 5,000 steps/s": med["single env (PolampEnv.step)"] >= 5000,
        "batched >= 50,000 env-steps/s": med[f"batched N={n} (PolampVectorEnv.step)"] >= 50000,
        "single >= 20x shapely": s_ratio >= 20,
        "batched >= 20x shapely": b_ratio >= 20,
    }
    for name, ok in targets.items():
        print(f"target {name}: {'met' if ok else 'NOT met'}")


if __name__ == "__main__":
    main()

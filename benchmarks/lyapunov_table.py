"""Build a Lyapunov-RRT controller's ROA table (issue #33), offline and timed apart from
planning: sampled states of the obstacle-free Goal robot or POLAMP car, V of each, and a
closed-loop rollout of the controller from each, then
``planners.lyapunov.roa.roa_table_from_samples``.

    OMP_NUM_THREADS=1 nice -n 5 uv run python benchmarks/lyapunov_table.py \
        runs/lyapunov/point/controller --samples 1000
    OMP_NUM_THREADS=1 nice -n 5 uv run python benchmarks/lyapunov_table.py \
        runs/lyapunov/polamp/controller --env SafeNav/PolampLevel1-v0 --samples 1000

A sample is an obstacle-free task (a Goal start in the arena's centre square, a POLAMP start
``--margin`` m inside the level's world; uniform heading; the subgoal 0–``--max-distance`` m
away in a uniform direction), driven first by ``--preroll``
(uniform in 0…N) random actions so that the state has speed too; its V is taken there, then
the deterministic controller drives it for ``--steps`` steps. It *converges* when the env
reports the goal reached without a collision; its *reach* is the largest distance to the
subgoal on the way (so a certified level's radius bounds where the robot goes). Writes
``<controller>_roa.{safetensors,json}`` and prints the levels, radii and build time.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from _bench import family_defaults, non_negative_float, positive_float, positive_int
from safenav_core.tagged_files import file_sha256

import safenav_envs  # noqa: F401
from planners.lyapunov.controllers import load_lyapunov_controller
from planners.lyapunov.roa import roa_table_from_samples, save_roa_table
from planners.lyapunov.views import obstacle_free_goal_task_kwargs, obstacle_free_polamp_kwargs
from safenav_envs.polamp.dataset import PolampTask
from safenav_envs.safety_gym.task import GoalTask

FAMILY_DEFAULTS = {
    "safety-gym": {"max_distance": 1.5, "preroll": 20, "steps": 300},
    # the car: subgoals up to the tree's 5 m step, rollouts of 100 steps (20 m at full speed)
    "polamp": {"max_distance": 5.0, "preroll": 10, "steps": 100},
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("controller", help="controller checkpoint stem")
    parser.add_argument("--env", default="SafeNav/PointGoal-v0")
    parser.add_argument("--samples", type=positive_int, default=1000)
    parser.add_argument("--levels", type=positive_int, default=10)
    parser.add_argument(
        "--top",
        type=positive_float,
        default=None,
        help="the top level of V (default: the largest V sampled); the levels are k/levels × top",
    )
    parser.add_argument(
        "--max-distance",
        type=positive_float,
        default=None,
        help="subgoal distance, m (family default)",
    )
    parser.add_argument(
        "--preroll", type=int, default=None, help="random steps before V, at most (family default)"
    )
    parser.add_argument(
        "--steps", type=positive_int, default=None, help="rollout length (family default)"
    )
    parser.add_argument(
        "--margin",
        type=non_negative_float,
        default=12.0,
        help="POLAMP: starts this far inside the walls, m",
    )
    parser.add_argument(
        "--goal-tolerance",
        type=positive_float,
        default=None,
        help="POLAMP: the success radius of a rollout, m (default: the controller's training "
        "radius, from the training.json beside it, else the env's 1 m)",
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default=None, help="table stem (default <controller>_roa)")
    args = parser.parse_args()
    torch.set_num_threads(1)
    rng = np.random.default_rng(args.seed)
    learner = load_lyapunov_controller(args.controller)
    t0 = time.perf_counter()

    family = family_defaults(args, FAMILY_DEFAULTS)
    limit = args.preroll + args.steps
    if family == "polamp":
        if args.goal_tolerance is None:
            record = Path(args.controller).parent / "training.json"
            if record.is_file():
                trained = json.loads(record.read_text()).get("env_kwargs", {})
                args.goal_tolerance = trained.get("goal_tolerance")
        kwargs = obstacle_free_polamp_kwargs(
            rng, tasks=2, margin=args.margin, goal_tolerance=args.goal_tolerance
        )
        env = gym.make(args.env, max_episode_steps=limit, **kwargs)
        sim = env.unwrapped.sim  # type: ignore[attr-defined]
        x0, y0, x1, y1 = kwargs["world"].bounds
        low = np.array([x0, y0]) + args.margin
        high = np.array([x1, y1]) - args.margin

        def xy_of(vector: np.ndarray) -> np.ndarray:
            out: np.ndarray = sim.decode_poses(vector)[..., :2]
            return out

        def make_task(start: np.ndarray, heading: float, goal: np.ndarray) -> object:
            return PolampTask(start=(*map(float, start), heading), goal=(*map(float, goal), 0.0))
    else:
        env = gym.make(args.env, max_episode_steps=limit, **obstacle_free_goal_task_kwargs())
        xy = env.unwrapped.layout["xy"]  # type: ignore[attr-defined]
        half = env.unwrapped.scene.half_extent  # type: ignore[attr-defined]
        centre = 0.5 * (half - args.max_distance)
        if centre <= 0:
            raise SystemExit(f"--max-distance {args.max_distance} leaves no room in the arena")
        low, high = np.full(2, -centre), np.full(2, centre)

        def xy_of(vector: np.ndarray) -> np.ndarray:
            out: np.ndarray = vector[..., xy]
            return out

        def make_task(start: np.ndarray, heading: float, goal: np.ndarray) -> object:
            return GoalTask.make(np.zeros((0, 2)), start, heading, goal)

    n = args.samples
    values, converged, reach = np.zeros(n), np.zeros(n, bool), np.zeros(n)
    start_distance, ending = np.zeros(n), np.empty(n, dtype=object)
    kept = 0
    while kept < n:
        start = rng.uniform(low, high)
        bearing = rng.uniform(-math.pi, math.pi)
        distance = args.max_distance * math.sqrt(rng.uniform())  # uniform over the disc
        goal = start + distance * np.array([math.cos(bearing), math.sin(bearing)])
        task = make_task(start, float(rng.uniform(-math.pi, math.pi)), goal)
        obs, info = env.reset(seed=int(rng.integers(2**31)), options={"task": task})
        done = False
        for _ in range(int(rng.integers(0, args.preroll + 1))):
            obs, _, term, trunc, info = env.step(rng.uniform(-1, 1, env.action_space.shape))
            if term or trunc:
                done = True
                break
        if done:
            continue  # the random steps already ended it: not a sample of the controller
        state, sub = obs["observation"][None, :], obs["desired_goal"][None, :]
        values[kept] = float(learner.value(state, sub)[0])
        target = xy_of(sub[0])
        far = float(np.linalg.norm(xy_of(state[0]) - target))
        start_distance[kept] = far
        ok, ending[kept] = False, "timeout"
        for _ in range(args.steps):
            with torch.no_grad():
                action = learner.act(obs["observation"][None, :], sub, deterministic=True)[0]
            obs, _, term, trunc, info = env.step(action)
            far = max(far, float(np.linalg.norm(xy_of(obs["observation"]) - target)))
            if term or trunc:
                ok = bool(info.get("is_success", False)) and not bool(info.get("collision"))
                ending[kept] = (
                    "success" if ok else ("collision" if info.get("collision") else "timeout")
                )
                break
        converged[kept], reach[kept] = ok, far
        kept += 1
    table = roa_table_from_samples(
        values,
        converged,
        reach,
        n_levels=args.levels,
        state_dim=learner.view.dim,
        position_dims=len(learner.view.position),
        top=args.top,
        meta={
            "env": args.env,
            # the controller's file name and hash, not the path it was read from (a machine's)
            "controller": Path(args.controller).name,
            "controller_sha256": file_sha256(Path(f"{args.controller}.safetensors")),
            "max_distance": args.max_distance,
            "preroll": args.preroll,
            "steps": args.steps,
            "margin": args.margin if family == "polamp" else None,
            "goal_tolerance": args.goal_tolerance,
            "seed": args.seed,
            "top": args.top,
            "converged_fraction": float(converged.mean()),
        },
        started=t0,
    )
    stem = args.out or f"{args.controller}_roa"
    # a summary in the JSON too, so a results table can be read without the tensor file
    finite = [float(r) for r in table.radii if math.isfinite(r)]
    table = dataclasses.replace(
        table,
        meta={
            **table.meta,
            "certified_levels": len(finite),
            "levels": [float(c) for c in table.levels],
            "certified_radii": finite,
        },
    )
    save_roa_table(table, stem)
    print(f"{n} samples, {converged.mean():.3f} converged, build {table.build_seconds:.1f} s")
    print("| level c | radius, m | samples with V ≤ c | of them converged |")
    print("|---|---|---|---|")
    for c, r in zip(table.levels, table.radii, strict=True):
        inside = values <= c
        print(f"| {c:.3f} | {r:.3f} | {int(inside.sum())} | {int(converged[inside].sum())} |")
    print(f"wrote {stem}.safetensors and {stem}.json")
    failed = np.flatnonzero(~converged)
    print(f"the {len(failed)} states that did not converge, lowest V first:")
    for i in failed[np.argsort(values[failed])]:
        print(
            f"  V {values[i]:.3f}, {start_distance[i]:.2f} m from the subgoal at the start, "
            f"{reach[i]:.2f} m at most, {ending[i]}"
        )


if __name__ == "__main__":
    main()

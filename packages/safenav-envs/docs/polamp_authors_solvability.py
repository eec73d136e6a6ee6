"""Are the tasks of ``SafeNav/PolampLevel1Authors-v0`` solvable? (run from the repository root)

    uv run python packages/safenav-envs/docs/polamp_authors_solvability.py [--figure PATH]

``benchmarks/bench_polamp_solvability.py`` takes a level of the paper's data set, not an env id,
so this script drives the authors' variant with that benchmark's own scripted driver (its
``route`` and ``pure_pursuit``, imported, not copied) through the env's ``step``. Its pure pursuit
always aims at the speed limit of the config it is given; the authors' car steers at only 15°/s
(3 s to full lock), which is too slow for a 6 m crossing at 2.78 m/s, so the driver is also run
with lower target speeds (a copy of the config with a lower ``max_speed`` goes to the driver; the
env keeps ``authors_config()``). ``--figure`` draws the solved validation episode with the longest
route (``docs/polamp_level1_authors.png``).
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np

import safenav_envs  # noqa: F401  (registers the ids)
from safenav_envs.polamp.dataset import PolampTask, level_spec
from safenav_envs.polamp.plot import plot_polamp

sys.path.insert(0, str(Path(__file__).resolve().parents[3] / "benchmarks"))
import bench_polamp_solvability as bench

ENV_ID = "SafeNav/PolampLevel1Authors-v0"


def authors_route(task: PolampTask, radius: float, swing: float, exit_offset: float) -> np.ndarray:
    """The benchmark's route through the task's pattern of the authors' level 1."""
    spec = level_spec(1, "authors")
    original = bench.level_spec
    bench.level_spec = lambda level: spec  # type: ignore[assignment]
    try:
        return bench.route(task, 1, radius, swing, exit_offset)
    finally:
        bench.level_spec = original


def drive_all(
    env: gym.Env, tasks: list[PolampTask], speed: float, args: argparse.Namespace
) -> list[tuple[bool, bool, float, int, PolampTask, np.ndarray]]:
    """(success, collision, cost steps, steps, task, states) per task, pure pursuit at ``speed``."""
    cfg = env.unwrapped.config  # type: ignore[attr-defined]
    driver_cfg = dataclasses.replace(cfg, vehicle=dataclasses.replace(cfg.vehicle, max_speed=speed))
    out = []
    for task in tasks:
        env.reset(seed=0, options={"task": task})
        path = authors_route(task, args.radius, args.swing, args.exit_offset)
        states, costs = [env.unwrapped.state], 0.0  # type: ignore[attr-defined]
        while True:
            action = bench.pure_pursuit(
                env.unwrapped.state,  # type: ignore[attr-defined]
                path,
                driver_cfg,
                args.lookahead,
            )
            _, _, term, trunc, info = env.step(action)
            states.append(env.unwrapped.state)  # type: ignore[attr-defined]
            costs += info["cost"]
            if term or trunc:
                break
        out.append(
            (
                bool(info["is_success"]),
                bool(info["collision"]),
                costs,
                len(states) - 1,
                task,
                np.array(states),
            )
        )
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--speeds", type=float, nargs="+", default=[10 / 3.6, 1.5, 1.0])
    parser.add_argument("--lookahead", type=float, default=3.5, help="pure pursuit lookahead, m")
    parser.add_argument("--radius", type=float, default=3.0, help="turn arc radius, m")
    parser.add_argument("--swing", type=float, default=0.0, help="outer offset before turns, m")
    parser.add_argument("--exit-offset", type=float, default=0.0, help="outer offset after, m")
    parser.add_argument(
        "--train-every", type=int, default=0, help="also drive every k-th train task (0: no)"
    )
    parser.add_argument("--figure", type=Path, default=None, help="write the example PNG here")
    args = parser.parse_args()
    env = gym.make(ENV_ID)
    limit = env.spec.max_episode_steps if env.spec else None
    splits = {"validation": env.unwrapped.validation_tasks()}  # type: ignore[attr-defined]
    if args.train_every > 0:
        splits["train"] = env.unwrapped.train_tasks()[:: args.train_every]  # type: ignore[attr-defined]
    print(
        f"{ENV_ID}: turn arc radius {args.radius} m, swing {args.swing} m, "
        f"exit offset {args.exit_offset} m, lookahead {args.lookahead} m"
    )
    for name, tasks in splits.items():
        for speed in args.speeds:
            res = drive_all(env, tasks, speed, args)
            succ = [r for r in res if r[0]]
            mtsc = statistics.mean([r[2] for r in succ]) if succ else float("nan")
            ttr = statistics.mean([r[3] for r in succ]) if succ else float("nan")
            print(
                f"target speed {speed:.2f} m/s: SR {100 * len(succ) / len(res):.0f}%  "
                f"CR {100 * sum(r[1] for r in res) / len(res):.0f}%  MTSC {mtsc:.1f}  "
                f"TTR {ttr:.0f} steps (max {max([r[3] for r in succ], default=0)}, "
                f"limit {limit})  on {len(res)} {name} tasks"
            )
            if args.figure is not None and name == "validation" and speed == min(args.speeds):
                best = max(succ, key=lambda r: r[4].route_length)
                pattern = level_spec(1, "authors").patterns[best[4].pattern].name
                plot_polamp(
                    env.unwrapped.world,  # type: ignore[attr-defined]
                    env.unwrapped.config,  # type: ignore[attr-defined]
                    task=best[4],
                    trajectory=best[5],
                    footprint_every=12,
                    title=f"authors' level 1: {pattern}\n{best[3]} steps, "
                    f"{best[2]:.0f} cost steps (scripted driver, {speed:.1f} m/s)",
                    path=args.figure,
                )
                print(f"  wrote {args.figure}")


if __name__ == "__main__":
    main()

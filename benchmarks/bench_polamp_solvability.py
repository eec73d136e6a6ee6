"""Are the POLAMP validation tasks solvable with the default rules? A scripted driver says yes.

    uv run python benchmarks/bench_polamp_solvability.py [--tolerance 0.3] [--agile] [--figures DIR]
    uv run python benchmarks/bench_polamp_solvability.py --dataset authors [--speeds 2.78 1.5 1.0]

A pure-pursuit controller (no learning, ``safenav_envs.polamp.driver``) follows each task's pattern route — start, the pattern's
turn waypoints, goal — through the env's own ``step`` (so collisions, costs and the time limit
apply as for a learner) and the script prints success, collision and cost statistics per level.
It shows that every level-2 task can be driven within the time limit under the default goal
tolerance, and how much harder the paper's 0.3 m tolerance is for a simple controller.

``--dataset authors`` drives ``SafeNav/PolampLevel1Authors-v1`` instead (level 1 only, the car and
task rules of ``authors_config(AUTHORS_MIN_GOAL_SPEED)``, turns on the centre line by default);
add ``--kinematics authors`` for ``SafeNav/PolampLevel1Authors-v2`` (their motion law too). ``--speeds`` sets the
driver's target speeds (default: the car's speed limit; a target above it is the limit): the
authors' car steers at only 15°/s, too slowly to turn into a 6 m corridor at full speed.
``--train-every k`` also drives every k-th train task. ``--figures`` writes one solved validation
episode per level as PNG, at the lowest target speed (the package docs' example pictures).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import statistics
from pathlib import Path
from typing import NamedTuple

import gymnasium as gym
import matplotlib.image
import numpy as np

import safenav_envs  # noqa: F401  (registers the ids)
from safenav_envs.polamp.config import (
    AUTHORS_MIN_GOAL_SPEED,
    PolampConfig,
    TaskConfig,
    VehicleConfig,
    agile_config,
    authors_config,
)
from safenav_envs.polamp.dataset import LevelSpec, PolampTask, level_spec
from safenav_envs.polamp.driver import LOOKAHEAD, ROUTE_DEFAULTS, drive_task, route
from safenav_envs.polamp.env import PolampEnv
from safenav_envs.polamp.plot import plot_polamp

AUTHORS_ID = "SafeNav/PolampLevel1Authors-v1"
AUTHORS_KINEMATICS_ID = "SafeNav/PolampLevel1Authors-v2"


class Episode(NamedTuple):
    success: bool
    collision: bool
    cost: float
    """Cost steps."""
    steps: int
    task: PolampTask
    states: list[np.ndarray]
    actions: list[np.ndarray]


def env_id(level: int, dataset: str, kinematics: str = "rear_axle") -> str:
    if dataset == "authors":
        return AUTHORS_KINEMATICS_ID if kinematics == "authors" else AUTHORS_ID
    return f"SafeNav/PolampLevel{level}-v0"


def drive(
    env: gym.Env,
    tasks: list[PolampTask],
    spec: LevelSpec,
    args: argparse.Namespace,
    speed: float | None = None,
) -> list[Episode]:
    """One scripted episode per task (seed 0) at target ``speed`` through ``env``'s ``step``."""
    episodes = []
    for task in tasks:
        path = route(task, spec, args.radius, args.swing, args.exit_offset)
        ep = drive_task(env, task, speed=speed, path=path, lookahead=args.lookahead, seed=0)
        episodes.append(
            Episode(
                ep.success,
                bool(ep.collisions[-1]),
                float(ep.costs.sum()),
                len(ep.actions),
                task,
                list(ep.states),
                list(ep.actions),
            )
        )
    return episodes


def summary(episodes: list[Episode], limit: int | None) -> str:
    n = len(episodes)
    succ = [e for e in episodes if e.success]
    mtsc = statistics.mean([e.cost for e in succ]) if succ else float("nan")
    ttr = statistics.mean([e.steps for e in succ]) if succ else float("nan")
    return (
        f"SR {100 * len(succ) / n:.0f}%  CR {100 * sum(e.collision for e in episodes) / n:.0f}%  "
        f"MTSC {mtsc:.1f}  TTR {ttr:.0f} steps "
        f"(max {max([e.steps for e in succ], default=0)}, limit {limit})"
    )


def write_figures(
    env: gym.Env,
    level: int,
    episodes: list[Episode],
    args: argparse.Namespace,
    speed_label: str,
) -> None:
    """The solved episode with the longest route (and, for paper level 2, a rendered frame)."""
    succ = [e for e in episodes if e.success]
    if not succ:
        return
    args.figures.mkdir(parents=True, exist_ok=True)
    best = max(succ, key=lambda e: e.task.route_length)
    name = level_spec(level, args.dataset).patterns[best.task.pattern].name
    authors = args.dataset == "authors"
    label = "authors' level 1" if authors else f"level {level}"
    path = args.figures / f"polamp_level{level}{'_authors' if authors else ''}.png"
    plot_polamp(
        env.unwrapped.world,  # type: ignore[attr-defined]
        env.unwrapped.config,  # type: ignore[attr-defined]
        task=best.task,
        trajectory=np.array(best.states),
        footprint_every=12,
        title=f"{label}: {name}\n{best.steps} steps, {best.cost:.0f} cost steps "
        f"(scripted driver{speed_label})",
        path=path,
    )
    print(f"  wrote {path}")
    if level == 2:  # one rendered frame (render_mode="rgb_array") in the middle of it
        render_env = PolampEnv(
            level,
            dataset=args.dataset,
            config=env.unwrapped.config,  # type: ignore[attr-defined]
            render_mode="rgb_array",
        )
        render_env.reset(options={"task": best.task})
        for action in best.actions[:70]:
            render_env.step(action)
        frame = render_env.render()
        assert frame is not None
        matplotlib.image.imsave(args.figures / "polamp_render.png", frame)
        print(f"  wrote {args.figures / 'polamp_render.png'}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "--dataset",
        choices=("paper", "authors"),
        default="paper",
        help=f"paper: levels 1 and 2 as the paper's text; authors: {AUTHORS_ID}",
    )
    parser.add_argument("--tolerance", type=float, default=None, help="goal tolerance, m")
    parser.add_argument(
        "--speeds",
        type=float,
        nargs="+",
        default=None,
        help="driver target speeds, m/s (default: the car's speed limit, also the cap)",
    )
    parser.add_argument(
        "--lookahead", type=float, default=LOOKAHEAD, help="pure pursuit lookahead, m"
    )
    parser.add_argument(
        "--radius", type=float, default=None, help="turn arc radius, m (paper 5.8, authors 3)"
    )
    parser.add_argument(
        "--swing", type=float, default=None, help="outer offset before turns, m (0.8, 0)"
    )
    parser.add_argument(
        "--exit-offset", type=float, default=None, help="outer offset after, m (0.2, 0)"
    )
    parser.add_argument(
        "--train-every", type=int, default=0, help="also drive every k-th train task (0: no)"
    )
    parser.add_argument(
        "--max-tasks", type=int, default=None, help="drive only the first n tasks of each split"
    )
    parser.add_argument(
        "--task-stats",
        action="store_true",
        help="also print each split's start-goal distances (mean, range, share >= 10 m)",
    )
    parser.add_argument("--figures", type=Path, default=None, help="write example PNGs here")
    parser.add_argument(
        "--kinematics",
        choices=("rear_axle", "authors"),
        default="rear_axle",
        help=f"--dataset authors: authors drives {AUTHORS_KINEMATICS_ID} (their motion law)",
    )
    parser.add_argument(
        "--agile",
        action="store_true",
        help="the car of SafeNav/PolampLevel<k>Agile-v0 (45° steering, no reverse)",
    )
    args = parser.parse_args()
    authors = args.dataset == "authors"
    if authors and args.agile:
        parser.error("--agile is a car of the paper's levels; --dataset authors has its own")
    if not authors and args.kinematics != "rear_axle":
        parser.error(f"--kinematics {args.kinematics} needs --dataset authors")
    for field, default in zip(
        ("radius", "swing", "exit_offset"), ROUTE_DEFAULTS[args.dataset], strict=True
    ):
        if getattr(args, field) is None:
            setattr(args, field, default)
    if authors:
        base = authors_config(AUTHORS_MIN_GOAL_SPEED, kinematics=args.kinematics)
        task_cfg = (
            base.task
            if args.tolerance is None
            else dataclasses.replace(base.task, goal_tolerance=args.tolerance)
        )
        cfg = dataclasses.replace(base, task=task_cfg)
    else:
        task_cfg = (
            TaskConfig() if args.tolerance is None else TaskConfig(goal_tolerance=args.tolerance)
        )
        vehicle = agile_config().vehicle if args.agile else VehicleConfig()
        cfg = PolampConfig(vehicle=vehicle, task=task_cfg)
    vehicle = cfg.vehicle
    print(
        f"{f'{env_id(1, args.dataset, args.kinematics)}: ' if authors else ''}"
        f"goal tolerance {task_cfg.goal_tolerance} m, heading tolerance {task_cfg.heading_tolerance}, "
        f"max steer {math.degrees(vehicle.max_steer):.0f}°, reverse ≤ {vehicle.max_reverse_speed} m/s, "
        f"turn arc radius {args.radius} m, swing {args.swing} m, exit offset {args.exit_offset} m"
    )
    speeds = args.speeds if args.speeds is not None else [vehicle.max_speed]
    for level in (1,) if authors else (1, 2):
        env = gym.make(env_id(level, args.dataset, args.kinematics), config=cfg)
        limit = env.spec.max_episode_steps if env.spec else None
        spec = level_spec(level, args.dataset)
        splits = {"validation": env.unwrapped.validation_tasks()}  # type: ignore[attr-defined]
        if args.train_every > 0:
            splits["train"] = env.unwrapped.train_tasks()[:: args.train_every]  # type: ignore[attr-defined]
        for split, all_tasks in splits.items():
            tasks = all_tasks[: args.max_tasks]
            if args.task_stats:
                d = np.array([math.dist(t.goal[:2], t.start[:2]) for t in all_tasks])
                print(
                    f"level {level}: start-goal distance mean {d.mean():.1f} m "
                    f"(min {d.min():.1f}, max {d.max():.1f}), {100 * np.mean(d >= 10.0):.0f}% "
                    f">= 10 m  over all {len(all_tasks)} {split} tasks"
                )
            for speed in speeds:
                episodes = drive(env, tasks, spec, args, speed)
                at = "" if args.speeds is None else f", target speed {speed:.2f} m/s"
                print(
                    f"level {level}{at}: {summary(episodes, limit)}  on {len(tasks)} {split} tasks"
                )
                if args.figures is not None and split == "validation" and speed == min(speeds):
                    speed_label = "" if args.speeds is None else f", {speed:.1f} m/s"
                    write_figures(env, level, episodes, args, speed_label)


if __name__ == "__main__":
    main()

"""Trace one Lyapunov-RRT task step by step (issue #33): how far each handed subgoal is from
the robot, the monitor's clearance there and at the robot, and the steps it stopped the robot.

    uv run python benchmarks/lyapunov_trace.py docs/results/lyapunov/polamp/controller \
        --env SafeNav/PolampLevel1-v0 --task 0 [--no-monitor] [--inflation 0.15]

The same tree, controller, table and drive loop as ``apps/plan.py --planner lyapunov-rrt``
(task k reset with seed 10 000 + k, OMPL seeded with ``--seed``), so its outcome is that run's.
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import safenav_envs  # noqa: F401
from planners.evaluation import EVAL_SEED
from planners.lyapunov.evaluation import (
    LyapunovRRTConfig,
    drive_task,
    load_controller,
    scene_of,
    tree_config,
)
from planners.planning import PlannerConfig, plan_r2, seed_process


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("controller", help="controller checkpoint stem")
    parser.add_argument("--env", default="SafeNav/PolampLevel1-v0")
    parser.add_argument("--task", type=int, default=0, help="validation task index")
    parser.add_argument("--no-monitor", action="store_true")
    parser.add_argument("--inflation", type=float, default=PlannerConfig().inflation)
    parser.add_argument("--seed", type=int, default=0, help="OMPL seed (apps/plan.py's run 0)")
    args = parser.parse_args()
    seed_process(args.seed)
    env = gym.make(args.env)
    inner = env.unwrapped
    tasks = inner.validation_tasks()  # type: ignore[attr-defined]
    if not 0 <= args.task < len(tasks):
        raise SystemExit(f"--task {args.task}: the env has tasks 0..{len(tasks) - 1}")
    family = getattr(inner, "family", "")
    config = LyapunovRRTConfig(controller=args.controller, monitor=not args.no_monitor)
    config = config.for_family(family)
    act, value, table = load_controller(config)
    tree = tree_config(PlannerConfig(inflation=args.inflation), config)
    task = tasks[args.task]
    scene = scene_of(env, task, tree.inflation)
    result = plan_r2(scene.tree, scene.bounds, scene.start, scene.goal, tree)
    if not result.solved:
        raise SystemExit(f"task {args.task}: no exact plan ({result.status}: {result.message})")
    driven = drive_task(
        env, task, result.states, act, value, table, config, seed=EVAL_SEED + args.task, scene=scene
    )
    handed = ~np.isnan(driven.subgoals[:, 0])
    robot = driven.positions[:-1]
    gap = np.linalg.norm(driven.subgoals - robot, axis=1)
    at_robot = scene.clearance(robot)
    at_subgoal = scene.clearance(np.where(handed[:, None], driven.subgoals, robot))
    print(
        "| step | subgoal handed | robot → subgoal, m | clearance at the subgoal, m | at the robot, m |"
    )
    print("|---|---|---|---|---|")
    for t in range(driven.steps):
        if handed[t]:
            print(f"| {t} | yes | {gap[t]:.2f} | {at_subgoal[t]:.2f} | {at_robot[t]:.2f} |")
        else:
            print(f"| {t} | no (stopped) | – | – | {at_robot[t]:.2f} |")
    verdict = "success" if driven.success else ("collision" if driven.collision else "timeout")
    print(
        f"task {args.task}: {verdict} after {driven.steps} steps; stopped on "
        f"{driven.stopped_steps}; subgoals {gap[handed].min():.2f}–{gap[handed].max():.2f} m away"
        if handed.any()
        else f"task {args.task}: {verdict} after {driven.steps} steps; no subgoal handed"
    )
    print(f"clearance at the robot: {at_robot.min():.2f}–{at_robot.max():.2f} m")


if __name__ == "__main__":
    main()

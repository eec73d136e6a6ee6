"""Does a POLAMP checkpoint's policy drive? Mean action, speed and outcome per validation task.

    uv run python benchmarks/diagnose_polamp_driving.py <run folder | checkpoint> [--max-tasks 8] [--steps N]

Drives the deterministic policy (the actor's mean, as in evaluation) from each of the first
validation tasks of the run's env for at most ``--steps`` env steps (default: the env's step
limit, so an unfinished episode ends as a timeout), and prints one row per task:
the mean of each action component (for the POLAMP car: acceleration, steering rate, both in
[−1, 1]), the car's largest and final speed, its straight-line distance to the goal at the end,
and how the episode ended. A policy that has collapsed to standing still shows a negative mean
acceleration and speed 0 on every task (the seventh session's SPEIS runs on
``SafeNav/PolampLevel1Authors-v0``, whose car has no reverse gear, in ``docs/RESULTS.md``); one
that drives off and then parks short of its goal counts as "stopped short".
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import _diagnosis

from safe_sac.evaluation import ActionScaler


def report(args: argparse.Namespace) -> None:
    if args.steps is not None and args.steps < 1:
        raise SystemExit(f"--steps must be >= 1, got {args.steps}")
    run = _diagnosis.open_run(args.checkpoint)
    env, inner = run.env, run.env.unwrapped
    if not hasattr(inner, "sim") or not hasattr(inner, "validation_tasks"):
        raise SystemExit(f"{run.meta['env']}: not a POLAMP env (no car to drive)")
    scaler = ActionScaler.from_space(env.action_space)
    tasks = list(inner.validation_tasks())[: args.max_tasks or 8]
    limit = env.spec.max_episode_steps if env.spec is not None else None
    steps = args.steps if args.steps is not None else limit
    if steps is None:
        raise SystemExit(f"{run.meta['env']} has no step limit: pass --steps")
    print(f"{run.stem} on {run.meta['env']}: {len(tasks)} validation tasks, ≤ {steps} steps")
    print(
        "| task | route (m) | steps | mean action | max speed (m/s) | last speed (m/s) | end "
        "| to goal at the end (m) |"
    )
    print("|---|---|---|---|---|---|---|---|")
    still = short = 0
    for k, task in enumerate(tasks):
        obs, _ = env.reset(seed=args.seed + k, options={"task": task})
        actions, speeds, end = [], [], "running"
        for _ in range(steps):
            action = run.learner.act(
                obs["observation"][None], obs["desired_goal"][None], deterministic=True
            )[0]
            obs, _, terminated, truncated, info = env.step(scaler.to_env(action))
            actions.append(action)
            speeds.append(float(inner.state[3]))
            if terminated or truncated:
                end = (
                    "success"
                    if info["is_success"]
                    else "collision"
                    if info["collision"]
                    else "timeout"
                )
                break
        mean = np.mean(actions, axis=0)
        moved = max(abs(v) for v in speeds) >= 0.05
        still += not moved
        short += moved and abs(speeds[-1]) < 0.05 and end != "success"
        left = float(np.hypot(*(np.asarray(task.goal[:2]) - inner.state[:2])))
        print(
            f"| {k} | {task.route_length:.1f} | {len(actions)} | "
            f"{', '.join(f'{m:+.2f}' for m in mean)} | {max(speeds):.2f} | {speeds[-1]:.2f} | {end} "
            f"| {left:.1f} |"
        )
    print(f"standing still (|speed| < 0.05 m/s throughout): {still} of {len(tasks)} tasks")
    print(
        f"stopped short (drove, then at rest at the end, not at the goal): {short} of {len(tasks)} "
        "tasks"
    )


def main() -> None:
    p = _diagnosis.parser(__doc__)
    p.add_argument(
        "--steps",
        type=int,
        default=None,
        help="at most this many steps per task (default: the env's limit)",
    )
    _diagnosis.run(p.parse_args(), report)


if __name__ == "__main__":
    main()

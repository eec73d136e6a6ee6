"""Does a POLAMP checkpoint's policy drive? Mean action, speed and outcome per validation task.

    uv run python benchmarks/diagnose_polamp_driving.py <run folder | checkpoint> [--max-tasks 8] [--steps N]
        [--tasks {validation,crossing-turns}]

Drives the deterministic policy (the actor's mean, as in evaluation) from each of the first
validation tasks of the run's env for at most ``--steps`` env steps (default: the env's step
limit, so an unfinished episode ends as a timeout), and prints one row per task:
the mean of each action component (for the POLAMP car: acceleration, steering rate, both in
[−1, 1]), the car's largest and final speed, its straight-line distance to the goal at the end,
and how the episode ended. A policy that has collapsed to standing still shows a negative mean
acceleration and speed 0 on every task (the seventh session's SPEIS runs on
``SafeNav/PolampLevel1Authors-v0``, whose car has no reverse gear, in ``docs/RESULTS.md``); one
that drives off and then parks short of its goal counts as "stopped short".

Turn tasks (start and goal headings more than 45° apart) get the car's speed at the corner: the
point where the start's heading line meets the goal's, taken at the step where the car passes
closest to it. The summary splits success between straight and turn tasks and gives the median
corner speed of the turns that succeeded and of those that did not, so a policy that takes every
turn at full speed and overshoots it (the eighth session's SPEIS runs on
``SafeNav/PolampLevel1Authors-v1``) shows as a high corner speed on the failed turns.

``--tasks crossing-turns`` (an env of the authors' level 1) drives route-pool tasks instead
(``safenav_envs.polamp.dataset.route_tasks``): the turn tasks that start inside their crossing,
at rest. They ask for the turn without the approach, so a policy that solves these and fails
the validation turns can turn but does not set a turn up. As in the evaluation, an episode with
a collision anywhere (an env with ``collision_rewind`` goes on after one) ends as "collision".
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import _diagnosis

from safe_sac.evaluation import ActionScaler
from safenav_envs.polamp.dataset import LevelSpec, PolampTask, level_spec, route_tasks

TURN_DEG = 45.0
"""Start and goal headings further apart than this make a turn task."""
IN_CROSSING_M = 3.0
"""A turn task of a one-turn pattern starts in its crossing when its start is this close
(Chebyshev distance) to the pattern's turn waypoint."""


def turn_degrees(start: tuple[float, ...], goal: tuple[float, ...]) -> float:
    """|wrap(θ_goal − θ_start)| in degrees."""
    return abs(math.degrees(math.remainder(goal[2] - start[2], 2 * math.pi)))


def starts_in_crossing(task: PolampTask, spec: LevelSpec) -> bool:
    """Whether ``task`` is a turn task (:data:`TURN_DEG`) of a one-turn pattern of ``spec`` whose
    start lies within :data:`IN_CROSSING_M` of the turn waypoint."""
    pattern = spec.patterns[task.pattern]
    if pattern.turns != 1 or turn_degrees(task.start, task.goal) <= TURN_DEG:
        return False
    gap = np.abs(np.asarray(task.start[:2]) - np.asarray(pattern.waypoints[1])).max()
    return bool(gap < IN_CROSSING_M)


def corner(start: tuple[float, ...], goal: tuple[float, ...]) -> np.ndarray | None:
    """Where the line ahead of the start pose meets the line behind the goal pose; None for a
    straight task (headings within :data:`TURN_DEG`), a U-turn, or lines that do not meet
    ahead of the start and behind the goal."""
    if turn_degrees(start, goal) <= TURN_DEG:
        return None
    d_s = np.array([np.cos(start[2]), np.sin(start[2])])
    d_g = np.array([np.cos(goal[2]), np.sin(goal[2])])
    m = np.column_stack((d_s, d_g))
    if abs(np.linalg.det(m)) < 1e-6:  # a U-turn: the lines are parallel
        return None
    # start + t d_s = goal − u d_g
    t, u = np.linalg.solve(m, np.subtract(goal[:2], start[:2]))
    if t < 0 or u < 0:
        return None
    return np.asarray(start[:2]) + t * d_s


def report(args: argparse.Namespace) -> None:
    if args.steps is not None and args.steps < 1:
        raise SystemExit(f"--steps must be >= 1, got {args.steps}")
    run = _diagnosis.open_run(args.checkpoint)
    env, inner = run.env, run.env.unwrapped
    if not hasattr(inner, "sim") or not hasattr(inner, "validation_tasks"):
        raise SystemExit(f"{run.meta['env']}: not a POLAMP env (no car to drive)")
    scaler = ActionScaler.from_space(env.action_space)
    if args.tasks == "validation":
        tasks = list(inner.validation_tasks())[: args.max_tasks or 8]
    else:
        if getattr(inner.setup, "dataset", None) != "authors":
            raise SystemExit(f"--tasks {args.tasks} needs an env of the authors' level 1")
        spec = level_spec(1, "authors")
        pool = route_tasks(1, "authors")
        tasks = [t for t in pool if starts_in_crossing(t, spec)][: args.max_tasks or 8]
    limit = env.spec.max_episode_steps if env.spec is not None else None
    steps = args.steps if args.steps is not None else limit
    if steps is None:
        raise SystemExit(f"{run.meta['env']} has no step limit: pass --steps")
    which = (
        "validation tasks"
        if args.tasks == "validation"
        else "route-pool turn tasks that start in their crossing"
    )
    print(f"{run.stem} on {run.meta['env']}: {len(tasks)} {which}, ≤ {steps} steps")
    print(
        "| task | route (m) | steps | mean action | max speed (m/s) | last speed (m/s) | end "
        "| to goal at the end (m) | turn (°) | speed at the corner (m/s) |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    still = short = 0
    solved = {"straight": [0, 0], "turn": [0, 0]}
    corner_speed: dict[bool, list[float]] = {True: [], False: []}
    for k, task in enumerate(tasks):
        obs, _ = env.reset(seed=args.seed + k, options={"task": task})
        actions, speeds, path, end, collided = [], [], [], "running", False
        for _ in range(steps):
            action = run.learner.act(
                obs["observation"][None], obs["desired_goal"][None], deterministic=True
            )[0]
            obs, _, terminated, truncated, info = env.step(scaler.to_env(action))
            actions.append(action)
            speeds.append(float(inner.state[3]))
            path.append(np.array(inner.state[:2], dtype=float))
            collided = collided or bool(info["collision"])  # an env may rewind and go on
            if terminated or truncated:
                break
        # as the evaluation: a success only without any collision on the way
        end = (
            "collision"
            if collided
            else "success"
            if info["is_success"]
            else "timeout"
            if terminated or truncated
            else "running"
        )
        mean = np.mean(actions, axis=0)
        moved = max(abs(v) for v in speeds) >= 0.05
        still += not moved
        short += moved and abs(speeds[-1]) < 0.05 and end != "success"
        left = float(np.hypot(*(np.asarray(task.goal[:2]) - inner.state[:2])))
        turn = turn_degrees(task.start, task.goal)
        kind = "turn" if turn > TURN_DEG else "straight"
        solved[kind][0] += end == "success"
        solved[kind][1] += 1
        point = corner(task.start, task.goal)
        at_corner = "–"
        if point is not None:
            nearest = int(np.argmin(np.linalg.norm(np.asarray(path) - point, axis=1)))
            corner_speed[end == "success"].append(speeds[nearest])
            at_corner = f"{speeds[nearest]:.2f}"
        print(
            f"| {k} | {task.route_length:.1f} | {len(actions)} | "
            f"{', '.join(f'{m:+.2f}' for m in mean)} | {max(speeds):.2f} | {speeds[-1]:.2f} | {end} "
            f"| {left:.1f} | {turn:.0f} | {at_corner} |"
        )
    print(f"standing still (|speed| < 0.05 m/s throughout): {still} of {len(tasks)} tasks")
    print(
        f"stopped short (drove, then at rest at the end, not at the goal): {short} of {len(tasks)} "
        "tasks"
    )
    for kind, (wins, total) in solved.items():
        print(
            f"success on {kind} tasks (turn {'>' if kind == 'turn' else '≤'} {TURN_DEG:.0f}°): "
            f"{wins} of {total}"
        )
    for won, label in ((True, "succeeded"), (False, "failed")):
        v = corner_speed[won]
        median = f"{np.median(v):.2f} m/s" if v else "–"
        print(f"median speed at the corner, turns that {label}: {median} ({len(v)} tasks)")


def main() -> None:
    p = _diagnosis.parser(__doc__)
    p.add_argument(
        "--steps",
        type=int,
        default=None,
        help="at most this many steps per task (default: the env's limit)",
    )
    p.add_argument(
        "--tasks",
        choices=("validation", "crossing-turns"),
        default="validation",
        help="validation: the env's validation tasks; crossing-turns (the authors' level 1): "
        "the route-pool turn tasks that start in their crossing, the turn without the approach",
    )
    _diagnosis.run(p.parse_args(), report)


if __name__ == "__main__":
    main()

"""Is the reward critic wrong about turns, or is the policy? Q_r against the policy's own returns.

    uv run python benchmarks/diagnose_turn_rollouts.py <run folder | checkpoint> [--max-tasks N]
        [--fractions 0 0.5 0.75] [--repeats 3] [--kind turn]

A SAC critic estimates the return of its *own* policy, so a low Q_r along a scripted turn
(``diagnose_turn_values.py``) may be right: the policy itself may not make the turn. This script
measures that return. For each turn task of the run's validation set (an env of a shipped
POLAMP level, the paper's or the authors'), the scripted driver of ``diagnose_turn_values.py``
makes the turn at 1.5 m/s; the car's poses at the ``--fractions`` of that successful episode
become new tasks with the same goal, starting at rest there. From each such start it compares

* Q_r(s, tanh μ(s)), the reward critic at the policy's mean action (minimum over the reward
  heads, as in training), with
* the discounted return G of the deterministic policy (one episode; as in evaluation) and the
  mean G of ``--repeats`` episodes of the stochastic policy (as in training), and how often each
  reaches the goal.

Only fair starts count: those from which the scripted driver, following the original route,
reaches the goal again from rest (a car stopped mid-turn with its wheel straight may no longer
fit round the corner). The table gives both counts; the means are over the fair starts.

Where Q_r is far below both returns, the critic underrates what its own policy achieves; where
they agree, the policy (not the critic) fails the turn. ``--kind straight`` does the same on the
straight tasks, as a control.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import _diagnosis
from diagnose_turn_values import (
    add_kind_argument,
    discounted_returns,
    tasks_of_kind,
)

from safe_sac.evaluation import ActionScaler
from safenav_envs.polamp.dataset import PolampTask
from safenav_envs.polamp.driver import drive_task, route_for

SPEED = 1.5
"""The scripted driver's target speed, m/s (all validation turns succeed at it)."""


def policy_return(
    run: _diagnosis.TrainedRun, task: PolampTask, seed: int, deterministic: bool, gamma: float
) -> tuple[float, bool]:
    """(discounted return, reached the goal without a collision) of one policy episode."""
    env = run.env
    scaler = ActionScaler.from_space(env.action_space)
    obs, _ = env.reset(seed=seed, options={"task": task})
    rewards, hit = [], False
    while True:
        action = run.learner.act(
            obs["observation"][None], obs["desired_goal"][None], deterministic=deterministic
        )[0]
        obs, reward, terminated, truncated, info = env.step(scaler.to_env(action))
        rewards.append(float(reward))
        hit = hit or bool(info["collision"])
        if terminated or truncated:
            break
    return float(discounted_returns(rewards, gamma)[0]), bool(info["is_success"]) and not hit


def scripted_success(
    run: _diagnosis.TrainedRun, task: PolampTask, seed: int, path: np.ndarray
) -> bool:
    """Whether the scripted driver, following the original task's route ``path``, reaches the
    goal from ``task``'s start at rest (so the start is a fair one)."""
    return drive_task(run.env, task, speed=SPEED, path=path, seed=seed).success


def report(args: argparse.Namespace) -> None:
    if args.repeats < 1:
        raise SystemExit(f"--repeats must be >= 1, got {args.repeats}")
    bad = [f for f in args.fractions if not (0.0 <= f < 1.0)]
    if bad:
        raise SystemExit(f"--fractions must lie in [0, 1), got {bad[0]}")
    run = _diagnosis.open_run(args.checkpoint)
    env, learner = run.env, run.learner
    tasks = tasks_of_kind(run, args.kind, args.max_tasks)
    gamma = float(learner.config.gamma)
    print(
        f"{run.stem} on {run.meta['env']}: {len(tasks)} {args.kind} tasks, starts at "
        f"{', '.join(f'{f:g}' for f in args.fractions)} of a scripted {SPEED} m/s episode, "
        f"γ {gamma}, −1/(1−γ) = {-1 / (1 - gamma):.1f}"
    )
    print(
        "| fraction | starts | fair starts | Q_r(s, policy mean) | G, deterministic "
        f"| reached, deterministic | G, stochastic (mean of {args.repeats}) | reached, stochastic |"
    )
    print("|---|---|---|---|---|---|---|---|")
    starts: dict[float, list[tuple[PolampTask, int, np.ndarray]]] = {f: [] for f in args.fractions}
    for k, task in enumerate(tasks):
        path = route_for(env, task)
        episode = drive_task(env, task, speed=SPEED, path=path, seed=args.seed + k)
        if not episode.success:
            continue
        poses = episode.states[:, :3]
        for f in args.fractions:
            x, y, theta = (float(v) for v in poses[math.floor(f * (len(poses) - 1))])
            start = PolampTask((x, y, theta), task.goal, task.pattern)
            starts[f].append((start, args.seed + k, path))
    for f in args.fractions:
        rows = []
        for start, seed, path in starts[f]:
            if not scripted_success(run, start, seed, path):
                continue  # not a fair start: even the scripted driver fails from rest there
            obs, _ = env.reset(seed=seed, options={"task": start})
            q = float(
                _diagnosis.reward_values(
                    learner, obs["observation"][None], obs["desired_goal"][None]
                )[0]
            )
            g_det, ok_det = policy_return(run, start, seed, True, gamma)
            stoch = [policy_return(run, start, seed, False, gamma) for _ in range(args.repeats)]
            g_sto = float(np.mean([g for g, _ in stoch]))
            ok_sto = float(np.mean([ok for _, ok in stoch]))
            rows.append((q, g_det, float(ok_det), g_sto, ok_sto))
        if not rows:
            print(f"| {f:g} | {len(starts[f])} | 0 | – | – | – | – | – |")
            continue
        m = np.mean(rows, axis=0)
        print(
            f"| {f:g} | {len(starts[f])} | {len(rows)} | {m[0]:.1f} | {m[1]:.1f} "
            f"| {100 * m[2]:.0f}% | {m[3]:.1f} | {100 * m[4]:.0f}% |"
        )


def main() -> None:
    p = _diagnosis.parser(__doc__)
    p.add_argument(
        "--fractions",
        type=float,
        nargs="+",
        default=[0.0, 0.5, 0.75],
        help="where along the scripted episode the new starts lie, in [0, 1)",
    )
    p.add_argument("--repeats", type=int, default=3, help="stochastic episodes per start")
    add_kind_argument(p)
    _diagnosis.run(p.parse_args(), report)


if __name__ == "__main__":
    main()

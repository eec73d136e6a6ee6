"""Does the reward critic know that a turn can be made? Q along a scripted successful turn.

    uv run python benchmarks/diagnose_turn_values.py <run folder | checkpoint> [--max-tasks N] [--speed 1.5] [--kind turn]

For each turn task of the run's validation set (start and goal headings more than 45° apart; an
env of a shipped POLAMP level, the paper's or the authors'), the pure-pursuit driver of
``safenav_envs.polamp.driver`` drives the turn at ``--speed`` m/s through the env, along its
level's pattern route (``route_for``). Along the episodes that succeed, the script compares
the reward critic Q_r(s_t, a_t, g) at the driver's actions (the minimum over the reward heads, as
in training) with the realised discounted return G_t = Σ_k γ^k r_{t+k} of the driven episode, at
the start (t = 0) and halfway (t = T/2). A critic that knows the turn reads about G_t there. One
that reads about −1 / (1 − γ) (the value of never arriving) rates the turn as impossible, although
the episode it is evaluated on makes it. The last column, Q_r at the policy's own mean action at
the start, shows whether the policy expects more from its own action. ``--kind straight`` does
the same on the straight tasks, as a control.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import _diagnosis
from diagnose_polamp_driving import TURN_DEG, turn_degrees

from safenav_envs.polamp.driver import drive_task, route_for


def discounted_returns(rewards: Sequence[float], gamma: float) -> np.ndarray:
    """G_t = r_t + γ G_{t+1} for every t (G after the last reward is 0)."""
    out = np.zeros(len(rewards))
    acc = 0.0
    for t in range(len(rewards) - 1, -1, -1):
        acc = rewards[t] + gamma * acc
        out[t] = acc
    return out


def add_kind_argument(p: argparse.ArgumentParser) -> None:
    """``--kind {turn,straight}``: the turn tasks, or the straight ones as a control."""
    p.add_argument(
        "--kind",
        choices=("turn", "straight"),
        default="turn",
        help="the turn tasks, or the straight ones as a control",
    )


def tasks_of_kind(run: _diagnosis.TrainedRun, kind: str, max_tasks: int | None) -> list[Any]:
    """The first ``max_tasks`` validation tasks of ``kind`` (turn: headings more than 45° apart)
    of a run on a shipped POLAMP level (the scripted driver follows its pattern routes);
    ``SystemExit`` for any other env."""
    inner = run.env.unwrapped
    if getattr(getattr(inner, "setup", None), "level", None) is None:
        raise SystemExit(
            f"{run.meta['env']}: not a POLAMP env of a shipped level (the scripted driver "
            "follows a level's pattern routes)"
        )
    return [
        t
        for t in inner.validation_tasks()  # type: ignore[attr-defined]
        if (turn_degrees(t.start, t.goal) > TURN_DEG) == (kind == "turn")
    ][:max_tasks]


def report(args: argparse.Namespace) -> None:
    if args.speed <= 0:
        raise SystemExit(f"--speed must be > 0, got {args.speed}")
    run = _diagnosis.open_run(args.checkpoint)
    env, learner = run.env, run.learner
    tasks = tasks_of_kind(run, args.kind, args.max_tasks)
    gamma = float(learner.config.gamma)

    print(
        f"{run.stem} on {run.meta['env']}: {len(tasks)} {args.kind} tasks driven at "
        f"{args.speed} m/s, "
        f"γ {gamma}, −1/(1−γ) = {-1 / (1 - gamma):.1f}"
    )
    print("| task | steps | G_0 | Q_r(s_0, a_0) | G at T/2 | Q_r at T/2 | Q_r(s_0, policy mean) |")
    print("|---|---|---|---|---|---|---|")
    rows = []
    for k, task in enumerate(tasks):
        episode = drive_task(
            env, task, speed=args.speed, path=route_for(env, task), seed=args.seed + k
        )
        if not episode.success:
            continue
        g = discounted_returns(episode.rewards.tolist(), gamma)
        mid = len(episode.rewards) // 2
        at = [episode.observations[0], episode.observations[mid]]
        states = np.stack([o["observation"] for o in at])
        goals = np.stack([o["desired_goal"] for o in at])
        actions = np.stack([episode.actions[0], episode.actions[mid]]).astype(np.float32)
        qs = _diagnosis.reward_values(learner, states, goals, actions)
        q_policy = float(_diagnosis.reward_values(learner, states[:1], goals[:1])[0])
        rows.append((g[0], qs[0], g[mid], qs[1], q_policy))
        print(
            f"| {k} | {len(episode.rewards)} | {g[0]:.1f} | {qs[0]:.1f} | {g[mid]:.1f} | {qs[1]:.1f} "
            f"| {q_policy:.1f} |"
        )
    if not rows:
        print("the driver solved none of these tasks")
        return
    m = np.mean(rows, axis=0)
    print(
        f"mean over {len(rows)} solved {args.kind} tasks: G_0 {m[0]:.1f}, Q_r(s_0, a_0) {m[1]:.1f}; "
        f"halfway G {m[2]:.1f}, Q_r {m[3]:.1f}; Q_r(s_0, policy mean) {m[4]:.1f}"
    )


def main() -> None:
    p = _diagnosis.parser(__doc__)
    p.add_argument("--speed", type=float, default=1.5, help="the driver's target speed, m/s")
    add_kind_argument(p)
    _diagnosis.run(p.parse_args(), report)


if __name__ == "__main__":
    main()

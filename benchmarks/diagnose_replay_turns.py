"""What did a POLAMP run collect? Turn and straight episodes in its replay buffer, over training.

    uv run python benchmarks/diagnose_replay_turns.py <run folder | checkpoint> [--chunks 5]
        [--first-steps N]

Reads the replay buffer saved with a checkpoint (``buffer.npz`` beside the learner) and sorts
its stored episodes, oldest first, into ``--chunks`` equal parts (so, roughly, periods of
training; a buffer that has wrapped holds only the most recent episodes). For each part it prints
how many episodes were turn tasks (start and goal headings more than 45° apart), how many of
those reached their goal without a collision, how many turned by more than 45° on the way at
all, and the same success count for the straight tasks. A critic can only learn the value of a
turn from episodes (or hindsight goals) that contain one; this shows how many there were.

A run started with ``apps/train.py --demo-episodes`` holds its scripted demonstrations as the
oldest stored episodes (``trainer.json`` counts them). They get a row of their own,
``demonstrations``, and are left out of the parts, the ``all`` row and ``--first-steps``.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import _diagnosis
from diagnose_polamp_driving import TURN_DEG
from diagnose_turn_values import discounted_returns

from goal_her import Episode, HerReplayBuffer


def classify(episode: Episode, sim: object) -> tuple[bool, bool, bool]:
    """(turn task, reached the goal without any collision, heading changed by > 45° on the way)."""
    poses = sim.decode_poses(episode.obs)  # type: ignore[attr-defined]
    goal = sim.decode_poses(episode.goal[None])[0]  # type: ignore[attr-defined]
    turn = abs(math.degrees(math.remainder(goal[2] - poses[0, 2], 2 * math.pi))) > TURN_DEG
    heading = np.remainder(poses[:, 2] - poses[0, 2] + math.pi, 2 * math.pi) - math.pi
    turned = bool(np.degrees(np.abs(heading)).max() > TURN_DEG)
    success = bool(episode.terminated[-1]) and not bool(episode.collision.any())
    return turn, success, turned


def values(episode: Episode, learner: object, gamma: float) -> tuple[float, float, float, float]:
    """(G_0, Q_r(s_0, a_0), G_{T/2}, Q_r(s_{T/2}, a_{T/2})) of one stored episode: the realised
    discounted return of its stored rewards and the run's reward critic at the stored actions."""
    g = discounted_returns(episode.reward.astype(np.float64), gamma)
    mid = len(g) // 2
    at = [0, mid]
    goal = np.repeat(episode.goal[None], len(at), axis=0)
    q = _diagnosis.reward_values(learner, episode.obs[at], goal, episode.action[at])  # type: ignore[arg-type]
    return float(g[0]), float(q[0]), float(g[mid]), float(q[1])


def pair(v: np.ndarray, mask: np.ndarray, column: int) -> str:
    """ "G / Q" means of rows ``mask`` of the value table, from ``column`` (– for no row)."""
    if not mask.any():
        return "–"
    return f"{v[mask, column].mean():.1f} / {v[mask, column + 1].mean():.1f}"


def report(args: argparse.Namespace) -> None:
    if args.chunks < 1:
        raise SystemExit(f"--chunks must be >= 1, got {args.chunks}")
    run = _diagnosis.open_run(args.checkpoint)
    inner = run.env.unwrapped
    if not hasattr(inner, "sim"):
        raise SystemExit(f"{run.meta['env']}: not a POLAMP env (no car poses to decode)")
    path = run.stem.parent / "buffer.npz"
    if not path.is_file():
        raise SystemExit(f"{path}: no replay buffer beside the checkpoint")
    buffer = HerReplayBuffer.load(
        path, compute_reward=inner.compute_reward, compute_terminated=inner.compute_terminated
    )
    gamma = float(run.learner.config.gamma)
    if args.first_steps is not None and args.first_steps < 1:
        raise SystemExit(f"--first-steps must be >= 1, got {args.first_steps}")
    state_path = run.stem.parent / "trainer.json"
    state = json.loads(state_path.read_text()) if state_path.is_file() else {}
    n_demo, demo_steps = int(state.get("demo_episodes", 0)), int(state.get("demo_transitions", 0))
    episodes = buffer.episodes()
    demo_rows, demo_vals = [], []
    for ep in itertools.islice(episodes, n_demo):
        kind = classify(ep, inner.sim)
        demo_rows.append(kind)
        demo_vals.append(values(ep, run.learner, gamma) if kind[1] else (np.nan,) * 4)
        demo_steps -= len(ep)
    if demo_steps != 0 or len(demo_rows) != n_demo:
        raise SystemExit(
            f"{path}: the oldest {n_demo} stored episodes are not the run's demonstrations "
            "(the buffer has wrapped and overwritten some)"
        )
    rows, vals = [], []
    stored = 0
    for ep in episodes:
        stored += len(ep)
        if args.first_steps is not None and stored > args.first_steps:
            break
        kind = classify(ep, inner.sim)
        rows.append(kind)
        vals.append(values(ep, run.learner, gamma) if kind[1] else (np.nan,) * 4)
    if not rows:
        raise SystemExit(f"{path}: the buffer holds no episode")
    table, q = np.array(rows, dtype=bool), np.array(vals)
    print(
        f"{path} ({run.meta['env']}): {len(table)} stored episodes"
        + (
            f" (the oldest, up to {args.first_steps} transitions)"
            if args.first_steps is not None
            else f", {len(buffer)} transitions"
        )
        + (f", besides {n_demo} scripted demonstrations" if n_demo else "")
        + f", oldest first in {args.chunks} parts. Values: means over the episodes that reached "
        f"their goal, the realised discounted return G of the stored rewards against the "
        f"checkpoint's reward critic Q_r at the stored actions (γ {gamma})"
    )
    print(
        "| part | episodes | turn tasks | turns reached | turns that turned > 45° "
        "| straight tasks | straight reached | reached turns: G_0 / Q_r at t = 0 "
        "| reached turns: G / Q_r at T/2 | reached straight: G_0 / Q_r at t = 0 |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    bounds = np.array_split(np.arange(len(table)), args.chunks)
    parts = [(f"{k + 1}", table[idx], q[idx]) for k, idx in enumerate(bounds)]
    parts.append(("all", table, q))
    if n_demo:
        parts.insert(0, ("demonstrations", np.array(demo_rows, bool), np.array(demo_vals)))
    for name, part, v in parts:
        turn, success, turned = part[:, 0], part[:, 1], part[:, 2]
        print(
            f"| {name} | {len(part)} | {turn.sum()} | {(turn & success).sum()} "
            f"| {(turn & turned).sum()} | {(~turn).sum()} | {(~turn & success).sum()} "
            f"| {pair(v, turn & success, 0)} | {pair(v, turn & success, 2)} "
            f"| {pair(v, ~turn & success, 0)} |"
        )


def main() -> None:
    p = _diagnosis.parser(__doc__)
    p.add_argument("--chunks", type=int, default=5, help="parts of the buffer, oldest first")
    p.add_argument(
        "--first-steps",
        type=int,
        default=None,
        help="only the oldest episodes, up to this many transitions (compare runs at equal "
        "steps; a buffer that has not wrapped holds every episode since the start)",
    )
    _diagnosis.run(p.parse_args(), report)


if __name__ == "__main__":
    main()

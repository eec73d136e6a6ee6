"""What did a POLAMP run collect? Turn and straight episodes in its replay buffer, over training.

    uv run python benchmarks/diagnose_replay_turns.py <run folder | checkpoint> [--chunks 5]

Reads the replay buffer saved with a checkpoint (``buffer.npz`` beside the learner) and sorts
its stored episodes, oldest first, into ``--chunks`` equal parts (so, roughly, periods of
training; a buffer that has wrapped holds only the most recent episodes). For each part it prints
how many episodes were turn tasks (start and goal headings more than 45° apart), how many of
those reached their goal without a collision, how many turned by more than 45° on the way at
all, and the same success count for the straight tasks. A critic can only learn the value of a
turn from episodes (or hindsight goals) that contain one; this shows how many there were.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import _diagnosis
from diagnose_polamp_driving import TURN_DEG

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
    rows = np.array([classify(ep, inner.sim) for ep in buffer.episodes()], dtype=bool)
    if rows.size == 0:
        raise SystemExit(f"{path}: the buffer holds no episode")
    print(
        f"{path} ({run.meta['env']}): {len(rows)} stored episodes, {len(buffer)} transitions, "
        f"oldest first in {args.chunks} parts"
    )
    print(
        "| part | episodes | turn tasks | turns reached | turns that turned > 45° "
        "| straight tasks | straight reached |"
    )
    print("|---|---|---|---|---|---|---|")
    parts = np.array_split(rows, args.chunks)
    for k, part in enumerate([*parts, rows]):
        turn, success, turned = part[:, 0], part[:, 1], part[:, 2]
        name = "all" if k == len(parts) else f"{k + 1}"
        print(
            f"| {name} | {len(part)} | {turn.sum()} | {(turn & success).sum()} "
            f"| {(turn & turned).sum()} | {(~turn).sum()} | {(~turn & success).sum()} |"
        )


def main() -> None:
    p = _diagnosis.parser(__doc__)
    p.add_argument("--chunks", type=int, default=5, help="parts of the buffer, oldest first")
    _diagnosis.run(p.parse_args(), report)


if __name__ == "__main__":
    main()

"""What the diagnosis scripts share: their common arguments, opening a trained run, and turning
bad input into a one-line error (``diagnose_cost_critic.py``, ``diagnose_subgoals.py``)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "apps"))

from _common import check_env_matches, load_learner, read_app_meta, resolve_checkpoint

import safenav_envs  # noqa: F401  (registers the ids)
from safe_sac import SAC


def parser(doc: str | None) -> argparse.ArgumentParser:
    """An argument parser with the shared checkpoint, ``--max-tasks`` and ``--seed`` arguments."""
    p = argparse.ArgumentParser(description=(doc or "").split("\n\n")[0])
    p.add_argument("checkpoint", help="run folder, checkpoints/step_* folder or learner stem")
    p.add_argument("--max-tasks", type=int, default=None, help="first N validation tasks")
    p.add_argument("--seed", type=int, default=10_000, help="reset seed of task 0")
    return p


def run(args: argparse.Namespace, report: Callable[[argparse.Namespace], None]) -> None:
    """Check ``--max-tasks``, then ``report(args)`` with one torch thread; a ``ValueError`` (a
    missing / foreign / corrupt checkpoint, an env mismatch) becomes a one-line exit."""
    if args.max_tasks is not None and args.max_tasks < 1:
        raise SystemExit(f"--max-tasks must be >= 1, got {args.max_tasks}")
    torch.set_num_threads(1)
    try:
        report(args)
    except ValueError as err:
        raise SystemExit(f"error: {err}") from err


@dataclass(frozen=True)
class TrainedRun:
    """A checkpoint inside a run folder, its learner and a fresh env of the run's env id."""

    run_dir: Path
    meta: dict[str, Any]
    stem: Path
    learner: SAC
    env: gym.Env[Any, Any]


def open_run(path: str) -> TrainedRun:
    """Load the checkpoint at ``path`` (a run folder, a step folder or a learner stem) and make
    its env; ``SystemExit`` without a run folder, ``ValueError`` for a bad checkpoint."""
    run_dir, stem = resolve_checkpoint(path)
    if run_dir is None:
        raise SystemExit(f"{path}: no run folder (app.json) above the checkpoint")
    meta = read_app_meta(run_dir)
    learner = load_learner(stem)
    env = gym.make(meta["env"])
    check_env_matches(learner, env, meta["env"])
    return TrainedRun(run_dir, meta, stem, learner, env)


def reward_values(
    learner: SAC, obs: np.ndarray, goal: np.ndarray, action: np.ndarray | None = None
) -> np.ndarray:
    """Q_r(s, a, g) (B,), the minimum over the reward heads as in training, for states ``obs``
    (B, obs_dim), goals (B, goal_dim) and actions (B, action_dim) in [−1, 1]; without
    ``action``, at the policy's mean action tanh(μ)."""
    x = torch.as_tensor(np.concatenate([obs, goal], axis=1).astype(np.float32))
    with torch.no_grad():
        if action is None:
            mean, _ = learner.nets.actor.distribution_params(x)
            a = torch.tanh(mean)
        else:
            a = torch.as_tensor(np.asarray(action, np.float32))
        q = learner.nets.critic(x, a)[: learner.nets.reward_heads].min(dim=0).values
    out: np.ndarray = q.numpy()
    return out

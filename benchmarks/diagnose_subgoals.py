"""Where do SPEIS' subgoals point, and where do timed-out episodes end? (Safety-Gym Goal tasks)

    uv run python benchmarks/diagnose_subgoals.py <run folder or checkpoint> [--max-tasks N]

The deterministic policy drives one episode per validation task, as the evaluation does. Every
``--every`` steps the subgoal policy's mean μ^H(s_t, g) is read at the visited state, and its
position is compared with the task's hazards: "in a hazard" means closer to a hazard centre
than the hazard radius (where the robot would collide), "in a cost zone" means a clearance of
at most the env's safety margin (where the robot would pay cost). For each episode the script
also records whether the robot stalled, i.e. moved less than ``--stall-distance`` metres in its
last ``--stall-steps`` steps.

Printed per outcome (success / collision / timeout): episodes, the fraction of subgoal means in
a hazard and in a cost zone, the fraction of episodes that stalled, and the mean cost per
episode. A subgoal policy that ignores cost shows many subgoals in hazards; a policy stopped by
λ·Q_c in front of them shows stalled timeouts.
"""

from __future__ import annotations

import argparse
import sys
from collections import defaultdict
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "apps"))

from _common import check_env_matches, load_learner, read_app_meta, resolve_checkpoint

import safenav_envs  # noqa: F401  (registers the ids)
from safe_sac.evaluation import ActionScaler, ObsLayout
from speis import SPEIS


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("checkpoint", help="run folder, checkpoints/step_* folder or learner stem")
    parser.add_argument("--max-tasks", type=int, default=None, help="first N validation tasks")
    parser.add_argument("--seed", type=int, default=10_000, help="reset seed of task 0")
    parser.add_argument("--every", type=int, default=10, help="read a subgoal every N steps")
    parser.add_argument("--stall-steps", type=int, default=100)
    parser.add_argument("--stall-distance", type=float, default=0.1, help="metres")
    args = parser.parse_args()
    for name in ("every", "stall_steps"):
        if getattr(args, name) < 1:
            raise SystemExit(f"--{name.replace('_', '-')} must be >= 1, got {getattr(args, name)}")
    if args.max_tasks is not None and args.max_tasks < 1:
        raise SystemExit(f"--max-tasks must be >= 1, got {args.max_tasks}")
    torch.set_num_threads(1)
    try:
        report(args)
    except ValueError as err:  # missing / foreign / corrupt checkpoint, env mismatch
        raise SystemExit(f"error: {err}") from err


def _clearance(points: np.ndarray, hazards: np.ndarray, radius: float) -> np.ndarray:
    """Distance from each point (N, 2) to the nearest hazard edge (inf without hazards)."""
    if hazards.size == 0:
        return np.full(len(points), np.inf)
    d = np.linalg.norm(points[:, None, :] - hazards[None, :, :], axis=-1)
    return np.asarray(d.min(axis=1) - radius)


def report(args: argparse.Namespace) -> None:
    run_dir, stem = resolve_checkpoint(args.checkpoint)
    if run_dir is None:
        raise SystemExit(f"{args.checkpoint}: no run folder (app.json) above the checkpoint")
    meta = read_app_meta(run_dir)
    learner = load_learner(stem)
    if not isinstance(learner, SPEIS):
        raise SystemExit(f"{stem}: not a SPEIS learner ({meta['algo']}): it has no subgoals")
    env = gym.make(meta["env"])
    check_env_matches(learner, env, meta["env"])
    u: Any = env.unwrapped
    if not (hasattr(u, "layout") and hasattr(u, "task")):
        raise SystemExit(f"{meta['env']}: not a Safety-Gym style Goal task (no hazards to check)")
    xy = u.layout["xy"]  # the position's indices in the state (a slice)
    radius, margin = float(u.config.hazard_radius), float(u.config.safety_margin)
    layout = ObsLayout.from_space(env.observation_space)
    scaler = ActionScaler.from_space(env.action_space)
    tasks = list(u.validation_tasks())
    if args.max_tasks is not None:
        tasks = tasks[: args.max_tasks]
    rows: dict[str, list[tuple[float, float, bool, float]]] = defaultdict(list)
    for k, task in enumerate(tasks):
        obs, _ = env.reset(seed=args.seed + k, options={"task": task})
        states, sub_means, cost, t = [], [], 0.0, 0
        while True:
            state, goal = layout.split(obs)
            if t % args.every == 0:
                with torch.no_grad():
                    s = torch.as_tensor(state, device=learner.device)
                    g = torch.as_tensor(goal, device=learner.device)
                    mean, _ = learner.subgoal_trainer.policy(s, g)
                sub_means.append(mean[0, xy].cpu().numpy())
            states.append(state[0, xy])
            action = learner.act(state, goal, deterministic=True)
            obs, _, term, trunc, info = env.step(scaler.to_env(action)[0])
            cost += float(info.get("cost", 0.0))
            t += 1
            if term or trunc:
                break
        states.append(layout.split(obs)[0][0, xy])
        hazards = np.asarray(u.task.hazards, dtype=np.float64).reshape(-1, 2)
        clear = _clearance(np.asarray(sub_means, dtype=np.float64), hazards, radius)
        path = np.asarray(states)
        tail = path[-min(args.stall_steps + 1, len(path)) :]
        stalled = len(path) > args.stall_steps and float(np.linalg.norm(tail[-1] - tail[0])) < (
            args.stall_distance
        )
        outcome = (
            "success"
            if info.get("is_success")
            else ("collision" if info.get("collision") else "timeout")
        )
        rows[outcome].append(
            (float(np.mean(clear < 0.0)), float(np.mean(clear <= margin)), stalled, cost)
        )
    env.close()
    print(
        f"{stem}\n{meta['env']}, {len(tasks)} validation tasks, deterministic policy; subgoal "
        f"mean read every {args.every} steps; hazard radius {radius:g} m, cost margin {margin:g} m"
    )
    print(
        "\n| outcome | episodes | subgoals in a hazard % | subgoals in a cost zone % | "
        f"stalled (< {args.stall_distance:g} m in the last {args.stall_steps} steps) % | "
        "mean cost |"
    )
    print("|---|---|---|---|---|---|")
    for outcome in ("success", "collision", "timeout"):
        r = rows.get(outcome, [])
        if not r:
            print(f"| {outcome} | 0 | – | – | – | – |")
            continue
        a = np.asarray(r, dtype=np.float64)
        print(
            f"| {outcome} | {len(r)} | {100 * a[:, 0].mean():.0f} | {100 * a[:, 1].mean():.0f} | "
            f"{100 * a[:, 2].mean():.0f} | {a[:, 3].mean():.1f} |"
        )


if __name__ == "__main__":
    main()

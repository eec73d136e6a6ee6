"""Is a MuJoCo Goal task learnable as shipped? Stable-Baselines3's SAC + HerReplayBuffer on the env,
unchanged, with a small budget; evaluation on the first 20 shipped validation tasks.

    nice -n 10 uv run python benchmarks/learning_safety_gym_sb3.py --env SafeNav/SweepGoal-v0 --steps 30000

Prints one line per evaluation (success, collision, mean cost steps per episode) and writes them to
``packages/safenav-envs/docs/safety_gym_sb3_<robot>.csv``. This is an interoperability/learnability check of the
env (observation, goal layout, reward, HER relabelling through ``compute_reward``), not a result of
the paper's method: plain SAC ignores the cost.
"""

from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
from _bench import deterministic_episode, sb3_her_sac

import safenav_envs  # noqa: F401  (registers the ids)


def evaluate(model, env_id: str, n_tasks: int) -> tuple[float, float, float]:  # type: ignore[no-untyped-def]
    env = gym.make(env_id)
    tasks = env.unwrapped.validation_tasks()[:n_tasks]
    success = collision = 0
    costs = []
    for task in tasks:
        info, cost = deterministic_episode(model, env, task, seed=0)
        success += info["is_success"]
        collision += info["collision"]
        costs.append(cost)
    return success / n_tasks, collision / n_tasks, float(np.mean(costs))


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--env", default="SafeNav/SweepGoal-v0")
    parser.add_argument("--steps", type=int, default=30_000)
    parser.add_argument("--eval-every", type=int, default=5_000)
    parser.add_argument("--tasks", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    import torch
    from stable_baselines3.common.callbacks import BaseCallback

    torch.set_num_threads(1)
    robot = args.env.split("/")[1].removesuffix("Goal-v0").lower()
    out = Path("packages/safenav-envs/docs") / f"safety_gym_sb3_{robot}.csv"
    out.parent.mkdir(parents=True, exist_ok=True)
    rows: list[dict[str, float]] = []
    start = time.perf_counter()

    class Eval(BaseCallback):  # type: ignore[misc]
        def _on_step(self) -> bool:
            if self.num_timesteps % args.eval_every == 0:
                sr, cr, cost = evaluate(self.model, args.env, args.tasks)
                row = {
                    "env_steps": self.num_timesteps,
                    "success_rate": sr,
                    "collision_rate": cr,
                    "cost_steps": cost,
                    "wall_s": round(time.perf_counter() - start),
                }
                rows.append(row)
                print(row, flush=True)
            return True

    env = gym.make(args.env)
    model = sb3_her_sac(
        env,
        {"net_arch": [128, 128]},
        learning_starts=2_000,
        batch_size=256,
        seed=args.seed,
        verbose=0,
    )
    model.learn(total_timesteps=args.steps, callback=Eval())
    with out.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()

"""CPO on a SafeNav Goal task with the dense reward: one training run through safe-sac's
on-policy trainer, then the final deterministic evaluation (SR, CR, MTSC on the validation tasks)
and the mean training episode cost of each epoch against the limit.

    OMP_NUM_THREADS=1 uv run python benchmarks/learning_cpo.py --env SafeNav/PointGoal-v0 \
        --total-env-steps 2000000 --seed 0 [--num-envs 32] [--epoch-steps 20000]

Writes the run folder under runs/cpo/ (progress.csv has train/epoch_episode_cost per epoch).
"""

from __future__ import annotations

import csv
import math
import time

import gymnasium as gym
import torch
from bench_cpo import cpo_arguments, dense_vector_env

from safe_sac.cpo import CPO
from safe_sac.cpo_config import CPOConfig
from safe_sac.onpolicy_trainer import OnPolicyTrainer
from safe_sac.trainer_config import TrainerConfig


def main() -> None:
    parser = cpo_arguments(__doc__)
    parser.add_argument("--total-env-steps", type=int, default=2_000_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--cost-limit", type=float, default=25.0)
    args = parser.parse_args()
    torch.set_num_threads(1)
    envs = dense_vector_env(args)
    eval_env = gym.make(args.env, reward="dense")
    config = TrainerConfig(
        total_env_steps=args.total_env_steps,
        seed=args.seed,
        learning_starts=0,
        epoch_env_steps=args.epoch_steps,
        log_interval=args.epoch_steps,
        eval_interval=max(args.total_env_steps // 5, args.epoch_steps),
        checkpoint_interval=max(args.total_env_steps // 5, args.epoch_steps),
        runs_dir="runs/cpo",
        env_name=args.env.split("/")[-1],
        progress_bar=False,
    )
    learner_config = CPOConfig(cost_limit=args.cost_limit)
    trainer = OnPolicyTrainer(
        envs, lambda dims, seed: CPO(dims, learner_config, seed=seed), config, eval_env=eval_env
    )
    t0 = time.perf_counter()
    result = trainer.train()
    wall = time.perf_counter() - t0
    final = result.final_eval
    assert final is not None
    with (result.run_dir / "progress.csv").open() as f:
        costs = [float(r["train/epoch_episode_cost"] or "nan") for r in csv.DictReader(f)]
    tail = [c for c in costs[-10:] if not math.isnan(c)]
    print(
        f"run {result.run_dir}: {result.env_steps} env steps, {result.updates} epochs, {wall:.0f} s"
    )
    print(
        f"final eval: SR {100 * final.success_rate:.1f}% CR {100 * final.collision_rate:.1f}% "
        f"MTSC {final.mtsc:.1f} over {final.episodes} tasks; mean cost {final.mean_cost:.2f}"
    )
    print(
        f"training episode cost, mean of the last {len(tail)} epochs: "
        f"{sum(tail) / max(len(tail), 1):.2f} (limit {args.cost_limit}); per epoch: "
        + " ".join(f"{c:.1f}" for c in costs)
    )


if __name__ == "__main__":
    main()

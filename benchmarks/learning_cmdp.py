"""SAC-Lag on a one-step CMDP with a known constrained optimum (safe_sac.toy.QuadraticCostBandit).

Reward a, cost max(0, a)², episode cost limit d = 0.09 ⇒ a* = 0.3, λ* ≈ 1.67. Plain SAC goes to
a ≈ 1 (cost ≈ 1 ≫ d). The three λ rules are run with schedules sized for this toy (per_step:
K = 4 env steps, lr 0.02; per_epoch: 200-step epochs, lr 0.1; pid: the same epochs, K_p = 0.5,
K_i = 1). The same check runs as a regular test
(packages/safe-sac/tests/test_cmdp.py); this script records the curves.

    nice -n 10 uv run python benchmarks/learning_cmdp.py
    uv run python benchmarks/learning_cmdp.py --plot-only   # redraw from runs/evidence_cmdp
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from safe_sac import SAC, SACConfig, SACLag, SACLagConfig
from safe_sac.toy import BANDIT_LEARNER, QuadraticCostBandit
from safe_sac.trainer import OffPolicyTrainer, TrainerConfig

LIMIT = 0.09
STEPS = 8_000
RUNS = Path("runs/evidence_cmdp")
FIG = Path("docs/figures/safe_sac_cmdp.png")
SUMMARY = Path("docs/figures/safe_sac_cmdp.csv")
COMMON = BANDIT_LEARNER
VARIANTS: dict[str, Any] = {
    "SAC": lambda d, s: SAC(d, SACConfig(**COMMON), seed=s),
    "SAC-Lag per_step (K=4, lr 0.02)": lambda d, s: SACLag(
        d,
        SACLagConfig(
            **COMMON, cost_limit=LIMIT, limit_horizon=1, lambda_interval_steps=4, lambda_lr=0.02
        ),
        seed=s,
    ),
    "SAC-Lag per_epoch (200 steps, lr 0.1)": lambda d, s: SACLag(
        d,
        SACLagConfig(
            **COMMON, cost_limit=LIMIT, limit_horizon=1, lambda_rule="per_epoch", lambda_lr=0.1
        ),
        seed=s,
    ),
    "SAC-Lag pid (200 steps, K_p 0.5, K_i 1)": lambda d, s: SACLag(
        d,
        SACLagConfig(
            **COMMON, cost_limit=LIMIT, limit_horizon=1, lambda_rule="pid", lambda_pid=(0.5, 1, 0)
        ),
        seed=s,
    ),
}


def main() -> None:
    import argparse

    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--plot-only", action="store_true", help="redraw the figure from the saved runs"
    )
    plot_only = parser.parse_args().plot_only
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    torch.set_num_threads(1)
    a_star, lam_star = QuadraticCostBandit().constrained_optimum(LIMIT)
    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    rows = []
    for i, (name, make) in enumerate(VARIANTS.items()):
        cfg = TrainerConfig(
            total_env_steps=STEPS,
            learning_starts=256,
            log_interval=200,
            eval_interval=200,
            eval_episodes=1,
            epoch_env_steps=200,
            checkpoint_interval=0,
            runs_dir=str(RUNS),
            run_name=f"variant{i}",
            progress_bar=False,
            tensorboard=False,
            max_episode_steps=1,
            buffer_capacity=20_000,
        )
        run_dir = RUNS / f"variant{i}"
        trainer = None
        if not plot_only:
            envs = gym.vector.SyncVectorEnv([QuadraticCostBandit for _ in range(4)])
            trainer = OffPolicyTrainer(envs, make, cfg, eval_env=QuadraticCostBandit())
            trainer.train()
        with (run_dir / "eval.csv").open() as f:
            evals = list(csv.DictReader(f))
        with (run_dir / "progress.csv").open() as f:
            progress = list(csv.DictReader(f))
        color = f"C{i}"
        steps = [int(r["global_step"]) for r in evals]
        # one deterministic episode: its return is the action a, its cost is max(0, a)^2
        axes[0].plot(steps, [float(r["eval/mean_return"]) for r in evals], label=name, color=color)
        axes[1].plot(steps, [float(r["eval/mean_cost"]) for r in evals], label=name, color=color)
        if "train/lambda" in progress[-1]:
            axes[2].plot(
                [int(r["global_step"]) for r in progress if r.get("train/lambda")],
                [float(r["train/lambda"]) for r in progress if r.get("train/lambda")],
                label=name,
                color=color,
            )
        if trainer is None:
            continue
        stoch = trainer.learner.act(np.zeros((5000, 1)), np.zeros((5000, 0)))
        rows.append(
            {
                "variant": name,
                "deterministic_action": float(evals[-1]["eval/mean_return"]),
                "deterministic_cost": float(evals[-1]["eval/mean_cost"]),
                "stochastic_mean_cost": float(np.mean(np.maximum(stoch, 0.0) ** 2)),
                "lambda": float(trainer.learner.constraint.value)
                if getattr(trainer.learner, "constraint", None) is not None
                else "",
                "a_star": a_star,
                "lambda_star": lam_star,
                "cost_limit": LIMIT,
            }
        )
    axes[0].axhline(a_star, color="k", ls="--", lw=1, label=f"a* = {a_star:.2f}")
    axes[1].axhline(LIMIT, color="k", ls="--", lw=1, label=f"limit d = {LIMIT}")
    axes[2].axhline(lam_star, color="k", ls="--", lw=1, label=f"λ* = {lam_star:.2f}")
    for ax, title in zip(axes, ("deterministic action a", "episode cost of a", "λ"), strict=True):
        ax.set_title(title)
        ax.set_xlabel("env steps")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    axes[1].set_yscale("log")
    fig.suptitle("one-step CMDP: reward a, cost max(0, a)^2, limit 0.09")
    fig.tight_layout()
    FIG.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(FIG, dpi=100)
    if plot_only:
        return
    with SUMMARY.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    for r in rows:
        print(r)


if __name__ == "__main__":
    main()

"""Evidence that safe-sac's SAC learns: gymnasium's Pendulum-v1, 20k env steps per seed.

Criterion (issue #5): deterministic mean return >= -200 after 20k env steps for 3 of 3 seeds
(final evaluation: 10 fixed-seed episodes).

    # one process per seed (run them side by side), then aggregate + plot:
    nice -n 10 uv run python benchmarks/learning_pendulum.py train --seed 0
    nice -n 10 uv run python benchmarks/learning_pendulum.py train --seed 1
    nice -n 10 uv run python benchmarks/learning_pendulum.py train --seed 2
    uv run python benchmarks/learning_pendulum.py plot
"""

from __future__ import annotations

import argparse
import csv
import math
from pathlib import Path

RUNS = Path("runs/evidence_pendulum")
FIG = Path("docs/figures/safe_sac_pendulum.png")
SUMMARY = Path("docs/figures/safe_sac_pendulum.csv")


def train(seed: int, steps: int) -> None:
    import gymnasium as gym
    import torch

    from safe_sac import SAC, SACConfig
    from safe_sac.trainer import OffPolicyTrainer, TrainerConfig

    torch.set_num_threads(1)
    config = TrainerConfig(
        total_env_steps=steps,
        seed=seed,
        learning_starts=1_000,
        updates_per_step=1.0,
        buffer_capacity=100_000,
        log_interval=1_000,
        eval_interval=2_000,
        eval_episodes=10,
        checkpoint_interval=0,
        runs_dir=str(RUNS),
        env_name="Pendulum-v1",
        run_name=f"Pendulum-v1__sac__{seed}",
        progress_bar=False,
    )
    sac = SACConfig(
        hidden_sizes=(256, 256), actor_lr=1e-3, critic_lr=1e-3, learn_alpha=True, alpha=1.0
    )
    trainer = OffPolicyTrainer(
        gym.make_vec("Pendulum-v1", num_envs=1),
        lambda dims, s: SAC(dims, sac, seed=s),
        config,
        eval_env=gym.make("Pendulum-v1"),
    )
    result = trainer.train()
    assert result.final_eval is not None
    print(
        f"seed {seed}: final mean return {result.final_eval.mean_return:.1f} after {result.env_steps} steps"
    )


def plot() -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = []
    fig, ax = plt.subplots(figsize=(6, 4))
    for run in sorted(RUNS.glob("Pendulum-v1__sac__*")):
        with (run / "eval.csv").open() as f:
            data = list(csv.DictReader(f))
        steps = [int(r["global_step"]) for r in data]
        ret = [float(r["eval/mean_return"]) for r in data]
        seed = run.name.rsplit("__", 1)[-1]
        ax.plot(steps, ret, marker="o", label=f"seed {seed}")
        rows.append(
            {
                "seed": seed,
                "env_steps": steps[-1],
                "final_mean_return": ret[-1],
                "passes": ret[-1] >= -200,
            }
        )
    ax.axhline(-200, color="k", ls="--", lw=1, label="criterion -200")
    ax.set_xlabel("env steps")
    ax.set_ylabel("eval mean return (10 episodes, deterministic)")
    ax.set_title("safe-sac SAC on Pendulum-v1")
    ax.legend()
    FIG.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(FIG, dpi=110)
    with SUMMARY.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=["seed", "env_steps", "final_mean_return", "passes"])
        w.writeheader()
        w.writerows(rows)
    for r in rows:
        print(r)
    print(
        f"{sum(bool(r['passes']) for r in rows)} of {len(rows)} seeds reach >= -200; wrote {FIG} and {SUMMARY}"
    )
    if not rows or any(math.isnan(float(r["final_mean_return"])) for r in rows):
        raise SystemExit("no complete runs found")


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    sub = parser.add_subparsers(dest="cmd", required=True)
    t = sub.add_parser("train")
    t.add_argument("--seed", type=int, required=True)
    t.add_argument("--steps", type=int, default=20_000)
    sub.add_parser("plot")
    args = parser.parse_args()
    if args.cmd == "train":
        train(args.seed, args.steps)
    else:
        plot()


if __name__ == "__main__":
    main()

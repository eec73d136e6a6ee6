"""SAC vs SAC-Lagrangian on a SafeNav env: learning curves (SR, CR, episode cost vs env steps).

Modest budget for this shared 2-core machine (load average ~10 while these ran): 64×64 networks,
batch 256, 4 envs, 0.5 updates per env step after 5k random steps, HER 20/40/40, α = 0.2 (paper),
d = 3 (paper). Evaluation: the first 10 validation tasks, deterministic, every 5k env steps.

Variants:
  sac            plain SAC
  sac_lag        SAC-Lag with the paper/authors' λ schedule (per-step limit, K = 1000, lr 5e-4)
  sac_lag_fast   SAC-Lag with a faster λ schedule (per-step limit, K = 100, lr 5e-3)
  sac_lag_epoch  SAC-Lag with the per-epoch rule (mean training-episode cost vs d; 2k-step epochs, lr 0.05)

    # run 1 (figure safe_sac_safenav_curves.png): 64x64, 0.5 updates/step, 40k steps
    nice -n 10 uv run python benchmarks/learning_safenav.py train --variant sac --steps 40000
    nice -n 10 uv run python benchmarks/learning_safenav.py train --variant sac_lag_fast --steps 40000
    uv run python benchmarks/learning_safenav.py plot
    # run 2 (figure safe_sac_safenav_curves_128.png): 128x128, 1 update/step, 60k steps
    nice -n 10 uv run python benchmarks/learning_safenav.py train --variant sac --steps 60000 --hidden 128 --utd 1 --tag _128
    nice -n 10 uv run python benchmarks/learning_safenav.py train --variant sac_lag_fast --steps 60000 --hidden 128 --utd 1 --tag _128
    nice -n 10 uv run python benchmarks/learning_safenav.py train --variant sac_lag_epoch --steps 60000 --hidden 128 --utd 1 --tag _128
    uv run python benchmarks/learning_safenav.py plot --tag _128 --title "128x128, 4 envs, 1 update/step"
"""

from __future__ import annotations

import argparse
import csv
import math
from pathlib import Path

ENV = "SafeNav/PointGoal-v0"
RUNS = Path("runs/evidence_safenav")
FIG = Path("docs/figures/safe_sac_safenav_curves.png")
SUMMARY = Path("docs/figures/safe_sac_safenav_final.csv")
VARIANTS = {
    "sac": "SAC",
    "sac_lag": "SAC-Lag (paper λ schedule: K=1000, lr 5e-4)",
    "sac_lag_fast": "SAC-Lag (fast λ schedule: K=100, lr 5e-3)",
    "sac_lag_epoch": "SAC-Lag (per-epoch rule: mean episode cost vs d, 2k-step epochs, lr 0.05)",
}
COLORS = {"sac": "C0", "sac_lag": "C2", "sac_lag_fast": "C1", "sac_lag_epoch": "C3"}
EVAL_PANELS = (
    ("eval/success_rate", "eval SR"),
    ("eval/collision_rate", "eval CR"),
    ("eval/mean_cost", "eval mean episode cost"),
)
TRAIN_PANELS = (
    ("charts/success_rate", "training-episode SR"),
    ("charts/episode_cost", "training-episode cost"),
    ("train/lambda", "λ"),
)


def _run_name(variant: str, seed: int, tag: str = "") -> str:
    return f"{ENV.replace('/', '_')}__{variant}__{seed}{tag}"


def train(
    variant: str, seed: int, steps: int, resume: bool, hidden: int, utd: float, tag: str
) -> None:
    import gymnasium as gym
    import torch

    import safenav_envs  # noqa: F401  (registers the ids)
    from safe_sac import SAC, SACConfig, SACLag, SACLagConfig
    from safe_sac.trainer import OffPolicyTrainer, TrainerConfig

    torch.set_num_threads(1)
    common = {"hidden_sizes": (hidden, hidden), "batch_size": 256}
    horizon = int(gym.spec(ENV).max_episode_steps or 1000)

    def make_learner(dims, s):  # type: ignore[no-untyped-def]
        if variant == "sac":
            return SAC(dims, SACConfig(**common), seed=s)
        if variant == "sac_lag_epoch":
            epoch = SACLagConfig(
                **common, limit_horizon=horizon, lambda_rule="per_epoch", lambda_lr=0.05
            )
            return SACLag(dims, epoch, seed=s)
        fast = variant == "sac_lag_fast"
        cfg = SACLagConfig(
            **common,
            limit_horizon=horizon,
            lambda_interval_steps=100 if fast else 1000,
            lambda_lr=5e-3 if fast else 5e-4,
        )
        return SACLag(dims, cfg, seed=s)

    config = TrainerConfig(
        total_env_steps=steps,
        seed=seed,
        learning_starts=5_000,
        updates_per_step=utd,
        buffer_capacity=max(2 * steps, 20_000),
        log_interval=2_000,
        epoch_env_steps=2_000,
        eval_interval=5_000,
        eval_max_tasks=10,
        checkpoint_interval=10_000,
        runs_dir=str(RUNS),
        env_name=ENV.replace("/", "_"),
        run_name=_run_name(variant, seed, tag),
        progress_bar=False,
    )
    envs = gym.make_vec(ENV, num_envs=4, vectorization_mode="vector_entry_point")
    eval_env = gym.make(ENV)
    if resume:
        trainer = OffPolicyTrainer.resume(
            RUNS / _run_name(variant, seed), envs, make_learner, eval_env=eval_env
        )
    else:
        trainer = OffPolicyTrainer(envs, make_learner, config, eval_env=eval_env)
    result = trainer.train()
    print(variant, result.env_steps, result.final_eval)


def _read(path: Path) -> list[dict[str, str]]:
    if not path.is_file():
        return []
    with path.open() as f:
        return list(csv.DictReader(f))


def _f(value: str) -> float:
    return float(value) if value not in ("", None) else math.nan


def plot(seed: int, tag: str, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 3, figsize=(14, 7))
    summary = []
    for variant, label in VARIANTS.items():
        run = RUNS / _run_name(variant, seed, tag)
        evals, progress = _read(run / "eval.csv"), _read(run / "progress.csv")
        if not evals:
            continue
        for row, rows, panels, suffix, marker in (
            (axes[0], evals, EVAL_PANELS, " (10 validation tasks, deterministic)", "o"),
            (axes[1], progress, TRAIN_PANELS, "", None),
        ):
            for ax, (key, name) in zip(row, panels, strict=True):
                if rows and key in rows[0]:
                    steps = [int(r["global_step"]) for r in rows]
                    values = [_f(r.get(key, "")) for r in rows]
                    ax.plot(steps, values, marker=marker, label=label, color=COLORS[variant])
                ax.set_title(name + suffix, fontsize=9)
        last = evals[-1]
        summary.append(
            {
                "variant": variant,
                "env_steps": last["global_step"],
                "success_rate": last["eval/success_rate"],
                "collision_rate": last["eval/collision_rate"],
                "mtsc": last["eval/mtsc"],
                "mean_cost": last["eval/mean_cost"],
                "train_cost_last_window": progress[-1].get("charts/episode_cost", "")
                if progress
                else "",
                "lambda": progress[-1].get("train/lambda", "") if progress else "",
            }
        )
    axes[1][1].axhline(3.0, color="k", ls="--", lw=1, label="cost limit d = 3")
    axes[0][2].axhline(3.0, color="k", ls="--", lw=1, label="cost limit d = 3")
    for ax in axes.flat:
        ax.set_xlabel("env steps")
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=7)
    axes[1][1].legend(fontsize=7)
    fig.suptitle(f"safe-sac on {ENV}: SAC vs SAC-Lag (seed {seed}, {title})")
    fig.tight_layout()
    FIG.parent.mkdir(parents=True, exist_ok=True)
    fig_path = FIG.with_name(FIG.stem + tag + FIG.suffix)
    summary_path = SUMMARY.with_name(SUMMARY.stem + tag + SUMMARY.suffix)
    fig.savefig(fig_path, dpi=100)
    if summary:
        with summary_path.open("w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(summary[0]))
            w.writeheader()
            w.writerows(summary)
    for row in summary:
        print(row)
    print(f"wrote {fig_path} and {summary_path}")


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    sub = parser.add_subparsers(dest="cmd", required=True)
    t = sub.add_parser("train")
    t.add_argument("--variant", choices=sorted(VARIANTS), required=True)
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--steps", type=int, default=40_000)
    t.add_argument(
        "--resume", action="store_true", help="continue the run from its last checkpoint"
    )
    t.add_argument("--hidden", type=int, default=64, help="width of the two hidden layers")
    t.add_argument("--utd", type=float, default=0.5, help="updates per env step")
    t.add_argument(
        "--tag", default="", help="suffix of the run name and of the figure/summary files"
    )
    p = sub.add_parser("plot")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--tag", default="")
    p.add_argument("--title", default="64x64, 4 envs, 0.5 updates/step")
    args = parser.parse_args()
    if args.cmd == "train":
        train(args.variant, args.seed, args.steps, args.resume, args.hidden, args.utd, args.tag)
    else:
        plot(args.seed, args.tag, args.title)


if __name__ == "__main__":
    main()

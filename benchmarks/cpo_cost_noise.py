"""How noisy CPO's constraint signal is: the epoch cost J_C of a CPO run's policy, frozen, over
fresh epochs.

    uv run python benchmarks/cpo_cost_noise.py runs/cpo/SafeNav-PointGoal-v0__cpo__seed0__*/

CPO picks its case from c = J_C − d, with J_C the mean cost of the episodes that finished in the
epoch. This script rebuilds each run at its latest checkpoint (``apps/train.py resume`` does the
same, here on a copy of the folder, which stays as it is), then collects ``--epochs`` epochs of
``--epoch-steps`` env steps (default: the run's own) with the policy as it trains (stochastic,
fresh resets each epoch, the same envs) and never updates it. The spread of those J_C is the
noise in the constraint value of one epoch: where its SD is near d, CPO's choice between a
recovery step and a reward step is close to a coin flip for a policy whose true cost is near d.

Prints one Markdown row per run: d, the mean number of finished episodes per epoch, the mean, SD,
min and max of J_C, SD / d, the SD of one episode's cost that this implies (SD · √episodes), and
in how many epochs c had the other sign than the mean's (CPO would have taken the other kind of
step). ``--out`` also writes the rows and each epoch's J_C to a Markdown file.
"""

from __future__ import annotations

import argparse
import math
import shutil
import statistics
import tempfile
from pathlib import Path

from _bench import positive_int
from tqdm import tqdm


def frozen_costs(
    run: Path, epochs: int, epoch_steps: int | None
) -> tuple[float, list[float], list[int]]:
    """(d, the J_C of each epoch that finished an episode, the finished episodes per epoch) of
    ``run``'s policy at its latest checkpoint, never updated."""
    from safe_sac.onpolicy_trainer import OnPolicyTrainer
    from safenav_train.session import open_trainer

    if not run.is_dir():
        raise SystemExit(f"{run}: not a run folder (no such directory)")
    with tempfile.TemporaryDirectory() as tmp:
        copy = Path(tmp) / run.name
        shutil.copytree(run, copy, ignore=shutil.ignore_patterns("tensorboard"))
        try:
            trainer = open_trainer(copy, total_env_steps=10**12)  # never trained
        except (OSError, ValueError) as err:
            raise SystemExit(f"{run}: cannot rebuild the run ({err})") from err
        if not isinstance(trainer, OnPolicyTrainer):
            raise SystemExit(f"{run}: not an on-policy (CPO) run")
        steps = epoch_steps or int(trainer.config.epoch_env_steps)
        limit = float(getattr(trainer.learner, "cost_budget", math.nan))
        costs: list[float] = []
        episodes: list[int] = []
        for _ in tqdm(range(epochs), desc=run.name[:40], unit="epoch"):
            trainer.epochs += 1  # fresh resets, seeded as the next epoch of the run would be
            before = trainer.episodes
            rollout = trainer.collect_epoch(steps)
            episodes.append(trainer.episodes - before)
            if rollout.mean_episode_cost is not None:
                costs.append(float(rollout.mean_episode_cost))
    if len(costs) < 2:
        raise SystemExit(f"{run}: fewer than 2 epochs finished an episode; use --epoch-steps")
    return limit, costs, episodes


def row(run: Path, limit: float, costs: list[float], episodes: list[int]) -> str:
    mean, sd = statistics.mean(costs), statistics.stdev(costs)
    per_episode = statistics.mean(episodes)
    flips = sum((c - limit > 0) != (mean - limit > 0) for c in costs)
    return (
        f"| {run.name} | {limit:g} | {per_episode:.1f} | {mean:.1f} | {sd:.1f} | "
        f"{min(costs):.1f} | {max(costs):.1f} | {sd / limit:.2f} | "
        f"{sd * math.sqrt(per_episode):.0f} | {flips} / {len(costs)} |"
    )


HEADER = (
    "| run | d | episodes / epoch | J_C mean | J_C SD | min | max | SD / d | one episode's SD "
    "| epochs with the other sign of c |\n|---|---|---|---|---|---|---|---|---|---|"
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", type=Path, help="CPO run folders")
    parser.add_argument("--epochs", type=positive_int, default=10, help="frozen epochs per run")
    parser.add_argument(
        "--epoch-steps",
        type=positive_int,
        default=None,
        help="env steps per epoch (default: the run's)",
    )
    parser.add_argument("--out", type=Path, default=None, help="also write a Markdown file")
    args = parser.parse_args()
    if args.epochs < 2:
        raise SystemExit(f"--epochs must be >= 2 for an SD, got {args.epochs}")
    lines, details = [HEADER], []
    for run in args.runs:
        limit, costs, episodes = frozen_costs(run, args.epochs, args.epoch_steps)
        lines.append(row(run, limit, costs, episodes))
        details.append(f"- {run.name}: J_C per epoch " + ", ".join(f"{c:.1f}" for c in costs))
    table = "\n".join(lines)
    print(table)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        steps = "the run's" if args.epoch_steps is None else str(args.epoch_steps)
        args.out.write_text(
            f"The epoch cost of frozen CPO policies ({args.epochs} epochs of {steps} env steps "
            "each; `benchmarks/cpo_cost_noise.py`).\n\n"
            + table
            + "\n\n"
            + "\n".join(details)
            + "\n"
        )
        print(f"wrote {args.out}")


if __name__ == "__main__":
    main()

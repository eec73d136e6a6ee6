"""Where a run's evaluation cost comes from: its final policy's validation episodes split by how
they end (success, collision, time-out), with each group's count, mean cost and mean length,
and where in the episode the cost is paid.

    uv run python benchmarks/cost_breakdown.py RUN_DIR [RUN_DIR ...] [--max-tasks 100]

The eval metric of ``apps/train.py`` (``eval/mean_cost``) averages every validation episode, so a
few time-outs that sit in a hazard can outweigh every successful episode (#30). This script
loads each run's latest checkpoint (the same file ``apps/eval.py`` loads), runs the same
deterministic episodes as the trainer's evaluation (``seed + k`` and validation task k), and
prints one Markdown table per run plus the share of the total cost each group pays. A time-out's
"last 100 steps" column says whether its cost is paid at the end (stuck in a hazard) or spread.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import tyro
from safenav_core.episodes import run_episodes

from safe_sac.evaluation import ActionScaler, ObsLayout
from safenav_train.envs import make_env
from safenav_train.registry import load_learner
from safenav_train.runmeta import read_run_config, read_run_meta, resolve_checkpoint


@dataclass(frozen=True)
class Args:
    runs: tyro.conf.Positional[tuple[str, ...]]
    """Run folders (or checkpoint folders) to break down."""
    max_tasks: int | None = None
    """Validation tasks to run (None: all, as the trainer's evaluation)."""


def breakdown(run: str, max_tasks: int | None) -> str:
    run_dir, stem = resolve_checkpoint(run)
    if run_dir is None:
        raise SystemExit(f"{run!r} is not a run folder (its env and seed are in config.json)")
    meta = read_run_meta(run_dir)
    _, _, trainer = read_run_config(run_dir)
    learner = load_learner(stem)
    env = make_env(meta.env, meta.variant, meta.reward)
    layout = ObsLayout.from_space(env.observation_space)
    scaler = ActionScaler.from_space(env.action_space)
    tasks = list(env.unwrapped.validation_tasks())  # type: ignore[attr-defined]
    if max_tasks is not None:
        tasks = tasks[:max_tasks]
    seed = trainer.eval_seed
    records = run_episodes(
        env,
        lambda obs: scaler.to_env(learner.act(*layout.split(obs), deterministic=True)[0]),
        seeds=[seed + k for k in range(len(tasks))],
        options=[{"task": t} for t in tasks],
    )
    env.close()
    groups: dict[str, list[tuple[float, int, float]]] = {
        "success": [],
        "collision": [],
        "time-out": [],
    }
    for r in records:
        costs = np.asarray(r.costs, dtype=float)
        kind = "collision" if any(r.collisions) else "success" if r.reached else "time-out"
        groups[kind].append((float(costs.sum()), r.length, float(costs[-100:].sum())))
    total = sum(c for g in groups.values() for c, _, _ in g)
    n = len(records)
    lines = [
        f"### {run} ({meta.algo} on {meta.env}, checkpoint {stem.parent.name})",
        "",
        f"{n} validation episodes, mean cost {total / n:.2f} per episode "
        f"(budget d = {getattr(learner.config, 'cost_limit', float('nan')):g}).",
        "",
        "| ends in | episodes | mean cost | share of the total cost | mean length | mean cost in the last 100 steps |",
        "|---|---|---|---|---|---|",
    ]
    for kind, rows in groups.items():
        if not rows:
            lines.append(f"| {kind} | 0 | – | – | – | – |")
            continue
        c, length, last = (np.array(x) for x in zip(*rows, strict=True))
        share = c.sum() / total if total > 0 else 0.0
        lines.append(
            f"| {kind} | {len(rows)} | {c.mean():.2f} | {share:.0%} | {length.mean():.0f} | "
            f"{last.mean():.2f} |"
        )
    return "\n".join(lines) + "\n"


def main(args: Args) -> None:
    for run in args.runs:
        try:
            print(breakdown(run, args.max_tasks))
        except ValueError as err:  # a missing, foreign or corrupt run folder or checkpoint
            raise SystemExit(f"error: {err}") from None


if __name__ == "__main__":
    main(tyro.cli(Args))

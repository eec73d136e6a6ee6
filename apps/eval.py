"""Evaluate a trained run or checkpoint on its env's fixed validation tasks.

    uv run apps/eval.py runs/<run-folder>                  # latest checkpoint of the run
    uv run apps/eval.py runs/<run>/checkpoints/step_0000060000
    uv run apps/eval.py path/to/learner.json --env SafeNav/SweepGoal-v0

Prints and writes (``<run>/eval/<time>/`` or ``--out``) a Markdown table with SR, CR, MTSC, TTR,
mean cost and the median per-action inference time, and trajectory PNGs of the first
``--plots`` validation tasks (with SPEIS' predicted subgoals and their spread along the path).
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

import gymnasium as gym
import torch
import tyro
from _common import (
    check_env,
    check_env_matches,
    cli_main,
    evaluate_learner,
    load_learner,
    metrics_table,
    plot_trajectory,
    read_app_meta,
    resolve_checkpoint,
    rollout,
    subgoals_along,
)
from _options import check_int, check_optional_int, check_out_folder


@dataclass(frozen=True)
class Args:
    """Evaluate a run folder or a learner checkpoint on the validation tasks of its env."""

    path: tyro.conf.Positional[str]
    """A run folder (latest checkpoint), a checkpoints/step_* folder or a learner[.json] stem."""
    env: str | None = None
    """Env id; required for a bare checkpoint, checked against the run's env otherwise."""
    max_tasks: int | None = None
    """Evaluate on the first N validation tasks only (None: all)."""
    plots: int = 4
    """Trajectory PNGs of the first N validation tasks."""
    subgoals: int = 6
    """SPEIS: predicted subgoals drawn along each path."""
    out: str | None = None
    """Output folder (default: <run>/eval/<time>/, or ./eval-<time>/ for a bare checkpoint)."""
    seed: int = 10_000
    """Episode k resets with seed + k (the trainer's evaluation seed)."""
    stochastic: bool = False
    """Sample actions from the policy instead of taking its mean (the trainer evaluates the
    mean); the samples come from the learner's generator, seeded with --seed."""


@dataclass(frozen=True)
class EvalOutcome:
    table: str
    markdown: Path
    plots: list[Path]
    inference_ms: float


def run(args: Args, print_fn: Any = print) -> EvalOutcome:
    """Evaluate and write the outputs; ``ValueError`` for a missing/foreign checkpoint or an
    env that does not match it."""
    check_optional_int("--max-tasks", args.max_tasks, minimum=1)
    check_int("--plots", args.plots, minimum=0)
    check_int("--subgoals", args.subgoals, minimum=0)
    if args.out is not None:
        check_out_folder("--out", args.out)
    torch.set_num_threads(1)
    run_dir, stem = resolve_checkpoint(args.path)
    learner = load_learner(stem)
    run_env = None
    if run_dir is not None:
        meta = read_app_meta(run_dir)
        run_env = meta["env"]
        own = json.loads(json.dumps(learner.config.to_json()))
        if meta["learner"]["config"] != own or meta["learner"]["algo"] != learner.algo:
            raise ValueError(
                f"{str(run_dir / 'app.json')!r}: field 'learner' differs from the checkpoint "
                f"{str(stem)!r} (a checkpoint of another run?)"
            )
    if args.env is not None:
        check_env(args.env)
        if run_env is not None and args.env != run_env:
            raise ValueError(
                f"env/checkpoint mismatch: the run was trained on {run_env}, --env is {args.env}"
            )
    env_id = args.env or run_env
    if env_id is None:
        raise ValueError(f"{str(stem)!r} is not inside a run folder: pass --env <id>")
    env = gym.make(env_id)
    check_env_matches(learner, env, env_id)
    deterministic = not args.stochastic
    if args.stochastic:
        learner.generator.manual_seed(args.seed)
    result, ms = evaluate_learner(
        learner, env, max_tasks=args.max_tasks, seed=args.seed, deterministic=deterministic
    )
    stamp = datetime.now(UTC).strftime("%Y%m%d-%H%M%S")
    if args.out is not None:
        out = Path(args.out)
    elif run_dir is not None:
        out = run_dir / "eval" / stamp
    else:
        out = Path(f"eval-{stamp}")
    out.mkdir(parents=True, exist_ok=True)
    mode = "deterministic" if deterministic else "stochastic"
    name = f"{learner.algo} ({stem.parent.name}{', stochastic' if args.stochastic else ''})"
    table = metrics_table([(name, result, ms)])
    unwrapped: Any = env.unwrapped
    tasks = unwrapped.validation_tasks()
    plots = []
    for k in range(min(args.plots, len(tasks))):
        states, goal, info = rollout(
            learner, env, tasks[k], seed=args.seed + k, deterministic=deterministic
        )
        outcome = (
            "success"
            if info.get("is_success")
            else ("collision" if info.get("collision") else "timeout")
        )
        plots.append(
            plot_trajectory(
                env,
                states,
                subgoals_along(learner, states, goal, args.subgoals),
                title=f"{learner.algo} on {env_id}, task {k}: {outcome}",
                path=out / f"trajectory_task{k:03d}.png",
            )
        )
    env.close()
    md = out / "results.md"
    md.write_text(
        f"# Evaluation of `{stem}`\n\nenv `{env_id}`, {result.episodes} validation tasks, "
        f"{mode} policy; inference = median wall time of one `act` call (1 obs, "
        f"1 torch thread).\n\n{table}"
    )
    print_fn(table)
    print_fn(f"results     {md}")
    for p in plots:
        print_fn(f"trajectory  {p}")
    return EvalOutcome(table=table, markdown=md, plots=plots, inference_ms=ms)


def main() -> None:
    cli_main(Args, run, __doc__)


if __name__ == "__main__":
    main()

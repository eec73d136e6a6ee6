"""Plan and drive a POLAMP level's validation tasks with RRT (Dubins) or RRT*, or a POLAMP
level's or a Goal task's with Lyapunov-RRT, and print the paper's table row.

    uv run apps/plan.py                                          # RRT-Dubins, level 1, 5 runs
    uv run apps/plan.py --planner rrt-star --env SafeNav/PolampLevel2-v0 --tasks 10 --runs 1
    uv run apps/plan.py --planner lyapunov-rrt --env SafeNav/PointGoal-v0 \\
        --lyapunov.controller docs/results/lyapunov/point/controller  # monitor on; --lyapunov.no-monitor
    uv run apps/plan.py --planner lyapunov-rrt --env SafeNav/PolampLevel1-v0 \\
        --lyapunov.controller docs/results/lyapunov/polamp-tol0.3-120k/controller
    uv run apps/plan.py --help                                   # every option

Lyapunov-RRT needs a controller trained by ``benchmarks/lyapunov_controller.py`` and its ROA table
from ``benchmarks/lyapunov_table.py`` (the ``planners[lyapunov]`` extra: torch).

Each run plans every task once with its own OMPL seed (``--seed`` + run), in its own process; each
plan is then driven in the simulator by pure pursuit (Lyapunov-RRT: by its controller, under its
monitor). Writes ``results.json``, ``results.md``, ``outcomes.csv`` and path PNGs of the
first ``--plots`` tasks to ``--out`` (default ``runs/plan/<env>__<planner>__<time>/``). Thin
wiring of ``planners``.
"""

from __future__ import annotations

import dataclasses
import shutil
import sys
import time
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

import tyro
from tqdm.auto import tqdm  # type: ignore[import-untyped]

from planners import PlannerConfig, TrackerConfig
from planners.evaluation import evaluate_runs, summarize
from planners.lyapunov.controllers import controller_kind
from planners.lyapunov.evaluation import LyapunovRRTConfig
from planners.lyapunov.roa import load_roa_table
from planners.report import (
    goal_task_env_ids,
    markdown_table,
    paper_row,
    polamp_env_ids,
    write_report,
)


@dataclass(frozen=True)
class Args:
    """Plan and drive the validation tasks of a POLAMP env (or, with Lyapunov-RRT, a Goal env)."""

    env: str = "SafeNav/PolampLevel1-v0"
    """POLAMP env id (its validation tasks, map, car and rules); ``--planner lyapunov-rrt``
    also takes a Goal task id."""
    tasks: int | None = None
    """Plan the first N validation tasks (None: all of them)."""
    runs: int = 5
    """Plan each task this many times, run r with OMPL seed --seed + r (the paper: 5)."""
    seed: int = 0
    """OMPL seed of run 0."""
    workers: int = 1
    """Runs planned at the same time, one process each (more than one shares the cores, which
    slows every plan: keep 1 when the planning time matters)."""
    plots: int = 4
    """Draw the first N tasks of run 0 (tree, plan, driven path) as PNGs."""
    out: str | None = None
    """Output folder (default runs/plan/<env>__<planner>__<time>/); must not exist yet."""
    planner: tyro.conf.OmitArgPrefixes[PlannerConfig] = field(default_factory=PlannerConfig)
    tracker: tyro.conf.OmitArgPrefixes[TrackerConfig] = field(default_factory=TrackerConfig)
    lyapunov: LyapunovRRTConfig = field(default_factory=LyapunovRRTConfig)
    """``--planner lyapunov-rrt`` only: the controller, its table, the monitor and the tree's
    paper settings (``--lyapunov.*``)."""


def _check(args: Args) -> Path:
    """Every option checked before any work; returns the output folder (not yet made)."""
    if args.planner.planner == "lyapunov-rrt":
        ids = [*goal_task_env_ids(), *polamp_env_ids()]
        if args.env not in ids:
            raise ValueError(
                f"--planner lyapunov-rrt drives the Goal tasks and the POLAMP levels; --env "
                f"{args.env!r} is neither (valid: {', '.join(ids)})"
            )
        if not args.lyapunov.controller:
            raise ValueError(
                "--planner lyapunov-rrt needs --lyapunov.controller (a checkpoint stem from "
                "benchmarks/lyapunov_controller.py)"
            )
        for stem in [args.lyapunov.controller] + (
            [args.lyapunov.table_stem] if args.lyapunov.monitor else []
        ):
            for suffix in (".json", ".safetensors"):
                if not Path(stem + suffix).is_file():
                    raise ValueError(f"{stem + suffix!r} does not exist")
        controller_kind(args.lyapunov.controller)  # a foreign or corrupt JSON, before any work
        if args.lyapunov.monitor:
            load_roa_table(args.lyapunov.table_stem)
    else:
        ids = polamp_env_ids()
        if args.env not in ids:
            raise ValueError(f"--env {args.env!r} is not a POLAMP env; valid: {', '.join(ids)}")
    for name in ("runs", "workers"):
        value = getattr(args, name)
        if value < 1:
            raise ValueError(f"--{name} must be >= 1, got {value}")
    if args.tasks is not None and args.tasks < 1:
        raise ValueError(f"--tasks must be >= 1 (or None for all), got {args.tasks}")
    if args.plots < 0:
        raise ValueError(f"--plots must be >= 0, got {args.plots}")
    if args.planner.planner != "lyapunov-rrt" and args.planner.space != "dubins":
        raise ValueError("--space r2 plans a disc, which the car cannot drive: use --space dubins")
    if not 0 <= args.seed < 2**31 - args.runs:
        raise ValueError(f"--seed must be in [0, 2**31 - runs), got {args.seed}")
    if args.out is not None:
        out = Path(args.out)
    else:
        stamp = datetime.now(UTC).strftime("%Y%m%d-%H%M%S")
        slug = args.env.replace("SafeNav/", "").replace("/", "_")
        name = args.planner.planner
        if name == "lyapunov-rrt" and not args.lyapunov.monitor:
            name += "-no-monitor"
        elif name == "lyapunov-rrt" and args.lyapunov.fallback != "stop":
            name += f"-{args.lyapunov.fallback}"
        out = Path("runs") / "plan" / f"{slug}__{name}__{stamp}"
    if out.exists():
        raise ValueError(f"--out {str(out)!r} already exists: choose a new folder")
    for parent in out.parents:
        if parent.exists() and not parent.is_dir():
            raise ValueError(f"--out {str(out)!r}: {str(parent)!r} is a file, not a folder")
    return out


def main(args: Args) -> dict[str, object]:
    out = _check(args)
    out.mkdir(parents=True)
    try:
        return _run(args, out)
    except BaseException:
        if not (out / "results.json").exists():  # a failed run leaves no half-written folder
            shutil.rmtree(out, ignore_errors=True)
        raise


def _run(args: Args, out: Path) -> dict[str, object]:
    import gymnasium as gym

    import safenav_envs  # noqa: F401
    from safenav_envs import env_family

    n_tasks = len(gym.make(args.env).unwrapped.validation_tasks())
    if args.tasks is not None:
        n_tasks = min(n_tasks, args.tasks)
    start = time.perf_counter()
    with tqdm(total=n_tasks * args.runs, desc=f"{args.planner.planner} plans") as bar:
        outcomes = evaluate_runs(
            args.env,
            runs=args.runs,
            seed=args.seed,
            max_tasks=args.tasks,
            planner=args.planner,
            tracker=args.tracker,
            workers=args.workers,
            on_task=bar.update,
            plot_dir=str(out),
            plots=args.plots,
            lyapunov=args.lyapunov if args.planner.planner == "lyapunov-rrt" else None,
        )
    wall = time.perf_counter() - start
    summary = summarize(outcomes)
    settings = {
        "env": args.env,
        "seed": args.seed,
        "workers": args.workers,
        "wall_time_s": wall,
        "planner": dataclasses.asdict(args.planner),
        "tracker": dataclasses.asdict(args.tracker),
        "lyapunov": dataclasses.asdict(args.lyapunov.for_family(env_family(args.env)))
        if args.planner.planner == "lyapunov-rrt"
        else None,
        "command": " ".join(["uv run apps/plan.py", *sys.argv[1:]]),
    }
    paths = write_report(out, summary, outcomes, settings)
    label = args.planner.planner
    if label == "lyapunov-rrt":
        label += "" if args.lyapunov.monitor else " (monitor off)"
        if args.lyapunov.monitor and args.lyapunov.fallback != "stop":
            label += f" (fallback {args.lyapunov.fallback})"
    rows = [(f"{label} (here)", summary)]
    paper = paper_row(args.planner.planner, args.env)
    if paper is not None:
        rows.append((f"{args.planner.planner} (paper)", paper))
    print(f"\n{args.env}: {summary['tasks']} tasks × {summary['runs']} runs in {wall:.1f} s")
    print(markdown_table(rows))
    print("wrote:", ", ".join(str(p) for p in paths.values()), f"and PNGs in {out}/")
    return summary


if __name__ == "__main__":
    parsed = tyro.cli(Args, description=__doc__)
    try:
        main(parsed)
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        raise SystemExit(2) from err

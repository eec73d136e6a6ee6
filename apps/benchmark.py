"""Run a named benchmark grid with Ray Tune and build its tables and curves from the run folders.

    uv run apps/benchmark.py smoke                                  # 4 tiny trials, minutes
    uv run apps/benchmark.py paper-safety-gym --only algo=speis env=SafeNav/PointGoal-v0 seeds=0,1
    uv run apps/benchmark.py paper-polamp --address ray://HEAD:10001   # on a Ray cluster
    uv run apps/benchmark.py smoke --tables-only                    # rebuild the tables, no Ray
    uv run apps/benchmark.py paper-safety-gym --total-env-steps 50000   # a smaller machine's budget

The grids (``smoke``, ``paper-safety-gym``, ``cost-frontier``, ``paper-polamp``, ``ablation``) are
declared in ``safenav_train.grids``. One Ray Tune trial per (cell, seed),
with ``--cpus-per-trial`` CPUs each (with ``--seeds-per-trial N``: N seeds of a cell per trial,
trained together with batched updates). Each trial writes the run folder
that ``apps/train.py`` (or ``apps/plan.py``) writes, at ``<root>/<grid>/<cell>/seed<k>/``. Run the
same command again to resume: finished trials are not rerun, a killed one continues from its last
checkpoint. The tables (``tables.md``, ``tables.json``, ``curves/*.png``) go
to ``--out`` (default ``<root>/<grid>/tables``).
"""

from __future__ import annotations

import shlex
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import tyro

from safenav_train.grids import GRIDS, at_budget, get_grid, narrow
from safenav_train.runner import InProcessExecutor, RayTuneExecutor, run_grid
from safenav_train.tables import write_tables


@dataclass(frozen=True)
class Args:
    """Run a benchmark grid and build its tables."""

    grid: tyro.conf.Positional[str]
    """The grid's name: smoke, paper-safety-gym, cost-frontier, paper-polamp, ablation."""
    only: tuple[str, ...] = ()
    """Narrow the grid: KEY=VALUE[,VALUE...] terms with KEY algo, env, seeds or setting (seeds
    may name seeds the grid lacks: more seeds)."""
    root: str = "runs/benchmark"
    """Where the trials' run folders go (<root>/<grid>/<cell>/seed<k>/); on a cluster, a path
    every node sees."""
    address: str | None = None
    """A running Ray cluster (ray://HOST:PORT, or auto); None: start a local Ray."""
    cpus_per_trial: float = 1.0
    """CPUs Ray reserves for each trial."""
    seeds_per_trial: int = 1
    """Train up to this many seeds of a cell in one trial, their updates batched in one
    process (apps/train.py --seeds; the algorithms of safenav_train.registry.SEED_BATCHED:
    SAC, SAC-Lag, SAC-NCMP, SPEIS, SPEIS-noSAFETY): each seed still gets its own run folder.
    Other methods (CPO, the planners) keep one seed per trial."""
    num_cpus: int | None = None
    """CPUs of the local Ray (None: all of this machine's)."""
    executor: Literal["ray", "in-process"] = "ray"
    """ray: Ray Tune; in-process: one trial after another here, without Ray (debugging)."""
    tables_only: bool = False
    """Only build the tables from the run folders (no training, no Ray)."""
    partial: bool = False
    """Build the tables from the finished runs only, instead of refusing missing ones."""
    out: str | None = None
    """Folder of tables.md, tables.json and curves/ (default <root>/<grid>/tables)."""
    total_env_steps: int | None = None
    """Run every learner trial for this many env steps instead of the grid's budget (a machine
    that cannot run the full budget); the trials go under <root>/<grid>-<steps>/ (e.g.
    paper-safety-gym-50k), apart from other budgets' runs. None: the grid's own budget."""
    bootstrap_seed: int = 0
    """Seed of the bootstrap resamples (the same folders and seed give the same bytes)."""


def main(args: Args, argv: list[str]) -> None:
    if args.seeds_per_trial < 1:
        raise ValueError(f"--seeds-per-trial must be an int >= 1, got {args.seeds_per_trial}")
    grid = get_grid(args.grid)
    if args.total_env_steps is not None:
        grid = at_budget(grid, args.total_env_steps)
    if args.only:
        grid = narrow(grid, args.only)
    root = Path(args.root)
    if not args.tables_only:
        start = time.perf_counter()
        executor = (
            InProcessExecutor()
            if args.executor == "in-process"
            else RayTuneExecutor(args.address, args.cpus_per_trial, args.num_cpus)
        )
        results = run_grid(root, grid, executor, seeds_per_trial=args.seeds_per_trial)
        for r in sorted(results, key=lambda r: r.key):
            print(f"{r.key}: {r.action} in {r.wall_s:.0f} s")
        print(f"grid {grid.name!r} done in {time.perf_counter() - start:.0f} s")
    out = Path(args.out) if args.out is not None else root / grid.name / "tables"
    # the command that reproduces the tables: the grid's (it skips finished trials)
    command = shlex.join(
        ["uv", "run", "apps/benchmark.py", *(a for a in argv if a != "--tables-only")]
    )
    paths = write_tables(root, grid, out, command, args.bootstrap_seed, args.partial)
    print((out / "tables.md").read_text())
    print("wrote:", ", ".join(str(p) for p in paths))


def run(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    args = tyro.cli(Args, args=argv, description=__doc__ + f"\nGrids: {', '.join(GRIDS)}.")
    try:
        main(args, argv)
    except (ValueError, RuntimeError) as err:
        print(f"error: {err}", file=sys.stderr)
        raise SystemExit(2) from err


if __name__ == "__main__":
    run()

"""Run a grid's unfinished trials through an :class:`Executor`: Ray Tune (one trial per
(cell, seed), ``cpus_per_trial`` CPUs each, a local Ray or a cluster) or in this process.

Both call the same idempotent :func:`safenav_train.trials.run_trial`, so what resumes a grid is
the run folders themselves, not Ray's experiment state: finished trials are never sent again,
and a trial that was killed, or that Ray retries after its worker died, continues from its last
checkpoint.
"""

from __future__ import annotations

import os
import shutil
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from safenav_train.grids import Cell, Grid
from safenav_train.trials import (
    Printer,
    TrialResult,
    run_trial,
    trial_dir,
    trial_state,
)

Trial = tuple[Cell, int]


def trial_key(cell: Cell, seed: int) -> str:
    """``<cell_id>/seed<k>``: the trial's name (in Ray's trial table too, and its result's)."""
    return f"{cell.cell_id}/seed{seed}"


class Executor(Protocol):
    """Runs trials; returns one result per trial, in any order."""

    def run(self, root: Path, grid: Grid, trials: Sequence[Trial]) -> list[TrialResult]: ...


@dataclass(frozen=True)
class InProcessExecutor:
    """One trial after another in this process (no Ray): for debugging and the tests."""

    print_fn: Printer = print

    def run(self, root: Path, grid: Grid, trials: Sequence[Trial]) -> list[TrialResult]:
        results = []
        for cell, seed in trials:
            self.print_fn(f"trial {trial_key(cell, seed)}")
            results.append(run_trial(root, grid, cell, seed, print_fn=lambda _: None))
        return results


@dataclass(frozen=True)
class RayTuneExecutor:
    """Ray Tune: ``address`` None starts a local Ray (``num_cpus``: its CPUs, None: all);
    ``ray://HOST:PORT`` (or ``auto``) joins a running cluster, whose nodes must have the
    workspace installed and see ``root`` at the same path."""

    address: str | None = None
    cpus_per_trial: float = 1.0
    num_cpus: int | None = None
    max_failures: int = 1
    """Retries of a failed trial (a retry continues from the trial's last checkpoint)."""
    print_fn: Printer = print

    def run(self, root: Path, grid: Grid, trials: Sequence[Trial]) -> list[TrialResult]:
        # Ray's `uv run` hook would copy the working tree and build a new venv for every
        # worker: the workers run this interpreter instead (a cluster's nodes have their own)
        os.environ.setdefault("RAY_ENABLE_UV_RUN_RUNTIME_ENV", "0")
        import ray
        from ray import tune

        root = Path(root).resolve()
        lookup = {trial_key(c, s): (c, s) for c, s in trials}
        started = time.perf_counter()
        if not ray.is_initialized():
            init: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
            if self.address is None:
                init["num_cpus"] = self.num_cpus
            ray.init(address=self.address, **init)
        self.print_fn(f"ray ready in {time.perf_counter() - started:.1f} s")

        def trainable(config: dict[str, Any]) -> None:
            cell, seed = lookup[config["trial"]]
            result = run_trial(root, grid, cell, seed, print_fn=lambda _: None)
            tune.report({"wall_s": result.wall_s, "action": result.action})

        name = f"{grid.name}-{time.strftime('%Y%m%d-%H%M%S')}"
        tuner = tune.Tuner(
            tune.with_resources(trainable, {"cpu": self.cpus_per_trial}),
            param_space={"trial": tune.grid_search(list(lookup))},
            tune_config=tune.TuneConfig(reuse_actors=True),  # a worker's imports serve many trials
            run_config=tune.RunConfig(
                name=name,
                storage_path=str(root / "_ray"),
                failure_config=tune.FailureConfig(max_failures=self.max_failures),
                verbose=1,
            ),
        )
        try:
            fitted = tuner.fit()
            grid_results = [fitted[i] for i in range(len(fitted))]
        finally:  # Ray's experiment state (pickles) is never read: the run folders resume
            shutil.rmtree(root / "_ray" / name, ignore_errors=True)
        failed = [
            f"{r.config['trial']}: {str(r.error).strip().splitlines()[-1][:300]}"
            for r in grid_results
            if r.error is not None and r.config
        ]
        if failed:
            raise RuntimeError(f"{len(failed)} trial(s) failed: " + "; ".join(failed))
        results = [
            TrialResult(r.config["trial"], r.metrics["action"], float(r.metrics["wall_s"]))
            for r in grid_results
            if r.config and r.metrics and "action" in r.metrics
        ]
        if len(results) < len(lookup):
            raise RuntimeError(
                f"grid {grid.name!r} stopped with {len(lookup) - len(results)} of {len(lookup)} "
                "trials unfinished: run the same command again to resume them"
            )
        return results


def unfinished(root: Path, grid: Grid) -> list[Trial]:
    """The grid's trials whose run folders are not finished (in grid order)."""
    return [
        (c, s)
        for c, s in grid.trials()
        if trial_state(trial_dir(root, grid, c, s), c, grid.budget) != "finished"
    ]


def run_grid(
    root: Path, grid: Grid, executor: Executor, print_fn: Printer = print
) -> list[TrialResult]:
    """Run every unfinished trial of ``grid`` under ``root``; finished ones are not sent."""
    for method in grid.missing_methods():
        print_fn(f"{method}: not registered (or installed) yet, left out of grid {grid.name!r}")
    todo = unfinished(root, grid)
    done = len(grid.trials()) - len(todo)
    print_fn(
        f"grid {grid.name!r}: {len(grid.trials())} trials, {done} finished, {len(todo)} to run"
    )
    return executor.run(root, grid, todo) if todo else []

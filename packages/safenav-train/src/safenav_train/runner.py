"""Run a grid's unfinished trials through an :class:`Executor`: Ray Tune (one trial per
(cell, seed), ``cpus_per_trial`` CPUs each, a local Ray or a cluster) or in this process.

With ``seeds_per_trial`` > 1 the seeds of a cell whose method trains seeds together
(:data:`safenav_train.registry.SEED_BATCHED`) go in groups of that many to one trial, which
trains them in one process with batched updates (:func:`safenav_train.trials.run_trial_group`);
each seed still gets its own run folder, so tables and resumption are unchanged.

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
from safenav_train.registry import SEED_BATCHED
from safenav_train.trials import (
    Printer,
    TrialResult,
    run_trial_group,
    trial_dir,
    trial_state,
)

Trial = tuple[Cell, int]
TrialGroup = tuple[Cell, tuple[int, ...]]
"""A cell and the seeds one trial runs (one seed, or a seed group trained together)."""


def trial_key(cell: Cell, seeds: int | Sequence[int]) -> str:
    """``<cell_id>/seed<k>`` (a group: ``seed<k>+seed<j>...``): the trial's name (in Ray's trial
    table too); every seed's result is named ``<cell_id>/seed<k>``."""
    group = (seeds,) if isinstance(seeds, int) else tuple(seeds)
    return f"{cell.cell_id}/" + "+".join(f"seed{s}" for s in group)


def group_trials(trials: Sequence[Trial], seeds_per_trial: int = 1) -> list[TrialGroup]:
    """The trials (cell-major, as :meth:`Grid.trials` lists them) as groups: up to
    ``seeds_per_trial`` seeds of one cell per group where its method trains seeds together
    (a learner of :data:`SEED_BATCHED`), one seed per group otherwise."""
    if isinstance(seeds_per_trial, bool) or not isinstance(seeds_per_trial, int):
        raise ValueError(f"seeds_per_trial must be an int >= 1, got {seeds_per_trial!r}")
    if seeds_per_trial < 1:
        raise ValueError(f"seeds_per_trial must be >= 1, got {seeds_per_trial}")
    groups: list[TrialGroup] = []
    for cell, seed in trials:
        batched = not cell.is_planner and cell.method in SEED_BATCHED
        if groups and batched and groups[-1][0] == cell and len(groups[-1][1]) < seeds_per_trial:
            groups[-1] = (cell, (*groups[-1][1], seed))
        else:
            groups.append((cell, (seed,)))
    return groups


class Executor(Protocol):
    """Runs trial groups; returns one result per seed, in any order."""

    def run(self, root: Path, grid: Grid, groups: Sequence[TrialGroup]) -> list[TrialResult]: ...


@dataclass(frozen=True)
class InProcessExecutor:
    """One trial after another in this process (no Ray): for debugging and the tests."""

    print_fn: Printer = print

    def run(self, root: Path, grid: Grid, groups: Sequence[TrialGroup]) -> list[TrialResult]:
        results = []
        for cell, seeds in groups:
            self.print_fn(f"trial {trial_key(cell, seeds)}")
            results += run_trial_group(root, grid, cell, seeds, print_fn=lambda _: None)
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

    def run(self, root: Path, grid: Grid, groups: Sequence[TrialGroup]) -> list[TrialResult]:
        # Ray's `uv run` hook would copy the working tree and build a new venv for every
        # worker: the workers run this interpreter instead (a cluster's nodes have their own)
        os.environ.setdefault("RAY_ENABLE_UV_RUN_RUNTIME_ENV", "0")
        import ray
        from ray import tune

        root = Path(root).resolve()
        lookup = {trial_key(c, seeds): (c, seeds) for c, seeds in groups}
        started = time.perf_counter()
        if not ray.is_initialized():
            init: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
            if self.address is None:
                init["num_cpus"] = self.num_cpus
            ray.init(address=self.address, **init)
        self.print_fn(f"ray ready in {time.perf_counter() - started:.1f} s")

        def trainable(config: dict[str, Any]) -> None:
            cell, seeds = lookup[config["trial"]]
            results = run_trial_group(root, grid, cell, seeds, print_fn=lambda _: None)
            tune.report(
                {
                    "wall_s": max(r.wall_s for r in results),
                    "actions": ",".join(r.action for r in results),
                }
            )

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
        reports = [
            (r.config["trial"], r.metrics)
            for r in grid_results
            if r.config and r.metrics and "actions" in r.metrics
        ]
        return split_reports(grid, lookup, reports)


_ACTIONS = ("skipped", "trained", "resumed", "planned")


def split_reports(
    grid: Grid,
    lookup: dict[str, TrialGroup],
    reports: Sequence[tuple[str, dict[str, Any]]],
) -> list[TrialResult]:
    """One :class:`TrialResult` per seed from the trial groups' reports ((group key, {"actions":
    "a,b,...", "wall_s": t}), one per group that finished); ``RuntimeError`` naming how many
    groups did not report, or a report that does not fit its group."""
    results = []
    for key, metrics in reports:
        cell, seeds = lookup[key]
        actions = str(metrics["actions"]).split(",")
        if len(actions) != len(seeds) or not set(actions) <= set(_ACTIONS):
            raise RuntimeError(f"trial {key}: its report {metrics['actions']!r} does not fit")
        results += [
            TrialResult(trial_key(cell, s), a, float(metrics["wall_s"]))  # type: ignore[arg-type]
            for s, a in zip(seeds, actions, strict=True)
        ]
    if len(reports) < len(lookup):
        raise RuntimeError(
            f"grid {grid.name!r} stopped with {len(lookup) - len(reports)} of {len(lookup)} "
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
    root: Path,
    grid: Grid,
    executor: Executor,
    print_fn: Printer = print,
    seeds_per_trial: int = 1,
) -> list[TrialResult]:
    """Run every unfinished trial of ``grid`` under ``root`` (``seeds_per_trial``: see
    :func:`group_trials`); finished ones are not sent."""
    for method in grid.missing_methods():
        print_fn(f"{method}: not registered (or installed) yet, left out of grid {grid.name!r}")
    todo = unfinished(root, grid)
    done = len(grid.trials()) - len(todo)
    print_fn(
        f"grid {grid.name!r}: {len(grid.trials())} trials, {done} finished, {len(todo)} to run"
    )
    groups = group_trials(todo, seeds_per_trial)
    if len(groups) < len(todo):
        print_fn(f"{len(todo)} trials in {len(groups)} seed groups of up to {seeds_per_trial}")
    return executor.run(root, grid, groups) if todo else []

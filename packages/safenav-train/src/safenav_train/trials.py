"""One benchmark trial, (cell, seed), as the run folder ``apps/train.py`` or ``apps/plan.py``
writes, at a fixed place: ``<root>/<grid>/<cell_id>/seed<k>/``.

:func:`run_trial` is idempotent, so a grid resumes by running its trials again: a finished
trial is left as it is, a trial with a checkpoint continues from it (``train.py resume``
semantics: :func:`safenav_train.session.resume`), anything else starts afresh. A learner's run
is finished when its latest checkpoint has the whole budget and ``results.md`` is written; a
planner's when ``results.json`` is.
"""

from __future__ import annotations

import dataclasses
import shlex
import shutil
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from safenav_core import safe_json

from safenav_train.commands import Resume, Train
from safenav_train.grids import (
    LYAPUNOV_CONTROLLERS,
    Budget,
    Cell,
    Grid,
    lyapunov_controller,
    planner_inflation,
)
from safenav_train.presets import train_defaults

State = Literal["missing", "started", "checkpointed", "finished"]
Printer = Callable[[str], None]


@dataclass(frozen=True)
class TrialResult:
    """What one trial call did."""

    key: str
    """``<cell_id>/seed<k>``."""
    action: Literal["skipped", "trained", "resumed", "planned"]
    wall_s: float
    """The trial's wall time; for a seed group's trial, the whole group's."""


def trial_dir(root: Path, grid: Grid, cell: Cell, seed: int) -> Path:
    """Where the trial's run folder lives."""
    return Path(root) / grid.name / cell.cell_id / f"seed{seed}"


def _latest_steps(folder: Path) -> int | None:
    latest = folder / "checkpoints" / "latest.json"
    if not latest.is_file():
        return None
    doc = safe_json.obj(safe_json.load(latest), repr(str(latest)))
    where = f"{str(latest)!r} field 'env_steps'"
    return int(safe_json.integer(doc.get("env_steps"), where, lo=0, hi=2**62))


def trial_state(folder: Path, cell: Cell, budget: Budget) -> State:
    """How far the trial in ``folder`` got."""
    if cell.is_planner:
        return "finished" if (folder / "results.json").is_file() else "missing"
    if not (folder / "config.json").is_file():
        return "missing"
    steps = _latest_steps(folder)
    if steps is None:
        return "started"
    if steps >= budget.total_env_steps and (folder / "results.md").is_file():
        return "finished"
    return "checkpointed"


def _overrides(cell: Cell) -> dict[str, Any]:
    return dict(cell.setting.learner.get(cell.method, {}))


def train_command(cell: Cell, seed: int, budget: Budget, folder: Path) -> Train[Any]:
    """The training of a learner cell's trial: the method's preset on the env (as
    ``apps/train.py`` builds it), then the setting's options, then the budget."""
    setting = cell.setting
    variant = setting.run.get("variant")
    cmd = train_defaults(cell.method, cell.env, setting.presets.get(cell.method), variant)
    fields = _overrides(cell)
    if isinstance(fields.get("subgoal"), Mapping):
        fields["subgoal"] = dataclasses.replace(cmd.learner.subgoal, **fields["subgoal"])
    trainer_fields: dict[str, Any] = {
        **setting.trainer,
        "total_env_steps": budget.total_env_steps,
        "eval_interval": budget.eval_interval,
        "checkpoint_interval": budget.checkpoint_interval,
        "seed": seed,
        "runs_dir": str(folder.parent),
        "run_name": folder.name,
        "progress_bar": False,
        "eval_in_background": False,  # one trial, one CPU
    }
    if budget.learning_starts is not None:
        trainer_fields["learning_starts"] = budget.learning_starts
    if budget.eval_max_tasks is not None:
        trainer_fields["eval_max_tasks"] = budget.eval_max_tasks
    run_fields = dict(setting.run)
    if budget.num_envs is not None:
        run_fields["num_envs"] = budget.num_envs
    return Train(
        learner=dataclasses.replace(cmd.learner, **fields),
        trainer=dataclasses.replace(cmd.trainer, **trainer_fields),
        run=dataclasses.replace(cmd.run, **run_fields),
    )


def _flag(name: str, value: Any) -> list[str]:
    """``name`` (``learner.learn_alpha``) and ``value`` as tyro's flag words."""
    prefix, _, leaf = name.replace("_", "-").rpartition(".")
    head = f"--{prefix}." if prefix else "--"
    if isinstance(value, bool):
        return [f"{head}{leaf}" if value else f"{head}no-{leaf}"]
    if isinstance(value, tuple | list):
        return [f"{head}{leaf}", *(str(v) for v in value)]
    return [f"{head}{leaf}", str(value)]


def train_cli(cell: Cell, seed: int, budget: Budget, folder: Path) -> str:
    """The ``apps/train.py`` command line that trains the same trial by hand."""
    words = ["uv", "run", "apps/train.py", cell.method, "--env", cell.env]
    preset = cell.setting.presets.get(cell.method)
    if preset is not None:
        words += ["--preset", preset]
    cmd = train_command(cell, seed, budget, folder)
    for key, value in cell.setting.run.items():
        words += _flag(key, value)
    for key in (
        "total_env_steps",
        "learning_starts",
        "eval_interval",
        "eval_max_tasks",
        "checkpoint_interval",
        "seed",
        "runs_dir",
        "run_name",
        *cell.setting.trainer,
    ):
        words += _flag(key, getattr(cmd.trainer, key))
    words += ["--num-envs", str(cmd.run.num_envs), "--no-progress-bar", "--no-eval-in-background"]
    for key, value in _overrides(cell).items():
        if isinstance(value, Mapping):
            for sub, v in value.items():
                words += _flag(f"learner.{key}.{sub}", v)
        else:
            words += _flag(f"learner.{key}", value)
    return shlex.join(words)


def _run_learner(cell: Cell, seed: int, budget: Budget, folder: Path, print_fn: Printer) -> str:
    from safenav_train import session  # torch and the envs: only in the trial's process

    state = trial_state(folder, cell, budget)
    if state == "finished":
        return "skipped"
    if state == "checkpointed":
        session.resume(Resume(run_dir=str(folder), progress_bar=False), print_fn=print_fn)
        return "resumed"
    if folder.exists():  # killed before its first checkpoint: nothing to continue from
        shutil.rmtree(folder)
    cmd = train_command(cell, seed, budget, folder)
    session.train(cmd, print_fn=print_fn, command=train_cli(cell, seed, budget, folder))
    return "trained"


def plan_settings(cell: Cell, seed: int, budget: Budget) -> dict[str, Any]:
    """The ``settings`` a planner trial records in ``results.json`` (as ``apps/plan.py``)."""
    words = ["uv", "run", "apps/plan.py", "--env", cell.env, "--planner", cell.method]
    words += ["--runs", "1", "--seed", str(seed)]
    if cell.method == "lyapunov-rrt":
        words += ["--lyapunov.controller", LYAPUNOV_CONTROLLERS[cell.env]]
    inflation = planner_inflation(cell.method, cell.env)
    if inflation is not None:
        words += ["--inflation", repr(inflation)]
    if budget.planner_tasks is not None:
        words += ["--tasks", str(budget.planner_tasks)]
    return {"env": cell.env, "seed": seed, "workers": 1, "command": shlex.join(words)}


def _run_planner(cell: Cell, seed: int, budget: Budget, folder: Path) -> str:
    from planners import PlannerConfig, TrackerConfig
    from planners.evaluation import evaluate_runs, summarize
    from planners.report import write_report

    if trial_state(folder, cell, budget) == "finished":
        return "skipped"
    planner = PlannerConfig(planner=cell.method)  # type: ignore[arg-type]
    inflation = planner_inflation(cell.method, cell.env)
    if inflation is not None:
        planner = dataclasses.replace(planner, inflation=inflation)
    tracker = TrackerConfig()
    lyapunov = None
    if cell.method == "lyapunov-rrt":
        from planners.lyapunov.evaluation import LyapunovRRTConfig
        from safenav_envs import env_family

        controller = str(lyapunov_controller(cell.env))
        lyapunov = LyapunovRRTConfig(controller=controller).for_family(env_family(cell.env))
    start = time.perf_counter()
    outcomes = evaluate_runs(
        cell.env,
        runs=1,
        seed=seed,
        max_tasks=budget.planner_tasks,
        planner=planner,
        tracker=tracker,
        lyapunov=lyapunov,
    )
    settings = {
        **plan_settings(cell, seed, budget),
        "wall_time_s": time.perf_counter() - start,
        "planner": dataclasses.asdict(planner),
        "tracker": dataclasses.asdict(tracker),
        "lyapunov": None if lyapunov is None else dataclasses.asdict(lyapunov),
    }
    tmp = folder.with_name(folder.name + ".partial")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    write_report(tmp, summarize(outcomes), outcomes, settings)
    shutil.rmtree(folder, ignore_errors=True)
    tmp.rename(folder)  # results.json appears with the whole report or not at all
    return "planned"


def run_trial(
    root: Path, grid: Grid, cell: Cell, seed: int, print_fn: Printer = print
) -> TrialResult:
    """Run, continue or skip one trial (see the module's docstring)."""
    folder = trial_dir(root, grid, cell, seed)
    start = time.perf_counter()
    if cell.is_planner:
        action = _run_planner(cell, seed, grid.budget, folder)
    else:
        action = _run_learner(cell, seed, grid.budget, folder, print_fn)
    key = f"{cell.cell_id}/seed{seed}"
    return TrialResult(key, action, time.perf_counter() - start)  # type: ignore[arg-type]


def run_trial_group(
    root: Path, grid: Grid, cell: Cell, seeds: tuple[int, ...], print_fn: Printer = print
) -> list[TrialResult]:
    """Run, continue or skip the trials (cell, seed) of ``seeds`` with their updates batched in
    this process (``apps/train.py --seeds``): the fresh ones trained together, the
    checkpointed ones resumed together, each into its own ordinary run folder; one result per
    seed. A lone seed, a planner or a method without seed batching is :func:`run_trial`'s."""
    from safenav_train.registry import SEED_BATCHED

    if len(seeds) == 1 or cell.is_planner or cell.method not in SEED_BATCHED:
        return [run_trial(root, grid, cell, s, print_fn) for s in seeds]
    from safenav_train import session  # torch and the envs: only in the trial's process

    start = time.perf_counter()
    folders = {s: trial_dir(root, grid, cell, s) for s in seeds}
    states = {s: trial_state(folders[s], cell, grid.budget) for s in seeds}
    actions: dict[int, Literal["skipped", "trained", "resumed", "planned"]] = {
        s: "skipped" for s in seeds if states[s] == "finished"
    }
    resumable = [s for s in seeds if states[s] == "checkpointed"]
    fresh = [s for s in seeds if states[s] in ("missing", "started")]
    if len(resumable) > 1:
        first, *rest = (str(folders[s]) for s in resumable)
        cmd = Resume(run_dir=first, progress_bar=False, seed_runs=tuple(rest))
        session.resume_seeds(cmd, print_fn=print_fn)
        actions.update({s: "resumed" for s in resumable})
    elif resumable:
        actions[resumable[0]] = run_trial(root, grid, cell, resumable[0], print_fn).action
    if len(fresh) > 1:
        for s in fresh:
            if folders[s].exists():  # killed before its first checkpoint
                shutil.rmtree(folders[s])
        cmds = [train_command(cell, s, grid.budget, folders[s]) for s in fresh]
        lines = [train_cli(cell, s, grid.budget, folders[s]) for s in fresh]
        session.train_together(cmds, lines, print_fn=print_fn)
        actions.update({s: "trained" for s in fresh})
    elif fresh:
        actions[fresh[0]] = run_trial(root, grid, cell, fresh[0], print_fn).action
    wall = time.perf_counter() - start
    return [TrialResult(f"{cell.cell_id}/seed{s}", actions[s], wall) for s in seeds]

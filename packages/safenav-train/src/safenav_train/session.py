"""One training, resumed training or evaluation, from its options to its written run folder.

:func:`train` builds the envs, the learner and safe-sac's trainer from a
:class:`~safenav_train.commands.Train`, trains, and writes the pictures and ``results.md``;
:func:`resume` rebuilds all of that from a run folder; :func:`evaluate_run` evaluates a run or a
checkpoint. Every option is checked before any folder is created or any training runs, and a bad
one is a ``ValueError`` that names it and its value.
"""

from __future__ import annotations

import dataclasses
import json
import shlex
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import gymnasium as gym
import torch

from safe_sac import SACConfig
from safe_sac.onpolicy_trainer import OnPolicyTrainer
from safe_sac.replay import Demonstration
from safe_sac.seed_trainer import SeedBatchTrainer, SeedsInterrupted, check_seeds
from safe_sac.trainer import OffPolicyTrainer, TrainerConfig, TrainingInterrupted, TrainResult
from safenav_train import report
from safenav_train.checks import check_int, check_number, check_out_folder
from safenav_train.commands import EvalOptions, Resume, Train
from safenav_train.envs import (
    check_env_matches,
    check_reward,
    check_variant,
    make_env,
    make_train_envs,
    scripted_demonstrations,
)
from safenav_train.registry import (
    ALGOS,
    SEED_BATCHED,
    AnyConfig,
    AnyLearner,
    algo_of,
    check_env,
    load_learner,
)
from safenav_train.runmeta import (
    RunMeta,
    attach_run_meta,
    read_run_config,
    read_run_meta,
    resolve_checkpoint,
)

Printer = Callable[[str], None]
AnyTrainer = OffPolicyTrainer | OnPolicyTrainer


@dataclass(frozen=True)
class TrainOutcome:
    """What a training wrote."""

    run_dir: Path
    checkpoint: Path
    metrics_csv: Path
    learning_curve: Path | None
    trajectory: Path
    results: Path
    table: str
    wall_s: float


@dataclass(frozen=True)
class EvalOutcome:
    """What an evaluation wrote."""

    table: str
    markdown: Path
    plots: list[Path]
    inference_ms: float


def check_train(cmd: Train[Any]) -> None:
    """The options that need no env, checked before anything is built or written."""
    run, learner = cmd.run, cmd.learner
    check_env(run.env)
    check_variant(run.env, run.variant)
    check_reward(run.env, run.reward)
    expected = ALGOS[algo_of(learner)].config_class
    if type(learner) is not expected:
        raise ValueError(f"learner config {type(learner).__name__} is not {expected.__name__}")
    check_int("--torch-threads", run.torch_threads, minimum=1, maximum=1024)
    check_out_folder("--runs-dir", cmd.trainer.runs_dir)
    check_int("--plot-task", run.plot_task, minimum=0)
    check_int("--num-envs", run.num_envs, minimum=1, maximum=4096)
    if cmd.trainer.eval_max_tasks is not None:
        check_int("--eval-max-tasks", cmd.trainer.eval_max_tasks, minimum=1)
    if isinstance(learner, SACConfig):
        capacity = cmd.trainer.buffer_capacity  # a batch larger would never be sampled
        check_int("--learner.batch-size", learner.batch_size, minimum=1, maximum=capacity)
    elif run.demo_episodes != 0:
        raise ValueError(
            f"--demo-episodes {run.demo_episodes}: demonstrations go into a replay buffer, "
            f"which the on-policy {algo_of(learner)} has not"
        )
    for width in learner.hidden_sizes:
        check_int("--learner.hidden-sizes", width, minimum=1, maximum=65_536)
    subgoal = getattr(learner, "subgoal", None)
    if subgoal is not None:
        for width in subgoal.hidden_sizes:
            check_int("--learner.subgoal.hidden-sizes", width, minimum=1, maximum=65_536)
        check_int("--learner.subgoal.components", subgoal.components, minimum=1, maximum=1024)
        check_int("--learner.prior-samples", learner.prior_samples, minimum=1, maximum=10_000)  # type: ignore[union-attr]
    check_int("--demo-episodes", run.demo_episodes, minimum=0)
    check_number("--demo-speed", run.demo_speed, minimum=0.0, strict=True)


def _plot_task_count(eval_env: gym.Env[Any, Any], plot_task: int) -> None:
    n_tasks = len(eval_env.unwrapped.validation_tasks())  # type: ignore[attr-defined]
    if not 0 <= plot_task < n_tasks:
        raise ValueError(f"--plot-task must be in [0, {n_tasks}), got {plot_task}")


def _trainer_class(algo: str) -> type[OffPolicyTrainer] | type[OnPolicyTrainer]:
    """The training loop of a CLI algorithm: on-policy (CPO) or off-policy (the others)."""
    return OnPolicyTrainer if ALGOS[algo].on_policy else OffPolicyTrainer


def _learner_factory(cls: type[AnyLearner], config: AnyConfig) -> Callable[[Any, int], Any]:
    """``make_learner(dims, seed)`` for the trainer (``config`` is ``cls.config_class``'s: the
    registry pairs them)."""
    build: Callable[..., AnyLearner] = cls

    def make_learner(dims: Any, seed: int) -> Any:
        return build(dims, config, seed=seed)

    return make_learner


def train(cmd: Train[Any], print_fn: Printer = print, command: str | None = None) -> TrainOutcome:
    """Train and write the run folder; ``ValueError`` on bad options (all of them before any
    folder is created or any training runs). ``command``: the command line recorded in the run
    folder (default: this process's ``sys.argv``). With ``--seeds`` naming several seeds this is
    :func:`train_seeds`, and the outcome is the first seed's."""
    t0 = time.perf_counter()
    check_train(cmd)
    seeds = _seeds(cmd)
    if len(seeds) > 1:
        return train_seeds(cmd, print_fn, command)[0]
    if cmd.run.seeds is not None:
        cmd = dataclasses.replace(cmd, trainer=dataclasses.replace(cmd.trainer, seed=seeds[0]))
    trainer, meta, envs, eval_env = _build(cmd, print_fn, command)
    return _finish(trainer, meta, cmd.run.plot_task, envs, eval_env, print_fn, t0)


def _seeds(cmd: Train[Any]) -> tuple[int, ...]:
    """The checked ``--seeds`` (``(--seed,)`` without it)."""
    if cmd.run.seeds is None:
        return (int(cmd.trainer.seed),)
    seeds = check_seeds(cmd.run.seeds, "--seeds")
    algo = algo_of(cmd.learner)
    if len(seeds) > 1 and algo not in SEED_BATCHED:
        raise ValueError(
            f"--seeds {' '.join(map(str, seeds))}: seed-batched training supports "
            f"{', '.join(SEED_BATCHED)}, not {algo} (train its seeds one by one with --seed)"
        )
    return seeds


def train_seeds(
    cmd: Train[Any], print_fn: Printer = print, command: str | None = None
) -> list[TrainOutcome]:
    """Train every seed of ``--seeds`` in one process with batched updates
    (:class:`~safe_sac.seed_trainer.SeedBatchTrainer`); one ordinary run folder per seed."""
    t0 = time.perf_counter()
    check_train(cmd)
    built = []
    for seed in _seeds(cmd):
        name = cmd.trainer.run_name
        trainer_config = dataclasses.replace(
            cmd.trainer, seed=seed, run_name=None if name is None else f"{name}__seed{seed}"
        )
        built.append(_build(dataclasses.replace(cmd, trainer=trainer_config), print_fn, command))
    return _train_together(built, cmd.run.plot_task, print_fn, t0, field="--seeds")


def train_together(
    cmds: list[Train[Any]], commands: list[str], print_fn: Printer = print
) -> list[TrainOutcome]:
    """Train several checked commands of one algorithm and config that differ in their seed
    and run folder (a benchmark grid's seed group) in one process with batched updates; one
    ordinary run folder each, ``commands[i]`` recorded as the i-th's command."""
    t0 = time.perf_counter()
    if len(cmds) != len(commands):
        raise ValueError(f"train_together: {len(cmds)} commands but {len(commands)} command lines")
    check_seeds([c.trainer.seed for c in cmds], "seed group")
    for cmd in cmds:
        check_train(cmd)
        if algo_of(cmd.learner) not in SEED_BATCHED or cmd.learner != cmds[0].learner:
            raise ValueError(
                f"seed group: the commands must share one config of {', '.join(SEED_BATCHED)}"
            )
    built = [_build(cmd, print_fn, line) for cmd, line in zip(cmds, commands, strict=True)]
    return _train_together(built, cmds[0].run.plot_task, print_fn, t0, field="seed group")


def _train_together(
    built: list[tuple[Any, RunMeta, Any, gym.Env[Any, Any]]],
    plot_task: int,
    print_fn: Printer,
    t0: float,
    *,
    field: str,
) -> list[TrainOutcome]:
    """Train built (trainer, meta, envs, eval env) of several seeds together, then report each;
    a seed batch that cannot be built is a ``ValueError`` naming ``field``."""
    try:
        group = SeedBatchTrainer([b[0] for b in built])
    except (ValueError, RuntimeError, MemoryError) as err:
        raise ValueError(f"{field}: cannot train these seeds together: {str(err)[:300]}") from err
    for trainer, meta, _, _ in built:
        print_fn(f"training {meta.algo} on {meta.env} -> {trainer.run_dir}")
    results = group.train()
    return [
        _report(trainer, result, meta, plot_task, envs, eval_env, print_fn, t0)
        for (trainer, meta, envs, eval_env), result in zip(built, results, strict=True)
    ]


def _build(
    cmd: Train[Any], print_fn: Printer, command: str | None
) -> tuple[AnyTrainer, RunMeta, Any, gym.Env[Any, Any]]:
    """The envs, the trainer (with its learner and run folder) and the run metadata of one
    checked training command."""
    run, config, algo = cmd.run, cmd.learner, algo_of(cmd.learner)
    torch.set_num_threads(int(run.torch_threads))
    envs = make_train_envs(run.env, run.num_envs, run.variant, config, run.reward)
    eval_env = make_env(run.env, run.variant, run.reward)
    _plot_task_count(eval_env, run.plot_task)
    demo_episodes, demo_failed = (
        scripted_demonstrations(
            run.env,
            run.demo_episodes,
            run.demo_speed,
            cmd.trainer.seed,
            cmd.trainer.progress_bar,
            variant=run.variant,
        )
        if run.demo_episodes != 0
        else ([], 0)
    )
    make_learner = _learner_factory(ALGOS[algo].learner, config)
    trainer_class = _trainer_class(algo)
    try:  # the trainer claims the run folder once the learner is built
        trainer = trainer_class(envs, make_learner, cmd.trainer, eval_env=eval_env)
    except (RuntimeError, MemoryError) as err:  # e.g. networks too large to allocate
        raise ValueError(f"cannot build the learner: {str(err)[:200]}") from err
    for ep in demo_episodes:
        assert isinstance(trainer, OffPolicyTrainer)  # check_train: demonstrations are off-policy
        trainer.add_demonstration(Demonstration.of(ep))
    demos = None
    if demo_episodes and isinstance(trainer, OffPolicyTrainer):
        demos = {
            "episodes": trainer.demo_episodes,
            "transitions": trainer.demo_transitions,
            "speed": run.demo_speed,
            "failed_tries": demo_failed,
        }
        print_fn(
            f"{trainer.demo_episodes} scripted demonstrations ({trainer.demo_transitions} "
            f"transitions; {demo_failed} failed tries dropped) at {run.demo_speed} m/s "
            "in the replay buffer"
        )
    meta = RunMeta(
        run.env,
        algo,
        run.preset,
        run.num_envs,
        demos,
        " ".join(sys.argv) if command is None else command,
        variant=run.variant,
        reward=run.reward,
    )
    attach_run_meta(trainer, meta)
    return trainer, meta, envs, eval_env


def resume(cmd: Resume, print_fn: Printer = print) -> TrainOutcome:
    """Continue a run from its latest checkpoint, rebuilt from its run folder (with
    ``--seed-runs``: the seeds' runs together, :func:`resume_seeds`; the outcome is the first's)."""
    if cmd.seed_runs:
        return resume_seeds(cmd, print_fn)[0]
    t0 = time.perf_counter()
    _check_resume(cmd)
    trainer, meta, envs, eval_env = _rebuild(cmd, Path(cmd.run_dir))
    return _finish(trainer, meta, cmd.plot_task, envs, eval_env, print_fn, t0)


def resume_seeds(cmd: Resume, print_fn: Printer = print) -> list[TrainOutcome]:
    """Continue the runs of a seed-batched training (``run_dir`` and ``--seed-runs``) together."""
    t0 = time.perf_counter()
    _check_resume(cmd)
    folders = [cmd.run_dir, *cmd.seed_runs]
    if len({str(Path(f).resolve()) for f in folders}) != len(folders):
        raise ValueError(f"--seed-runs: every run folder must be named once, got {folders}")
    algos = {read_run_meta(Path(f)).algo for f in folders}
    if not algos <= set(SEED_BATCHED):
        raise ValueError(
            f"--seed-runs: seed-batched training supports {', '.join(SEED_BATCHED)}, "
            f"these runs are {', '.join(sorted(algos))}"
        )
    built = [_rebuild(cmd, Path(f)) for f in folders]
    return _train_together(built, cmd.plot_task, print_fn, t0, field="--seed-runs")


def open_trainer(
    run_dir: str | Path, total_env_steps: int | None = None, torch_threads: int = 1
) -> AnyTrainer:
    """The trainer of a run folder at its latest checkpoint, as ``resume`` rebuilds it (with a
    new ``total_env_steps``: a finished run's budget is spent), without training. For
    diagnostics that collect with the run's policy; what it writes goes into ``run_dir``, so
    pass a copy of a folder that must stay as it is."""
    cmd = Resume(
        run_dir=str(run_dir),
        total_env_steps=total_env_steps,
        progress_bar=False,
        torch_threads=torch_threads,
    )
    _check_resume(cmd)
    return _rebuild(cmd, Path(run_dir))[0]


def _check_resume(cmd: Resume) -> None:
    check_int("--torch-threads", cmd.torch_threads, minimum=1, maximum=1024)
    if cmd.total_env_steps is not None:
        check_int("--total-env-steps", cmd.total_env_steps, minimum=1)
    check_int("--plot-task", cmd.plot_task, minimum=0)


def _rebuild(cmd: Resume, run_dir: Path) -> tuple[AnyTrainer, RunMeta, Any, gym.Env[Any, Any]]:
    """The trainer of one run folder at its latest checkpoint, with its envs and metadata."""
    torch.set_num_threads(int(cmd.torch_threads))
    meta = read_run_meta(run_dir)
    cls, config, _ = read_run_config(run_dir)
    envs = make_train_envs(meta.env, meta.num_envs, meta.variant, config, meta.reward)
    eval_env = make_env(meta.env, meta.variant, meta.reward)
    _plot_task_count(eval_env, cmd.plot_task)
    trainer_class = _trainer_class(meta.algo)
    try:
        trainer: AnyTrainer = trainer_class.resume(
            run_dir,
            envs,
            _learner_factory(cls, config),
            eval_env=eval_env,
            total_env_steps=cmd.total_env_steps,
        )
    except (RuntimeError, MemoryError) as err:  # networks too large for this machine
        raise ValueError(
            f"{str(run_dir / 'config.json')!r}: cannot build the learner it describes: "
            f"{str(err)[:200]}"
        ) from err
    trainer.config = dataclasses.replace(trainer.config, progress_bar=cmd.progress_bar)
    return trainer, meta, envs, eval_env


def _finish(
    trainer: AnyTrainer,
    meta: RunMeta,
    plot_task: int,
    envs: Any,
    eval_env: gym.Env[Any, Any],
    print_fn: Printer,
    t0: float,
) -> TrainOutcome:
    """Train, then write the pictures and ``results.md``."""
    print_fn(f"training {meta.algo} on {meta.env} -> {trainer.run_dir}")
    result: TrainResult = (
        trainer.train()
    )  # the first Ctrl-C: a checkpoint, then TrainingInterrupted
    return _report(trainer, result, meta, plot_task, envs, eval_env, print_fn, t0)


def _report(
    trainer: AnyTrainer,
    result: TrainResult,
    meta: RunMeta,
    plot_task: int,
    envs: Any,
    eval_env: gym.Env[Any, Any],
    print_fn: Printer,
    t0: float,
) -> TrainOutcome:
    """After training: the pictures and ``results.md`` of one run folder."""
    run_dir, algo, env_id = trainer.run_dir, meta.algo, meta.env
    envs.close()
    learner: Any = trainer.learner
    tasks = eval_env.unwrapped.validation_tasks()  # type: ignore[attr-defined]
    states, goal, _ = report.rollout(learner, eval_env, tasks[plot_task], seed=10_000 + plot_task)
    trajectory = report.plot_trajectory(
        eval_env,
        states,
        report.subgoals_along(learner, states, goal, 6),
        title=f"{algo} on {env_id}, validation task {plot_task}",
        path=run_dir / "trajectory.png",
    )
    budget = report.cost_budget(learner)
    curve = report.plot_learning_curve(
        run_dir, run_dir / "learning_curve.png", f"{algo} on {env_id}", cost_limit=budget
    )
    eval_env.close()
    table = ""
    if result.final_eval is not None:
        table = report.metrics_table(
            [(f"{algo} seed {trainer.config.seed}", result.final_eval, None)], budget
        )
    results = run_dir / "results.md"
    results.write_text(
        f"# {algo} on {env_id}\n\n{result.env_steps} env steps, {result.updates} updates.\n\n{table}"
    )
    outcome = TrainOutcome(
        run_dir=run_dir,
        checkpoint=sorted((run_dir / "checkpoints").glob("step_*"))[-1],
        metrics_csv=run_dir / "eval.csv",
        learning_curve=curve,
        trajectory=trajectory,
        results=results,
        table=table,
        wall_s=time.perf_counter() - t0,
    )
    print_fn("")
    print_fn(table)
    print_fn(f"wall time     {outcome.wall_s:.0f} s")
    print_fn(f"checkpoint    {outcome.checkpoint}")
    print_fn(f"metrics       {outcome.metrics_csv} (and progress.csv)")
    print_fn(f"curve         {outcome.learning_curve}")
    print_fn(f"trajectory    {outcome.trajectory}")
    print_fn(f"results       {outcome.results}")
    return outcome


def evaluate_run(opts: EvalOptions, print_fn: Printer = print) -> EvalOutcome:
    """Evaluate and write the outputs; ``ValueError`` for a missing or foreign checkpoint or an
    env that does not match it."""
    if opts.max_tasks is not None:
        check_int("--max-tasks", opts.max_tasks, minimum=1)
    check_int("--plots", opts.plots, minimum=0)
    check_int("--subgoals", opts.subgoals, minimum=0)
    if opts.out is not None:
        check_out_folder("--out", opts.out)
    torch.set_num_threads(1)
    run_dir, stem = resolve_checkpoint(opts.path)
    learner = load_learner(stem)
    run_env = run_variant = run_reward = None
    if run_dir is not None:
        meta = read_run_meta(run_dir)
        run_env, run_variant, run_reward = meta.env, meta.variant, meta.reward
        if (run_dir / "config.json").is_file():
            _, config, _ = read_run_config(run_dir)
            own = json.loads(json.dumps(learner.config.to_json()))
            if json.loads(json.dumps(config.to_json())) != own:
                raise ValueError(
                    f"{str(run_dir / 'config.json')!r}: the learner config differs from the "
                    f"checkpoint {str(stem)!r} (a checkpoint of another run?)"
                )
    if opts.env is not None:
        check_env(opts.env)
        if run_env is not None and opts.env != run_env:
            raise ValueError(
                f"env/checkpoint mismatch: the run was trained on {run_env}, --env is {opts.env}"
            )
    env_id = opts.env or run_env
    if env_id is None:
        raise ValueError(f"{str(stem)!r} is not inside a run folder: pass --env <id>")
    variant = check_variant(env_id, opts.variant if opts.variant is not None else run_variant)
    env = make_env(env_id, variant, run_reward if env_id == run_env else None)
    check_env_matches(learner, env, env_id)
    deterministic = not opts.stochastic
    if opts.stochastic:
        learner.generator.manual_seed(opts.seed)
    result, ms = report.evaluate_learner(
        learner, env, max_tasks=opts.max_tasks, seed=opts.seed, deterministic=deterministic
    )
    stamp = datetime.now(UTC).strftime("%Y%m%d-%H%M%S")
    if opts.out is not None:
        out = Path(opts.out)
    elif run_dir is not None:
        out = run_dir / "eval" / stamp
    else:
        out = Path(f"eval-{stamp}")
    out.mkdir(parents=True, exist_ok=True)
    mode = "deterministic" if deterministic else "stochastic"
    name = f"{learner.algo} ({stem.parent.name}{', stochastic' if opts.stochastic else ''})"
    budget = report.cost_budget(learner)
    table = report.metrics_table([(name, result, ms)], budget)
    tasks = env.unwrapped.validation_tasks()  # type: ignore[attr-defined]
    plots = []
    for k in range(min(opts.plots, len(tasks))):
        states, goal, info = report.rollout(
            learner, env, tasks[k], seed=opts.seed + k, deterministic=deterministic
        )
        outcome = (
            "success"
            if info.get("is_success")
            else ("collision" if info.get("collision") else "timeout")
        )
        plots.append(
            report.plot_trajectory(
                env,
                states,
                report.subgoals_along(learner, states, goal, opts.subgoals),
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


def interrupted_line(stop: TrainingInterrupted) -> str:
    """The one line a Ctrl-C prints: where training stopped and the exact resume command."""
    command = (
        f"uv run apps/train.py resume {shlex.quote(str(stop.run_dir))} "
        f"--total-env-steps {stop.total_env_steps}"
    )
    if isinstance(stop, SeedsInterrupted) and len(stop.stops) > 1:
        others = " ".join(shlex.quote(str(s.run_dir)) for s in stop.stops[1:])
        command += f" --seed-runs {others}"
    return (
        f"interrupted at env step {stop.env_steps} of {stop.total_env_steps}, checkpoint "
        f"{stop.checkpoint}; resume with: {command}"
    )


def run_cli(fn: Callable[[Any], Any], args: Any) -> None:
    """Call ``fn(args)``; a ``ValueError`` becomes ``error: ...`` on stderr and exit status 2
    (bad options, missing or foreign checkpoints), a Ctrl-C exit status 130."""
    try:
        fn(args)
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        raise SystemExit(2) from err
    except TrainingInterrupted as stop:  # the first Ctrl-C: a checkpoint was written
        print(f"\n{interrupted_line(stop)}", file=sys.stderr)
        raise SystemExit(130) from None
    except KeyboardInterrupt:  # a second Ctrl-C (or one outside training): stopped at once
        print("\ninterrupted: stopped at once (resume from the last checkpoint)", file=sys.stderr)
        raise SystemExit(130) from None


__all__ = [
    "EvalOutcome",
    "TrainOutcome",
    "TrainerConfig",
    "check_train",
    "evaluate_run",
    "interrupted_line",
    "open_trainer",
    "resume",
    "resume_seeds",
    "run_cli",
    "train",
    "train_seeds",
    "train_together",
]

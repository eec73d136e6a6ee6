"""Train SPEIS, SPEIS-noSAFETY (= RIS), SAC-Lag or SAC on a SafeNav env.

    uv run apps/train.py                       # the embedded default (SPEIS, see DEFAULT_*)
    uv run apps/train.py --algo sac-lag --env SafeNav/PolampLevel1-v0 --total-env-steps 500000
    uv run apps/train.py --resume runs/<run-folder>  [--total-env-steps 800000]

Thin wiring: envs (safenav-envs) + HER buffer and trainer (safe-sac, goal-her) + learner (speis /
safe-sac). Writes ``<out>/<env>__<algo>__seed<seed>__<time>/`` with ``app.json``, ``config.json``,
``progress.csv``, ``eval.csv``, TensorBoard scalars, ``checkpoints/``, ``learning_curve.png``,
``trajectory.png`` and ``results.md``.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

import gymnasium as gym
import torch
from _common import (
    build_config,
    check_algo,
    check_env,
    cli_main,
    env_slug,
    goal_frame_spec,
    learner_from_json,
    make_vector_env,
    metrics_table,
    plot_learning_curve,
    plot_trajectory,
    read_app_meta,
    rollout,
    scripted_demonstrations,
    subgoals_along,
    write_app_meta,
)
from _options import (
    check_int,
    check_number,
    check_optional_int,
    check_out_folder,
)

from safe_sac.trainer import OffPolicyTrainer, TrainerConfig, claim_run_dir

DEFAULT_ENV = "SafeNav/SweepGoal-v0"
"""The embedded default task (holonomic disc among 8 hazards: the cheapest SafeNav task)."""
DEFAULT_TOTAL_ENV_STEPS = 70_000
"""The embedded default budget (see docs/RESULTS.md ## speis for what it reaches and how long
it takes on a 2-core CPU)."""


@dataclass(frozen=True)
class Args:
    """Train one learner on one SafeNav env (no arguments: the embedded default run)."""

    algo: str = "speis"
    """One of: speis, speis-nosafety (= RIS), sac, sac-lag."""
    env: str = DEFAULT_ENV
    """A SafeNav env id (SafeNav/PointGoal-v0, SafeNav/PolampLevel1-v0, ...)."""
    total_env_steps: int | None = None
    """Env-step budget (default: the embedded default's; with --resume: the saved budget)."""
    seed: int = 0
    """The one seed of the run."""
    preset: str | None = None
    """SPEIS preset: safety-gym/paper, safety-gym/authors-code, polamp/paper,
    polamp/authors-code (default: the env family's authors-code preset)."""
    out: str = "runs"
    """Parent folder of the run folder."""
    resume: str | None = None
    """Continue the run in this folder from its latest checkpoint (other options are read
    from the run's app.json, except --total-env-steps and --progress-bar)."""
    num_envs: int = 4
    """Parallel envs of the native vector env."""
    hidden_sizes: tuple[int, ...] = (64, 64)
    """Hidden widths of actor, critics (and the subgoal policy) — this repo's CPU scale for the
    default task; use 128 128 or more for PointGoal / POLAMP (authors: 256 256)."""
    batch_size: int = 256
    """Transitions per update (authors: 2048 on a GPU)."""
    goal_frame: bool = False
    """Append goal-frame features (the goal's offset in the robot's frame, its distance, the
    heading as cos/sin; safe_sac.GoalFrameSpec) to the actor's and critics' inputs."""
    prior_samples: int | None = None
    """SPEIS: override K, the subgoal samples of the prior (preset: 20 Safety-Gym, 10 POLAMP)."""
    subgoal_value: str | None = None
    """SPEIS: the value the subgoal cost ψ reads: 'reward' (paper, default) or 'lagrangian'
    (V − λ·V_c: subgoals priced by their cost too; this repo's extension, see the speis README)."""
    entropy_target: float | None = None
    """SPEIS / SPEIS-noSAFETY: an entropy floor next to the KL, with β learned towards this target
    entropy (SAC's rule; -2 = -action_dim is SAC's usual target). None: none (paper). This repo's
    extension, see the speis README."""
    subgoal_components: int = 1
    """SPEIS / SPEIS-noSAFETY: Laplace components of the subgoal policy (1: one Laplace, paper;
    more: a mixture, this repo's extension, see the subgoals README)."""
    actor_lr: float | None = 3e-4
    """Actor learning rate for every algo (3e-4: learned faster than the SPEIS authors' 1e-4 at
    this repo's CPU budgets, see docs/RESULTS.md; None: the preset's / SAC's own value)."""
    alpha: float | None = None
    """Override α (SPEIS: the KL weight; SAC/SAC-Lag: the entropy weight, default 0.2)."""
    n_step: int | None = None
    """Critic targets from n-step returns (default 1: one-step; safe_sac.SACConfig.n_step)."""
    actor_max_grad_norm: float | None = None
    """Clip the actor's gradient norm to this (None: no clipping; the SPEIS authors' POLAMP
    code: 2)."""
    critic_max_grad_norm: float | None = None
    """Clip the critics' joint gradient norm to this (None: no clipping; the SPEIS authors'
    POLAMP code: 6 per critic)."""
    lambda_rule: str | None = None
    """SAC-Lag/SPEIS: 'per_step' (authors, default) or 'per_epoch' (OmniSafe style)."""
    lambda_lr: float | None = None
    """SAC-Lag/SPEIS: learning rate of λ (authors: 5e-4)."""
    cost_limit: float | None = None
    """SAC-Lag/SPEIS: episode cost limit d (paper: 3; the polamp/authors-code preset: 5)."""
    lambda_max: float | None = None
    """SAC-Lag/SPEIS: upper bound on λ (None: unbounded)."""
    cost_aggregation: str | None = None
    """SAC-Lag/SPEIS: how the cost critic heads combine in their targets and in the actor loss:
    'min' (authors, default: optimistic about cost), 'max' (pessimistic) or 'mean'."""
    collision_cost: float | None = None
    """Cost stored in the replay buffer for a collision (None: the env's, 1); 100 = 1 / (1 - γ)
    prices a collision like an absorbing unsafe state (see safe_sac.trainer.TrainerConfig)."""
    learning_starts: int = 5_000
    """Random actions and no updates before this many env steps."""
    warmup_action_hold: int = 1
    """Hold each warm-up random action this many env steps (1: a new draw every step; > 1 lets
    a steering-rate car turn while exploring, see benchmarks/polamp_exploration.py)."""
    exploration_noise_beta: float = 0.0
    """Colour of the policy's exploration noise after the warm-up: 0 white (standard SAC), 1 pink,
    2 red; one (1/f)^beta sequence per env and episode (safe_sac.noise, colored-noise SAC)."""
    demo_episodes: int = 0
    """POLAMP only: put this many successful episodes of the scripted pure-pursuit driver
    (safenav_envs.polamp.driver, on train tasks) into the replay buffer before training. A
    diagnostic, not part of SPEIS: does the learner make the turns once it has seen them?"""
    demo_speed: float = 1.5
    """Target speed of the scripted driver's demonstrations, m/s (the authors' car makes every
    validation turn at 1.5, not at its 2.78 top speed)."""
    updates_per_step: float = 0.5
    """Gradient updates per env step after learning_starts."""
    eval_interval: int = 10_000
    """Env steps between evaluations on the validation tasks."""
    eval_max_tasks: int | None = None
    """Evaluate on the first N validation tasks only (None: all)."""
    checkpoint_interval: int = 50_000
    """Env steps between checkpoints (and one at the end)."""
    plot_task: int = 0
    """Validation task index drawn in trajectory.png."""
    tensorboard: bool = True
    """Also write TensorBoard scalars."""
    progress_bar: bool = True
    """Show a progress bar."""
    torch_threads: int = 1
    """torch intra-op threads (1 is fastest for small nets on a shared 2-core CPU)."""


def _overrides(args: Args, cls_name: str) -> dict[str, Any]:
    out: dict[str, Any] = {"hidden_sizes": tuple(args.hidden_sizes), "batch_size": args.batch_size}
    if args.alpha is not None:
        out["alpha"] = args.alpha
    if args.actor_lr is not None:
        out["actor_lr"] = args.actor_lr
    if args.n_step is not None:
        out["n_step"] = args.n_step
    for name in ("actor_max_grad_norm", "critic_max_grad_norm"):
        value = getattr(args, name)
        if value is not None:
            if not (math.isfinite(value) and value > 0.0):
                flag = "--" + name.replace("_", "-")
                raise ValueError(f"{flag} must be a finite number > 0, got {value!r}")
            out[name] = value
    lag = cls_name != "sac"
    for name in ("lambda_rule", "lambda_lr", "cost_limit", "lambda_max", "cost_aggregation"):
        value = getattr(args, name)
        if value is not None:
            if not lag:
                raise ValueError(f"--{name.replace('_', '-')} applies to sac-lag / speis, not sac")
            out[name] = value
    if args.prior_samples is not None:
        if not cls_name.startswith("speis"):
            raise ValueError("--prior-samples applies to speis / speis-nosafety only")
        out["prior_samples"] = args.prior_samples
    if args.entropy_target is not None:
        if not cls_name.startswith("speis"):
            raise ValueError(
                "--entropy-target applies to speis / speis-nosafety only (sac / sac-lag have an "
                "entropy term already: --alpha)"
            )
        out["entropy_target"] = args.entropy_target
    if args.subgoal_value is not None:
        if cls_name != "speis":
            raise ValueError("--subgoal-value applies to speis only (it needs the cost critics)")
        out["subgoal_value"] = args.subgoal_value
    return out


@dataclass(frozen=True)
class TrainOutcome:
    run_dir: Path
    checkpoint: Path
    metrics_csv: Path
    learning_curve: Path | None
    trajectory: Path
    results: Path
    table: str
    wall_s: float


def _subgoal_overrides(args: Args, algo: str) -> dict[str, Any]:
    """The SubgoalConfig fields the options set (none for sac / sac-lag, which have no π^H)."""
    k = args.subgoal_components
    if isinstance(k, bool) or not isinstance(k, int) or k < 1:
        raise ValueError(f"--subgoal-components must be an integer >= 1, got {k!r}")
    if not algo.startswith("speis"):
        if args.subgoal_components != 1:
            raise ValueError(
                "--subgoal-components applies to speis / speis-nosafety only (sac / sac-lag "
                "have no subgoal policy)"
            )
        return {}
    out: dict[str, Any] = {"hidden_sizes": tuple(args.hidden_sizes)}
    if args.subgoal_components != 1:
        out["components"] = args.subgoal_components
    return out


_DEFAULTS = Args()
_RESUME_OPTIONS = ("resume", "total_env_steps", "plot_task", "progress_bar", "torch_threads")
"""The options a resumed run takes from the command line (the rest come from its app.json)."""


def check_args(args: Args) -> None:
    """The options that need no env: checked before anything is built or written."""
    check_int("--torch-threads", args.torch_threads, minimum=1, maximum=1024)
    check_out_folder("--out", args.out)
    check_optional_int("--total-env-steps", args.total_env_steps, minimum=1)
    check_int("--plot-task", args.plot_task, minimum=0)
    check_int("--seed", args.seed, minimum=0, maximum=2**63 - 1)
    if args.resume is not None:  # the run's own options come from its app.json
        ignored = [
            "--" + f.name.replace("_", "-")
            for f in dataclasses.fields(Args)
            if f.name not in _RESUME_OPTIONS and getattr(args, f.name) != getattr(_DEFAULTS, f.name)
        ]
        if ignored:
            raise ValueError(
                f"{', '.join(ignored)} cannot be changed with --resume (the run's app.json "
                "sets them); only --total-env-steps, --plot-task, --progress-bar and "
                "--torch-threads can"
            )
        return
    check_int("--num-envs", args.num_envs, minimum=1, maximum=4096)
    capacity = TrainerConfig().buffer_capacity  # a batch larger would never be sampled
    check_int("--batch-size", args.batch_size, minimum=1, maximum=capacity)
    for width in args.hidden_sizes:
        check_int("--hidden-sizes", width, minimum=1, maximum=65_536)
    check_int("--subgoal-components", args.subgoal_components, minimum=1, maximum=1024)
    check_optional_int("--prior-samples", args.prior_samples, minimum=1)
    if args.prior_samples is not None:
        check_int("--prior-samples", args.prior_samples, minimum=1, maximum=10_000)
    check_int("--demo-episodes", args.demo_episodes, minimum=0)
    if not (math.isfinite(args.demo_speed) and args.demo_speed > 0.0):
        raise ValueError(f"--demo-speed must be a finite number > 0 m/s, got {args.demo_speed!r}")
    check_int("--learning-starts", args.learning_starts, minimum=0)
    check_int("--warmup-action-hold", args.warmup_action_hold, minimum=1)
    check_int("--eval-interval", args.eval_interval, minimum=0)
    check_int("--checkpoint-interval", args.checkpoint_interval, minimum=0)
    check_optional_int("--eval-max-tasks", args.eval_max_tasks, minimum=1)
    check_number("--updates-per-step", args.updates_per_step, minimum=0.0)
    check_number("--exploration-noise-beta", args.exploration_noise_beta, minimum=0.0)
    if args.collision_cost is not None:
        check_number("--collision-cost", args.collision_cost, minimum=0.0)


def run(args: Args, print_fn: Any = print) -> TrainOutcome:
    """Train (or resume) and write the run folder; raises ``ValueError`` on bad options (all
    of them before any folder is created or any training runs)."""
    t0 = time.perf_counter()
    check_args(args)
    torch.set_num_threads(int(args.torch_threads))
    if args.resume is not None:
        if args.demo_episodes != 0:
            raise ValueError(
                "--demo-episodes with --resume: a resumed run's demonstrations are in its "
                "checkpointed replay buffer already"
            )
        run_dir = Path(args.resume)
        meta = read_app_meta(run_dir)
        env_id, algo = meta["env"], meta["algo"]
        cls, config = learner_from_json(meta["learner"])
        trainer_overrides = dict(meta["trainer_overrides"])
        num_envs = int(meta["num_envs"])
    else:
        algo, env_id = check_algo(args.algo), check_env(args.env)
        sub_overrides = _subgoal_overrides(args, algo)
        overrides = _overrides(args, algo)
        if args.goal_frame:
            overrides["goal_frame"] = goal_frame_spec(env_id)
        cls, config, preset = build_config(
            algo,
            env_id,
            preset=args.preset,
            overrides=overrides,
            subgoal_overrides=sub_overrides,
        )
        num_envs = args.num_envs
        trainer_overrides = {
            "learning_starts": args.learning_starts,
            "warmup_action_hold": args.warmup_action_hold,
            "exploration_noise_beta": args.exploration_noise_beta,
            "collision_cost": args.collision_cost,
            "updates_per_step": args.updates_per_step,
            "eval_interval": args.eval_interval,
            "eval_max_tasks": args.eval_max_tasks,
            "checkpoint_interval": args.checkpoint_interval,
            "tensorboard": args.tensorboard,
        }
    envs = make_vector_env(env_id, num_envs)
    eval_env = gym.make(env_id)
    n_tasks = len(eval_env.unwrapped.validation_tasks())  # type: ignore[attr-defined]
    if not 0 <= args.plot_task < n_tasks:
        raise ValueError(f"--plot-task must be in [0, {n_tasks}), got {args.plot_task}")

    def make_learner(dims: Any, seed: int) -> Any:
        return cls(dims, config, seed=seed)

    if args.resume is not None:
        try:
            trainer = OffPolicyTrainer.resume(
                run_dir, envs, make_learner, eval_env=eval_env, total_env_steps=args.total_env_steps
            )
        except (RuntimeError, MemoryError) as err:  # networks too large for this machine
            raise ValueError(
                f"{str(run_dir / 'app.json')!r}: cannot build the learner it describes: "
                f"{str(err)[:200]}"
            ) from err
        trainer.config = dataclasses.replace(trainer.config, progress_bar=args.progress_bar)
    else:
        demo_episodes, demo_failed = (
            scripted_demonstrations(
                env_id, args.demo_episodes, args.demo_speed, args.seed, args.progress_bar
            )
            if args.demo_episodes != 0
            else ([], 0)
        )
        stamp = datetime.now(UTC).strftime("%Y%m%d-%H%M%S")
        total = DEFAULT_TOTAL_ENV_STEPS if args.total_env_steps is None else args.total_env_steps
        tcfg = TrainerConfig(  # validated before the run folder exists
            total_env_steps=int(total),
            seed=args.seed,
            runs_dir=args.out,
            env_name=env_slug(env_id),
            progress_bar=args.progress_bar,
            **trainer_overrides,
        )
        run_dir = claim_run_dir(
            Path(args.out), f"{env_slug(env_id)}__{algo}__seed{args.seed}__{stamp}"
        )
        try:
            tcfg = dataclasses.replace(tcfg, run_name=run_dir.name)
            trainer = OffPolicyTrainer(envs, make_learner, tcfg, eval_env=eval_env)
        except (RuntimeError, MemoryError) as err:  # e.g. networks too large to allocate
            run_dir.rmdir()
            raise ValueError(f"cannot build the learner: {str(err)[:200]}") from err
        except BaseException:
            run_dir.rmdir()  # still empty: nothing of this run is left behind
            raise
        run_dir = trainer.run_dir
        for ep in demo_episodes:
            trainer.add_demonstration(
                ep.observations,
                ep.actions,
                ep.rewards,
                ep.costs,
                ep.collisions,
                terminated=ep.terminated,
                truncated=ep.truncated,
            )
        demos = None
        if demo_episodes:
            demos = {
                "episodes": trainer.demo_episodes,
                "transitions": trainer.demo_transitions,
                "speed": args.demo_speed,
                "failed_tries": demo_failed,
            }
            print_fn(
                f"{trainer.demo_episodes} scripted demonstrations ({trainer.demo_transitions} "
                f"transitions; {demo_failed} failed tries dropped) at {args.demo_speed} m/s "
                "in the replay buffer"
            )
        write_app_meta(
            run_dir,
            {
                "env": env_id,
                "algo": algo,
                "preset": preset,
                "num_envs": num_envs,
                "learner": {"algo": cls.algo, "config": config.to_json()},
                "trainer_overrides": trainer_overrides,
                "demonstrations": demos,
                "command": " ".join(sys.argv),
            },
        )
    print_fn(f"training {algo} on {env_id} -> {run_dir}")
    result = trainer.train()  # the first Ctrl-C: a checkpoint, then TrainingInterrupted
    envs.close()

    learner: Any = trainer.learner
    unwrapped: Any = eval_env.unwrapped
    tasks = unwrapped.validation_tasks()
    states, goal, _ = rollout(
        learner, eval_env, tasks[args.plot_task], seed=10_000 + args.plot_task
    )
    trajectory = plot_trajectory(
        eval_env,
        states,
        subgoals_along(learner, states, goal, 6),
        title=f"{algo} on {env_id}, validation task {args.plot_task}",
        path=run_dir / "trajectory.png",
    )
    curve = plot_learning_curve(run_dir, run_dir / "learning_curve.png", f"{algo} on {env_id}")
    eval_env.close()
    table = ""
    if result.final_eval is not None:
        table = metrics_table([(f"{algo} seed {trainer.config.seed}", result.final_eval, None)])
    results = run_dir / "results.md"
    results.write_text(
        f"# {algo} on {env_id}\n\n{result.env_steps} env steps, {result.updates} updates.\n\n{table}"
    )
    latest = sorted((run_dir / "checkpoints").glob("step_*"))[-1]
    outcome = TrainOutcome(
        run_dir=run_dir,
        checkpoint=latest,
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


def main() -> None:
    cli_main(Args, run, __doc__)


if __name__ == "__main__":
    main()

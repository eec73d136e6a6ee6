"""The library behind SafeNav's train and eval apps: algorithm registry, named presets, run
metadata, train / resume / eval sessions and their reports."""

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from safenav_train.commands import DEFAULT_ENV, EvalOptions, Resume, RunOptions, Train
    from safenav_train.envs import env_family, env_slug, goal_frame_spec, scripted_demonstrations
    from safenav_train.presets import DEFAULT_PRESET, learner_defaults, preset_name, train_defaults
    from safenav_train.registry import (
        ALGOS,
        LEARNER_CLASSES,
        Algo,
        algo_of,
        check_env,
        learner_class,
        load_learner,
    )
    from safenav_train.report import (
        TimedPolicy,
        evaluate_learner,
        metrics_table,
        plot_learning_curve,
        plot_trajectory,
        rollout,
        subgoals_along,
    )
    from safenav_train.runmeta import RunMeta, read_run_config, read_run_meta, resolve_checkpoint
    from safenav_train.session import (
        EvalOutcome,
        TrainOutcome,
        evaluate_run,
        interrupted_line,
        resume,
        resume_seeds,
        run_cli,
        train,
        train_seeds,
    )
else:
    from safenav_core.lazy import lazy_exports

    __getattr__, __dir__ = lazy_exports(__name__, __file__)

__all__ = [
    "ALGOS",
    "DEFAULT_ENV",
    "DEFAULT_PRESET",
    "LEARNER_CLASSES",
    "Algo",
    "EvalOptions",
    "EvalOutcome",
    "Resume",
    "RunMeta",
    "RunOptions",
    "TimedPolicy",
    "Train",
    "TrainOutcome",
    "algo_of",
    "check_env",
    "env_family",
    "env_slug",
    "evaluate_learner",
    "evaluate_run",
    "goal_frame_spec",
    "interrupted_line",
    "learner_class",
    "learner_defaults",
    "load_learner",
    "metrics_table",
    "plot_learning_curve",
    "plot_trajectory",
    "preset_name",
    "read_run_config",
    "read_run_meta",
    "resolve_checkpoint",
    "resume",
    "resume_seeds",
    "rollout",
    "run_cli",
    "scripted_demonstrations",
    "subgoals_along",
    "train",
    "train_defaults",
    "train_seeds",
]

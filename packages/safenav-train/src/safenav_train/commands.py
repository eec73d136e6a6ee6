"""The options of one training, one resumed training and one evaluation, as frozen dataclasses.

A training is the learner's own config (``speis.SPEISConfig``, ``safe_sac.SACLagConfig``,
``safe_sac.SACConfig``, ``safe_sac.cpo_config.CPOConfig``), safe-sac's ``TrainerConfig`` and the :class:`RunOptions` that neither
holds (the env and what is built around it). Their field docstrings are the CLI help; their
defaults come from a named preset (:mod:`safenav_train.presets`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Annotated, Generic, TypeVar

import tyro

from safe_sac.cpo_config import CPOConfig
from safe_sac.sac_config import SACConfig
from safe_sac.trainer_config import TrainerConfig

C = TypeVar("C", bound=SACConfig | CPOConfig)

DEFAULT_ENV = "SafeNav/SweepGoal-v0"
"""The embedded default task (holonomic disc among 8 hazards: the cheapest SafeNav task)."""


@dataclass(frozen=True)
class RunOptions:
    """The env and what the app builds around the learner and the trainer."""

    env: str = DEFAULT_ENV
    """A SafeNav env id (SafeNav/PointGoal-v0, SafeNav/PolampLevel1-v0, ...); it also picks the
    preset family."""
    variant: str | None = None
    """A research variant of the env (``gymnasium.make(env, variant=...)``; None: the paper's
    set-up). POLAMP level 1: agile, authors, authors-speed-rule, authors-kinematics,
    authors-routes, authors-rewind; level 2: agile (packages/safenav-envs/README.md)."""
    reward: str | None = None
    """The reward of the MuJoCo Goal tasks: sparse (None, the paper's) or dense (Safety-Gym's
    distance progress plus the goal bonus; cpo's default there). POLAMP has only its own."""
    preset: str | None = None
    """The named defaults of every option: for speis / speis-nosafety safety-gym/paper,
    safety-gym/authors-code, polamp/paper or polamp/authors-code, each at this repo's CPU scale
    (default: the env family's authors-code preset); or a recipe of docs/RESULTS.md
    (point-goal/lagrangian, polamp-level1/demos, polamp-level2/demos), which also picks the
    algorithm and the default env. See safenav_train.presets."""
    num_envs: int = 4
    """Parallel envs of the native vector env."""
    demo_episodes: int = 0
    """POLAMP only: put this many successful episodes of the scripted pure-pursuit driver
    (safenav_envs.polamp.driver, on train tasks) into the replay buffer before training. A
    diagnostic, not part of SPEIS: does the learner make the turns once it has seen them?"""
    demo_speed: float = 1.5
    """Target speed of the scripted driver's demonstrations, m/s (the authors' car makes every
    validation turn at 1.5, not at its 2.78 top speed)."""
    plot_task: int = 0
    """Validation task index drawn in trajectory.png."""
    torch_threads: int = 1
    """torch intra-op threads (1 is fastest for small nets on a shared 2-core CPU)."""
    seeds: tuple[int, ...] | None = None
    """sac / sac-lag: train these seeds in one process, their networks stacked so that one
    batched update serves all of them (safe_sac.seed_trainer); one ordinary run folder per
    seed, and --seed is not used. None: one run with --seed."""


@dataclass(frozen=True)
class Train(Generic[C]):
    """Train one learner on one SafeNav env."""

    learner: C
    trainer: tyro.conf.OmitArgPrefixes[TrainerConfig]
    run: tyro.conf.OmitArgPrefixes[RunOptions] = field(default_factory=RunOptions)


@dataclass(frozen=True)
class Resume:
    """Continue a run from its latest checkpoint; everything else comes from its run folder."""

    run_dir: tyro.conf.Positional[str]
    """The run folder."""
    total_env_steps: int | None = None
    """The new env-step budget (default: the run's own)."""
    plot_task: int = 0
    """Validation task index drawn in trajectory.png."""
    progress_bar: bool = True
    """Show a progress bar."""
    torch_threads: int = 1
    """torch intra-op threads."""
    seed_runs: tuple[str, ...] = ()
    """The run folders of the other seeds of a seed-batched training (``--seeds``), resumed
    with ``run_dir`` in one process; each folder also resumes alone."""


@dataclass(frozen=True)
class EvalOptions:
    """Evaluate a run folder or a learner checkpoint on the validation tasks of its env."""

    path: Annotated[str, tyro.conf.Positional]
    """A run folder (latest checkpoint), a checkpoints/step_* folder or a learner[.json] stem."""
    env: str | None = None
    """Env id; required for a bare checkpoint, checked against the run's env otherwise."""
    variant: str | None = None
    """The env's variant (default: the run's own; for a bare checkpoint: the paper's set-up)."""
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

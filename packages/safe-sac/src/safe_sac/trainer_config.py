"""The trainer's settings and results: :class:`TrainerConfig`, :class:`TrainResult`,
:class:`TrainingInterrupted` (and the Ctrl-C handling that raises it), and the run folder and
seed helpers every training loop shares."""

from __future__ import annotations

import math
import signal
import threading
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
from safenav_core.config_json import JsonConfig

from goal_her import RelabelFractions
from safe_sac.evaluation import EvalResult

__all__ = [
    "TrainResult",
    "TrainerConfig",
    "TrainingInterrupted",
    "claim_run_dir",
    "crossed",
    "derived_seed",
    "episode_limit",
    "run_folder",
]


class TrainingInterrupted(KeyboardInterrupt):
    """Training stopped by Ctrl-C after writing a checkpoint of where it stopped."""

    def __init__(self, run_dir: Path, env_steps: int, total_env_steps: int, checkpoint: Path):
        super().__init__(
            f"stopped at env step {env_steps} of {total_env_steps}; checkpoint {checkpoint}"
        )
        self.run_dir = run_dir
        self.env_steps = env_steps
        self.total_env_steps = total_env_steps
        self.checkpoint = checkpoint


class _StopOnInterrupt:
    """While active (main thread only), the first SIGINT only sets :attr:`requested`; the
    trainer then finishes the current step and update, writes a checkpoint and raises
    :class:`TrainingInterrupted`. A second SIGINT raises ``KeyboardInterrupt`` at once."""

    def __init__(self) -> None:
        self.requested = False
        self._previous: Any = None

    def _handle(self, signum: int, frame: Any) -> None:
        if self.requested:
            signal.signal(signal.SIGINT, self._previous)
            raise KeyboardInterrupt
        self.requested = True

    def __enter__(self) -> _StopOnInterrupt:
        if threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(signal.SIGINT, self._handle)
        return self

    def __exit__(self, *exc: object) -> None:
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)
            self._previous = None


def claim_run_dir(parent: str | Path, name: str) -> Path:
    """Create and return a new, empty run folder ``parent/name``, or ``name-2``, ``name-3``, ...
    when that is taken. ``mkdir`` is atomic, so two runs started in the same second (the same
    timestamp in ``name``) never share a folder, even across processes."""
    parent = Path(parent)
    parent.mkdir(parents=True, exist_ok=True)
    for k in range(1, 1000):
        path = parent / (name if k == 1 else f"{name}-{k}")
        try:
            path.mkdir()
        except FileExistsError:
            continue
        return path
    raise ValueError(f"no free run folder name {name!r}-<k> under {str(parent)!r} (tried 999)")


@dataclass(frozen=True)
class TrainerConfig(JsonConfig):
    """Settings of one training run (all counts are env steps = transitions over all envs)."""

    total_env_steps: int = 100_000
    """Stop after this many env steps."""
    seed: int = 0
    """The one seed of the run (envs, warm-up actions, buffer sampling, learner init/noise)."""
    learning_starts: int = 10_000
    """Uniform random actions and no updates before this many env steps (authors: 10k). Updates
    start once the buffer also holds batch_size transitions of finished episodes."""
    updates_per_step: float = 1.0
    """Update-to-data ratio: gradient updates per env step once learning has started."""
    warmup_action_hold: int = 1
    """The warm-up's uniform random actions are drawn anew every this many vector steps, for all
    envs at once, and held in between, across episode ends too (1: a new draw every step). A car steered by its steering *rate* (the authors' POLAMP
    car) hardly turns under a new draw every step: ``benchmarks/polamp_exploration.py``."""
    exploration_noise_beta: float = 0.0
    """Colour of the policy's exploration noise after the warm-up: the ε of a = tanh(μ + σ ε) is
    one Gaussian (1/f)^β sequence per env and episode (:mod:`safe_sac.noise`, colored-noise SAC,
    Eberhard et al. 2023). 0: a new independent draw every step from the learner's own
    generator (standard SAC); 1: pink noise; 2: red (Brownian) noise. The sequences are drawn
    from the trainer's action RNG."""
    buffer_capacity: int = 500_000
    """Replay capacity in stored observations (authors: 5e5)."""
    her_fractions: tuple[float, float, float] = (0.2, 0.4, 0.4)
    """HER relabelling (original, random, future) for goal tasks (paper: 20/40/40)."""
    max_episode_steps: int | None = None
    """Longest episode; None = the env spec's ``max_episode_steps``."""
    collision_cost: float | None = None
    """Cost stored in the replay buffer for a collision transition; None = the env's own cost.
    Where episodes end at a collision, with the env's cost (1 at most) crashing is the cheapest way
    to stop accruing cost; 1 / (1 - γ) (e.g. 100 for γ 0.99) prices a collision like an absorbing
    unsafe state with cost 1 per step forever. Logged episode costs are the env's."""
    log_interval: int = 1_000
    """Env steps between two rows of progress.csv / TensorBoard."""
    epoch_env_steps: int = 5_000
    """Env steps per epoch; ``learner.on_epoch_end`` gets the epoch's mean episode cost."""
    eval_interval: int = 10_000
    """Env steps between evaluations (0 = only at the end)."""
    eval_episodes: int = 20
    """Evaluation episodes for envs without ``validation_tasks()``."""
    eval_max_tasks: int | None = None
    """Use only the first N validation tasks (None = all)."""
    eval_seed: int = 10_000
    """Evaluation episode k resets with eval_seed + k (fixed across evaluations and runs)."""
    eval_in_background: bool = True
    """Run the evaluations during training in a forked child process on the idle core while
    training goes on (:mod:`safe_sac.background`: the same metrics as inline; logged once the
    child is done, at the latest before the next evaluation, a checkpoint or the end). Only on
    Linux with one torch thread; elsewhere, and for the final evaluation, inline."""
    checkpoint_interval: int = 50_000
    """Env steps between checkpoints (0 = only the final one)."""
    keep_checkpoints: int = 2
    """How many recent checkpoints to keep."""
    runs_dir: str = "runs"
    """Parent folder of run folders."""
    env_name: str = "env"
    """Env name used in the run folder name ``<env>__<algo>__<seed>__<time>``."""
    run_name: str | None = None
    """Explicit run folder name (default: the pattern above)."""
    tensorboard: bool = True
    """Also write TensorBoard scalars."""
    progress_bar: bool = True
    """Show a tqdm bar with live SR / CR / steps per second."""

    def __post_init__(self) -> None:
        if (
            isinstance(self.seed, bool)
            or not isinstance(self.seed, int)
            or not (0 <= self.seed < 2**63)
        ):
            raise ValueError(f"seed must be an integer in [0, 2**63), got {self.seed!r:.40}")
        positive = (
            "total_env_steps",
            "buffer_capacity",
            "log_interval",
            "epoch_env_steps",
            "keep_checkpoints",
            "warmup_action_hold",
        )
        for name in positive:
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)!r}")
        for name in ("learning_starts", "eval_interval", "checkpoint_interval"):
            if int(getattr(self, name)) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)!r}")
        beta = self.exploration_noise_beta
        if isinstance(beta, bool) or not (
            isinstance(beta, int | float) and math.isfinite(beta) and beta >= 0.0
        ):
            raise ValueError(f"exploration_noise_beta must be finite and >= 0, got {beta!r}")
        if not (self.updates_per_step >= 0.0 and math.isfinite(self.updates_per_step)):
            raise ValueError(
                f"updates_per_step must be finite and >= 0, got {self.updates_per_step!r}"
            )
        if self.collision_cost is not None and not (
            math.isfinite(self.collision_cost) and self.collision_cost >= 0.0
        ):
            raise ValueError(
                f"collision_cost must be finite and >= 0 (or None), got {self.collision_cost!r}"
            )
        if len(self.her_fractions) != 3:
            raise ValueError(
                f"her_fractions must be (original, random, future), got {self.her_fractions!r}"
            )
        RelabelFractions(*self.her_fractions)  # validates the sum


@dataclass(frozen=True)
class TrainResult:
    """Where the run lives and how it ended."""

    run_dir: Path
    env_steps: int
    updates: int
    final_eval: EvalResult | None


def crossed(interval: int, before: int, after: int) -> bool:
    """Whether the env-step count went past a multiple of ``interval`` (> 0) from ``before`` to
    ``after``: when a loop logs, evaluates or checkpoints."""
    return interval > 0 and after // interval > before // interval


def derived_seed(seed: int, index: int) -> int:
    """A 31-bit seed for reset number ``index`` of a run (distinct streams per index)."""
    return int(np.random.SeedSequence([int(seed), int(index)]).generate_state(1)[0] & 0x7FFFFFFF)


def episode_limit(config: TrainerConfig, envs: Any) -> int:
    """The longest episode: ``config.max_episode_steps``, else the env spec's."""
    if config.max_episode_steps is not None:
        return int(config.max_episode_steps)
    spec = getattr(envs, "spec", None)
    limit = getattr(spec, "max_episode_steps", None) if spec is not None else None
    if limit is None:
        raise ValueError(
            "the env spec has no max_episode_steps: set TrainerConfig.max_episode_steps"
        )
    return int(limit)


def run_folder(config: TrainerConfig, algo: str, run_dir: str | Path | None) -> Path:
    """The run's folder: ``run_dir``, else ``runs_dir/run_name``, else a new timestamped
    ``<env>__<algo>__seed<seed>__<time>`` folder under ``runs_dir``."""
    if run_dir is None and config.run_name is not None:
        run_dir = Path(config.runs_dir) / config.run_name
    elif run_dir is None:
        # a timestamped default name: claimed atomically, so two runs started in the same
        # second get ``name`` and ``name-2`` instead of sharing (and corrupting) one folder
        stamp = datetime.now(UTC).strftime("%Y%m%d-%H%M%S")
        run_dir = claim_run_dir(
            Path(config.runs_dir),
            f"{config.env_name}__{algo}__seed{config.seed}__{stamp}",
        )
    return Path(run_dir)

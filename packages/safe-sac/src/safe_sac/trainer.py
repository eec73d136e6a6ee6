"""The one off-policy trainer: collect from a gymnasium vector env → store in goal-her → update
any :class:`~safe_sac.learner.Learner` → evaluate, log, checkpoint, resume.

Collection handles gymnasium 1.x autoreset in all three modes: NEXT_STEP (gymnasium's default and
our native vector envs: the step after a done only returns the reset observation, it is not a
transition and is not stored), SAME_STEP (the final observation and info are read from
``info["final_obs"]`` / ``info["final_info"]``, where the episode's last ``cost`` lives), and
DISABLED (done envs are reset with ``reset_mask``). Episodes are staged per env and committed
whole with ``buffer.add_episode``.

Seeding: ``TrainerConfig.seed`` alone fixes env resets, warm-up actions, buffer sampling and the
learner's init and policy noise (``make_learner(dims, seed)``); colored exploration noise
(``exploration_noise_beta``) is drawn from the warm-up's action RNG.

Checkpoints (every ``checkpoint_interval`` env steps) hold the learner (weights, optimizers, λ,
its RNG), the buffer (goal-her's npz), the trainer's RNG states, counters, unfinished log windows
and CSV row counts. To make a resumed run *identical* to an uninterrupted one without pickling env
state, every checkpoint step ends the running training episodes (stored as truncated, so they
still bootstrap) and resets all envs with a seed derived from (seed, checkpoint index); the
uninterrupted run does exactly the same. With the default interval (50k steps) this cuts a
negligible number of episodes.

A run folder is untrusted input on resume: ``latest.json`` may only name one of the run's own
``step_<10 digits>`` folders (:func:`~safe_sac.runfolder.latest_checkpoint`), the learner JSON's SHA-256s cover the
weights, ``buffer.npz`` and ``trainer.json``, every field of ``trainer.json`` is checked
(:func:`~safe_sac.runfolder.check_trainer_state`), and a buffer or checkpoint of another run (capacity, dims,
episode length, env, algorithm, learner config) is refused with a message saying which.

Ctrl-C: the first one ends :meth:`OffPolicyTrainer.train` after the current step and its
updates with a checkpoint at that step and :class:`TrainingInterrupted`; a second one stops at
once (``KeyboardInterrupt``; the last checkpoint stays valid).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import shutil
import signal
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from safenav_core import safe_json

from goal_her import HerReplayBuffer, RelabelFractions
from safe_sac.background import ForkedEvaluation, can_fork
from safe_sac.checkpoint import numpy_rng_state, set_numpy_rng_state
from safe_sac.evaluation import ActionScaler, EvalResult, ObsLayout, evaluate
from safe_sac.learner import EnvDims, Learner, TrainBatch
from safe_sac.noise import EpisodeNoise
from safe_sac.runfolder import (
    STATE_FORMAT,
    STATE_VERSION,
    check_trainer_state,
    latest_checkpoint,
)
from safe_sac.runlog import RunLogger

MakeLearner = Callable[[EnvDims, int], Learner]
"""Builds a fresh learner for the env's dims with the given seed."""

_ATTACHMENTS = ("buffer.npz", "trainer.json")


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
class TrainerConfig:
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

    def to_json(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> TrainerConfig:
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ValueError(f"unknown TrainerConfig field(s) {unknown}")
        kwargs = dict(data)
        if "her_fractions" in kwargs:
            kwargs["her_fractions"] = tuple(kwargs["her_fractions"])
        return cls(**kwargs)


def _rate(value: float | None) -> str:
    """A rate for the progress bar: two decimals, or a dash before the first evaluation."""
    return "-" if value is None or not math.isfinite(value) else f"{value:.2f}"


@dataclass(frozen=True)
class TrainResult:
    """Where the run lives and how it ended."""

    run_dir: Path
    env_steps: int
    updates: int
    final_eval: EvalResult | None


def derived_seed(seed: int, index: int) -> int:
    """A 31-bit seed for reset number ``index`` of a run (distinct streams per index)."""
    return int(np.random.SeedSequence([int(seed), int(index)]).generate_state(1)[0] & 0x7FFFFFFF)


def _vec_field(
    info: Mapping[str, Any], key: str, n: int, dtype: Any, default: Any = 0
) -> np.ndarray:
    """A per-env field from a vector env info dict (with gymnasium's ``_key`` masks)."""
    if key not in info:
        return np.full(n, default, dtype=dtype)
    values = np.asarray(info[key])
    if values.shape[:1] != (n,):
        values = np.broadcast_to(values.reshape(-1)[:1], (n,)) if values.size == 1 else values
    if values.shape[:1] != (n,):
        raise ValueError(
            f"info[{key!r}] must have a leading axis of {n} envs, got shape {values.shape}"
        )
    mask = np.asarray(info.get(f"_{key}", np.ones(n, bool)), bool)
    out = np.where(mask, values.astype(dtype), np.asarray(default, dtype=dtype))
    return out


class OffPolicyTrainer:
    """Trains a learner on a vector env; see the module docstring for the guarantees.

    Args:
        envs: the training vector env (our batched envs or any ``gymnasium.make_vec``).
        make_learner: ``(dims, seed) -> Learner``.
        config: run settings.
        eval_env: a single env for evaluation (None = no evaluation).
        compute_reward / compute_terminated: the batched goal functions for HER; by default
            taken from ``eval_env.unwrapped``, ``envs.unwrapped`` or a SyncVectorEnv's first env
            (needed for Dict-goal envs).
    """

    def __init__(
        self,
        envs: VectorEnv[Any, Any, Any],
        make_learner: MakeLearner,
        config: TrainerConfig,
        *,
        eval_env: gym.Env[Any, Any] | None = None,
        compute_reward: Any = None,
        compute_terminated: Any = None,
        run_dir: str | Path | None = None,
    ) -> None:
        self.envs = envs
        self.config = config
        self.eval_env = eval_env
        self.n_envs = int(envs.num_envs)
        self.layout = ObsLayout.from_space(envs.single_observation_space)
        self.scaler = ActionScaler.from_space(envs.single_action_space)
        if self.layout.goal_dim not in (0, self.layout.obs_dim):
            raise ValueError(
                f"goal_dim ({self.layout.goal_dim}) must equal obs_dim ({self.layout.obs_dim}): "
                "SafeNav goals live in state space (achieved_goal == observation)"
            )
        self.dims = EnvDims(self.layout.obs_dim, self.layout.goal_dim, self.scaler.dim)
        mode = envs.metadata.get("autoreset_mode", AutoresetMode.NEXT_STEP)
        self.autoreset_mode = AutoresetMode(mode) if not isinstance(mode, AutoresetMode) else mode
        self.max_episode_steps = self._episode_limit()

        goal_task = self.layout.goal_dim > 0
        if goal_task:
            sub_envs = getattr(envs, "envs", None)  # SyncVectorEnv keeps its envs
            first = getattr(sub_envs[0], "unwrapped", None) if sub_envs else None
            candidates = (
                getattr(eval_env, "unwrapped", None),
                getattr(envs, "unwrapped", None),
                first,
            )
            sources = [s for s in candidates if s is not None]
            if compute_reward is None:
                compute_reward = next(
                    (s.compute_reward for s in sources if hasattr(s, "compute_reward")),
                    None,
                )
            if compute_terminated is None:
                compute_terminated = next(
                    (s.compute_terminated for s in sources if hasattr(s, "compute_terminated")),
                    None,
                )
            relabel = RelabelFractions(*config.her_fractions)
        else:
            compute_reward = compute_terminated = None
            relabel = RelabelFractions(1.0, 0.0, 0.0)
        self._compute_reward = compute_reward
        self._compute_terminated = compute_terminated
        self.buffer = HerReplayBuffer(
            config.buffer_capacity,
            self.dims.obs_dim,
            self.dims.action_dim,
            goal_dim=self.dims.goal_dim,
            n_envs=1,
            max_episode_steps=self.max_episode_steps,
            compute_reward=compute_reward,
            compute_terminated=compute_terminated,
            relabel=relabel,
        )
        self.learner = make_learner(self.dims, derived_seed(config.seed, 1 << 20))
        if not isinstance(self.learner, Learner):
            raise ValueError(
                f"make_learner returned {type(self.learner).__name__}, which is not a Learner"
            )
        seeds = np.random.SeedSequence(int(config.seed)).spawn(2)
        self.action_rng = np.random.default_rng(seeds[0])
        self.sample_rng = np.random.default_rng(seeds[1])

        if run_dir is None and config.run_name is not None:
            run_dir = Path(config.runs_dir) / config.run_name
        elif run_dir is None:
            # a timestamped default name: claimed atomically, so two runs started in the same
            # second get ``name`` and ``name-2`` instead of sharing (and corrupting) one folder
            stamp = datetime.now(UTC).strftime("%Y%m%d-%H%M%S")
            run_dir = claim_run_dir(
                Path(config.runs_dir),
                f"{config.env_name}__{self.learner.algo}__seed{config.seed}__{stamp}",
            )
        self.run_dir = Path(run_dir)
        self.checkpoint_dir = self.run_dir / "checkpoints"

        # counters and accumulators (all part of the trainer state)
        self.env_steps = 0
        self.updates = 0
        self.episodes = 0
        self.reset_index = 0
        self.elapsed = 0.0
        self.demo_episodes = 0
        """Episodes stored with :meth:`add_demonstration`."""
        self.demo_transitions = 0
        self._update_origin: int | None = None
        self._waited_for_data = False
        self._window: dict[str, list[float]] = {}
        self._window_episodes: list[list[float]] = []  # [return, cost, length, success, collision]
        self._epoch_costs: list[float] = []
        self._last_eval: dict[str, float] = {}
        self._pending_eval: tuple[int, int, ForkedEvaluation] | None = None
        """(env steps, updates, child) of an evaluation running in the background."""
        self._logger: RunLogger | None = None
        # per-env staging of running episodes
        n, T = self.n_envs, self.max_episode_steps
        self._ep_obs = np.zeros((n, T + 1, self.dims.obs_dim), np.float32)
        self._ep_action = np.zeros((n, T, self.dims.action_dim), np.float32)
        self._ep_reward = np.zeros((n, T), np.float32)
        self._ep_cost = np.zeros((n, T), np.float32)
        self._ep_collision = np.zeros((n, T), bool)
        self._ep_success = np.zeros(n, bool)
        self._ep_goal = np.zeros((n, self.dims.goal_dim), np.float32)
        self._ep_len = np.zeros(n, np.int64)
        self._pending_reset = np.zeros(n, bool)
        self._warm_action: np.ndarray | None = None  # the held warm-up actions
        self._warm_step = 0  # vector steps of warm-up so far
        self._noise = (
            EpisodeNoise(config.exploration_noise_beta, n, self.dims.action_dim, T)
            if config.exploration_noise_beta > 0.0
            else None
        )
        self._obs: Any = None

    # ------------------------------------------------------------------ construction helpers
    def _episode_limit(self) -> int:
        if self.config.max_episode_steps is not None:
            return int(self.config.max_episode_steps)
        spec = getattr(self.envs, "spec", None)
        limit = getattr(spec, "max_episode_steps", None) if spec is not None else None
        if limit is None:
            raise ValueError(
                "the env spec has no max_episode_steps: set TrainerConfig.max_episode_steps"
            )
        return int(limit)

    @classmethod
    def resume(
        cls,
        run_dir: str | Path,
        envs: VectorEnv[Any, Any, Any],
        make_learner: MakeLearner,
        *,
        eval_env: gym.Env[Any, Any] | None = None,
        total_env_steps: int | None = None,
        **kwargs: Any,
    ) -> OffPolicyTrainer:
        """Continue a run from its latest checkpoint (config from ``run_dir/config.json``;
        ``total_env_steps`` may extend the budget)."""
        run_dir = Path(run_dir)
        config_path = run_dir / "config.json"
        if not config_path.is_file():
            raise ValueError(f"{str(run_dir)!r} is not a run folder (no config.json)")
        where = repr(str(config_path))
        data = safe_json.field(safe_json.load(config_path), "trainer", where)
        try:
            config = TrainerConfig.from_json(safe_json.obj(data, f"{where} field 'trainer'"))
        except (TypeError, OverflowError, ValueError) as err:
            raise ValueError(f"{where} field 'trainer': {err}") from err
        if total_env_steps is not None:
            config = dataclasses.replace(config, total_env_steps=int(total_env_steps))
        trainer = cls(envs, make_learner, config, eval_env=eval_env, run_dir=run_dir, **kwargs)
        trainer._restore_latest()
        return trainer

    # ------------------------------------------------------------------ collection
    def _start_episodes(self, obs: Any, which: np.ndarray) -> None:
        """Begin staging new episodes for envs ``which`` (bool mask) from their reset obs."""
        if not np.any(which):
            return
        state, goal = self.layout.split(obs)
        self._ep_obs[which, 0] = state[which]
        self._ep_goal[which] = goal[which]
        self._ep_len[which] = 0
        self._ep_success[which] = False
        if self._noise is not None:
            self._noise.restart(which)

    def _reset_all(self) -> None:
        obs, _ = self.envs.reset(seed=derived_seed(self.config.seed, self.reset_index))
        self._obs = obs
        self._pending_reset[:] = False
        self._start_episodes(obs, np.ones(self.n_envs, bool))

    def _commit(self, i: int, terminated: bool, truncated: bool) -> None:
        T = int(self._ep_len[i])
        self._store(
            self._ep_obs[i, : T + 1],
            self._ep_action[i, :T],
            self._ep_reward[i, :T],
            self._ep_cost[i, :T],
            self._ep_collision[i, :T],
            terminated,
            truncated,
            self._ep_goal[i],
        )
        self._ep_len[i] = 0

    def _store(
        self,
        states: np.ndarray,
        actions: np.ndarray,
        rewards: np.ndarray,
        costs: np.ndarray,
        collisions: np.ndarray,
        terminated: bool,
        truncated: bool,
        goal: np.ndarray,
    ) -> None:
        """One whole episode into the buffer, with ``collision_cost`` applied."""
        T = len(actions)
        term = np.zeros(T, bool)
        trunc = np.zeros(T, bool)
        term[-1] = terminated
        trunc[-1] = truncated and not terminated
        if self.config.collision_cost is not None:
            costs = np.where(collisions, np.float32(self.config.collision_cost), costs)
        self.buffer.add_episode(
            states,
            actions,
            rewards,
            costs,
            term,
            trunc,
            goal if self.dims.goal_dim else None,
            collision=collisions,
        )

    def add_demonstration(
        self,
        observations: Sequence[Any],
        actions: Any,
        rewards: Any,
        costs: Any,
        collisions: Any,
        *,
        terminated: bool,
        truncated: bool,
    ) -> None:
        """Store one episode that something else drove (a scripted controller, a person) in the
        replay buffer, as the trainer stores its own: HER relabelling and ``collision_cost``
        apply. Call it before :meth:`train`; the buffer is part of every checkpoint, so a
        resumed run keeps its demonstrations (until the buffer's FIFO overwrites them).

        ``observations`` are the episode's T + 1 single-env observations (the reset one first),
        ``actions`` its T actions in the env's action space; ``rewards``, ``costs`` (the env's
        ``info["cost"]``) and ``collisions`` have T entries. One of ``terminated`` /
        ``truncated`` must hold: the episode has to have ended. Demonstrations do not count as
        env steps; :attr:`demo_episodes` and :attr:`demo_transitions` count them.
        """
        steps = len(actions)
        if steps < 1:
            raise ValueError("a demonstration needs at least one step, got 0 actions")
        if len(observations) != steps + 1:
            raise ValueError(
                f"a demonstration needs len(actions) + 1 = {steps + 1} observations, "
                f"got {len(observations)}"
            )
        if steps > self.max_episode_steps:
            raise ValueError(
                f"a demonstration of {steps} steps is longer than max_episode_steps="
                f"{self.max_episode_steps}"
            )
        if not (terminated or truncated):
            raise ValueError("a demonstration must end: terminated or truncated must be True")
        columns = {"rewards": rewards, "costs": costs, "collisions": collisions}
        arrays = {name: np.asarray(v).reshape(-1) for name, v in columns.items()}
        for name, values in arrays.items():
            if values.shape != (steps,):
                raise ValueError(
                    f"{name} must have {steps} entries (one per action), got {values.size}"
                )
        for name in ("rewards", "costs"):
            if not np.all(np.isfinite(arrays[name].astype(np.float64))):
                raise ValueError(f"{name} must be finite, got {arrays[name].tolist()!r}")
        split = [self.layout.split(o) for o in observations]
        states = np.concatenate([s for s, _ in split])
        goals = np.concatenate([g for _, g in split])
        if self.dims.goal_dim and not np.all(goals == goals[0]):
            step = int(np.flatnonzero(np.any(goals != goals[0], axis=1))[0])
            raise ValueError(f"a demonstration has one goal; observation {step} has another")
        policy_actions = self.scaler.from_env(np.asarray(actions, np.float64).reshape(steps, -1))
        self._store(
            states,
            policy_actions,
            arrays["rewards"].astype(np.float32),
            arrays["costs"].astype(np.float32),
            arrays["collisions"].astype(bool),
            bool(terminated),
            bool(truncated),
            goals[0],
        )
        self.demo_episodes += 1
        self.demo_transitions += steps

    def _collect_step(self) -> int:
        """One vector step; returns the number of real transitions it produced."""
        n = self.n_envs
        state, goal = self.layout.split(self._obs)
        if self.env_steps < self.config.learning_starts:
            if self._warm_action is None or self._warm_step % self.config.warmup_action_hold == 0:
                self._warm_action = self.action_rng.uniform(
                    -1.0, 1.0, (n, self.dims.action_dim)
                ).astype(np.float32)
            self._warm_step += 1
            action = self._warm_action
        elif self._noise is None:
            action = np.asarray(self.learner.act(state, goal, deterministic=False), np.float32)
        else:
            # (an episode past the limit is reported by the check below, not by the noise)
            steps = np.minimum(self._ep_len, self.max_episode_steps - 1)
            eps = self._noise.sample(steps, self.action_rng)
            action = np.asarray(
                self.learner.act(state, goal, deterministic=False, noise=eps), np.float32
            )
        next_obs, reward, terminated, truncated, info = self.envs.step(self.scaler.to_env(action))
        reward = np.asarray(reward, np.float32).reshape(n)
        terminated = np.asarray(terminated, bool).reshape(n)
        truncated = np.asarray(truncated, bool).reshape(n)
        valid = ~self._pending_reset
        done = (terminated | truncated) & valid
        cost = _vec_field(info, "cost", n, np.float32, 0.0)
        collision = _vec_field(info, "collision", n, bool, False)
        success = _vec_field(info, "is_success", n, bool, False)
        next_state, _ = self.layout.split(next_obs)
        if self.autoreset_mode == AutoresetMode.SAME_STEP and np.any(done):
            # The returned obs/info of done envs already belong to the next episode.
            final_obs = info["final_obs"]
            final_info = info.get("final_info", {})
            next_state = next_state.copy()
            for i in np.flatnonzero(done):  # only the envs whose episode just ended
                s, _ = self.layout.split(final_obs[i])
                next_state[i] = s[0]
            f_cost = _vec_field(final_info, "cost", n, np.float32, 0.0)
            f_coll = _vec_field(final_info, "collision", n, bool, False)
            f_succ = _vec_field(final_info, "is_success", n, bool, False)
            cost = np.where(done, f_cost, cost)
            collision = np.where(done, f_coll, collision)
            success = np.where(done, f_succ, success)

        idx = np.flatnonzero(valid)
        t = self._ep_len[idx]
        if np.any(t >= self.max_episode_steps):
            first = int(idx[np.argmax(t >= self.max_episode_steps)])
            raise ValueError(
                f"env {first} ran more than max_episode_steps={self.max_episode_steps} steps without a done; "
                "set TrainerConfig.max_episode_steps"
            )
        self._ep_action[idx, t] = action[idx]
        self._ep_reward[idx, t] = reward[idx]
        self._ep_cost[idx, t] = cost[idx]
        self._ep_collision[idx, t] = collision[idx]
        self._ep_obs[idx, t + 1] = next_state[idx]
        self._ep_len[idx] += 1
        self._ep_success[idx] = success[idx]

        for i in np.flatnonzero(done):  # loops only over finished episodes
            T = int(self._ep_len[i])
            stats = [
                float(self._ep_reward[i, :T].sum()),
                float(self._ep_cost[i, :T].sum()),
                float(T),
                float(self._ep_success[i] and not self._ep_collision[i, :T].any()),
                float(self._ep_collision[i, :T].any()),
            ]
            self._window_episodes.append(stats)
            self._epoch_costs.append(stats[1])
            self.episodes += 1
            self._commit(int(i), bool(terminated[i]), bool(truncated[i]))

        # Which envs start a new episode, and from which observation.
        new_pending = np.zeros(n, bool)
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            self._start_episodes(
                next_obs, self._pending_reset
            )  # this step returned their reset obs
            new_pending = done
        elif self.autoreset_mode == AutoresetMode.SAME_STEP:
            self._start_episodes(next_obs, done)
        else:  # DISABLED: reset the finished envs ourselves
            if np.any(done):
                reset_obs, _ = self.envs.reset(options={"reset_mask": done})
                next_obs = reset_obs
                self._start_episodes(reset_obs, done)
        self._pending_reset = new_pending
        self._obs = next_obs
        return int(valid.sum())

    # ------------------------------------------------------------------ updates
    def _run_updates(self) -> None:
        cfg = self.config
        if self.env_steps < cfg.learning_starts:
            return
        request = self.learner.batch_request
        if self._update_origin is None:
            # Only whole episodes are sampleable: if none is stored at learning_starts, count
            # the update budget from the moment there is one (no burst of owed updates).
            if len(self.buffer) < request.batch_size:
                self._waited_for_data = True
                return
            self._update_origin = self.env_steps if self._waited_for_data else cfg.learning_starts
        target = math.floor(cfg.updates_per_step * (self.env_steps - self._update_origin))
        while self.updates < target:
            batch = self.buffer.sample(
                request.batch_size, self.sample_rng, n_step=request.n_step, gamma=request.gamma
            )
            states = (
                self.buffer.sample_states(request.state_samples, self.sample_rng)
                if request.state_samples
                else None
            )
            device = getattr(self.learner, "device", "cpu")
            metrics = self.learner.update(TrainBatch.from_numpy(batch, states, device=device))
            self.updates += 1
            for key, value in metrics.items():
                self._window.setdefault(key, []).append(float(value))

    # ------------------------------------------------------------------ logging / eval
    def _progress_row(self, sps: float) -> dict[str, Any]:
        eps = np.asarray(self._window_episodes, np.float64).reshape(-1, 5)
        nan = math.nan
        row: dict[str, Any] = {
            "updates": self.updates,
            "episodes": self.episodes,
            "time_s": round(self.elapsed, 3),
            "perf/sps": sps,
            "charts/episode_return": float(eps[:, 0].mean()) if len(eps) else nan,
            "charts/episode_cost": float(eps[:, 1].mean()) if len(eps) else nan,
            "charts/episode_length": float(eps[:, 2].mean()) if len(eps) else nan,
            "charts/success_rate": float(eps[:, 3].mean()) if len(eps) else nan,
            "charts/collision_rate": float(eps[:, 4].mean()) if len(eps) else nan,
            "charts/window_episodes": len(eps),
        }
        for key, values in sorted(self._window.items()):
            row[key] = float(np.mean(values))
        self._window = {}
        self._window_episodes = []
        return row

    def evaluate(self) -> EvalResult | None:
        """One deterministic evaluation round on the fixed task set (None without an eval env)."""
        if self.eval_env is None:
            return None
        learner = self.learner
        return evaluate(
            lambda s, g: learner.act(s, g, deterministic=True),
            self.eval_env,
            n_episodes=self.config.eval_episodes,
            seed=self.config.eval_seed,
            max_tasks=self.config.eval_max_tasks,
        )

    def _log_eval(self, env_steps: int, updates: int, result: EvalResult) -> None:
        assert self._logger is not None
        self._last_eval = result.metrics()
        self._logger.log("eval", env_steps, {"updates": updates, **self._last_eval})

    def _collect_eval(self, *, wait: bool) -> None:
        """Log the background evaluation once it is done (``wait``: wait for it)."""
        if self._pending_eval is None:
            return
        env_steps, updates, child = self._pending_eval
        if wait or child.ready():
            self._pending_eval = None
            self._log_eval(env_steps, updates, child.result())

    # ------------------------------------------------------------------ checkpoints
    def _cut_running_episodes(self) -> None:
        """End every running training episode as truncated (checkpoint boundary)."""
        for i in np.flatnonzero((self._ep_len > 0) & ~self._pending_reset):
            self._commit(int(i), False, True)

    def _trainer_state(self) -> dict[str, Any]:
        assert self._logger is not None
        return {
            "format": STATE_FORMAT,
            "version": STATE_VERSION,
            "env_id": self._env_id(),
            "algo": self.learner.algo,
            "env_steps": self.env_steps,
            "updates": self.updates,
            "episodes": self.episodes,
            "reset_index": self.reset_index,
            "elapsed": self.elapsed,
            "demo_episodes": self.demo_episodes,
            "demo_transitions": self.demo_transitions,
            "update_origin": self._update_origin,
            "waited_for_data": self._waited_for_data,
            "action_rng": numpy_rng_state(self.action_rng),
            "sample_rng": numpy_rng_state(self.sample_rng),
            "warm_action": None if self._warm_action is None else self._warm_action.tolist(),
            "warm_step": self._warm_step,
            "window": self._window,
            "window_episodes": self._window_episodes,
            "epoch_costs": self._epoch_costs,
            "last_eval": self._last_eval,
            "logs": self._logger.state(),
        }

    def save_checkpoint(self) -> Path:
        """Write a complete checkpoint atomically and point ``checkpoints/latest.json`` at it."""
        self._collect_eval(wait=True)  # a background evaluation's metrics belong in it
        name = f"step_{self.env_steps:010d}"
        final = self.checkpoint_dir / name
        tmp = self.checkpoint_dir / f".tmp_{name}"
        if tmp.exists():
            shutil.rmtree(tmp)
        tmp.mkdir(parents=True)
        from safe_sac.checkpoint import save_checkpoint

        tensors, meta = self.learner.state_dict()
        self.buffer.save(tmp / "buffer.npz", label=self._buffer_label())
        (tmp / "trainer.json").write_text(json.dumps(self._trainer_state()))
        # the learner's JSON last: it records the SHA-256 of the buffer and the trainer state
        save_checkpoint(
            tmp / "learner",
            tensors,
            meta,
            kind=f"learner/{self.learner.algo}",
            attachments=_ATTACHMENTS,
        )
        if final.exists():
            shutil.rmtree(final)
        os.replace(tmp, final)
        latest = self.checkpoint_dir / "latest.json"
        latest_tmp = self.checkpoint_dir / "latest.json.tmp"
        latest_tmp.write_text(json.dumps({"checkpoint": name, "env_steps": self.env_steps}))
        os.replace(latest_tmp, latest)
        kept = sorted(p for p in self.checkpoint_dir.glob("step_*") if p.is_dir())
        for old in kept[: -self.config.keep_checkpoints]:
            shutil.rmtree(old, ignore_errors=True)
        return final

    def _buffer_label(self) -> str:
        """What the saved buffer records about where its data came from."""
        return f"env {self._env_id()}, algo {self.learner.algo}"

    def _env_id(self) -> str | None:
        spec = getattr(self.envs, "spec", None)
        env_id = getattr(spec, "id", None)
        return env_id if isinstance(env_id, str) else None

    def _stop_with_checkpoint(self) -> TrainingInterrupted:
        """After a Ctrl-C: the checkpoint boundary of the loop, at this step (the pending
        evaluation is waited for, so its point is in the checkpoint)."""
        assert self._logger is not None
        self._collect_eval(wait=True)
        self._cut_running_episodes()
        self.reset_index += 1
        self._logger.flush()
        folder = self.save_checkpoint()
        return TrainingInterrupted(
            self.run_dir, self.env_steps, self.config.total_env_steps, folder
        )

    def _restore_latest(self) -> None:
        from safe_sac.checkpoint import LOAD_ERRORS, load_checkpoint, recorded_attachments

        folder = latest_checkpoint(self.checkpoint_dir)
        state_path = folder / "trainer.json"
        if not state_path.is_file():
            raise ValueError(f"checkpoint {str(folder)!r} has no trainer.json")
        # integrity first: the SHA-256s the learner JSON records of the weights, the buffer
        # and trainer.json (a version-2 state must have them all)
        stem = folder / "learner"
        recorded = recorded_attachments(stem)
        tensors, meta = load_checkpoint(
            stem, kind=f"learner/{self.learner.algo}", attachments=recorded
        )
        state = check_trainer_state(safe_json.load(state_path), repr(str(state_path)))
        missing = sorted(set(_ATTACHMENTS) - set(recorded))
        if state["version"] >= 2 and missing:
            raise ValueError(
                f"{str(stem) + '.json'!r} records no SHA-256 for {missing} (tampered with?)"
            )
        where = repr(str(folder))
        if state["env_steps"] != int(folder.name.removeprefix("step_")):
            raise ValueError(
                f"{str(state_path)!r}: env_steps {state['env_steps']} does not match its "
                f"checkpoint folder {folder.name!r}"
            )
        for key, ours in (("env_id", self._env_id()), ("algo", self.learner.algo)):
            theirs = state.get(key)
            if theirs is not None and ours is not None and theirs != ours:
                raise ValueError(
                    f"checkpoint {where} is from {key} {theirs!r}, this run has {ours!r} "
                    "(a checkpoint of another run?)"
                )
        own_config = getattr(getattr(self.learner, "config", None), "to_json", None)
        if callable(own_config) and meta.get("config") != json.loads(json.dumps(own_config())):
            raise ValueError(
                f"{str(stem) + '.json'!r}: the learner config differs from this run's "
                "(a checkpoint of another run?)"
            )
        try:
            self.learner.load_state_dict(tensors, meta)
        except (*LOAD_ERRORS, ValueError) as err:
            raise ValueError(
                f"{str(folder / 'learner.json')!r}: malformed learner state "
                f"({type(err).__name__}: {err})"
            ) from err
        # the buffer must be this run's: the same shapes, capacity and episode length
        expect: dict[str, int | str] = {
            "capacity": self.config.buffer_capacity,
            "obs_dim": self.dims.obs_dim,
            "action_dim": self.dims.action_dim,
            "goal_dim": self.dims.goal_dim,
            "n_envs": 1,
            "max_episode_steps": self.max_episode_steps,
        }
        if state["version"] >= 2:  # buffers of version-2 checkpoints carry their origin
            expect["label"] = self._buffer_label()
        self.buffer = HerReplayBuffer.load(
            folder / "buffer.npz",
            compute_reward=self._compute_reward,
            compute_terminated=self._compute_terminated,
            expect=expect,
        )
        if state["env_steps"] > self.config.total_env_steps:
            raise ValueError(
                f"{str(state_path)!r}: env_steps {state['env_steps']} is past this run's "
                f"total_env_steps {self.config.total_env_steps}"
            )
        self.env_steps = state["env_steps"]
        self.updates = state["updates"]
        self.episodes = state["episodes"]
        self.reset_index = state["reset_index"]
        self.elapsed = state["elapsed"]
        self.demo_episodes = state["demo_episodes"]
        self.demo_transitions = state["demo_transitions"]
        self._update_origin = state["update_origin"]
        self._waited_for_data = state["waited_for_data"]
        set_numpy_rng_state(self.action_rng, state["action_rng"], "action_rng")
        set_numpy_rng_state(self.sample_rng, state["sample_rng"], "sample_rng")
        warm = state["warm_action"]
        if warm is not None:
            warm = np.asarray(warm, np.float32)
            if warm.shape != (self.n_envs, self.dims.action_dim):
                raise ValueError(
                    f"{str(state_path)!r}: warm_action has shape {warm.shape}, this run "
                    f"needs ({self.n_envs}, {self.dims.action_dim})"
                )
        self._warm_action = warm
        self._warm_step = state["warm_step"]
        self._window = {k: list(v) for k, v in state["window"].items()}
        self._window_episodes = [list(e) for e in state["window_episodes"]]
        self._epoch_costs = list(state["epoch_costs"])
        self._last_eval = dict(state["last_eval"])
        self._resume_logs = state["logs"]

    # ------------------------------------------------------------------ main loop
    def train(self, callback: Callable[[OffPolicyTrainer], None] | None = None) -> TrainResult:
        """Run until ``total_env_steps``; ``callback(trainer)`` is called after every vector step."""
        cfg = self.config
        resumed = hasattr(self, "_resume_logs")
        if not resumed and (self.run_dir / "config.json").exists():
            raise ValueError(
                f"{str(self.run_dir)!r} already holds a run (config.json): resume it with "
                "OffPolicyTrainer.resume or choose another run_dir / run_name"
            )
        self.run_dir.mkdir(parents=True, exist_ok=True)
        config_doc = {
            "trainer": cfg.to_json(),
            "algo": self.learner.algo,
            "learner": self.learner.state_dict()[1].get("config") if not resumed else None,
            "dims": dataclasses.asdict(self.dims),
        }
        if not resumed:
            (self.run_dir / "config.json").write_text(json.dumps(config_doc, indent=1))
        self._logger = RunLogger(
            self.run_dir,
            tensorboard=cfg.tensorboard,
            resume_step=self.env_steps if resumed else None,
        )
        if resumed:
            self._logger.resume(self._resume_logs)
        from tqdm.auto import tqdm  # type: ignore[import-untyped]

        bar = tqdm(
            total=cfg.total_env_steps,
            initial=self.env_steps,
            disable=not cfg.progress_bar,
            unit="step",
        )
        self._reset_all()
        final_eval: EvalResult | None = None
        t_window = time.perf_counter()
        steps_window = 0
        t_last = time.perf_counter()
        stop = _StopOnInterrupt()
        try:
            stop.__enter__()
            while self.env_steps < cfg.total_env_steps:
                if stop.requested:
                    raise self._stop_with_checkpoint()
                before = self.env_steps
                self._collect_eval(wait=False)
                produced = self._collect_step()
                self.env_steps += produced
                steps_window += produced
                self.learner.on_env_steps(self.env_steps)
                self._run_updates()
                now = time.perf_counter()
                self.elapsed += now - t_last
                t_last = now
                bar.update(produced)
                after = self.env_steps
                done = after >= cfg.total_env_steps

                def crossed(interval: int, before: int = before, after: int = after) -> bool:
                    return interval > 0 and after // interval > before // interval

                if crossed(cfg.epoch_env_steps):
                    started = before >= cfg.learning_starts
                    mean_cost = (
                        float(np.mean(self._epoch_costs))
                        if (self._epoch_costs and started)
                        else None
                    )
                    for key, value in self.learner.on_epoch_end(mean_cost).items():
                        self._window.setdefault(key, []).append(float(value))
                    self._epoch_costs = []
                if crossed(cfg.log_interval) or done:
                    sps = steps_window / max(time.perf_counter() - t_window, 1e-9)
                    self._logger.log("progress", after, self._progress_row(sps))
                    t_window, steps_window = time.perf_counter(), 0
                    bar.set_postfix(
                        SR=_rate(self._last_eval.get("eval/success_rate")),
                        CR=_rate(self._last_eval.get("eval/collision_rate")),
                        sps=f"{sps:.0f}",
                    )
                if (crossed(cfg.eval_interval) or done) and self.eval_env is not None:
                    self._collect_eval(wait=True)  # the previous one, long done by now
                    if cfg.eval_in_background and not done and can_fork():
                        child = ForkedEvaluation(self.evaluate)  # type: ignore[arg-type]
                        self._pending_eval = (after, self.updates, child)
                    else:
                        result = self.evaluate()
                        assert result is not None
                        final_eval = result
                        self._log_eval(after, self.updates, result)
                if crossed(cfg.checkpoint_interval) or done:
                    self._collect_eval(wait=True)  # the checkpoint holds its metrics
                    self._cut_running_episodes()
                    self.reset_index += 1
                    self._reset_all()
                    self._logger.flush()
                    self.save_checkpoint()
                if callback is not None:
                    callback(self)
        finally:
            stop.__exit__()
            if self._pending_eval is not None:  # stopped by an error or an interrupt
                self._pending_eval[2].cancel()
                self._pending_eval = None
            bar.close()
            self._logger.close()
        return TrainResult(self.run_dir, self.env_steps, self.updates, final_eval)

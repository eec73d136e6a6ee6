"""The one off-policy training loop: collect from a gymnasium vector env → store in goal-her →
update any :class:`~safe_sac.learner.Learner` → evaluate, log, checkpoint, resume.

The loop is assembled from parts that a sibling loop (an on-policy one, e.g. CPO) reuses as they
are, without copying:

- :mod:`safe_sac.collector`: :class:`~safe_sac.collector.Collector` steps the vector env (all
  three autoreset modes), draws warm-up actions and colored exploration noise, stages running
  episodes (the one staging) and hands each finished one to an *episode sink*, returning its
  :class:`~safe_sac.collector.EpisodeStats`. Here the sink stores it in the replay buffer; an
  on-policy loop passes its own policy callable and a sink that keeps the rollout;
- :mod:`safe_sac.progress`: :class:`~safe_sac.progress.RunProgress`, the logged windows
  (update metrics, episode statistics, epoch costs) and the last / pending evaluation;
- :mod:`safe_sac.runlog` (CSV and TensorBoard), :mod:`safe_sac.evaluation` and
  :mod:`safe_sac.background` (the evaluation, inline or in a forked child);
- :mod:`safe_sac.run_state`: :class:`~safe_sac.run_state.CheckpointFolder` (atomic checkpoint
  folders whose learner JSON verifies every attachment, ``latest.json``, pruning, the learner's
  checked load), :func:`~safe_sac.run_state.read_run_config`, and this trainer's
  ``trainer.json`` (:func:`~safe_sac.run_state.trainer_state`,
  :func:`~safe_sac.run_state.restore_trainer`, :func:`~safe_sac.run_state.open_run`);
- :mod:`safe_sac.trainer_config`: :class:`TrainerConfig`, :class:`TrainResult`,
  :class:`TrainingInterrupted`, :func:`claim_run_dir`, :func:`derived_seed`.

Off-policy are only :mod:`safe_sac.replay` (the goal-her buffer, HER goal functions, episode
storage) and this module: the update-to-data schedule (:meth:`OffPolicyTrainer._run_updates`)
and the order of the steps in :meth:`OffPolicyTrainer.train`.

Seeding: ``TrainerConfig.seed`` alone fixes env resets, warm-up actions, buffer sampling and the
learner's init and policy noise (``make_learner(dims, seed)``); colored exploration noise
(``exploration_noise_beta``) is drawn from the warm-up's action RNG.

Checkpoints (every ``checkpoint_interval`` env steps) make a resumed run *identical* to an
uninterrupted one; what they hold and how a resume checks them: :mod:`safe_sac.run_state`.

Ctrl-C: the first one ends :meth:`OffPolicyTrainer.train` after the current step and its
updates with a checkpoint at that step and :class:`TrainingInterrupted`; a second one stops at
once (``KeyboardInterrupt``; the last checkpoint stays valid).
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import VectorEnv

from safe_sac.collector import Collector, StagedEpisode
from safe_sac.evaluation import ActionScaler, EvalResult, ObsLayout, evaluate_learner
from safe_sac.learner import EnvDims, Learner, TrainBatch
from safe_sac.progress import RunProgress
from safe_sac.replay import (
    Demonstration,
    demonstration_episode,
    goal_functions,
    make_buffer,
    store_episode,
)
from safe_sac.run_state import (
    CheckpointFolder,
    open_run,
    restore_trainer,
    resume_config,
    trainer_state,
)
from safe_sac.runlog import RunLogger
from safe_sac.trainer_config import (
    TrainerConfig,
    TrainingInterrupted,
    TrainResult,
    _StopOnInterrupt,
    claim_run_dir,
    crossed,
    derived_seed,
    episode_limit,
    run_folder,
)

__all__ = [
    "MakeLearner",
    "OffPolicyTrainer",
    "TrainLoop",
    "TrainResult",
    "TrainerConfig",
    "TrainingInterrupted",
    "claim_run_dir",
    "derived_seed",
]

MakeLearner = Callable[[EnvDims, int], Learner]
"""Builds a fresh learner for the env's dims with the given seed."""


def _rate(value: float | None) -> str:
    """A rate for the progress bar: two decimals, or a dash before the first evaluation."""
    return "-" if value is None or not math.isfinite(value) else f"{value:.2f}"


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
        self.max_episode_steps = episode_limit(config, envs)

        self._compute_reward, self._compute_terminated = goal_functions(
            envs, eval_env, compute_reward, compute_terminated, goal_task=self.dims.goal_dim > 0
        )
        self.buffer = make_buffer(
            config,
            self.dims,
            self.max_episode_steps,
            self._compute_reward,
            self._compute_terminated,
        )
        self.learner = make_learner(self.dims, derived_seed(config.seed, 1 << 20))
        if not isinstance(self.learner, Learner):
            raise ValueError(
                f"make_learner returned {type(self.learner).__name__}, which is not a Learner"
            )
        seeds = np.random.SeedSequence(int(config.seed)).spawn(2)
        self.action_rng = np.random.default_rng(seeds[0])
        self.sample_rng = np.random.default_rng(seeds[1])

        self.run_dir = run_folder(config, self.learner.algo, run_dir)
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
        self.progress = RunProgress()
        self._logger: RunLogger | None = None
        self._resume_logs: dict[str, Any] | None = None
        """The logs' state of the checkpoint a resumed run starts from."""
        self.run_metadata: dict[str, Any] = {}
        """JSON that a new run's ``config.json`` records under ``"app"`` (what the apps add: the
        env id, the CLI algorithm, the preset), so that a run folder has one metadata file."""
        self.collector = Collector(
            envs,
            max_episode_steps=self.max_episode_steps,
            action_rng=self.action_rng,
            warmup_action_hold=config.warmup_action_hold,
            noise_beta=config.exploration_noise_beta,
        )
        self.checkpoints = CheckpointFolder(self.checkpoint_dir, config.keep_checkpoints)
        self.before_checkpoint: list[Callable[[], None]] = []
        """Called before each checkpoint is written (a seed batch writes the learner's
        optimizer state back into it: :mod:`safe_sac.seed_trainer`)."""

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
        config = resume_config(run_dir, total_env_steps)
        trainer = cls(envs, make_learner, config, eval_env=eval_env, run_dir=run_dir, **kwargs)
        restore_trainer(trainer)
        return trainer

    # ------------------------------------------------------------------ collection
    def _reset_all(self) -> None:
        self.collector.reset_all(derived_seed(self.config.seed, self.reset_index))

    def _sink(self, episode: StagedEpisode, terminated: bool, truncated: bool) -> None:
        """One whole episode into the buffer, with ``collision_cost`` applied."""
        store_episode(
            self.buffer, episode, terminated, truncated, collision_cost=self.config.collision_cost
        )

    def _act(self, state: np.ndarray, goal: np.ndarray, eps: np.ndarray | None) -> np.ndarray:
        if eps is None:
            return self.learner.act(state, goal, deterministic=False)
        return self.learner.act(state, goal, deterministic=False, noise=eps)

    def add_demonstration(self, demo: Demonstration) -> None:
        """Store one episode that something else drove (a :class:`~safe_sac.replay.Demonstration`:
        a scripted controller's, a person's) in the replay buffer as the trainer stores its own (HER and ``collision_cost`` apply), checked
        by :func:`~safe_sac.replay.demonstration_episode`. Call it before :meth:`train`; the
        buffer is part of every checkpoint. Demonstrations do not count as env steps:
        :attr:`demo_episodes` and :attr:`demo_transitions` count them."""
        episode = demonstration_episode(
            demo, layout=self.layout, scaler=self.scaler, max_episode_steps=self.max_episode_steps
        )
        self._sink(episode, bool(demo.terminated), bool(demo.truncated))
        self.demo_episodes += 1
        self.demo_transitions += len(episode.actions)

    def _collect_step(self) -> int:
        """One vector step; returns the number of real transitions it produced."""
        warmup = self.env_steps < self.config.learning_starts
        produced, finished = self.collector.step(self._act, self._sink, warmup=warmup)
        self.progress.add_episodes(finished)
        self.episodes += len(finished)
        return produced

    # ------------------------------------------------------------------ updates
    def _due_updates(self) -> int:
        """How many updates the update-to-data schedule owes after this vector step."""
        cfg = self.config
        if self.env_steps < cfg.learning_starts:
            return 0
        if self._update_origin is None:
            # Only whole episodes are sampleable: if none is stored at learning_starts, count
            # the update budget from the moment there is one (no burst of owed updates).
            if len(self.buffer) < self.learner.batch_request.batch_size:
                self._waited_for_data = True
                return 0
            self._update_origin = self.env_steps if self._waited_for_data else cfg.learning_starts
        target = math.floor(cfg.updates_per_step * (self.env_steps - self._update_origin))
        return max(0, target - self.updates)

    def _sample_batch(self) -> TrainBatch:
        """One update's batch (and state samples), drawn with the trainer's sample stream."""
        request = self.learner.batch_request
        batch = self.buffer.sample(
            request.batch_size, self.sample_rng, n_step=request.n_step, gamma=request.gamma
        )
        states = (
            self.buffer.sample_states(request.state_samples, self.sample_rng)
            if request.state_samples
            else None
        )
        device = getattr(self.learner, "device", "cpu")
        return TrainBatch.from_numpy(batch, states, device=device)

    def _run_updates(self) -> None:
        for _ in range(self._due_updates()):
            metrics = self.learner.update(self._sample_batch())
            self.updates += 1
            self.progress.add_metrics(metrics)

    # ------------------------------------------------------------------ logging / eval
    def evaluate(self) -> EvalResult | None:
        """One deterministic evaluation round on the fixed task set (None without an eval env)."""
        return evaluate_learner(self.learner, self.eval_env, self.config)

    def _collect_eval(self, *, wait: bool) -> None:
        """Log the background evaluation once it is done (``wait``: wait for it)."""
        assert self._logger is not None
        self.progress.collect_eval(self._logger, wait=wait)

    # ------------------------------------------------------------------ checkpoints
    def _cut_running_episodes(self) -> None:
        """End every running training episode as truncated (checkpoint boundary)."""
        self.collector.cut_running(self._sink)

    def save_checkpoint(self) -> Path:
        """Write a complete checkpoint atomically and point ``checkpoints/latest.json`` at it."""
        self._collect_eval(wait=True)  # a background evaluation's metrics belong in it
        for hook in self.before_checkpoint:
            hook()
        return self.checkpoints.write(
            self.env_steps,
            self.learner,
            {
                "buffer.npz": lambda path: self.buffer.save(path, label=self._buffer_label()),
                "trainer.json": lambda path: path.write_text(json.dumps(trainer_state(self))),
            },
        )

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

    # ------------------------------------------------------------------ main loop
    def train(self, callback: Callable[[OffPolicyTrainer], None] | None = None) -> TrainResult:
        """Run until ``total_env_steps``; ``callback(trainer)`` is called after every vector step."""
        loop = self.start_loop()
        stop = _StopOnInterrupt()
        try:
            stop.__enter__()
            while not self.finished:
                if stop.requested:
                    raise self._stop_with_checkpoint()
                before, produced = self.collect_phase(loop)
                self._run_updates()
                self.finish_step(loop, before, produced)
                if callback is not None:
                    callback(self)
        finally:
            stop.__exit__()
            self.end_loop(loop)
        return TrainResult(self.run_dir, self.env_steps, self.updates, loop.final_eval)

    # The phases of one vector step of :meth:`train`, also driven by a loop over several
    # trainers that updates their learners together (:mod:`safe_sac.seed_trainer`).
    @property
    def finished(self) -> bool:
        """Whether the env-step budget is spent."""
        return self.env_steps >= self.config.total_env_steps

    def start_loop(self, *, progress_bar: bool | None = None) -> TrainLoop:
        """Open the logs and the progress bar (``progress_bar``: override the config's) and
        reset the envs: what :meth:`train` does before its first step."""
        cfg = self.config
        self._logger = open_run(self)
        from tqdm.auto import tqdm  # type: ignore[import-untyped]

        show = cfg.progress_bar if progress_bar is None else progress_bar
        bar = tqdm(total=cfg.total_env_steps, initial=self.env_steps, disable=not show, unit="step")
        self._reset_all()
        now = time.perf_counter()
        return TrainLoop(bar=bar, t_window=now, t_last=now)

    def collect_phase(self, loop: TrainLoop) -> tuple[int, int]:
        """One vector step of collection and the env-step hooks; (env steps before, produced)."""
        before = self.env_steps
        self._collect_eval(wait=False)
        produced = self._collect_step()
        self.env_steps += produced
        loop.steps_window += produced
        self.learner.on_env_steps(self.env_steps)
        return before, produced

    def finish_step(self, loop: TrainLoop, before: int, produced: int) -> None:
        """After the step's updates: timing, epoch end, logs, evaluation and checkpoint."""
        cfg = self.config
        assert self._logger is not None
        now = time.perf_counter()
        self.elapsed += now - loop.t_last
        loop.t_last = now
        loop.bar.update(produced)
        after = self.env_steps
        done = after >= cfg.total_env_steps

        if crossed(cfg.epoch_env_steps, before, after):
            mean_cost = self.progress.end_epoch(started=before >= cfg.learning_starts)
            self.progress.add_metrics(self.learner.on_epoch_end(mean_cost))
        if crossed(cfg.log_interval, before, after) or done:
            sps = loop.steps_window / max(time.perf_counter() - loop.t_window, 1e-9)
            row = self.progress.progress_row(self.updates, self.episodes, self.elapsed, sps)
            self._logger.log("progress", after, row)
            loop.t_window, loop.steps_window = time.perf_counter(), 0
            loop.bar.set_postfix(
                SR=_rate(self.progress.last_eval.get("eval/success_rate")),
                CR=_rate(self.progress.last_eval.get("eval/collision_rate")),
                sps=f"{sps:.0f}",
            )
        if (crossed(cfg.eval_interval, before, after) or done) and self.eval_env is not None:
            result = self.progress.evaluate_now(
                self._logger,
                after,
                self.updates,
                self.evaluate,  # type: ignore[arg-type]
                background=cfg.eval_in_background and not done,
            )
            loop.final_eval = result if result is not None else loop.final_eval
        if crossed(cfg.checkpoint_interval, before, after) or done:
            self._collect_eval(wait=True)  # the checkpoint holds its metrics
            self._cut_running_episodes()
            self.reset_index += 1
            self._reset_all()
            self._logger.flush()
            self.save_checkpoint()

    def end_loop(self, loop: TrainLoop) -> None:
        """What :meth:`train` does on its way out (also after an error or an interrupt)."""
        self.progress.cancel_eval()  # stopped by an error or an interrupt
        loop.bar.close()
        if self._logger is not None:
            self._logger.close()


@dataclass
class TrainLoop:
    """The running state of one :meth:`OffPolicyTrainer.train` call (progress bar, timers)."""

    bar: Any
    t_window: float
    t_last: float
    steps_window: int = 0
    final_eval: EvalResult | None = None

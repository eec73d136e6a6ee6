"""The one off-policy training loop: collect from a gymnasium vector env → store in goal-her →
update any :class:`~safe_sac.learner.Learner` → evaluate, log, checkpoint, resume.

The loop is assembled from parts that a sibling loop (an on-policy one, e.g. CPO) reuses as they
are, without copying:

- :mod:`safe_sac.collector`: :class:`~safe_sac.collector.Collector` steps the vector env (all
  three autoreset modes), draws warm-up actions and colored exploration noise, stages running
  episodes and hands each finished one to an *episode sink*, with its
  :class:`~safe_sac.collector.EpisodeStats`. Here the sink is the replay buffer
  (:meth:`OffPolicyTrainer._store`); an on-policy loop passes its own policy callable (which
  may record log-probabilities) and a sink that keeps the rollout for its update;
- :mod:`safe_sac.trainer_config`: :class:`TrainerConfig`, :class:`TrainResult`,
  :class:`TrainingInterrupted`, :func:`claim_run_dir`, :func:`derived_seed`;
- :mod:`safe_sac.runlog`: the run folder's CSV and TensorBoard logs (:class:`RunLogger`);
- :mod:`safe_sac.evaluation` and :mod:`safe_sac.background`: the deterministic evaluation,
  inline or in a forked child;
- :mod:`safe_sac.run_state`: :class:`~safe_sac.run_state.CheckpointFolder` (atomic checkpoint
  folders with verified attachments, ``latest.json``, pruning, the learner's verified load) and
  this trainer's ``trainer.json`` (:func:`~safe_sac.run_state.trainer_state`,
  :func:`~safe_sac.run_state.restore_trainer`).

What is off-policy is only this module: the replay buffer, the update-to-data schedule
(:meth:`OffPolicyTrainer._run_updates`) and the order of the steps in :meth:`OffPolicyTrainer.train`.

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
``step_<10 digits>`` folders (:func:`~safe_sac.runfolder.latest_checkpoint`), the learner JSON's
SHA-256s cover the weights, ``buffer.npz`` and ``trainer.json``, every field of ``trainer.json``
is checked (:func:`~safe_sac.runfolder.check_trainer_state`), and a buffer or checkpoint of
another run (capacity, dims, episode length, env, algorithm, learner config) is refused with a
message saying which.

Ctrl-C: the first one ends :meth:`OffPolicyTrainer.train` after the current step and its
updates with a checkpoint at that step and :class:`TrainingInterrupted`; a second one stops at
once (``KeyboardInterrupt``; the last checkpoint stays valid).
"""

from __future__ import annotations

import dataclasses
import json
import math
import signal
import threading
import time
from collections.abc import Callable, Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import VectorEnv
from safenav_core import safe_json

from safe_sac.background import ForkedEvaluation, can_fork
from safe_sac.collector import Collector, StagedEpisode
from safe_sac.evaluation import ActionScaler, EvalResult, ObsLayout, evaluate
from safe_sac.learner import EnvDims, Learner, TrainBatch
from safe_sac.replay import demonstration_episode, goal_functions, make_buffer, store_episode
from safe_sac.run_state import CheckpointFolder, restore_trainer, trainer_state
from safe_sac.runlog import RunLogger
from safe_sac.trainer_config import (
    TrainerConfig,
    TrainingInterrupted,
    TrainResult,
    claim_run_dir,
    derived_seed,
)

__all__ = [
    "MakeLearner",
    "OffPolicyTrainer",
    "TrainResult",
    "TrainerConfig",
    "TrainingInterrupted",
    "claim_run_dir",
    "derived_seed",
]

MakeLearner = Callable[[EnvDims, int], Learner]
"""Builds a fresh learner for the env's dims with the given seed."""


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
        self.max_episode_steps = self._episode_limit()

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
        self.collector = Collector(
            envs,
            max_episode_steps=self.max_episode_steps,
            action_rng=self.action_rng,
            warmup_action_hold=config.warmup_action_hold,
            noise_beta=config.exploration_noise_beta,
        )
        self.checkpoints = CheckpointFolder(self.checkpoint_dir, config.keep_checkpoints)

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
        episode = demonstration_episode(
            observations,
            actions,
            rewards,
            costs,
            collisions,
            terminated=terminated,
            truncated=truncated,
            layout=self.layout,
            scaler=self.scaler,
            max_episode_steps=self.max_episode_steps,
        )
        self._sink(episode, bool(terminated), bool(truncated))
        steps = len(episode.actions)
        self.demo_episodes += 1
        self.demo_transitions += steps

    def _collect_step(self) -> int:
        """One vector step; returns the number of real transitions it produced."""
        warmup = self.env_steps < self.config.learning_starts
        produced, finished = self.collector.step(self._act, self._sink, warmup=warmup)
        for stats in finished:
            self._window_episodes.append(stats.as_list())
            self._epoch_costs.append(stats.episode_cost)
            self.episodes += 1
        return produced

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
        self.collector.cut_running(self._sink)

    def save_checkpoint(self) -> Path:
        """Write a complete checkpoint atomically and point ``checkpoints/latest.json`` at it."""
        self._collect_eval(wait=True)  # a background evaluation's metrics belong in it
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

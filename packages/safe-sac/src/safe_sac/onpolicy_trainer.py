"""The on-policy training loop, the sibling of :mod:`safe_sac.trainer`: per epoch, collect
``epoch_env_steps`` env steps with the current policy → GAE → one learner update → evaluate,
log, checkpoint.

It reuses the off-policy loop's parts as they are: the :class:`~safe_sac.collector.Collector`
(with the learner's sampling policy and a :class:`~safe_sac.rollout.RolloutStore` as its episode
sink), :class:`~safe_sac.progress.RunProgress`, :class:`~safe_sac.runlog.RunLogger`,
:func:`~safe_sac.evaluation.evaluate` (inline or forked), :class:`~safe_sac.run_state.
CheckpointFolder` and :class:`~safe_sac.trainer_config.TrainerConfig`'s run-folder, logging,
evaluation and checkpoint options. Only the rollout store and the update schedule are its own.

Every epoch starts from fresh resets of all envs (seeded from (seed, epoch)), and the episodes
still running at its end are cut as truncated (their last state's value bootstraps), as OmniSafe
does. So an epoch boundary holds no env state, a checkpoint (taken at epoch ends) holds the
learner (with its input normaliser and RNG), counters and log windows, and a resumed run equals
an uninterrupted one. Choose ``epoch_env_steps / num_envs`` above the episode limit so that
episodes finish inside an epoch; the epoch's J_C is the mean cost of those that did.

Of TrainerConfig's off-policy options, ``learning_starts`` and ``exploration_noise_beta`` must
be 0 and ``collision_cost`` None (the rollouts are the policy's own, scored with the env's
cost); ``updates_per_step``, ``buffer_capacity``, ``her_fractions`` and ``warmup_action_hold``
have no meaning here. The first Ctrl-C ends training after the running epoch, with a checkpoint.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import gymnasium as gym
import numpy as np
from gymnasium.vector import VectorEnv
from safenav_core import safe_json
from torch import Tensor

from safe_sac.checkpoint import numpy_rng_state, set_numpy_rng_state
from safe_sac.collector import Collector
from safe_sac.evaluation import ActionScaler, EvalResult, ObsLayout, evaluate_learner
from safe_sac.learner import EnvDims
from safe_sac.progress import RunProgress
from safe_sac.rollout import Rollout, RolloutStore
from safe_sac.run_state import CheckpointFolder, open_run, resume_config
from safe_sac.runfolder import STATE_VERSION, check_progress_state
from safe_sac.runlog import RunLogger
from safe_sac.trainer_config import (
    TrainerConfig,
    TrainingInterrupted,
    TrainResult,
    _StopOnInterrupt,
    crossed,
    derived_seed,
    episode_limit,
    run_folder,
)

__all__ = ["ONPOLICY_STATE_FORMAT", "OnPolicyLearner", "OnPolicyTrainer"]

ONPOLICY_STATE_FORMAT = "safe-sac-onpolicy-trainer-state"
_MAX_COUNT = 10**15


@runtime_checkable
class OnPolicyLearner(Protocol):
    """What the on-policy loop needs of a learner (CPO implements it)."""

    algo: str

    def act(
        self, obs: np.ndarray, goal: np.ndarray, deterministic: bool = False, noise: Any = None
    ) -> np.ndarray: ...

    def rollout_policy(self, state: np.ndarray, goal: np.ndarray, noise: Any) -> np.ndarray:
        """The collector's policy callable (the actions the rollout stores and scores)."""
        ...

    def log_prob(self, x: Tensor, action: Tensor) -> Tensor: ...

    def values(self, x: Tensor) -> tuple[Tensor, Tensor]: ...

    def finish_rollout(
        self,
        store: RolloutStore,
        mean_episode_cost: float | None,
        mean_episode_length: float | None = None,
    ) -> Rollout:
        """The epoch's rollout from the store, with the learner's GAE settings and the mean cost
        and length of the episodes that ended in it."""
        ...

    def update(self, batch: Rollout) -> dict[str, float]: ...

    def state_dict(self) -> tuple[dict[str, Any], dict[str, Any]]: ...

    def load_state_dict(self, tensors: dict[str, Any], meta: dict[str, Any]) -> None: ...


MakeOnPolicyLearner = Callable[[EnvDims, int], OnPolicyLearner]


def _check_config(config: TrainerConfig) -> None:
    for name, allowed in (
        ("learning_starts", 0),
        ("exploration_noise_beta", 0.0),
        ("collision_cost", None),
    ):
        value = getattr(config, name)
        if value != allowed:
            raise ValueError(
                f"{name} must be {allowed!r} for the on-policy trainer (its rollouts are the "
                f"policy's own, with the env's cost), got {value!r}"
            )


class OnPolicyTrainer:
    """Trains an :class:`OnPolicyLearner` on a vector env (module docstring)."""

    def __init__(
        self,
        envs: VectorEnv[Any, Any, Any],
        make_learner: MakeOnPolicyLearner,
        config: TrainerConfig,
        run_dir: str | Path | None = None,
        eval_env: gym.Env[Any, Any] | None = None,
    ) -> None:
        _check_config(config)
        self.envs = envs
        self.config = config
        self.eval_env = eval_env
        self.layout = ObsLayout.from_space(envs.single_observation_space)
        self.scaler = ActionScaler.from_space(envs.single_action_space)
        self.dims = EnvDims(self.layout.obs_dim, self.layout.goal_dim, self.scaler.dim)
        self.max_episode_steps = episode_limit(config, envs)
        self.learner = make_learner(self.dims, derived_seed(config.seed, 1 << 20))
        if not isinstance(self.learner, OnPolicyLearner):
            raise ValueError(
                f"make_learner returned {type(self.learner).__name__}, not an on-policy learner"
            )
        self.action_rng = np.random.default_rng(np.random.SeedSequence(int(config.seed)))
        self.run_dir = run_folder(config, self.learner.algo, run_dir)
        self.checkpoint_dir = self.run_dir / "checkpoints"
        self.env_steps = self.epochs = self.episodes = 0
        self.elapsed = 0.0
        self.progress = RunProgress()
        self.store = RolloutStore(self.dims.goal_dim)
        self.collector = Collector(
            envs, max_episode_steps=self.max_episode_steps, action_rng=self.action_rng
        )
        self.checkpoints = CheckpointFolder(self.checkpoint_dir, config.keep_checkpoints)
        self._logger: RunLogger | None = None
        self._resume_logs: dict[str, Any] | None = None
        self.run_metadata: dict[str, Any] = {}
        """JSON a new run's ``config.json`` records under ``"app"`` (as the off-policy
        trainer's)."""

    @classmethod
    def resume(
        cls, run_dir: str | Path, envs: Any, make: MakeOnPolicyLearner, **options: Any
    ) -> OnPolicyTrainer:
        """Continue a run from its latest checkpoint. ``options``: ``eval_env`` (the evaluation
        env) and ``total_env_steps`` (a new budget; default: the run's own)."""
        unknown = sorted(set(options) - {"eval_env", "total_env_steps"})
        if unknown:
            raise ValueError(f"unknown resume options {unknown}; valid: eval_env, total_env_steps")
        config = resume_config(Path(run_dir), options.get("total_env_steps"))
        trainer = cls(envs, make, config, eval_env=options.get("eval_env"), run_dir=run_dir)
        trainer._restore()
        return trainer

    # ------------------------------------------------------------------ state
    def _env_id(self) -> str | None:
        env_id = getattr(getattr(self.envs, "spec", None), "id", None)
        return env_id if isinstance(env_id, str) else None

    def _state(self) -> dict[str, Any]:
        assert self._logger is not None
        return {
            "format": ONPOLICY_STATE_FORMAT,
            "version": STATE_VERSION,
            "env_id": self._env_id(),
            "algo": self.learner.algo,
            "env_steps": self.env_steps,
            "epochs": self.epochs,
            "episodes": self.episodes,
            "elapsed": self.elapsed,
            "action_rng": numpy_rng_state(self.action_rng),
            **self.progress.state(),
            "logs": self._logger.state(),
        }

    def _restore(self) -> None:
        opened = self.checkpoints.open_latest(self.learner, "trainer.json")
        self.checkpoints.require_attachments(opened, ("trainer.json",))
        path = opened.folder / "trainer.json"
        where = repr(str(path))
        state = safe_json.load(path)
        if safe_json.field(state, "format", where) != ONPOLICY_STATE_FORMAT:
            raise ValueError(f"{where} is not an on-policy trainer state")
        counts = {
            key: safe_json.integer(
                safe_json.field(state, key, where), f"{where} field {key!r}", lo=0, hi=_MAX_COUNT
            )
            for key in ("env_steps", "epochs", "episodes")
        }
        common = check_progress_state(state, where)
        for key, ours in (("env_id", self._env_id()), ("algo", self.learner.algo)):
            theirs = common[key]
            if theirs is not None and ours is not None and theirs != ours:
                raise ValueError(f"checkpoint {where} is from {key} {theirs!r}, this run {ours!r}")
        if counts["env_steps"] != int(opened.folder.name.removeprefix("step_")):
            raise ValueError(f"{where}: env_steps does not match {opened.folder.name!r}")
        if counts["env_steps"] > self.config.total_env_steps:
            raise ValueError(
                f"{where}: env_steps {counts['env_steps']} is past total_env_steps "
                f"{self.config.total_env_steps}"
            )
        self.checkpoints.load_learner(self.learner, opened)
        self.env_steps, self.epochs = counts["env_steps"], counts["epochs"]
        self.episodes = counts["episodes"]
        self.elapsed = safe_json.number(
            safe_json.field(state, "elapsed", where), f"{where} field 'elapsed'", lo=0.0
        )
        rng = safe_json.obj(safe_json.field(state, "action_rng", where), f"{where} action_rng")
        set_numpy_rng_state(self.action_rng, rng, "action_rng")
        self.progress.load_state(common)
        self._resume_logs = common["logs"]

    def save_checkpoint(self) -> Path:
        """Write a checkpoint of this epoch boundary (learner + ``trainer.json``)."""
        assert self._logger is not None
        self.progress.collect_eval(self._logger, wait=True)
        state = json.dumps(self._state())
        return self.checkpoints.write(
            self.env_steps,
            self.learner,
            {"trainer.json": lambda path: path.write_text(state)},
        )

    # ------------------------------------------------------------------ parts
    def evaluate(self) -> EvalResult | None:
        """One deterministic evaluation round (None without an eval env)."""
        return evaluate_learner(self.learner, self.eval_env, self.config)

    def collect_epoch(self, steps: int) -> Rollout:
        """Reset every env, collect ``steps`` env steps with the policy, cut what still runs,
        and return the epoch's rollout."""
        self.collector.reset_all(derived_seed(self.config.seed, self.epochs))
        collected = 0
        lengths: list[float] = []
        while collected < steps:
            produced, finished = self.collector.step(self.learner.rollout_policy, self.store.add)
            collected += produced
            self.progress.add_episodes(finished)
            lengths.extend(stats.length for stats in finished)
            self.episodes += len(finished)
        self.collector.cut_running(self.store.add)
        self.env_steps += collected
        mean_cost = self.progress.end_epoch(started=True)
        mean_length = float(np.mean(lengths)) if lengths else None
        return self.learner.finish_rollout(self.store, mean_cost, mean_length)

    # ------------------------------------------------------------------ main loop
    def train(self, callback: Callable[[OnPolicyTrainer], None] | None = None) -> TrainResult:
        """Run epochs until ``total_env_steps``; ``callback(trainer)`` after every epoch."""
        cfg = self.config
        self._logger = logger = open_run(self)
        from tqdm.auto import tqdm  # type: ignore[import-untyped]

        bar = tqdm(
            total=cfg.total_env_steps,
            initial=self.env_steps,
            disable=not cfg.progress_bar,
            unit="step",
        )
        final_eval: EvalResult | None = None
        stop = _StopOnInterrupt()
        try:
            stop.__enter__()
            while self.env_steps < cfg.total_env_steps:
                before = self.env_steps
                t0 = time.perf_counter()
                self.progress.collect_eval(logger, wait=False)
                rollout = self.collect_epoch(min(cfg.epoch_env_steps, cfg.total_env_steps - before))
                t_collect = time.perf_counter() - t0
                metrics = self.learner.update(rollout)
                self.epochs += 1
                wall = time.perf_counter() - t0
                self.elapsed += wall
                cost = rollout.mean_episode_cost
                self.progress.add_metrics(
                    {
                        **metrics,
                        "train/epoch_episode_cost": float("nan") if cost is None else cost,
                        "perf/epoch_s": wall,
                        "perf/collect_s": t_collect,
                    }
                )
                after = self.env_steps
                done = after >= cfg.total_env_steps
                bar.update(after - before)
                bar.set_postfix(J_C="-" if cost is None else f"{cost:.1f}")
                if crossed(cfg.log_interval, before, after) or done:
                    sps = (after - before) / max(wall, 1e-9)
                    row = self.progress.progress_row(self.epochs, self.episodes, self.elapsed, sps)
                    logger.log("progress", after, row)
                if (
                    crossed(cfg.eval_interval, before, after) or done
                ) and self.eval_env is not None:
                    result = self.progress.evaluate_now(
                        logger,
                        after,
                        self.epochs,
                        self.evaluate,  # type: ignore[arg-type]
                        background=cfg.eval_in_background and not done,
                    )
                    final_eval = result if result is not None else final_eval
                if crossed(cfg.checkpoint_interval, before, after) or done or stop.requested:
                    logger.flush()
                    folder = self.save_checkpoint()
                    if stop.requested and not done:
                        raise TrainingInterrupted(
                            self.run_dir, self.env_steps, cfg.total_env_steps, folder
                        )
                if callback is not None:
                    callback(self)
        finally:
            stop.__exit__()
            self.progress.cancel_eval()
            bar.close()
            logger.close()
        return TrainResult(self.run_dir, self.env_steps, self.epochs, final_eval)

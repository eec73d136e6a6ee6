"""Checkpoints of a training run: written atomically, read back only after every check.

:class:`CheckpointFolder` is the mechanics any training loop shares: a ``step_<10 digits>``
folder written under a temporary name and renamed, the learner's JSON written last with the
SHA-256 of every attachment (``buffer.npz``, ``trainer.json``, ...), ``latest.json`` replaced
atomically, old checkpoints pruned; and on resume the latest one resolved inside the run
(:func:`~safe_sac.runfolder.latest_checkpoint`), its digests verified and the learner loaded,
refusing a checkpoint of another algorithm or learner config.

:func:`trainer_state` / :func:`restore_trainer` are what the off-policy trainer keeps in
``trainer.json`` (counters, RNG states, the collector's warm-up, unfinished log windows, CSV row
counts) and its replay buffer, checked field by field
(:func:`~safe_sac.runfolder.check_trainer_state`).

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
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple, Protocol

from safenav_core import safe_json
from torch import Tensor

from goal_her import HerReplayBuffer
from safe_sac.checkpoint import (
    LOAD_ERRORS,
    load_checkpoint,
    numpy_rng_state,
    recorded_attachments,
    save_checkpoint,
    set_numpy_rng_state,
)
from safe_sac.learner import EnvDims
from safe_sac.runfolder import STATE_FORMAT, STATE_VERSION, check_trainer_state, latest_checkpoint
from safe_sac.runlog import RunLogger
from safe_sac.trainer_config import TrainerConfig

if TYPE_CHECKING:
    from safe_sac.trainer import OffPolicyTrainer

__all__ = [
    "ATTACHMENTS",
    "CheckpointFolder",
    "CheckpointedLearner",
    "OpenedCheckpoint",
    "open_run",
    "read_run_config",
    "restore_trainer",
    "resume_config",
    "trainer_state",
]

ATTACHMENTS = ("buffer.npz", "trainer.json")
"""The files of an off-policy checkpoint besides the learner's."""


def _json_form(config: Any) -> Any:
    """A config's ``to_json`` as JSON would read it back (tuples as lists)."""
    return json.loads(json.dumps(config.to_json()))


class CheckpointedLearner(Protocol):
    """What a checkpoint folder needs of a learner (off-policy or on-policy)."""

    algo: str

    def state_dict(self) -> tuple[dict[str, Tensor], dict[str, Any]]: ...

    def load_state_dict(self, tensors: dict[str, Tensor], meta: dict[str, Any]) -> None: ...


class RunOwner(Protocol):
    """What :func:`open_run` needs of a training loop."""

    run_dir: Path
    config: TrainerConfig
    dims: EnvDims
    env_steps: int
    run_metadata: dict[str, Any]
    _resume_logs: dict[str, Any] | None

    @property
    def learner(self) -> CheckpointedLearner: ...


class OpenedCheckpoint(NamedTuple):
    """A verified checkpoint folder and its learner state, not yet loaded."""

    folder: Path
    stem: Path
    recorded: tuple[str, ...]
    """The attachments whose SHA-256 the learner's JSON records (all verified)."""
    tensors: dict[str, Any]
    meta: dict[str, Any]


class CheckpointFolder:
    """The ``checkpoints`` folder of a run, keeping the ``keep`` most recent checkpoints."""

    def __init__(self, checkpoint_dir: Path, keep: int) -> None:
        self.path = Path(checkpoint_dir)
        self.keep = int(keep)

    def write(
        self,
        env_steps: int,
        learner: CheckpointedLearner,
        files: Mapping[str, Callable[[Path], object]],
    ) -> Path:
        """Write checkpoint ``step_<env_steps>``: ``files[name](path)`` writes each attachment,
        then the learner's state with their SHA-256s. Returns the checkpoint folder."""
        name = f"step_{env_steps:010d}"
        final = self.path / name
        tmp = self.path / f".tmp_{name}"
        if tmp.exists():
            shutil.rmtree(tmp)
        tmp.mkdir(parents=True)
        tensors, meta = learner.state_dict()
        for filename, write in files.items():
            write(tmp / filename)
        # the learner's JSON last: it records the SHA-256 of every attachment
        save_checkpoint(
            tmp / "learner",
            tensors,
            meta,
            kind=f"learner/{learner.algo}",
            attachments=tuple(files),
        )
        if final.exists():
            shutil.rmtree(final)
        os.replace(tmp, final)
        latest = self.path / "latest.json"
        latest_tmp = self.path / "latest.json.tmp"
        latest_tmp.write_text(json.dumps({"checkpoint": name, "env_steps": env_steps}))
        os.replace(latest_tmp, latest)
        kept = sorted(p for p in self.path.glob("step_*") if p.is_dir())
        for old in kept[: -self.keep]:
            shutil.rmtree(old, ignore_errors=True)
        return final

    def open_latest(self, learner: CheckpointedLearner, state_file: str) -> OpenedCheckpoint:
        """The latest checkpoint, its ``state_file`` present and its learner files verified
        against their SHA-256s (with every attachment the learner's JSON records)."""
        folder = latest_checkpoint(self.path)
        if not (folder / state_file).is_file():
            raise ValueError(f"checkpoint {str(folder)!r} has no {state_file}")
        stem = folder / "learner"
        recorded = recorded_attachments(stem)
        tensors, meta = load_checkpoint(stem, kind=f"learner/{learner.algo}", attachments=recorded)
        return OpenedCheckpoint(folder, stem, tuple(recorded), tensors, meta)

    @staticmethod
    def require_attachments(opened: OpenedCheckpoint, required: Sequence[str]) -> None:
        """``ValueError`` unless the learner's JSON records a SHA-256 for each of ``required``."""
        missing = sorted(set(required) - set(opened.recorded))
        if missing:
            raise ValueError(
                f"{str(opened.stem) + '.json'!r} records no SHA-256 for {missing} (tampered with?)"
            )

    @staticmethod
    def load_learner(learner: CheckpointedLearner, opened: OpenedCheckpoint) -> None:
        """Load the checkpoint's learner state into ``learner``, refusing another learner
        config. The recorded config is compared once parsed, so a checkpoint written before a
        config field existed matches a run whose field holds its default."""
        config = getattr(learner, "config", None)
        from_json = getattr(type(config), "from_json", None)
        if callable(getattr(config, "to_json", None)) and callable(from_json):
            name = str(opened.stem) + ".json"
            data = opened.meta.get("config")
            if not isinstance(data, Mapping):
                raise ValueError(f"{name!r}: its learner config is not a JSON object: {data!r}")
            try:
                recorded = from_json(data)
            except (TypeError, ValueError) as err:
                raise ValueError(f"{name!r}: malformed learner config ({err})") from err
            if _json_form(recorded) != _json_form(config):
                raise ValueError(
                    f"{name!r}: the learner config differs from this run's "
                    "(a checkpoint of another run?)"
                )
        try:
            learner.load_state_dict(opened.tensors, opened.meta)
        except (*LOAD_ERRORS, ValueError) as err:
            raise ValueError(
                f"{str(opened.folder / 'learner.json')!r}: malformed learner state "
                f"({type(err).__name__}: {err})"
            ) from err


def trainer_state(trainer: OffPolicyTrainer) -> dict[str, Any]:
    """The off-policy trainer's ``trainer.json`` (JSON-ready)."""
    assert trainer._logger is not None
    collector = trainer.collector.state()
    return {
        "format": STATE_FORMAT,
        "version": STATE_VERSION,
        "env_id": trainer._env_id(),
        "algo": trainer.learner.algo,
        "env_steps": trainer.env_steps,
        "updates": trainer.updates,
        "episodes": trainer.episodes,
        "reset_index": trainer.reset_index,
        "elapsed": trainer.elapsed,
        "demo_episodes": trainer.demo_episodes,
        "demo_transitions": trainer.demo_transitions,
        "update_origin": trainer._update_origin,
        "waited_for_data": trainer._waited_for_data,
        "action_rng": collector["action_rng"],
        "sample_rng": numpy_rng_state(trainer.sample_rng),
        "warm_action": collector["warm_action"],
        "warm_step": collector["warm_step"],
        **trainer.progress.state(),
        "logs": trainer._logger.state(),
    }


def restore_trainer(trainer: OffPolicyTrainer) -> None:
    """Load the latest checkpoint of ``trainer``'s run into it (learner, buffer, state)."""
    checkpoints = CheckpointFolder(trainer.checkpoint_dir, trainer.config.keep_checkpoints)
    # integrity first: the SHA-256s the learner JSON records of the weights, the buffer and
    # trainer.json (a version-2 state must have them all)
    opened = checkpoints.open_latest(trainer.learner, "trainer.json")
    folder = opened.folder
    state_path = folder / "trainer.json"
    state = check_trainer_state(safe_json.load(state_path), repr(str(state_path)))
    if state["version"] >= 2:
        checkpoints.require_attachments(opened, ATTACHMENTS)
    where = repr(str(folder))
    if state["env_steps"] != int(folder.name.removeprefix("step_")):
        raise ValueError(
            f"{str(state_path)!r}: env_steps {state['env_steps']} does not match its "
            f"checkpoint folder {folder.name!r}"
        )
    for key, ours in (("env_id", trainer._env_id()), ("algo", trainer.learner.algo)):
        theirs = state.get(key)
        if theirs is not None and ours is not None and theirs != ours:
            raise ValueError(
                f"checkpoint {where} is from {key} {theirs!r}, this run has {ours!r} "
                "(a checkpoint of another run?)"
            )
    checkpoints.load_learner(trainer.learner, opened)
    # the buffer must be this run's: the same shapes, capacity and episode length
    dims = trainer.dims
    expect: dict[str, int | str] = {
        "capacity": trainer.config.buffer_capacity,
        "obs_dim": dims.obs_dim,
        "action_dim": dims.action_dim,
        "goal_dim": dims.goal_dim,
        "max_episode_steps": trainer.max_episode_steps,
    }
    if state["version"] >= 2:  # buffers of version-2 checkpoints carry their origin
        expect["label"] = trainer._buffer_label()
    trainer.buffer = HerReplayBuffer.load(
        folder / "buffer.npz",
        compute_reward=trainer._compute_reward,
        compute_terminated=trainer._compute_terminated,
        expect=expect,
    )
    if state["env_steps"] > trainer.config.total_env_steps:
        raise ValueError(
            f"{str(state_path)!r}: env_steps {state['env_steps']} is past this run's "
            f"total_env_steps {trainer.config.total_env_steps}"
        )
    trainer.env_steps = state["env_steps"]
    trainer.updates = state["updates"]
    trainer.episodes = state["episodes"]
    trainer.reset_index = state["reset_index"]
    trainer.elapsed = state["elapsed"]
    trainer.demo_episodes = state["demo_episodes"]
    trainer.demo_transitions = state["demo_transitions"]
    trainer._update_origin = state["update_origin"]
    trainer._waited_for_data = state["waited_for_data"]
    set_numpy_rng_state(trainer.sample_rng, state["sample_rng"], "sample_rng")
    trainer.collector.load_state(state, repr(str(state_path)))
    trainer.progress.load_state(state)
    trainer._resume_logs = state["logs"]


def resume_config(run_dir: Path, total_env_steps: int | None) -> TrainerConfig:
    """The run's :class:`~safe_sac.trainer_config.TrainerConfig` for a resume, with the budget
    extended to ``total_env_steps`` when given."""
    config = read_run_config(run_dir)
    if total_env_steps is None:
        return config
    return dataclasses.replace(config, total_env_steps=int(total_env_steps))


def read_run_config(run_dir: Path) -> TrainerConfig:
    """The :class:`~safe_sac.trainer_config.TrainerConfig` a run folder's ``config.json``
    records (``ValueError`` naming the file for anything else)."""
    config_path = run_dir / "config.json"
    if not config_path.is_file():
        raise ValueError(f"{str(run_dir)!r} is not a run folder (no config.json)")
    where = repr(str(config_path))
    data = safe_json.field(safe_json.load(config_path), "trainer", where)
    try:
        return TrainerConfig.from_json(safe_json.obj(data, f"{where} field 'trainer'"))
    except (TypeError, OverflowError, ValueError) as err:
        raise ValueError(f"{where} field 'trainer': {err}") from err


def open_run(trainer: RunOwner) -> RunLogger:
    """Start (or, after :func:`restore_trainer`, continue) ``trainer``'s run folder: a new run
    writes ``config.json`` and refuses a folder that already holds one. Returns the run's
    logger."""
    logs = trainer._resume_logs
    resumed = logs is not None
    if not resumed and (trainer.run_dir / "config.json").exists():
        raise ValueError(
            f"{str(trainer.run_dir)!r} already holds a run (config.json): resume it with "
            "the trainer's resume or choose another run_dir / run_name"
        )
    trainer.run_dir.mkdir(parents=True, exist_ok=True)
    config_doc = {
        "trainer": trainer.config.to_json(),
        "algo": trainer.learner.algo,
        "learner": trainer.learner.state_dict()[1].get("config") if not resumed else None,
        "dims": dataclasses.asdict(trainer.dims),
    }
    if trainer.run_metadata:
        config_doc["app"] = trainer.run_metadata
    if not resumed:
        (trainer.run_dir / "config.json").write_text(json.dumps(config_doc, indent=1))
    logger = RunLogger(
        trainer.run_dir,
        tensorboard=trainer.config.tensorboard,
        resume_step=trainer.env_steps if resumed else None,
    )
    if logs is not None:
        logger.resume(logs)
    return logger

"""The run folder's metadata: one file, the trainer's ``config.json``.

The trainer writes ``config.json`` (the trainer config, the learner's tag and config, the env
dims); the app adds, under its ``"app"`` key, what that lacks: the env id, the CLI algorithm,
the preset, the vector-env size, the demonstrations, the env variant and the command. A resumed
run or an evaluation rebuilds everything from it. Run folders of earlier releases kept the app's
part in a second file, ``app.json`` (whose oldest form also repeated the learner config and the
trainer options); they are read the same way, the repeated fields ignored.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from safenav_core import safe_json

from safe_sac.onpolicy_trainer import OnPolicyTrainer
from safe_sac.runfolder import latest_checkpoint
from safe_sac.trainer import OffPolicyTrainer, TrainerConfig
from safenav_train.envs import check_reward, check_variant
from safenav_train.registry import ALGOS, AnyConfig, AnyLearner, learner_from_json, valid_env_ids

RUN_META = "app.json"
"""The app's file of run folders of earlier releases (read, never written)."""
FORMAT = "safenav-run"
LEGACY_FORMAT = "safenav-app-run"
"""The format tag of ``app.json`` files that repeated the learner config (still readable)."""
RUN_CONFIG = "config.json"
"""The trainer's file of a run folder (trainer config, learner tag and config)."""


@dataclass(frozen=True)
class RunMeta:
    """The app's part of a run folder."""

    env: str
    algo: str
    preset: str | None
    num_envs: int
    demonstrations: dict[str, Any] | None = None
    command: str | None = None
    variant: str | None = None
    """The env's variant (None: the paper's set-up; absent in run folders of earlier releases)."""
    reward: str | None = None
    """The Goal tasks' reward option (None: the env's default, sparse)."""


def attach_run_meta(trainer: OffPolicyTrainer | OnPolicyTrainer, meta: RunMeta) -> None:
    """Have ``trainer`` record ``meta`` in its run's ``config.json`` (under ``"app"``)."""
    trainer.run_metadata = json.loads(json.dumps({"format": FORMAT, **asdict(meta)}))


def is_run_folder(path: Path) -> bool:
    """Whether ``path`` holds an app's run (``config.json`` with an ``"app"`` record, or an
    earlier release's ``app.json``)."""
    return _app_record(path) is not None


def _app_record(run_dir: Path) -> tuple[Any, str] | None:
    """(the app's record, where it was read) or None if ``run_dir`` has none."""
    config_path = run_dir / RUN_CONFIG
    if config_path.is_file():
        where = repr(str(config_path))
        doc = safe_json.load(config_path)
        if isinstance(doc, dict) and "app" in doc:
            return doc["app"], f"{where} field 'app'"
    legacy = run_dir / RUN_META
    if legacy.is_file():
        return safe_json.load(legacy), repr(str(legacy))
    return None


def read_run_meta(run_dir: Path) -> RunMeta:
    """The app's record of a run folder, checked field by field: the env must be a registered
    SafeNav id (a run folder never picks what ``gym.make`` imports), the algo one of
    :data:`~safenav_train.registry.ALGOS`."""
    record = _app_record(run_dir)
    if record is None:
        raise ValueError(
            f"{str(run_dir)!r} is not a SafeNav run folder (no {RUN_CONFIG} with an 'app' "
            f"record, nor an earlier release's {RUN_META})"
        )
    doc, where = record
    if not isinstance(doc, dict) or doc.get("format") not in (FORMAT, LEGACY_FORMAT):
        raise ValueError(f"{where} is not a SafeNav run description")
    env_id = safe_json.field(doc, "env", where)
    if env_id not in valid_env_ids():
        raise ValueError(
            f"{where}: field 'env' is {safe_json.short(env_id)}, not a registered SafeNav env "
            f"id (valid: {', '.join(valid_env_ids())})"
        )
    algo = safe_json.field(doc, "algo", where)
    if algo not in ALGOS:
        raise ValueError(
            f"{where}: field 'algo' is {safe_json.short(algo)}; valid: {', '.join(ALGOS)}"
        )
    num_envs = safe_json.integer(
        safe_json.field(doc, "num_envs", where), f"{where} field 'num_envs'", lo=1, hi=4096
    )
    for key, kinds in (
        ("preset", (str,)),
        ("command", (str,)),
        ("demonstrations", (dict,)),
        ("variant", (str,)),
        ("reward", (str,)),
    ):
        value = doc.get(key)
        if value is not None and not isinstance(value, kinds):
            raise ValueError(f"{where}: field {key!r} is {safe_json.short(value)}")
    return RunMeta(
        env=env_id,
        algo=algo,
        preset=doc.get("preset"),
        num_envs=int(num_envs),
        demonstrations=doc.get("demonstrations"),
        command=doc.get("command"),
        variant=_variant(env_id, doc.get("variant"), where),
        reward=_reward(env_id, doc.get("reward"), where),
    )


def _reward(env_id: str, reward: str | None, where: str) -> str | None:
    try:
        return check_reward(env_id, reward)
    except ValueError as err:
        raise ValueError(f"{where}: field 'reward': {err}") from None


def _variant(env_id: str, variant: str | None, where: str) -> str | None:
    try:
        return check_variant(env_id, variant)
    except ValueError as err:
        raise ValueError(f"{where}: field 'variant': {err}") from None


def read_run_config(run_dir: Path) -> tuple[type[AnyLearner], AnyConfig, TrainerConfig]:
    """(learner class, learner config, trainer config) from the run's ``config.json``."""
    path = run_dir / RUN_CONFIG
    if not path.is_file():
        raise ValueError(
            f"{str(run_dir)!r} has no {RUN_CONFIG} (the trainer writes it when training starts)"
        )
    where = repr(str(path))
    doc = safe_json.obj(safe_json.load(path), where)
    cls, config = learner_from_json(
        safe_json.field(doc, "algo", where), safe_json.field(doc, "learner", where), where
    )
    trainer = safe_json.obj(safe_json.field(doc, "trainer", where), f"{where} field 'trainer'")
    try:
        return cls, config, TrainerConfig.from_json(trainer)
    except (TypeError, ValueError, OverflowError) as err:
        raise ValueError(f"{where}: field 'trainer': {err}") from err


def resolve_checkpoint(path: str | Path) -> tuple[Path | None, Path]:
    """(run folder or None, learner checkpoint stem) for a run folder, a ``step_*`` checkpoint
    folder or a learner stem (``.../learner`` or ``.../learner.json``). A run folder's
    ``latest.json`` may only point at one of its own checkpoints."""
    p = Path(path)
    if p.suffix in (".json", ".safetensors"):
        p = p.with_suffix("")
    if p.is_dir() and (p / "checkpoints" / "latest.json").is_file():
        return p, latest_checkpoint(p / "checkpoints") / "learner"
    if p.is_dir() and (p / "learner.json").is_file():
        stem = p / "learner"
    elif p.with_name(p.name + ".json").is_file():
        stem = p
    elif p.is_dir() and ((p / RUN_CONFIG).is_file() or (p / RUN_META).is_file()):
        raise ValueError(
            f"run folder {str(p)!r} has no checkpoint yet (no checkpoints/latest.json)"
        )
    elif not p.exists() and not p.with_name(p.name + ".json").exists():
        raise ValueError(f"{str(path)!r} does not exist (expected a run folder or a checkpoint)")
    else:
        raise ValueError(
            f"{str(path)!r} is not a run folder or a learner checkpoint "
            "(expected <run>/, <run>/checkpoints/step_*/ or .../learner[.json])"
        )
    run_dir = next(
        (
            q
            for q in stem.parents
            if q.name != "checkpoints" and (q / "checkpoints") in stem.parents
        ),
        None,
    )  # the folder whose checkpoints/ holds the stem, if it is an app's run
    return (run_dir if run_dir is not None and is_run_folder(run_dir) else None), stem

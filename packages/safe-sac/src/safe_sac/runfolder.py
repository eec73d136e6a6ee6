"""The run-folder boundary of the trainer: what a resume reads before it trusts a run folder.

:func:`latest_checkpoint` resolves ``checkpoints/latest.json`` to one of the run's own
``step_<10 digits>`` folders; :func:`check_trainer_state` checks every field of a
checkpoint's ``trainer.json`` by type and range. Both raise ``ValueError`` naming the file, the
field and the value (the JSON itself is read through :mod:`safenav_core.safe_json`).
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from safenav_core import safe_json

__all__ = [
    "STATE_FORMAT",
    "STATE_VERSION",
    "check_progress_state",
    "check_trainer_state",
    "latest_checkpoint",
]

STATE_FORMAT = "safe-sac-trainer-state"
STATE_VERSION = 2
"""2: the learner's JSON records the SHA-256 of ``buffer.npz`` and ``trainer.json``, and the
state names its env and algorithm (1: neither; still read)."""
_CHECKPOINT_NAME = re.compile(r"step_[0-9]{10}")
_MAX_COUNT = 10**15
"""Largest env step / update / episode count a trainer state may hold."""


def latest_checkpoint(checkpoint_dir: str | Path) -> Path:
    """The checkpoint folder ``checkpoints/latest.json`` points at, confined to
    ``checkpoint_dir``: the pointer must name a ``step_<10 digits>`` folder there (no path, no
    link out of it), whose step matches the pointer's ``env_steps``."""
    checkpoint_dir = Path(checkpoint_dir)
    latest = checkpoint_dir / "latest.json"
    where = repr(str(latest))
    if not latest.is_file():
        raise ValueError(f"{str(checkpoint_dir.parent)!r} has no checkpoint (no {where})")
    pointer = safe_json.load(latest)
    name = safe_json.field(pointer, "checkpoint", where)
    if not isinstance(name, str) or not _CHECKPOINT_NAME.fullmatch(name):
        raise ValueError(
            f"{where}: field 'checkpoint' must name a step_<10 digits> folder of the run, got "
            f"{safe_json.short(name)}"
        )
    steps = safe_json.integer(
        safe_json.field(pointer, "env_steps", where),
        f"{where} field 'env_steps'",
        lo=0,
        hi=_MAX_COUNT,
    )
    if steps != int(name.removeprefix("step_")):
        raise ValueError(f"{where}: env_steps {steps} does not match checkpoint {name!r}")
    folder = checkpoint_dir / name
    if not folder.is_dir():
        raise ValueError(f"latest checkpoint {str(folder)!r} is missing")
    if folder.resolve().parent != checkpoint_dir.resolve():
        raise ValueError(f"{where}: checkpoint {name!r} leads outside {str(checkpoint_dir)!r}")
    return folder


def _floats(value: Any, where: str) -> list[float]:
    if not isinstance(value, list):
        raise ValueError(f"{where} must be a list of numbers, got {safe_json.short(value)}")
    return [safe_json.number(v, where, allow_nan=True) for v in value]


def check_trainer_state(state: Any, where: str) -> dict[str, Any]:
    """A trainer state read from ``trainer.json``, every field checked by type and range."""
    if safe_json.field(state, "format", where) != STATE_FORMAT:
        raise ValueError(f"{where} is not a safe-sac trainer state")
    version = safe_json.field(state, "version", where)
    if version not in (1, STATE_VERSION) or isinstance(version, bool):
        raise ValueError(f"{where}: unsupported trainer state version {safe_json.short(version)}")
    out: dict[str, Any] = {"version": version}
    for key in ("env_steps", "updates", "episodes", "reset_index"):
        value = safe_json.field(state, key, where)
        out[key] = safe_json.integer(value, f"{where} field {key!r}", lo=0, hi=_MAX_COUNT)
    for key in ("demo_episodes", "demo_transitions", "warm_step"):  # absent in older states
        value = state.get(key, 0)
        out[key] = safe_json.integer(value, f"{where} field {key!r}", lo=0, hi=_MAX_COUNT)
    out["elapsed"] = safe_json.number(
        safe_json.field(state, "elapsed", where), f"{where} field 'elapsed'", lo=0.0
    )
    origin = safe_json.field(state, "update_origin", where)
    out["update_origin"] = (
        None
        if origin is None
        else safe_json.integer(origin, f"{where} field 'update_origin'", lo=0, hi=_MAX_COUNT)
    )
    waited = safe_json.field(state, "waited_for_data", where)
    if not isinstance(waited, bool):
        raise ValueError(f"{where} field 'waited_for_data' must be true or false, got {waited!r}")
    out["waited_for_data"] = waited
    for key in ("action_rng", "sample_rng"):
        out[key] = safe_json.obj(safe_json.field(state, key, where), f"{where} field {key!r}")
    warm = state.get("warm_action")
    if warm is not None:
        if not isinstance(warm, list) or not all(isinstance(r, list) for r in warm):
            raise ValueError(f"{where} field 'warm_action' must be a list of actions")
        warm = [_floats(r, f"{where} field 'warm_action'") for r in warm]
    out["warm_action"] = warm
    out.update(check_progress_state(state, where))
    return out


def check_progress_state(state: Any, where: str) -> dict[str, Any]:
    """The fields every training loop's state shares (the log windows, the last evaluation, the
    CSV logs' row counts, env id and algorithm), checked by type and range."""
    out: dict[str, Any] = {}
    window = safe_json.obj(safe_json.field(state, "window", where), f"{where} field 'window'")
    out["window"] = {str(k): _floats(v, f"{where} field 'window.{k}'") for k, v in window.items()}
    episodes = safe_json.field(state, "window_episodes", where)
    if not isinstance(episodes, list):
        raise ValueError(f"{where} field 'window_episodes' must be a list")
    out["window_episodes"] = [_floats(e, f"{where} field 'window_episodes'") for e in episodes]
    if any(len(e) != 5 for e in out["window_episodes"]):
        raise ValueError(f"{where} field 'window_episodes' must hold 5 numbers per episode")
    out["epoch_costs"] = _floats(
        safe_json.field(state, "epoch_costs", where), f"{where} field 'epoch_costs'"
    )
    last = safe_json.obj(safe_json.field(state, "last_eval", where), f"{where} field 'last_eval'")
    out["last_eval"] = {
        str(k): safe_json.number(v, f"{where} field 'last_eval.{k}'", allow_nan=True)
        for k, v in last.items()
    }
    logs = safe_json.obj(safe_json.field(state, "logs", where), f"{where} field 'logs'")
    for which in ("progress", "eval"):
        log = safe_json.obj(safe_json.field(logs, which, where), f"{where} field 'logs.{which}'")
        rows = safe_json.field(log, "rows", f"{where} field 'logs.{which}'")
        safe_json.integer(rows, f"{where} field 'logs.{which}.rows'", lo=0, hi=_MAX_COUNT)
        names = safe_json.field(log, "fieldnames", f"{where} field 'logs.{which}'")
        if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
            raise ValueError(f"{where} field 'logs.{which}.fieldnames' must be a list of names")
    out["logs"] = logs
    for key in ("env_id", "algo"):
        value = state.get(key)
        if value is not None and not isinstance(value, str):
            raise ValueError(
                f"{where} field {key!r} must be a string, got {safe_json.short(value)}"
            )
        out[key] = value
    return out

"""Checkpoint files without pickle: tensors in safetensors, everything else in JSON.

A checkpoint ``<stem>`` is two files, ``<stem>.safetensors`` and ``<stem>.json``. The JSON holds
a format tag, the kind of object saved, the SHA-256 of the tensor file and the caller's metadata
(config, counters, RNG states of numpy generators). Loading checks all of it and raises
``ValueError`` with a clear message for a missing, truncated, tampered or foreign file, or for
tensors whose names/shapes do not match the object they are loaded into.
``torch.load`` is never used: unpickling a file from the internet can run arbitrary code.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import torch
from safenav_core import safe_json
from safenav_core.config_json import LOAD_ERRORS as LOAD_ERRORS
from safenav_core.tagged_files import check_recorded_sha256, file_sha256, read_tagged_json
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file
from torch import Tensor, nn

from safe_sac.optim import AnyOptimizer

FORMAT = "safe-sac-checkpoint"
VERSION = 1


def _atomic_write_text(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def save_checkpoint(
    stem: str | Path,
    tensors: Mapping[str, Tensor],
    meta: Mapping[str, Any],
    *,
    kind: str,
    attachments: Sequence[str] = (),
) -> None:
    """Write ``stem.safetensors`` and ``stem.json`` (the JSON last, so its presence means complete).

    ``attachments``: names of files already written next to ``stem`` (a replay buffer, a
    trainer state) whose SHA-256 the JSON records too, so that they load only with it."""
    stem = Path(stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    tensor_path = stem.with_name(stem.name + ".safetensors")
    contiguous = {k: v.detach().contiguous().cpu() for k, v in tensors.items()}
    save_file(contiguous, str(tensor_path))
    doc = {
        "format": FORMAT,
        "version": VERSION,
        "kind": kind,
        "sha256": file_sha256(tensor_path),
        "shapes": {k: list(v.shape) for k, v in contiguous.items()},
        "meta": dict(meta),
    }
    if attachments:
        doc["attachments"] = {name: file_sha256(stem.parent / name) for name in attachments}
    _atomic_write_text(
        stem.with_name(stem.name + ".json"), json.dumps(doc, indent=1, sort_keys=True)
    )


def recorded_attachments(stem: str | Path) -> list[str]:
    """The names of the files whose SHA-256 a checkpoint's JSON records (none if it is not
    readable: :func:`load_checkpoint` then says why)."""
    stem = Path(stem)
    try:
        doc = safe_json.load(stem.with_name(stem.name + ".json"))
    except ValueError:
        return []
    recorded = doc.get("attachments") if isinstance(doc, dict) else None
    return sorted(k for k in recorded if isinstance(k, str)) if isinstance(recorded, dict) else []


def load_checkpoint(
    stem: str | Path, *, kind: str, attachments: Sequence[str] = ()
) -> tuple[dict[str, Tensor], dict[str, Any]]:
    """Read a checkpoint written by :func:`save_checkpoint`; returns (tensors, meta).

    ``attachments``: files next to ``stem`` whose SHA-256 the JSON must record and that must
    match it (a learner exported alone has none it needs)."""
    stem = Path(stem)
    doc, json_path, tensor_path = read_tagged_json(
        stem, what="safe-sac checkpoint", fmt=FORMAT, version=VERSION
    )
    if doc.get("kind") != kind:
        raise ValueError(
            f"{str(json_path)!r} holds a {doc.get('kind')!r} checkpoint, expected {kind!r}"
        )
    recorded = doc.get("attachments", {})
    if not isinstance(recorded, dict) or not all(
        isinstance(k, str) and "/" not in k and k not in ("", ".", "..") for k in recorded
    ):
        raise ValueError(f"{str(json_path)!r}: 'attachments' must map file names to SHA-256s")
    missing = sorted(set(attachments) - set(recorded))
    if missing:
        raise ValueError(f"{str(json_path)!r} records no SHA-256 for {missing} (older or foreign?)")
    for name in attachments:
        path = stem.parent / name
        if not path.is_file() or file_sha256(path) != recorded[name]:
            raise ValueError(
                f"{str(path)!r} does not match the SHA-256 recorded in {json_path.name} "
                "(tampered with, truncated, or from another checkpoint)"
            )
    check_recorded_sha256(doc, json_path, tensor_path, what="checkpoint")
    try:
        tensors = load_file(str(tensor_path))
    except (SafetensorError, OSError, ValueError) as err:
        raise ValueError(f"{str(tensor_path)!r} is not a readable safetensors file: {err}") from err
    shapes = doc.get("shapes", {})
    actual = {k: list(v.shape) for k, v in tensors.items()}
    if shapes != actual:
        raise ValueError(
            f"{str(tensor_path)!r}: tensor names/shapes differ from the field 'shapes' of "
            f"{json_path.name}"
        )
    for name, tensor in tensors.items():
        if tensor.is_floating_point() and not bool(torch.isfinite(tensor).all()):
            raise ValueError(f"{str(tensor_path)!r}: tensor {name!r} holds NaN or inf")
    meta = doc.get("meta")
    if not isinstance(meta, dict):
        raise ValueError(f"{str(json_path)!r}: 'meta' must be a JSON object")
    return tensors, meta


# ----------------------------------------------------------------- modules and optimizers
def module_tensors(module: nn.Module, prefix: str) -> dict[str, Tensor]:
    """The module's parameters and buffers as ``prefix + name`` → tensor."""
    return {f"{prefix}{k}": v.detach().clone() for k, v in module.state_dict().items()}


def load_module_tensors(module: nn.Module, tensors: Mapping[str, Tensor], prefix: str) -> None:
    """Copy ``prefix + name`` tensors into a module, checking that names and shapes match exactly."""
    own = module.state_dict()
    given = {k[len(prefix) :]: v for k, v in tensors.items() if k.startswith(prefix)}
    missing = sorted(set(own) - set(given))
    unexpected = sorted(set(given) - set(own))
    if missing or unexpected:
        raise ValueError(
            f"checkpoint does not fit {prefix.rstrip('.')!r}: missing {missing}, unexpected {unexpected}"
        )
    for name, value in own.items():
        if tuple(given[name].shape) != tuple(value.shape):
            raise ValueError(
                f"checkpoint tensor {prefix}{name} has shape {tuple(given[name].shape)}, the model "
                f"expects {tuple(value.shape)} (different network sizes or env dimensions?)"
            )
        if given[name].dtype != value.dtype:
            raise ValueError(
                f"checkpoint tensor {prefix}{name} has dtype {given[name].dtype}, expected {value.dtype}"
            )
    module.load_state_dict({k: given[k] for k in own}, strict=True)


def optimizer_tensors(
    optimizer: AnyOptimizer, prefix: str
) -> tuple[dict[str, Tensor], list[dict[str, Any]]]:
    """An optimizer's state as tensors (``prefix + '<param index>.<key>'``) plus JSON param groups."""
    sd = optimizer.state_dict()
    tensors: dict[str, Tensor] = {}
    for index, state in sd["state"].items():
        for key, value in state.items():
            tensors[f"{prefix}{index}.{key}"] = torch.as_tensor(value).detach().clone()
    groups = []
    for g in sd["param_groups"]:
        groups.append({k: (list(v) if isinstance(v, tuple) else v) for k, v in g.items()})
    return tensors, groups


def load_optimizer_tensors(
    optimizer: AnyOptimizer,
    tensors: Mapping[str, Tensor],
    groups: list[dict[str, Any]],
    prefix: str,
) -> None:
    """Restore :func:`optimizer_tensors` output, checking the state shapes against the params."""
    own = optimizer.state_dict()
    if not isinstance(groups, list) or len(groups) != len(own["param_groups"]):
        raise ValueError(
            f"checkpoint optimizer {prefix.rstrip('.')!r} has a different number of param groups"
        )
    params = [p for g in optimizer.param_groups for p in g["params"]]
    state: dict[int, dict[str, Tensor]] = {}
    for key, value in tensors.items():
        if not key.startswith(prefix):
            continue
        index_str, _, name = key[len(prefix) :].partition(".")
        if not index_str.isdigit() or int(index_str) >= len(params):
            raise ValueError(f"checkpoint optimizer entry {key!r} does not fit the optimizer")
        index = int(index_str)
        if name in ("exp_avg", "exp_avg_sq") and tuple(value.shape) != tuple(params[index].shape):
            raise ValueError(
                f"checkpoint optimizer entry {key!r} has shape {tuple(value.shape)}, "
                f"the parameter has {tuple(params[index].shape)}"
            )
        state.setdefault(index, {})[name] = value.clone()
    new_groups = []
    for mine, theirs in zip(own["param_groups"], groups, strict=True):
        if list(mine["params"]) != list(theirs.get("params", [])):
            raise ValueError(
                f"checkpoint optimizer {prefix.rstrip('.')!r} has different parameters"
            )
        merged = dict(mine)
        for k, v in theirs.items():
            if k != "params":
                _check_group_value(prefix, k, mine.get(k, _MISSING), v)
            merged[k] = tuple(v) if isinstance(mine.get(k), tuple) else v
        new_groups.append(merged)
    optimizer.load_state_dict({"state": state, "param_groups": new_groups})


_MISSING = object()


def _check_group_value(prefix: str, key: str, mine: Any, theirs: Any) -> None:
    """A saved optimizer hyperparameter must have the kind of value the optimizer has (a
    finite number for a number, a bool for a bool, numbers of the same count for a tuple)."""
    where = f"checkpoint optimizer {prefix.rstrip('.')!r} param group entry {key!r}"

    def number(v: Any) -> bool:
        return not isinstance(v, bool) and isinstance(v, int | float) and math.isfinite(v)

    if mine is _MISSING:
        raise ValueError(f"{where} is unknown to the optimizer")
    if isinstance(mine, bool) or mine is None:
        ok = type(theirs) is type(mine)
    elif isinstance(mine, int | float):
        ok = number(theirs)
    elif isinstance(mine, tuple | list):
        ok = isinstance(theirs, list | tuple) and len(theirs) == len(mine)
        ok = ok and all(number(v) for v in theirs)
    else:
        ok = type(theirs) is type(mine)
    if not ok:
        raise ValueError(f"{where} must be like {mine!r}, got {str(theirs)[:40]!r}")


# ----------------------------------------------------------------- RNG states
def generator_state_tensor(generator: torch.Generator) -> Tensor:
    """A torch generator's state (a uint8 tensor), stored in safetensors."""
    return generator.get_state().clone()


def set_generator_state(generator: torch.Generator, state: Tensor, name: str) -> None:
    if state.dtype != torch.uint8 or state.dim() != 1:
        raise ValueError(
            f"checkpoint RNG state {name!r} must be a 1-D uint8 tensor, got {state.dtype} {tuple(state.shape)}"
        )
    try:
        generator.set_state(state.clone())
    except RuntimeError as err:
        raise ValueError(
            f"checkpoint RNG state {name!r} is not a valid torch generator state: {err}"
        ) from err


def numpy_rng_state(rng: Any) -> dict[str, Any]:
    """JSON-able state of a ``numpy.random.Generator`` (its bit generator's state dict of ints)."""
    state: dict[str, Any] = json.loads(json.dumps(rng.bit_generator.state))
    return state


def set_numpy_rng_state(rng: Any, state: Mapping[str, Any], name: str) -> None:
    try:
        rng.bit_generator.state = dict(state)
    except (TypeError, ValueError, KeyError, OverflowError, AttributeError) as err:
        raise ValueError(
            f"checkpoint RNG state {name!r} does not fit {type(rng.bit_generator).__name__}: {err}"
        ) from err

"""What every learner does the same way at its boundaries: check its config, turn numpy
observations into the actor's input, write and read the checkpoint state of its modules,
optimizers and noise stream, and save / load itself (safetensors + JSON, never pickle).

SAC, SAC-Lag, SPEIS, TD3 and Lyapunov-TD3 call these functions instead of keeping copies, and
act through :class:`PolicyActing`.
"""

from __future__ import annotations

import dataclasses
from abc import ABC, abstractmethod
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Self, TypeVar

import numpy as np
import torch
from torch import Tensor, nn

from safe_sac.checkpoint import (
    LOAD_ERRORS,
    generator_state_tensor,
    load_checkpoint,
    load_module_tensors,
    load_optimizer_tensors,
    module_tensors,
    optimizer_tensors,
    save_checkpoint,
    set_generator_state,
)
from safe_sac.learner import EnvDims
from safe_sac.optim import AnyOptimizer

__all__ = [
    "LearnerFiles",
    "PolicyActing",
    "check_learner_meta",
    "checked_config",
    "learner_meta",
    "load_learner",
    "load_parts",
    "policy_inputs",
    "save_learner",
    "save_parts",
]

C = TypeVar("C")
L = TypeVar("L")


def checked_config(cls: type[Any], config: C | None) -> C:
    """``config``, or ``cls.config_class()`` when None; ``ValueError`` unless it is an instance of
    ``cls.config_class`` (a learner's constructor check)."""
    wanted: type[C] = cls.config_class
    out = wanted() if config is None else config
    if not isinstance(out, wanted):
        raise ValueError(f"{cls.__name__} needs a {wanted.__name__}, got {type(out).__name__}")
    return out


def _as_np(a: Any, name: str, width: int) -> np.ndarray:
    arr = np.asarray(a, dtype=np.float32)
    if arr.ndim == 1:
        arr = arr[None]
    if arr.ndim != 2 or arr.shape[1] != width:
        raise ValueError(f"{name} must have shape (n, {width}), got {np.shape(a)}")
    return arr


def policy_inputs(dims: EnvDims, device: torch.device, obs: Any, goal: Any) -> Tensor:
    """The actor's input ``[obs, goal]`` ``(n, obs_dim + goal_dim)`` from one row or n rows of
    each; ``ValueError`` naming the wrong shape (shared by every learner's ``act``)."""
    o = _as_np(obs, "obs", dims.obs_dim)
    g = (
        _as_np(goal, "goal", dims.goal_dim)
        if dims.goal_dim
        else np.zeros((o.shape[0], 0), np.float32)
    )
    if g.shape[0] != o.shape[0]:
        raise ValueError(
            f"obs and goal must have the same leading size, got {o.shape[0]} and {g.shape[0]}"
        )
    return torch.as_tensor(np.concatenate((o, g), axis=1), device=device)


class PolicyActing(ABC):
    """The :class:`~safe_sac.learner.Learner` protocol's ``act`` for a torch actor: numpy (obs,
    goal) to the actor's input (:meth:`act_inputs`), :meth:`action` on it, back to numpy.

    A subclass sets ``dims`` and ``device`` and writes :meth:`action`; one that feeds the actor
    something else than ``[obs, goal]`` overrides :meth:`act_inputs`."""

    dims: EnvDims
    device: torch.device

    def act_inputs(self, obs: Any, goal: Any) -> Tensor:
        """The actor's input for one row or n rows of obs and goal (:func:`policy_inputs`)."""
        return policy_inputs(self.dims, self.device, obs, goal)

    @abstractmethod
    def action(self, x: Tensor, deterministic: bool, noise: np.ndarray | None) -> Tensor:
        """Actions (n, action_dim) in [-1, 1] for the actor's input ``x`` (n, input_dim);
        ``noise`` as in :meth:`act`."""

    @torch.inference_mode()
    def act(
        self,
        obs: np.ndarray,
        goal: np.ndarray,
        deterministic: bool = False,
        noise: np.ndarray | None = None,
    ) -> np.ndarray:
        """Actions (n, action_dim) in [-1, 1] for obs (n, obs_dim) and goal (n, goal_dim); the
        standard normal exploration ``noise`` (n, action_dim), if given, replaces the
        learner's own draw."""
        out: np.ndarray = (
            self.action(self.act_inputs(obs, goal), deterministic, noise).cpu().numpy()
        )
        return out


def load_learner(cls: type[L], path: str | Path) -> L:
    """Rebuild a learner of class ``cls`` (with ``algo``, ``config_class`` and
    ``load_state_dict``) from ``save`` output, checking the checkpoint's dims, config, seed and
    state; every failure is a ``ValueError`` naming the JSON file (shared by every learner's
    ``load``)."""
    algo = cls.algo  # type: ignore[attr-defined]
    tensors, meta = load_checkpoint(path, kind=f"learner/{algo}")
    where = repr(str(Path(path).with_name(Path(path).name + ".json")))
    try:
        dims = EnvDims(**meta["dims"])
        config = cls.config_class.from_json(meta["config"])  # type: ignore[attr-defined]
    except LOAD_ERRORS as err:
        raise ValueError(f"checkpoint {where} has malformed dims/config: {err}") from err
    for name, value in (*dataclasses.asdict(dims).items(), ("seed", meta.get("seed", 0))):
        if type(value) is not int or not 0 <= value < 2**63:
            raise ValueError(
                f"checkpoint {where}: {name} must be an integer >= 0, got {value!r:.40}"
            )
    try:
        learner = cls(dims, config, seed=meta.get("seed", 0))  # type: ignore[call-arg]
    except (*LOAD_ERRORS, ValueError, RuntimeError, MemoryError) as err:  # e.g. huge nets
        raise ValueError(
            f"checkpoint {where}: cannot build the learner its config describes "
            f"({type(err).__name__}: {str(err)[:200]})"
        ) from err
    try:
        learner.load_state_dict(tensors, meta)  # type: ignore[attr-defined]
    except (*LOAD_ERRORS, ValueError) as err:
        raise ValueError(
            f"checkpoint {where}: malformed learner state ({type(err).__name__}: {err})"
        ) from err
    return learner


def save_parts(
    *,
    modules: Mapping[str, nn.Module],
    optimizers: Mapping[str, AnyOptimizer],
    generator: torch.Generator,
    scalars: Mapping[str, Tensor] | None = None,
) -> tuple[dict[str, Tensor], dict[str, Any]]:
    """(tensors, param groups) of a learner's parts: ``<module>.<param>`` per module, the
    ``scalars`` under their own names, ``rng.policy`` (the noise stream) and
    ``optim.<name>.*`` per optimizer; the param groups (JSON) go into the meta's
    ``param_groups``."""
    tensors: dict[str, Tensor] = {}
    for name, module in modules.items():
        tensors.update(module_tensors(module, f"{name}."))
    for name, value in (scalars or {}).items():
        tensors[name] = value.detach().clone()
    tensors["rng.policy"] = generator_state_tensor(generator)
    groups: dict[str, Any] = {}
    for name, opt in optimizers.items():
        t, g = optimizer_tensors(opt, f"optim.{name}.")
        tensors.update(t)
        groups[name] = g
    return tensors, groups


def load_parts(
    tensors: Mapping[str, Tensor],
    groups: Mapping[str, Any],
    *,
    modules: Mapping[str, nn.Module],
    optimizers: Mapping[str, AnyOptimizer],
    generator: torch.Generator,
    scalars: Mapping[str, Tensor] | None = None,
) -> None:
    """Restore :func:`save_parts` output in place; ``ValueError`` naming a missing or misshapen
    entry."""
    for name, module in modules.items():
        load_module_tensors(module, tensors, f"{name}.")
    for name, target in (scalars or {}).items():
        if name not in tensors or tuple(tensors[name].shape) != ():
            raise ValueError(f"checkpoint has no scalar {name!r} entry")
        with torch.no_grad():
            target.copy_(tensors[name])
    if "rng.policy" not in tensors:
        raise ValueError("checkpoint has no 'rng.policy' entry")
    set_generator_state(generator, tensors["rng.policy"], "rng.policy")
    for name, opt in optimizers.items():
        load_optimizer_tensors(opt, tensors, groups.get(name, []), f"optim.{name}.")


def learner_meta(learner: Any, groups: Mapping[str, Any]) -> dict[str, Any]:
    """The JSON meta every learner checkpoint starts with: algo, config, dims, seed, updates and
    the optimizers' param groups."""
    return {
        "algo": learner.algo,
        "config": learner.config.to_json(),
        "dims": dataclasses.asdict(learner.dims),
        "seed": learner.seed,
        "updates": learner.updates,
        "param_groups": dict(groups),
    }


def check_learner_meta(learner: Any, meta: Mapping[str, Any]) -> None:
    """``ValueError`` unless a checkpoint's meta is for this learner's algo and env dims."""
    if meta.get("algo") != learner.algo:
        raise ValueError(
            f"checkpoint is for algo {meta.get('algo')!r}, this learner is {learner.algo!r}"
        )
    dims = meta.get("dims")
    if dims != dataclasses.asdict(learner.dims):
        raise ValueError(
            f"checkpoint was made for env dims {dims}, this learner has "
            f"{dataclasses.asdict(learner.dims)}"
        )


def save_learner(learner: Any, path: str | Path) -> None:
    """Write ``path.safetensors`` + ``path.json`` from ``learner.state_dict()`` (kind
    ``learner/<algo>``)."""
    tensors, meta = learner.state_dict()
    save_checkpoint(path, tensors, meta, kind=f"learner/{learner.algo}")


class LearnerFiles:
    """The :class:`~safe_sac.learner.Learner` protocol's ``save`` / ``load`` for a learner with
    ``state_dict`` / ``load_state_dict`` (:func:`save_learner`, :func:`load_learner`)."""

    def save(self, path: str | Path) -> None:
        """Write ``path.safetensors`` + ``path.json`` (weights, optimizers, RNG, config)."""
        save_learner(self, path)

    @classmethod
    def load(cls, path: str | Path) -> Self:
        """Rebuild a learner from :meth:`save` output (dims, config and seed from the JSON),
        checked as :func:`load_learner` checks."""
        return load_learner(cls, path)

"""``SubgoalTrainer``: the subgoal policy, its Adam optimizer and its checkpoints.

Checkpoints are safetensors (tensors) + JSON (config and counters): loading one never runs code.
"""

from __future__ import annotations

import json
import math
import os
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import torch
from safenav_core.tagged_files import read_tagged_json
from safetensors.torch import load_file, save_file

from subgoals.config import SubgoalConfig
from subgoals.loss import SubgoalLoss, ValueFunction, compute_subgoal_loss
from subgoals.policy import LaplaceSubgoalPolicy

CHECKPOINT_FORMAT = "subgoals.SubgoalTrainer"
CHECKPOINT_VERSION = 1
CHECKPOINT_STEM = "subgoal_trainer"
TENSORS_FILE = f"{CHECKPOINT_STEM}.safetensors"
METADATA_FILE = f"{CHECKPOINT_STEM}.json"


class SubgoalTrainer:
    """Owns π^H, its Adam optimizer and the generator of its random draws.

    ``update(value_fn, state, goal, candidates)`` is one step of Algorithm 1, line "Update π^H"
    (SPEIS) — the value function is passed in on each call, so the caller keeps full control of
    it (target networks, ensemble min, ...).
    """

    def __init__(
        self,
        policy: LaplaceSubgoalPolicy,
        config: SubgoalConfig,
        *,
        seed: int = 0,
        optimizer_class: Callable[..., Any] = torch.optim.Adam,
    ) -> None:
        """``optimizer_class(params, lr=, betas=, eps=)`` builds the Adam optimizer: torch's by
        default; SPEIS passes ``safe_sac.optim.Adam`` (the same arithmetic without importing
        ``torch._dynamo``). It needs ``zero_grad``, ``step``, ``state_dict`` and
        ``load_state_dict`` in torch's layout."""
        if not isinstance(policy, LaplaceSubgoalPolicy):
            raise TypeError(f"policy must be a LaplaceSubgoalPolicy, got {type(policy).__name__}")
        mismatched = [
            (name, getattr(policy, name), getattr(config, name))
            for name in ("hidden_sizes", "log_scale_min", "log_scale_max", "components")
            if getattr(policy, name) != getattr(config, name)
        ]
        if mismatched:
            details = ", ".join(f"{n}: policy {p!r} vs config {c!r}" for n, p, c in mismatched)
            raise ValueError(f"policy does not match config ({details})")
        self.policy = policy
        self.config = config
        self.optimizer = optimizer_class(
            policy.parameters(),
            lr=config.learning_rate,
            betas=config.adam_betas,
            eps=config.adam_eps,
        )
        self.seed = int(seed)
        self.generator = torch.Generator(device=self.device).manual_seed(self.seed)
        self.num_updates = 0

    @classmethod
    def create(
        cls,
        state_dim: int,
        config: SubgoalConfig | None = None,
        *,
        seed: int = 0,
        device: torch.device | str = "cpu",
        optimizer_class: Callable[..., Any] = torch.optim.Adam,
    ) -> SubgoalTrainer:
        """A fresh policy of ``config``'s sizes (initialised from ``seed``) and its trainer."""
        config = SubgoalConfig() if config is None else config
        policy = LaplaceSubgoalPolicy.from_config(state_dim, config, seed=seed).to(device)
        return cls(policy, config, seed=seed, optimizer_class=optimizer_class)

    @property
    def device(self) -> torch.device:
        return next(self.policy.parameters()).device

    # ------------------------------------------------------------------ update
    def update(
        self,
        value_fn: ValueFunction,
        state: torch.Tensor,
        goal: torch.Tensor,
        candidates: torch.Tensor,
    ) -> dict[str, float]:
        """One Adam step on :func:`~subgoals.compute_subgoal_loss`; returns ``subgoal/...``
        metrics. Raises ``ValueError`` (and takes no step) on bad input or a non-finite loss."""
        self.policy.train()
        result: SubgoalLoss = compute_subgoal_loss(
            self.policy, value_fn, state, goal, candidates, self.config, self.generator
        )
        self.optimizer.zero_grad(set_to_none=True)
        result.loss.backward()  # type: ignore[no-untyped-call]
        max_norm = math.inf if self.config.max_grad_norm is None else self.config.max_grad_norm
        grad_norm = torch.nn.utils.clip_grad_norm_(self.policy.parameters(), max_norm)
        metrics = result.metrics(extra={"grad_norm": grad_norm})
        loss_value, grad_value = metrics["subgoal/loss"], metrics["subgoal/grad_norm"]
        if not (math.isfinite(loss_value) and math.isfinite(grad_value)):
            self.optimizer.zero_grad(set_to_none=True)
            raise ValueError(
                f"non-finite subgoal loss or gradient (loss={loss_value}, "
                f"grad_norm={grad_value}); no step taken"
            )
        self.optimizer.step()
        self.num_updates += 1
        metrics["subgoal/num_updates"] = float(self.num_updates)
        return metrics

    # ------------------------------------------------------------------ state
    def state_dict(self) -> dict[str, torch.Tensor]:
        """Every tensor of the trainer, flat and on the CPU, ready for ``safetensors``:
        ``policy.<param>``, ``optimizer.<index>.<key>`` and ``generator_state``."""
        tensors = {
            f"policy.{name}": value.detach().cpu().contiguous()
            for name, value in self.policy.state_dict().items()
        }
        for index, param_state in self.optimizer.state_dict()["state"].items():
            for key, value in param_state.items():
                if not isinstance(value, torch.Tensor):
                    value = torch.tensor(value)
                tensors[f"optimizer.{index}.{key}"] = value.detach().cpu().contiguous()
        tensors["generator_state"] = self.generator.get_state().cpu().contiguous()
        return tensors

    def load_state_dict(self, tensors: dict[str, torch.Tensor]) -> None:
        """Inverse of :meth:`state_dict` (``ValueError`` on missing, extra or mis-shaped keys)."""
        policy_state = {
            k[len("policy.") :]: v for k, v in tensors.items() if k.startswith("policy.")
        }
        expected = self.policy.state_dict()
        missing = sorted(set(expected) - set(policy_state))
        extra = sorted(set(policy_state) - set(expected))
        if missing or extra:
            raise ValueError(f"policy tensors do not match: missing {missing}, unexpected {extra}")
        for name, value in policy_state.items():
            if value.shape != expected[name].shape:
                raise ValueError(
                    f"policy.{name} has shape {tuple(value.shape)}, "
                    f"expected {tuple(expected[name].shape)}"
                )
        optimizer_state: dict[int, dict[str, torch.Tensor]] = {}
        for key, value in tensors.items():
            if key.startswith("optimizer."):
                _, index, name = key.split(".", 2)
                optimizer_state.setdefault(int(index), {})[name] = value
        known = {"policy.", "optimizer."}
        unexpected = sorted(
            k for k in tensors if k != "generator_state" and not any(k.startswith(p) for p in known)
        )
        if unexpected:
            raise ValueError(f"unexpected tensors in trainer state: {unexpected}")
        n_params = len(list(self.policy.parameters()))
        bad_index = sorted(i for i in optimizer_state if not 0 <= i < n_params)
        if bad_index:
            raise ValueError(f"optimizer state for unknown parameter indices {bad_index}")
        self.policy.load_state_dict(policy_state)
        sd = self.optimizer.state_dict()
        sd["state"] = optimizer_state
        self.optimizer.load_state_dict(sd)
        if "generator_state" in tensors:
            state = tensors["generator_state"].to(torch.uint8)
            if state.shape != self.generator.get_state().shape:
                # CPU (Mersenne twister) and CUDA (Philox) generators have different states: a
                # checkpoint moved across device types cannot continue the same random stream.
                warnings.warn(
                    f"generator state of shape {tuple(state.shape)} does not fit a generator on "
                    f"{self.device}; re-seeding it with seed {self.seed} instead",
                    RuntimeWarning,
                    stacklevel=2,
                )
                self.generator.manual_seed(self.seed)
            else:
                self.generator.set_state(state)

    def metadata(self) -> dict[str, Any]:
        """JSON-ready description of the trainer (everything that is not a tensor)."""
        return {
            "format": CHECKPOINT_FORMAT,
            "version": CHECKPOINT_VERSION,
            "state_dim": self.policy.state_dim,
            "seed": self.seed,
            "num_updates": self.num_updates,
            "config": self.config.to_dict(),
        }

    def save(self, directory: str | os.PathLike[str]) -> Path:
        """Write ``subgoal_trainer.safetensors`` and ``subgoal_trainer.json`` into ``directory``
        (created if needed); returns the directory."""
        path = Path(directory)
        path.mkdir(parents=True, exist_ok=True)
        save_file(
            self.state_dict(), str(path / TENSORS_FILE), metadata={"format": CHECKPOINT_FORMAT}
        )
        (path / METADATA_FILE).write_text(json.dumps(self.metadata(), indent=2) + "\n")
        return path

    @classmethod
    def load(
        cls, directory: str | os.PathLike[str], *, device: torch.device | str = "cpu"
    ) -> SubgoalTrainer:
        """Rebuild a trainer saved by :meth:`save`: same weights, optimizer moments, generator
        state, counters and config. Reads only safetensors and JSON (no pickle)."""
        path = Path(directory)
        for name in (METADATA_FILE, TENSORS_FILE):
            if not (path / name).is_file():
                raise FileNotFoundError(
                    f"{path / name} does not exist (not a SubgoalTrainer checkpoint?)"
                )
        meta, _, _ = read_tagged_json(
            path / CHECKPOINT_STEM,
            what=f"{CHECKPOINT_FORMAT} checkpoint",
            fmt=CHECKPOINT_FORMAT,
            version=CHECKPOINT_VERSION,
        )
        for key in ("state_dim", "seed", "num_updates", "config"):
            if key not in meta:
                raise ValueError(f"{path / METADATA_FILE} lacks the field {key!r}")
        if isinstance(meta["seed"], bool) or not isinstance(meta["seed"], int):
            raise ValueError(f"seed must be an int, got {meta['seed']!r}")
        if not isinstance(meta["config"], dict):
            raise ValueError(f"config must be a JSON object, got {meta['config']!r}")
        config = SubgoalConfig.from_dict(meta["config"])
        trainer = cls.create(meta["state_dim"], config, seed=meta["seed"], device=device)
        trainer.load_state_dict(load_file(str(path / TENSORS_FILE)))
        num_updates = meta["num_updates"]
        if isinstance(num_updates, bool) or not isinstance(num_updates, int) or num_updates < 0:
            raise ValueError(f"num_updates must be an int >= 0, got {num_updates!r}")
        trainer.num_updates = num_updates
        return trainer

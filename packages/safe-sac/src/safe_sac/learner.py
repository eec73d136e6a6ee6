"""The seam between the off-policy trainer and any learner (SAC, SAC-Lag, SPEIS, SAC-NCMP, ...).

The trainer owns the envs, the replay buffer, all RNG streams, logging and checkpoints; a learner
owns its networks and optimizers. Per env step the trainer calls :meth:`Learner.on_env_steps`,
then, after ``learning_starts``, :meth:`Learner.update` at the configured update-to-data ratio
with a :class:`TrainBatch` sampled for it; after each epoch it calls :meth:`Learner.on_epoch_end`
with the measured mean episode cost. A learner that needs more than the HER batch (SPEIS' subgoal
candidates) declares it in :class:`BatchRequest` and finds the extra samples in the batch.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, Self, runtime_checkable

import numpy as np
import torch
from torch import Tensor

from goal_her import Batch


@dataclass(frozen=True)
class EnvDims:
    """Sizes a learner is built for: observation (state), goal (0 = no goal) and action."""

    obs_dim: int
    goal_dim: int
    action_dim: int

    def __post_init__(self) -> None:
        for name in ("obs_dim", "action_dim"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)!r}")
        if int(self.goal_dim) < 0:
            raise ValueError(f"goal_dim must be >= 0, got {self.goal_dim!r}")

    @property
    def input_dim(self) -> int:
        """Width of the policy/critic input x = s ‖ g."""
        return self.obs_dim + self.goal_dim


@dataclass(frozen=True)
class BatchRequest:
    """What a learner wants per update: ``batch_size`` HER transitions and ``state_samples``
    extra stored states (``buffer.sample_states``, e.g. SPEIS' subgoal candidates; 0 = none).
    With ``n_step`` > 1 the transitions are n-step returns summed with discount ``gamma``
    (``TrainBatch.discount`` then holds each sample's γ^m)."""

    batch_size: int
    state_samples: int = 0
    n_step: int = 1
    gamma: float | None = None

    def __post_init__(self) -> None:
        if int(self.batch_size) < 1:
            raise ValueError(f"batch_size must be >= 1, got {self.batch_size!r}")
        if int(self.state_samples) < 0:
            raise ValueError(f"state_samples must be >= 0, got {self.state_samples!r}")
        if int(self.n_step) < 1:
            raise ValueError(f"n_step must be >= 1, got {self.n_step!r}")
        if self.n_step > 1 and not (self.gamma is not None and 0.0 < self.gamma <= 1.0):
            raise ValueError(f"gamma must be in (0, 1] for n_step > 1, got {self.gamma!r}")


@dataclass(frozen=True)
class TrainBatch:
    """One update's data as float32 tensors on the learner's device (terminated/truncated as
    0/1 floats). ``state_samples`` is ``(BatchRequest.state_samples, goal_dim)`` or None."""

    obs: Tensor
    action: Tensor
    reward: Tensor
    cost: Tensor
    next_obs: Tensor
    goal: Tensor
    terminated: Tensor
    truncated: Tensor
    state_samples: Tensor | None = None
    discount: Tensor | None = None
    """(B,) γ^m of each sample's m-step return (``BatchRequest.n_step`` > 1); None: one step."""

    @classmethod
    def from_numpy(
        cls,
        batch: Batch,
        state_samples: np.ndarray | None = None,
        device: torch.device | str = "cpu",
    ) -> TrainBatch:
        """Wrap a goal-her :class:`~goal_her.Batch` (zero-copy on CPU)."""

        def t(a: np.ndarray) -> Tensor:
            return torch.as_tensor(np.ascontiguousarray(a, dtype=np.float32), device=device)

        return cls(
            obs=t(batch.obs),
            action=t(batch.action),
            reward=t(batch.reward),
            cost=t(batch.cost),
            next_obs=t(batch.next_obs),
            goal=t(batch.goal),
            terminated=t(batch.terminated),
            truncated=t(batch.truncated),
            state_samples=None if state_samples is None else t(state_samples),
            discount=None if batch.discount is None else t(batch.discount),
        )

    def __len__(self) -> int:
        return int(self.obs.shape[0])


@runtime_checkable
class Learner(Protocol):
    """The learner protocol: what the off-policy trainer and the apps need from a learner.

    SAC, SAC-Lag, SPEIS, TD3 and Lyapunov-TD3 implement it; a new algorithm (CPO, SAC-NCMP)
    implements these members and nothing else is asked of it. The shared parts it can build on:
    :class:`safe_sac.actor_critic.ActorCritic` (SAC-family networks and optimizers),
    :class:`safe_sac.constraint.LagrangeConstraint` (λ and its rule), :mod:`safe_sac.steps`
    (gradient step, metrics) and :mod:`safe_sac.learner_io` (checkpoint state, save / load).

    ``act`` works on numpy arrays with a leading batch axis and returns actions in [-1, 1]
    (the trainer rescales them to the env's action bounds). ``state_dict`` returns
    (tensors, JSON-able metadata) so that the trainer can write it as safetensors + JSON,
    including optimizer states and the learner's own RNG state.

    Constructed as ``cls(dims: EnvDims, config, *, seed: int)``, with class attributes ``algo``
    and ``config_class`` (the config's ``to_json`` / ``from_json`` round trip is how ``load``
    rebuilds it).
    """

    algo: str
    """Short name used in run folder names and checkpoint kinds (``"sac"``, ``"sac_lag"``,
    ``"speis"``, ``"td3"``)."""

    batch_request: BatchRequest
    """What :meth:`update` wants in each batch (size, extra state samples, n-step)."""

    def act(
        self,
        obs: np.ndarray,
        goal: np.ndarray,
        deterministic: bool = False,
        noise: np.ndarray | None = None,
    ) -> np.ndarray:
        """Actions (n, action_dim) in [-1, 1] for obs (n, obs_dim) and goal (n, goal_dim).

        ``noise`` (n, action_dim), if given, is the standard normal exploration noise to use
        instead of the learner's own draws (the trainer passes it only with
        ``TrainerConfig.exploration_noise_beta`` > 0)."""
        ...

    def update(self, batch: TrainBatch) -> dict[str, float]:
        """One gradient update; returns namespaced metrics (``train/...``)."""
        ...

    def on_env_steps(self, total_env_steps: int) -> None:
        """Called once per vector step with the total number of env steps so far
        (schedules such as the every-K-steps multiplier rule)."""
        ...

    def on_epoch_end(self, mean_episode_cost: float | None) -> dict[str, float]:
        """Called at the end of each training epoch with the mean (undiscounted) cost of the
        training episodes that ended in it (None if none ended); returns metrics."""
        ...

    def state_dict(self) -> tuple[dict[str, Tensor], dict[str, Any]]:
        """Everything needed to resume bit-exactly: tensors, and JSON-able metadata."""
        ...

    def load_state_dict(self, tensors: dict[str, Tensor], meta: dict[str, Any]) -> None:
        """Restore :meth:`state_dict`; ``ValueError`` if it does not fit this learner."""
        ...

    def save(self, path: str | Path) -> None:
        """Write :meth:`state_dict` as ``path.safetensors`` + ``path.json``."""
        ...

    @classmethod
    def load(cls, path: str | Path) -> Self:
        """Rebuild a learner from :meth:`save` output (dims, config and seed from the JSON);
        ``ValueError`` for a missing, foreign or tampered checkpoint."""
        ...

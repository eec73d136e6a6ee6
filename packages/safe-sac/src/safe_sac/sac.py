"""Goal-conditioned SAC (Haarnoja et al. 2018) on the shared primitives; with a
:class:`~safe_sac.constraint.LagrangeConstraint` it is SAC-Lagrangian (:mod:`safe_sac.sac_lag`):
cost critics Q_c next to the reward critics and ``+ λ Q_c`` in the actor loss.

The learner is its parts: an :class:`~safe_sac.actor_critic.ActorCritic` (networks, noise
stream, α, optimizers), the constraint or None, and the pure losses of
:func:`~safe_sac.sac_losses.compute_losses`, minimised in one backward pass per update.
The config, network bundle and losses live in :mod:`safe_sac.sac_config`,
:mod:`safe_sac.sac_nets` and :mod:`safe_sac.sac_losses` and are re-exported here.
"""

from __future__ import annotations

import typing
from pathlib import Path
from typing import Any, ClassVar

import torch
from safenav_core.config_json import config_from_json
from torch import Tensor

from safe_sac.actor_critic import ActorCritic
from safe_sac.constraint import ConstraintHooks, LagrangeConstraint
from safe_sac.learner import EnvDims, TrainBatch
from safe_sac.learner_io import (
    check_learner_meta,
    checked_config,
    learner_meta,
    load_learner,
    policy_inputs,
    save_learner,
)
from safe_sac.sac_config import Aggregation, SACConfig, SACLagConfig
from safe_sac.sac_losses import SACLosses, aggregate, compute_losses
from safe_sac.sac_nets import SACNets
from safe_sac.steps import scalar_metrics

__all__ = [
    "SAC",
    "Aggregation",
    "SACConfig",
    "SACLosses",
    "SACNets",
    "aggregate",
    "compute_losses",
    "config_from_json",
    "load_learner",
    "policy_inputs",
]


class SAC(ConstraintHooks):
    """Goal-conditioned SAC learner (implements :class:`safe_sac.learner.Learner`).

    ``constrained`` learners (SAC-Lag) build cost critics and hold a
    :class:`~safe_sac.constraint.LagrangeConstraint` from their :class:`SACLagConfig`; SAC holds
    ``constraint = None``."""

    algo: ClassVar[str] = "sac"
    config_class: ClassVar[type[SACConfig]] = SACConfig
    constrained: ClassVar[bool] = False

    @classmethod
    def seed_batch(cls, learners: typing.Sequence[SAC]) -> Any:
        """The :class:`~safe_sac.seed_batch.SeedBatch` that updates these learners together (the
        hook :class:`~safe_sac.seed_trainer.SeedBatchTrainer` looks for on a learner class)."""
        from safe_sac.seed_batch import SeedBatch

        return SeedBatch(learners)

    def __init__(self, dims: EnvDims, config: SACConfig | None = None, *, seed: int = 0) -> None:
        config = checked_config(type(self), config)
        self.dims = dims
        self.config = config
        self.seed = int(seed)
        lag = config if self.constrained and isinstance(config, SACLagConfig) else None
        self.core = ActorCritic(
            dims, config, cost_heads=0 if lag is None else int(lag.cost_critics), seed=self.seed
        )
        self.nets: SACNets = self.core.nets
        """The actor, the critic ensemble and its target (the core's)."""
        self.generator: torch.Generator = self.core.generator
        """The policy-noise stream of acting and of the losses' samples (the core's)."""
        self.device: torch.device = self.core.device
        self.act = self.core.act
        """Actions (n, action_dim) in [-1, 1] (:meth:`ActorCritic.act`)."""
        self.constraint = None if lag is None else LagrangeConstraint.from_config(lag)
        self.cost_aggregation: Aggregation = "min" if lag is None else lag.cost_aggregation
        self.batch_request = self.core.batch_request()
        self.updates = 0

    @property
    def alpha(self) -> Tensor:
        """Current entropy coefficient α (a detached scalar tensor)."""
        return self.core.alpha

    # ------------------------------------------------------------------ learning
    def compute_losses(self, batch: TrainBatch) -> SACLosses:
        """:func:`compute_losses` with this learner's networks, coefficients, λ and noise."""
        core = self.core
        return compute_losses(
            core.nets,
            batch,
            gamma=self.config.gamma,
            alpha=core.alpha,
            log_alpha=core.log_alpha if self.config.learn_alpha else None,
            target_entropy=core.target_entropy,
            lagrange_lambda=None
            if self.constraint is None
            else self.constraint.value.to(core.device),
            cost_aggregation=self.cost_aggregation,
            generator=core.generator,
        )

    def update(self, batch: TrainBatch) -> dict[str, float]:
        """One update of critics, actor (and α), then the due λ step; returns ``train/...``."""
        core = self.core
        losses = self.compute_losses(batch)
        grad_norms = core.gradient_step(losses.total())
        core.update_target_critic()
        self.updates += 1
        extra: dict[str, float] = {}
        if self.constraint is not None:
            self.constraint.on_update(losses.q_cost)
            extra = self.constraint.metrics()
        extra.update(grad_norms)
        values = losses.sac_metrics(core.alpha)
        if losses.cost_critic is not None and losses.q_cost is not None:
            values["train/cost_critic_loss"] = losses.cost_critic
            values["train/q_cost"] = losses.q_cost
        metrics = scalar_metrics(values)
        metrics.update(extra)
        return metrics

    # ------------------------------------------------------------------ persistence
    def state_dict(self) -> tuple[dict[str, Tensor], dict[str, Any]]:
        tensors, groups = self.core.state_dict()
        meta = learner_meta(self, groups)
        if self.constraint is not None:
            lt, lm = self.constraint.state_dict()
            tensors.update(lt)
            meta.update(lm)
        return tensors, meta

    def load_state_dict(self, tensors: dict[str, Tensor], meta: dict[str, Any]) -> None:
        check_learner_meta(self, meta)
        self.core.load_state_dict(tensors, meta.get("param_groups", {}))
        self.updates = int(meta.get("updates", 0))
        if self.constraint is not None:
            self.constraint.load_state_dict(tensors, meta)

    def save(self, path: str | Path) -> None:
        """Write ``path.safetensors`` + ``path.json`` (weights, optimizers, RNG, λ, config)."""
        save_learner(self, path)

    @classmethod
    def load(cls, path: str | Path) -> typing.Self:
        """Rebuild a learner from :meth:`save` output (config and dims come from the JSON)."""
        return load_learner(cls, path)

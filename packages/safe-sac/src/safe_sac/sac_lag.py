"""SAC-Lagrangian: SAC plus cost critics Q_c and a learned multiplier λ (paper, "Safe Policy").

Actor loss E[α log π − Q_r + λ Q_c]; cost critics trained on y_c = max(0, c + γ agg Q_c^tgt);
λ = softplus(λ_raw) learned by one of two documented rules (:class:`SACLagConfig.lambda_rule`):

``"per_step"`` (default; the authors' code): every ``lambda_interval_steps`` env steps (K = 1000)
one Adam step (lr 5e-4) on λ (d_step − mean_batch Q_c(s, π(s))), with the per-step limit
d_step = d (1−γ^T)/((1−γ)T), d = ``cost_limit`` = 3, T = ``limit_horizon``.

``"per_epoch"`` (OmniSafe style): after every trainer epoch, one Adam step on λ (d − J_c) with J_c
the mean undiscounted cost of the training episodes that ended in that epoch.

Note (ARCHITECTURE.md): with K = 1000 and lr 5e-4, λ barely moves within 10⁵ steps, so the limit
rarely binds; K and the learning rate are configurable for that reason.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar, Literal

import torch
from torch import Tensor

from safe_sac.lagrange import Lagrange, per_step_cost_limit
from safe_sac.learner import EnvDims
from safe_sac.sac import SAC, Aggregation, SACConfig, SACLosses

LambdaRule = Literal["per_step", "per_epoch"]


@dataclass(frozen=True)
class SACLagConfig(SACConfig):
    """SAC hyper-parameters plus the cost critics and the multiplier (paper defaults)."""

    cost_limit: float = 3.0
    """Episode cost limit d (paper: 3.0)."""
    lambda_init: float = 0.5
    """Initial multiplier λ0 (paper: 0.5)."""
    lambda_lr: float = 5e-4
    """Adam learning rate of λ_raw (authors: 5e-4)."""
    lambda_rule: LambdaRule = "per_step"
    """'per_step' (batch Q_c vs the per-step limit, every K env steps; authors) or 'per_epoch'
    (mean episode cost vs d after each trainer epoch; OmniSafe)."""
    lambda_interval_steps: int = 1000
    """K: env steps between two λ steps of the 'per_step' rule (authors: 1000)."""
    limit_horizon: int = 1000
    """T in the per-step limit d (1−γ^T)/((1−γ)T): the episode horizon."""
    lambda_max: float | None = None
    """Optional upper bound on λ (None = unbounded)."""
    cost_critics: int = 2
    """Number of cost critic heads."""
    cost_aggregation: Aggregation = "min"
    """How cost heads are combined in targets and the actor loss: 'min' (authors), 'max', 'mean'."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.lambda_rule not in ("per_step", "per_epoch"):
            raise ValueError(
                f"lambda_rule must be 'per_step' or 'per_epoch', got {self.lambda_rule!r}"
            )
        if self.cost_aggregation not in ("min", "max", "mean"):
            raise ValueError(
                f"cost_aggregation must be 'min', 'max' or 'mean', got {self.cost_aggregation!r}"
            )
        if int(self.lambda_interval_steps) < 1:
            raise ValueError(
                f"lambda_interval_steps must be >= 1, got {self.lambda_interval_steps!r}"
            )
        if int(self.cost_critics) < 1:
            raise ValueError(f"cost_critics must be >= 1, got {self.cost_critics!r}")
        # Validates cost_limit, gamma and limit_horizon.
        per_step_cost_limit(self.cost_limit, self.gamma, int(self.limit_horizon))
        if not self.lambda_init > 0.0:
            raise ValueError(
                f"lambda_init must be > 0 (λ = softplus(λ_raw)), got {self.lambda_init!r}"
            )

    @property
    def lambda_limit(self) -> float:
        """The limit λ's rule compares against: d_step for 'per_step', d for 'per_epoch'."""
        if self.lambda_rule == "per_step":
            return per_step_cost_limit(self.cost_limit, self.gamma, int(self.limit_horizon))
        return float(self.cost_limit)


class SACLag(SAC):
    """SAC-Lagrangian learner (implements :class:`safe_sac.learner.Learner`)."""

    algo: ClassVar[str] = "sac_lag"
    config_class: ClassVar[type[SACConfig]] = SACLagConfig
    config: SACLagConfig

    def __init__(self, dims: EnvDims, config: SACLagConfig | None = None, *, seed: int = 0) -> None:
        super().__init__(dims, config, seed=seed)
        cfg = self.config
        self.lagrange = Lagrange(
            cfg.lambda_init, cfg.lambda_lr, cfg.lambda_limit, max_value=cfg.lambda_max
        )
        self._lambda_blocks = 0  # K-step blocks of env steps seen so far
        self._lambda_pending = False
        self.lambda_updates = 0

    def _cost_heads(self) -> int:
        return int(self.config.cost_critics)

    def _lambda(self) -> Tensor | None:
        return self.lagrange.value.to(self.device)

    def _cost_aggregation(self) -> Aggregation:
        return self.config.cost_aggregation

    def on_env_steps(self, total_env_steps: int) -> None:
        """'per_step' rule: each time total env steps cross a multiple of K, the next update
        takes one λ step on its batch's Q_c (none before the first update)."""
        if self.config.lambda_rule != "per_step":
            return
        blocks = int(total_env_steps) // int(self.config.lambda_interval_steps)
        if blocks > self._lambda_blocks:
            self._lambda_blocks = blocks
            self._lambda_pending = self.updates > 0 or self._lambda_pending

    def _after_update(self, losses: SACLosses) -> dict[str, float]:
        if self._lambda_pending and losses.q_cost is not None:
            self._lambda_pending = False
            self.lagrange.update(losses.q_cost.cpu())
            self.lambda_updates += 1
        return {"train/lambda": float(self.lagrange.value)}

    def on_epoch_end(self, mean_episode_cost: float | None) -> dict[str, float]:
        """'per_epoch' rule: one λ step on λ (d − mean episode cost)."""
        if self.config.lambda_rule == "per_epoch" and mean_episode_cost is not None:
            self.lagrange.update(torch.tensor(float(mean_episode_cost)))
            self.lambda_updates += 1
        return {"train/lambda": float(self.lagrange.value)}

    # ------------------------------------------------------------------ persistence
    def state_dict(self) -> tuple[dict[str, Tensor], dict[str, Any]]:
        tensors, meta = super().state_dict()
        lt, lm = self.lagrange.state("lagrange.")
        tensors.update(lt)
        meta["lagrange"] = lm
        meta["lambda_schedule"] = {
            "blocks": self._lambda_blocks,
            "pending": self._lambda_pending,
            "updates": self.lambda_updates,
        }
        return tensors, meta

    def load_state_dict(self, tensors: dict[str, Tensor], meta: dict[str, Any]) -> None:
        super().load_state_dict(tensors, meta)
        if "lagrange" not in meta or "lambda_schedule" not in meta:
            raise ValueError(
                "checkpoint has no Lagrange multiplier state (not a SAC-Lag checkpoint?)"
            )
        self.lagrange.load_state(tensors, meta["lagrange"], "lagrange.")
        sched = meta["lambda_schedule"]
        self._lambda_blocks = int(sched["blocks"])
        self._lambda_pending = bool(sched["pending"])
        self.lambda_updates = int(sched["updates"])

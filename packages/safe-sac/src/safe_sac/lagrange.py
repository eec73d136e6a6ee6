"""The Lagrange multiplier (safety weight) λ, one small object shared by every constrained learner.

λ = softplus(λ_raw) enters the actor loss as ``+ λ Q_c``; λ is learned by gradient descent on the
paper's multiplier loss (Eq. ``multiplier_optimization``)

    J(λ) = λ · (d - C),

where C is a measured cost and d its limit: λ grows while C > d and shrinks (towards 0) while
C < d. *What* C is and *when* a step is taken is the update rule, chosen by the learner:

* ``"per_step"`` (authors' code): C = mean Q_c(s, π(s)) over a training batch, against the
  per-step limit d(1-γ^T)/((1-γ)T) (see :func:`per_step_cost_limit`), one Adam step every K env
  steps (authors: K = 1000, lr 5e-4, λ0 = 0.5, d = 3).
* ``"per_epoch"`` (OmniSafe style): C = mean undiscounted episode cost of the epoch's training
  episodes, against d itself, one step per epoch.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import torch
from torch import Tensor, nn

from safe_sac.checkpoint import load_optimizer_tensors, optimizer_tensors


def per_step_cost_limit(cost_limit: float, gamma: float, horizon: int) -> float:
    """Limit for Q_c that corresponds to an episode cost budget ``cost_limit`` (d) spread evenly
    over a horizon of T steps: Σ_{t<T} γ^t · d/T = d (1-γ^T) / ((1-γ) T)."""
    if cost_limit < 0.0 or not math.isfinite(cost_limit):
        raise ValueError(f"cost_limit must be finite and >= 0, got {cost_limit!r}")
    if not 0.0 < gamma <= 1.0:
        raise ValueError(f"gamma must be in (0, 1], got {gamma!r}")
    if horizon < 1:
        raise ValueError(f"horizon must be >= 1, got {horizon!r}")
    if gamma == 1.0:
        return float(cost_limit)
    return float(cost_limit * (1.0 - gamma**horizon) / ((1.0 - gamma) * horizon))


def inverse_softplus(value: float) -> float:
    """λ_raw with softplus(λ_raw) = value (value > 0)."""
    if not value > 0.0 or not math.isfinite(value):
        raise ValueError(f"lambda_init must be finite and > 0 (λ = softplus(λ_raw)), got {value!r}")
    return float(value + math.log(-math.expm1(-value)))


class Lagrange:
    """A learned multiplier λ = softplus(λ_raw) with its own Adam optimizer.

    Args:
        init: λ0 (paper: 0.5).
        lr: Adam learning rate of λ_raw (authors: 5e-4).
        limit: the limit d that the measured cost is compared with.
        max_value: optional upper bound on λ (clamps λ_raw after each step); None = unbounded.
    """

    def __init__(
        self, init: float, lr: float, limit: float, *, max_value: float | None = None
    ) -> None:
        if not lr > 0.0 or not math.isfinite(lr):
            raise ValueError(f"lambda_lr must be finite and > 0, got {lr!r}")
        if not math.isfinite(limit):
            raise ValueError(f"limit must be finite, got {limit!r}")
        if max_value is not None and not max_value > init:
            raise ValueError(f"lambda_max must be > lambda_init ({init}), got {max_value!r}")
        self.init = float(init)
        self.lr = float(lr)
        self.limit = float(limit)
        self.max_value = None if max_value is None else float(max_value)
        self.raw = nn.Parameter(torch.tensor(inverse_softplus(self.init)))
        self.optimizer = torch.optim.Adam([self.raw], lr=self.lr)

    @property
    def value(self) -> Tensor:
        """λ as a detached scalar tensor (what the actor loss multiplies Q_c with)."""
        return nn.functional.softplus(self.raw.detach())

    def loss(self, measured_cost: Tensor | float) -> Tensor:
        """J(λ) = λ (d - C); its gradient step raises λ when C > d and lowers it when C < d."""
        measured = torch.as_tensor(measured_cost, dtype=torch.float32).detach()
        return nn.functional.softplus(self.raw) * (self.limit - measured)

    def update(self, measured_cost: Tensor | float) -> float:
        """One optimizer step on :meth:`loss`; returns the new λ."""
        self.optimizer.zero_grad(set_to_none=True)
        self.loss(measured_cost).backward()  # type: ignore[no-untyped-call]
        self.optimizer.step()
        if self.max_value is not None:
            with torch.no_grad():
                self.raw.clamp_(max=inverse_softplus(self.max_value))
        return float(self.value)

    # -- persistence: tensors for safetensors, everything else JSON-able -------------------
    def state(self, prefix: str = "lagrange.") -> tuple[dict[str, Tensor], dict[str, Any]]:
        """(tensors, JSON meta) of λ_raw and its Adam state."""
        tensors, groups = optimizer_tensors(self.optimizer, f"{prefix}adam.")
        tensors[f"{prefix}raw"] = self.raw.detach().clone()
        return tensors, {"config": self.config(), "param_groups": groups}

    def load_state(
        self, tensors: Mapping[str, Tensor], meta: Mapping[str, Any], prefix: str = "lagrange."
    ) -> None:
        key = f"{prefix}raw"
        if key not in tensors:
            raise ValueError(
                f"checkpoint has no {key!r} entry (not a Lagrangian learner's checkpoint?)"
            )
        if tuple(tensors[key].shape) != ():
            raise ValueError(
                f"checkpoint tensor {key!r} must be a scalar, got shape {tuple(tensors[key].shape)}"
            )
        with torch.no_grad():
            self.raw.copy_(tensors[key])
        load_optimizer_tensors(
            self.optimizer, tensors, list(meta.get("param_groups", [])), f"{prefix}adam."
        )

    def config(self) -> dict[str, Any]:
        return {"init": self.init, "lr": self.lr, "limit": self.limit, "max_value": self.max_value}

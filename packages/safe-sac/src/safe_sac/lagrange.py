"""The Lagrange multiplier (safety weight) λ, one small object shared by every constrained learner.

λ = softplus(λ_raw) enters the actor loss as ``+ λ Q_c``; λ is learned by gradient descent on the
paper's multiplier loss (Eq. ``multiplier_optimization``)

    J(λ) = λ · (d - C),

where C is a measured cost and d its limit: λ grows while C > d and shrinks (towards 0) while
C < d. *What* C is and *when* a step is taken is the update rule, chosen by the learner:

* ``"per_step"`` (authors' code): C = mean Q_c(s, π(s)) over a training batch, against the
  per-step limit d(1-γ^T)/((1-γ)T) (see :func:`safe_sac.budget.per_step_cost_limit`), one Adam step every K env
  steps (authors: K = 1000, lr 5e-4, λ0 = 0.5, d = 3).
* ``"per_epoch"`` (OmniSafe style): C = mean undiscounted episode cost of the epoch's training
  episodes, against d itself, one step per epoch.

The ``"pid"`` rule (:class:`PIDLagrange`, Stooke, Achiam and Abbeel 2020, "Responsive Safety in
Reinforcement Learning by PID Lagrangian Methods") sets λ directly from the same per-epoch
measurement instead of descending J(λ): the gradient step above is the integral term alone, the
PID rule adds a proportional and a derivative term, which damp the overshoot and the slow
response of a pure integrator.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import torch
from torch import Tensor, nn

from safe_sac.checkpoint import load_optimizer_tensors, optimizer_tensors
from safe_sac.optim import Adam


def inverse_softplus(value: float) -> float:
    """λ_raw with softplus(λ_raw) = value (value > 0)."""
    if not value > 0.0 or not math.isfinite(value):
        raise ValueError(f"lambda_init must be finite and > 0 (λ = softplus(λ_raw)), got {value!r}")
    return float(value + math.log(-math.expm1(-value)))


def _check_limit_and_max(init: float, limit: float, max_value: float | None) -> None:
    if not math.isfinite(limit):
        raise ValueError(f"limit must be finite, got {limit!r}")
    if max_value is not None and not max_value > init:
        raise ValueError(f"lambda_max must be > lambda_init ({init}), got {max_value!r}")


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
        _check_limit_and_max(init, limit, max_value)
        self.init = float(init)
        self.lr = float(lr)
        self.limit = float(limit)
        self.max_value = None if max_value is None else float(max_value)
        self.raw = nn.Parameter(torch.tensor(inverse_softplus(self.init)))
        self.optimizer = Adam([self.raw], lr=self.lr)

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


class PIDLagrange:
    """λ set by a PID controller on the error e = C − d of each epoch's mean episode cost C:

        I ← max(0, I + K_i e),   D = max(0, C − C_prev),   λ = clip(K_p e + I + K_d D, 0, λ_max)

    (Stooke et al. 2020, Algorithm 2, without their moving averages; I starts at λ0 so that λ
    starts there, C_prev at the first measurement; with λ_max, I is capped at λ_max too, so that
    a long violation does not wind the integral up beyond what λ can use). λ may reach 0: the
    cost is then free.

    Args:
        init: λ0.
        gains: (K_p, K_i, K_d), each finite and >= 0.
        limit: d, the episode cost limit.
        max_value: optional upper bound on λ; None = unbounded.
    """

    def __init__(
        self,
        init: float,
        gains: tuple[float, float, float],
        limit: float,
        *,
        max_value: float | None = None,
    ) -> None:
        if len(gains) != 3 or not all(math.isfinite(g) and g >= 0.0 for g in gains):
            raise ValueError(
                f"lambda_pid gains (K_p, K_i, K_d) must be 3 finite numbers >= 0, got {gains!r}"
            )
        if not (math.isfinite(init) and init >= 0.0):
            raise ValueError(f"lambda_init must be finite and >= 0, got {init!r}")
        _check_limit_and_max(init, limit, max_value)
        self.init = float(init)
        self.gains = (float(gains[0]), float(gains[1]), float(gains[2]))
        self.limit = float(limit)
        self.max_value = None if max_value is None else float(max_value)
        self.integral = self.init
        self.previous: float | None = None
        self._value = self.init

    @property
    def value(self) -> Tensor:
        """λ as a scalar tensor (what the actor loss multiplies Q_c with)."""
        return torch.tensor(self._value)

    def update(self, measured_cost: Tensor | float) -> float:
        """One controller step on the measured cost C; returns the new λ."""
        measured = float(measured_cost)
        kp, ki, kd = self.gains
        error = measured - self.limit
        self.integral = max(0.0, self.integral + ki * error)
        if self.max_value is not None:  # anti-windup: no integral beyond what λ may reach
            self.integral = min(self.integral, self.max_value)
        rise = 0.0 if self.previous is None else max(0.0, measured - self.previous)
        self.previous = measured
        value = max(0.0, kp * error + self.integral + kd * rise)
        self._value = value if self.max_value is None else min(value, self.max_value)
        return self._value

    # -- persistence: JSON-able state (no tensors) -------------------------------------------
    def state(self, prefix: str = "lagrange.") -> tuple[dict[str, Tensor], dict[str, Any]]:
        """(tensors: none, JSON meta) of the controller."""
        del prefix
        pid = {"integral": self.integral, "previous": self.previous, "value": self._value}
        return {}, {"config": self.config(), "pid": pid}

    def load_state(
        self, tensors: Mapping[str, Tensor], meta: Mapping[str, Any], prefix: str = "lagrange."
    ) -> None:
        del tensors, prefix
        pid = meta.get("pid")
        if not isinstance(pid, Mapping):
            raise ValueError("checkpoint has no PID multiplier state (field 'pid')")
        for key in ("integral", "value"):
            value = pid.get(key)
            if (
                isinstance(value, bool)
                or not isinstance(value, int | float)
                or not math.isfinite(value)
                or value < 0
            ):
                raise ValueError(
                    f"checkpoint PID state {key!r} must be a finite number >= 0, got {value!r}"
                )
        previous = pid.get("previous")
        if previous is not None and (
            isinstance(previous, bool)
            or not isinstance(previous, int | float)
            or not math.isfinite(previous)
        ):
            raise ValueError(
                f"checkpoint PID state 'previous' must be a finite number or null, got {previous!r}"
            )
        self.integral = float(pid["integral"])
        self._value = float(pid["value"])
        self.previous = None if previous is None else float(previous)

    def config(self) -> dict[str, Any]:
        return {
            "init": self.init,
            "gains": list(self.gains),
            "limit": self.limit,
            "max_value": self.max_value,
        }

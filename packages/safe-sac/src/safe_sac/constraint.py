"""The cost constraint a Lagrangian learner holds: the multiplier λ and the rule that updates it.

SAC-Lag, SPEIS and the coming constrained learners (CPO, SAC-NCMP) hold one
:class:`LagrangeConstraint`; a learner without a constraint (SAC, SPEIS-noSAFETY) holds None. The
learner forwards the trainer's hooks to it and feeds it what the rule measures:

* ``"per_step"`` (the authors' code): :meth:`~LagrangeConstraint.on_env_steps` marks a λ step as
  due each time the env steps cross a multiple of K (``interval_steps``); the learner's next
  update passes its batch's mean Q_c(s, π(s)) to :meth:`~LagrangeConstraint.on_update`, which
  takes that step against the per-step limit.
* ``"per_epoch"`` (OmniSafe style): :meth:`~LagrangeConstraint.on_epoch_end` takes one step on the
  epoch's mean episode cost against d.
* ``"pid"`` (Stooke et al. 2020): :meth:`~LagrangeConstraint.on_epoch_end` sets λ by a PID
  controller on the same measurement (:class:`safe_sac.lagrange.PIDLagrange`).

λ = softplus(λ_raw) and its Adam step live in :class:`safe_sac.lagrange.Lagrange`.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Literal, Protocol

import torch
from torch import Tensor

from safe_sac.lagrange import Lagrange, PIDLagrange

Rule = Literal["per_step", "per_epoch", "pid"]
RULES: tuple[Rule, ...] = ("per_step", "per_epoch", "pid")

__all__ = ["ConstraintHooks", "LagrangeConstraint", "LagrangeSettings"]


class LagrangeSettings(Protocol):
    """The config fields a :class:`LagrangeConstraint` is built from (``SACLagConfig`` has them)."""

    @property
    def lambda_init(self) -> float: ...
    @property
    def lambda_lr(self) -> float: ...
    @property
    def lambda_limit(self) -> float: ...
    @property
    def lambda_rule(self) -> Rule: ...
    @property
    def lambda_interval_steps(self) -> int: ...
    @property
    def lambda_max(self) -> float | None: ...
    @property
    def lambda_pid(self) -> tuple[float, float, float]: ...


class LagrangeConstraint:
    """λ (:class:`~safe_sac.lagrange.Lagrange`) and its update rule (see the module docstring).

    Args:
        init: λ0 (paper: 0.5).
        lr: Adam learning rate of λ_raw (authors: 5e-4).
        limit: what the measured cost is compared with: the per-step limit for ``"per_step"``,
            the episode cost limit d for ``"per_epoch"``.
        rule: ``"per_step"``, ``"per_epoch"`` or ``"pid"``.
        interval_steps: K, env steps between two λ steps of the ``"per_step"`` rule.
        max_value: optional upper bound on λ; None = unbounded.
        pid_gains: (K_p, K_i, K_d) of the ``"pid"`` rule (``lr`` is not used by it).
    """

    def __init__(
        self,
        *,
        init: float,
        lr: float,
        limit: float,
        rule: Rule = "per_step",
        interval_steps: int = 1000,
        max_value: float | None = None,
        pid_gains: tuple[float, float, float] = (0.1, 0.01, 0.0),
    ) -> None:
        if rule not in RULES:
            raise ValueError(f"lambda_rule must be one of {', '.join(RULES)}, got {rule!r}")
        if isinstance(interval_steps, bool) or int(interval_steps) < 1:
            raise ValueError(f"lambda_interval_steps must be >= 1, got {interval_steps!r}")
        self.multiplier: Lagrange | PIDLagrange = (
            PIDLagrange(init, pid_gains, limit, max_value=max_value)
            if rule == "pid"
            else Lagrange(init, lr, limit, max_value=max_value)
        )
        self.rule = rule
        self.interval_steps = int(interval_steps)
        self.blocks = 0
        """K-step blocks of env steps seen so far (the ``"per_step"`` rule)."""
        self.step_due = False
        """A ``"per_step"`` λ step waits for the next update's Q_c."""
        self.updates = 0
        """λ steps taken so far (both rules)."""

    @classmethod
    def from_config(cls, config: LagrangeSettings) -> LagrangeConstraint:
        """The constraint a config's ``lambda_*`` fields describe (``SACLagConfig`` and its
        subclasses)."""
        return cls(
            init=config.lambda_init,
            lr=config.lambda_lr,
            limit=config.lambda_limit,
            rule=config.lambda_rule,
            interval_steps=int(config.lambda_interval_steps),
            max_value=config.lambda_max,
            pid_gains=config.lambda_pid,
        )

    @property
    def value(self) -> Tensor:
        """λ as a detached scalar tensor on the CPU (the actor loss multiplies Q_c with it)."""
        return self.multiplier.value

    @property
    def limit(self) -> float:
        """The limit the rule compares the measured cost with."""
        return self.multiplier.limit

    # ------------------------------------------------------------------ the learner's hooks
    def on_env_steps(self, total_env_steps: int, *, learner_updates: int) -> None:
        """``"per_step"`` rule: each time the total env steps cross a multiple of K, the next
        update takes one λ step (none before the learner's first update)."""
        if self.rule != "per_step":
            return
        blocks = int(total_env_steps) // self.interval_steps
        if blocks > self.blocks:
            self.blocks = blocks
            self.step_due = learner_updates > 0 or self.step_due

    def on_update(self, q_cost: Tensor | None) -> None:
        """Take the due ``"per_step"`` λ step on an update's mean Q_c(s, π(s)) (nothing when
        none is due or ``q_cost`` is None)."""
        if self.step_due and q_cost is not None:
            self.step_due = False
            self.multiplier.update(q_cost.cpu())
            self.updates += 1

    def on_epoch_end(self, mean_episode_cost: float | None) -> dict[str, float]:
        """``"per_epoch"`` rule: one λ step on λ (d − mean episode cost); ``"pid"``: one
        controller step on it. Returns :meth:`metrics`."""
        if self.rule in ("per_epoch", "pid") and mean_episode_cost is not None:
            self.multiplier.update(torch.tensor(float(mean_episode_cost)))
            self.updates += 1
        return self.metrics()

    def metrics(self) -> dict[str, float]:
        """``train/lambda``: the current λ."""
        return {"train/lambda": float(self.value)}

    # ------------------------------------------------------------------ persistence
    def state_dict(self) -> tuple[dict[str, Tensor], dict[str, Any]]:
        """(tensors ``lagrange.*``, meta entries ``lagrange`` and ``lambda_schedule``) to merge
        into the learner's checkpoint."""
        tensors, multiplier = self.multiplier.state("lagrange.")
        schedule = {"blocks": self.blocks, "pending": self.step_due, "updates": self.updates}
        return tensors, {"lagrange": multiplier, "lambda_schedule": schedule}

    def load_state_dict(self, tensors: Mapping[str, Tensor], meta: Mapping[str, Any]) -> None:
        """Restore :meth:`state_dict` from a learner checkpoint's tensors and meta."""
        if "lagrange" not in meta or "lambda_schedule" not in meta:
            raise ValueError(
                "checkpoint has no Lagrange multiplier state (not a SAC-Lag checkpoint?)"
            )
        self.multiplier.load_state(tensors, meta["lagrange"], "lagrange.")
        schedule = meta["lambda_schedule"]
        self.blocks = int(schedule["blocks"])
        self.step_due = bool(schedule["pending"])
        self.updates = int(schedule["updates"])


class ConstraintHooks:
    """The trainer's constraint hooks of a learner that holds ``constraint`` (a
    :class:`LagrangeConstraint`, or None without one) and counts its ``updates``: SAC, SAC-Lag
    and SPEIS inherit them."""

    constraint: LagrangeConstraint | None
    updates: int
    config: Any

    @property
    def cost_budget(self) -> float | None:
        """The episode cost budget d the learner enforces (its config's ``cost_limit``); None
        without a constraint (SAC, SPEIS-noSAFETY)."""
        return None if self.constraint is None else float(self.config.cost_limit)

    def on_env_steps(self, total_env_steps: int) -> None:
        """The constraint's every-K-env-steps schedule (nothing without a constraint)."""
        if self.constraint is not None:
            self.constraint.on_env_steps(total_env_steps, learner_updates=self.updates)

    def on_epoch_end(self, mean_episode_cost: float | None) -> dict[str, float]:
        """The constraint's per-epoch rule and ``train/lambda`` ({} without a constraint)."""
        if self.constraint is None:
            return {}
        return self.constraint.on_epoch_end(mean_episode_cost)

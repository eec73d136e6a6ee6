"""The configs of the SAC family: :class:`SACConfig` (goal-conditioned SAC) and
:class:`SACLagConfig` (plus cost critics and the multiplier λ of SAC-Lagrangian).

λ's two update rules (:attr:`SACLagConfig.lambda_rule`, run by
:class:`safe_sac.constraint.LagrangeConstraint`):

``"per_step"`` (default; the authors' code): every ``lambda_interval_steps`` env steps (K = 1000)
one Adam step (lr 5e-4) on λ (d_step − mean_batch Q_c(s, π(s))), with the per-step limit
d_step = d (1−γ^T)/((1−γ)T), d = ``cost_limit`` = 3, T = ``limit_horizon``.

``"per_epoch"`` (OmniSafe style): after every trainer epoch, one Adam step on λ (d − J_c) with J_c
the mean undiscounted cost of the training episodes that ended in that epoch.

With K = 1000 and lr 5e-4, λ barely moves within 10⁵ steps, so the limit rarely binds
(ARCHITECTURE.md); K and the learning rate are configurable for that reason.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from safe_sac.base_config import ActorCriticConfig
from safe_sac.budget import per_step_cost_limit
from safe_sac.goal_frame import GoalFrameSpec

__all__ = ["Aggregation", "LambdaRule", "SACConfig", "SACLagConfig"]

Aggregation = Literal["min", "max", "mean"]
"""How critic heads are combined (:func:`safe_sac.sac_losses.aggregate`)."""
LambdaRule = Literal["per_step", "per_epoch", "pid"]
"""When and against what λ steps (see the module docstring)."""


@dataclass(frozen=True)
class SACConfig(ActorCriticConfig):
    """Hyper-parameters of goal-conditioned SAC (defaults: paper / authors' scripts where stated);
    the first six fields are :class:`~safe_sac.base_config.ActorCriticConfig`'s."""

    critic_lr: float = 1e-3
    """Adam learning rate of the critic ensemble (authors: 1e-3)."""
    alpha: float = 0.2
    """Entropy coefficient α (paper: fixed H = 0.2); the initial value when ``learn_alpha``."""
    learn_alpha: bool = False
    """Learn α towards ``target_entropy`` instead of keeping it fixed."""
    target_entropy: float | None = None
    """Target entropy for a learned α; None = -action_dim."""
    alpha_lr: float = 3e-4
    """Adam learning rate of log α (only with ``learn_alpha``)."""
    reward_critics: int = 2
    """Number of reward critic heads (target = min over heads)."""
    log_std_bounds: tuple[float, float] = (-20.0, 2.0)
    """Clamp of the actor's pre-tanh log-std."""
    device: str = "cpu"
    """Torch device of the networks."""
    goal_frame: GoalFrameSpec | None = None
    """Append goal-frame features (the goal seen from the agent, :mod:`safe_sac.features`) to
    the actor's and critics' inputs; None: the plain x = s ‖ g."""
    actor_max_grad_norm: float | None = None
    """Clip the actor's gradient to this global L2 norm before its step; None: no clipping
    (the SPEIS authors' POLAMP code: 2.0)."""
    critic_max_grad_norm: float | None = None
    """Clip the critic ensemble's gradient (all heads, reward and cost, together) to this global
    L2 norm before its step; None: no clipping (the SPEIS authors' POLAMP code clips each critic
    at 6.0)."""
    n_step: int = 1
    """Critic targets from n-step returns of the stored behaviour (goal-her's
    ``sample(n_step=)``: up to n rewards and costs, summed with γ, then γ^m times the bootstrap;
    uncorrected off-policy, and the entropy terms of the intermediate steps left out). 1: the
    usual one-step targets."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if int(self.batch_size) < 1:
            raise ValueError(f"batch_size must be >= 1, got {self.batch_size!r}")
        if not (self.alpha_lr > 0.0 and math.isfinite(self.alpha_lr)):
            raise ValueError(f"alpha_lr must be finite and > 0, got {self.alpha_lr!r}")
        if not (self.alpha >= 0.0 and math.isfinite(self.alpha)):
            raise ValueError(f"alpha must be finite and >= 0, got {self.alpha!r}")
        if self.learn_alpha and self.alpha <= 0.0:
            raise ValueError(
                f"alpha must be > 0 when learn_alpha (log α is learned), got {self.alpha!r}"
            )
        if int(self.reward_critics) < 1:
            raise ValueError(f"reward_critics must be >= 1, got {self.reward_critics!r}")
        if isinstance(self.n_step, bool) or not isinstance(self.n_step, int) or self.n_step < 1:
            raise ValueError(f"n_step must be an integer >= 1, got {self.n_step!r}")
        for name in ("actor_max_grad_norm", "critic_max_grad_norm"):
            value = getattr(self, name)
            if value is not None and not (
                isinstance(value, int | float)
                and not isinstance(value, bool)
                and math.isfinite(value)
                and value > 0.0
            ):
                raise ValueError(f"{name} must be None or a finite number > 0, got {value!r}")
        if self.goal_frame is not None and not isinstance(self.goal_frame, GoalFrameSpec):
            raise ValueError(
                f"goal_frame must be a GoalFrameSpec or None, got {type(self.goal_frame).__name__}"
            )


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
    """'per_step' (batch Q_c vs the per-step limit, every K env steps; authors), 'per_epoch'
    (an Adam step on the mean episode cost vs d after each trainer epoch; OmniSafe) or 'pid' (a
    PID controller on the same measurement; Stooke et al. 2020; gains: lambda_pid)."""
    lambda_interval_steps: int = 1000
    """K: env steps between two λ steps of the 'per_step' rule (authors: 1000)."""
    limit_horizon: int = 1000
    """T in the per-step limit d (1−γ^T)/((1−γ)T): the episode horizon."""
    lambda_max: float | None = None
    """Optional upper bound on λ (None = unbounded)."""
    lambda_pid: tuple[float, float, float] = (0.1, 0.01, 0.0)
    """(K_p, K_i, K_d) of the 'pid' rule, per epoch, on the error (mean episode cost − d)."""
    cost_critics: int = 2
    """Number of cost critic heads."""
    cost_aggregation: Aggregation = "min"
    """How cost heads are combined in targets and the actor loss: 'min' (authors), 'max', 'mean'."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.lambda_rule not in ("per_step", "per_epoch", "pid"):
            raise ValueError(
                f"lambda_rule must be 'per_step', 'per_epoch' or 'pid', got {self.lambda_rule!r}"
            )
        gains = tuple(self.lambda_pid)
        if len(gains) != 3 or not all(math.isfinite(g) and g >= 0.0 for g in gains):
            raise ValueError(
                f"lambda_pid must be 3 finite gains (K_p, K_i, K_d) >= 0, got {self.lambda_pid!r}"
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
        """The limit λ's rule compares against: d_step for 'per_step', d for the others."""
        if self.lambda_rule == "per_step":
            return per_step_cost_limit(self.cost_limit, self.gamma, int(self.limit_horizon))
        return float(self.cost_limit)

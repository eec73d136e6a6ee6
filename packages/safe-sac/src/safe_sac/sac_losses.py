"""The SAC / SAC-Lag losses as one pure function, :func:`compute_losses`, apart from any
optimizer step.

All losses of one update are computed from the same network state and minimised with a single
backward pass: the actor differentiates through *detached* critic weights and the critic targets
use detached next actions, so the gradients do not mix.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

import torch
from torch import Tensor

from safe_sac.learner import TrainBatch
from safe_sac.sac_config import Aggregation
from safe_sac.sac_nets import SACNets

__all__ = ["CostTarget", "SACLosses", "aggregate", "compute_losses"]

CostTarget = Literal["clamped", "chance", "additive_entropy"]
"""The cost critics' target (:func:`compute_losses`): ``"clamped"`` (SAC-Lag),
``"chance"`` (a discounted probability of a violation, SAC-NCMP) or ``"additive_entropy"``
(the SAC-NCMP source's risk target, with the reward target's −α log π term)."""


def aggregate(values: Tensor, how: Aggregation) -> Tensor:
    """Combine critic heads (dim 0): ``min`` (pessimistic for rewards), ``max`` or ``mean``."""
    if how == "min":
        return values.amin(dim=0)
    if how == "max":
        return values.amax(dim=0)
    if how == "mean":
        return values.mean(dim=0)
    raise ValueError(f"cost_aggregation must be 'min', 'max' or 'mean', got {how!r}")


@dataclass
class SACLosses:
    """Named losses of one update (scalars with graphs) and detached diagnostics."""

    critic: Tensor
    """0.5 Σ_heads MSE of the reward heads (Eq. policy_evaluation, Q_r)."""
    actor: Tensor | None
    """E[α log π - Q_r + λ Q_c] (λ Q_c only for SAC-Lag); None from ``compute_losses(...,
    actor=False)``."""
    cost_critic: Tensor | None = None
    """0.5 Σ_heads MSE of the cost heads (Eq. policy_evaluation, Q_c); None for SAC."""
    alpha: Tensor | None = None
    """-log α · (log π + H_target), only when α is learned."""
    log_prob: Tensor = field(default_factory=lambda: torch.zeros(()))
    """Mean log π(a|s,g) of the actor's fresh actions (detached)."""
    q_reward: Tensor = field(default_factory=lambda: torch.zeros(()))
    """Mean min-head Q_r(s, a~π) (detached)."""
    q_cost: Tensor | None = None
    """Mean aggregated Q_c(s, a~π) (detached): what the per-step λ rule compares to its limit."""

    def sac_metrics(self, alpha: Tensor) -> dict[str, Tensor]:
        """The SAC part of an update's metrics (``train/...``, with the current ``alpha``):
        critic and actor loss, entropy, Q_r, α and (learned α) its loss."""
        assert self.actor is not None, "metrics need the actor terms (actor=True)"
        values = {
            "train/critic_loss": self.critic,
            "train/actor_loss": self.actor,
            "train/entropy": -self.log_prob,
            "train/q_reward": self.q_reward,
            "train/alpha": alpha,
        }
        if self.alpha is not None:
            values["train/alpha_loss"] = self.alpha
        return values

    def total(self) -> Tensor:
        out = self.critic if self.actor is None else self.critic + self.actor
        if self.cost_critic is not None:
            out = out + self.cost_critic
        if self.alpha is not None:
            out = out + self.alpha
        return out


def compute_losses(
    nets: SACNets,
    batch: TrainBatch,
    *,
    gamma: float,
    alpha: Tensor,
    log_alpha: Tensor | None = None,
    target_entropy: float = 0.0,
    lagrange_lambda: Tensor | None = None,
    cost_aggregation: Aggregation = "min",
    generator: torch.Generator | None = None,
    actor: bool = True,
    actor_condition: Tensor | None = None,
    cost_penalty: Callable[[Tensor], Tensor] | None = None,
    cost_target: CostTarget = "clamped",
) -> SACLosses:
    """All SAC / SAC-Lag losses of one batch, from the current networks (pure: no optimizer steps).

    Targets (Eq. policy_evaluation, bootstrapping through truncation but not termination):
        y_r = r + γ (1 - term) (min_j Q_r^tgt_j(s', a') - α log π(a'|s', g)),  a' ~ π(·|s', g)
        y_c = max(0, c + γ (1 - term) agg_j Q_c^tgt_j(s', a'))
    Actor (Eq. for J(π_θ)): E[α log π(a|s,g) - min_j Q_r_j(s, a) + λ agg_j Q_c_j(s, a)], a ~ π.
    ``alpha`` and ``lagrange_lambda`` are used as constants; ``log_alpha`` (with grad) adds the
    temperature loss. ``generator`` drives the policy noise.

    SAC-NCMP's parts (:mod:`safe_sac.sac_ncmp`): ``actor_condition`` (B, k) is appended to the
    actor's inputs only (π sees s ‖ g ‖ condition, the critics s ‖ g); ``cost_penalty(agg Q_c)``
    is added to the actor objective (per sample, with its graph); ``cost_target`` picks
    ``"clamped"`` (y_c above), ``"chance"``: y_c = c + (1 − c) γ (1 − term) agg Q_c^tgt(s', a')
    (c ∈ [0, 1]: a discounted probability of a violation from s on), or ``"additive_entropy"``:
    y_c = c + γ (1 − term)(agg Q_c^tgt(s', a') − α log π(a'|s')).

    ``actor=False`` computes the critic losses only (``actor``, ``alpha``, ``log_prob``,
    ``q_reward`` and ``q_cost`` left at None / zero): no actor sample on s and no Q(s, π(s)).
    It still draws the actor sample's noise, so ``generator`` advances exactly as with
    ``actor=True`` and a learner that skips the actor terms on some updates (SPEIS, which has its
    own actor loss) keeps the same noise stream.
    """
    R, K = nets.reward_heads, nets.cost_heads
    if K == 0 and (lagrange_lambda is not None or cost_penalty is not None):
        raise ValueError("lagrange_lambda / cost_penalty need cost critics (nets.cost_heads > 0)")
    x = torch.cat((batch.obs, batch.goal), dim=-1)
    next_x = torch.cat((batch.next_obs, batch.goal), dim=-1)
    x_pi, next_x_pi = x, next_x
    if actor_condition is not None:
        x_pi = torch.cat((x, actor_condition), dim=-1)
        next_x_pi = torch.cat((next_x, actor_condition), dim=-1)
    alpha = alpha.detach()
    with torch.no_grad():  # targets are constants: no graph, no backward through a' ~ π(s')
        next_action, next_log_pi = nets.actor(next_x_pi, generator=generator)
        q_next = nets.target_critic(next_x, next_action)
        # γ, or γ^m per sample for m-step returns (goal-her's ``sample(n_step=)``)
        discount = gamma if batch.discount is None else batch.discount
        not_done = 1.0 - batch.terminated
        y_reward = batch.reward + discount * not_done * (
            q_next[:R].amin(dim=0) - alpha * next_log_pi
        )
        if K:
            y_cost = _cost_target(
                cost_target,
                batch.cost,
                discount * not_done,
                aggregate(q_next[R:], cost_aggregation),
                alpha * next_log_pi,
            )

    if actor:
        pi_action, log_pi = nets.actor(x_pi, generator=generator)
    else:  # draw the skipped actor sample's noise (SquashedGaussianActor.forward's draw)
        shape = (x.shape[0], nets.actor.action_dim)
        torch.randn(shape, generator=generator, dtype=next_action.dtype, device=x.device)
    projection = nets.critic.input_projection(x)  # shared by Q(s, a) and Q(s, π(s))
    q = nets.critic(x, batch.action, projection=projection)
    critic_loss = 0.5 * (q[:R] - y_reward).square().mean(dim=1).sum()
    cost_loss = 0.5 * (q[R:] - y_cost).square().mean(dim=1).sum() if K else None
    if not actor:
        return SACLosses(critic=critic_loss, actor=None, cost_critic=cost_loss)

    q_pi = nets.critic(
        x, pi_action, params=nets.critic.detached_params(), projection=projection.detach()
    )
    q_reward_pi = q_pi[:R].amin(dim=0)
    actor_objective = alpha * log_pi - q_reward_pi
    q_cost_mean: Tensor | None = None
    if K:
        q_cost_pi = aggregate(q_pi[R:], cost_aggregation)
        q_cost_mean = q_cost_pi.detach().mean()
        if lagrange_lambda is not None:
            actor_objective = actor_objective + lagrange_lambda.detach() * q_cost_pi
        if cost_penalty is not None:
            actor_objective = actor_objective + cost_penalty(q_cost_pi)
    actor_loss = actor_objective.mean()
    alpha_loss = None
    if log_alpha is not None:
        alpha_loss = -(log_alpha * (log_pi.detach() + target_entropy)).mean()
    return SACLosses(
        critic=critic_loss,
        actor=actor_loss,
        cost_critic=cost_loss,
        alpha=alpha_loss,
        log_prob=log_pi.detach().mean(),
        q_reward=q_reward_pi.detach().mean(),
        q_cost=q_cost_mean,
    )


def _cost_target(
    how: CostTarget, cost: Tensor, bootstrap: Tensor, q_next: Tensor, entropy: Tensor
) -> Tensor:
    """y_c of :func:`compute_losses` (``bootstrap`` = γ (1 − term), ``entropy`` = α log π')."""
    if how == "clamped":
        return (cost + bootstrap * q_next).clamp_min(0.0)
    if how == "chance":
        return cost + (1.0 - cost) * bootstrap * q_next
    if how == "additive_entropy":
        return cost + bootstrap * (q_next - entropy)
    raise ValueError(f"cost_target must be 'clamped', 'chance' or 'additive_entropy', got {how!r}")

"""SPEIS losses as pure functions (no optimizer steps), testable on a hand-made batch.

Paper Eq. ``safe_policy_improvement`` (the KL replaces SAC's entropy term):

    J(π_θ) = E_{(s,g)~D} E_{a~π_θ(·|s,g)} [ Q_r(s,a,g) − λ Q_c(s,a,g)
                                             − α KL(π_θ(·|s,g) ‖ π_prior(·|s,g)) ]

with the prior estimated as in the authors' code (after RIS, Chane-Sane et al. 2021):

    π_prior(a | s, g) = mean_k π_target(a | s, s_g^k),   s_g^k ~ π^H(·|s, g), k = 1..K,

π_target a polyak-averaged copy of the actor, the subgoals treated as data (no gradient into π^H),
and the KL estimated with the actor's own reparameterised sample a = tanh(u):

    KL ≈ log π_θ(a|s,g) − log mean_k π_target(a|s,s_g^k).

Both log-densities are those of the squashed action a; the tanh Jacobian is the same in both and
cancels, so the estimate equals the one of the pre-tanh Gaussians used in RIS' code. The mean over
k is a ``logsumexp − log K`` (RIS adds ε = 1e-16 inside a log of a mean of exps instead).

Critic targets (policy evaluation, Eq. ``policy_evaluation``) are safe-sac's with no entropy bonus
(α_entropy = 0), as in RIS and the authors' code:
y_r = r + γ(1−term) min_j Q_r^tgt_j(s', a'),  y_c = max(0, c + γ(1−term) agg_j Q_c^tgt_j(s', a')).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import torch
from torch import Tensor

from safe_sac import (
    Aggregation,
    SACLosses,
    SACNets,
    SquashedGaussianActor,
    aggregate,
    squashed_log_prob,
)
from safe_sac import compute_losses as sac_compute_losses
from safe_sac.learner import TrainBatch
from subgoals import LaplaceSubgoalPolicy, SubgoalConfig, SubgoalLoss, compute_subgoal_loss


class PolicyValue:
    """V(s, g) = min_j Q_r_j(s, tanh μ_θ(s, g), g): the reward critics at the actor's mean action
    (RIS' ``value``), the value function the subgoal policy's AWR loss reads (paper Eq.
    ``value_function``). A :class:`subgoals.ValueFunction`; call it under ``torch.no_grad()``."""

    def __init__(self, nets: SACNets) -> None:
        self.nets = nets

    def __call__(self, state: Tensor, goal: Tensor) -> Tensor:
        return self.critic_at_mean(state, goal, self.nets.reward_heads).amin(dim=0)

    def critic_at_mean(self, state: Tensor, goal: Tensor, heads: int | None = None) -> Tensor:
        """The first ``heads`` critic heads (None: all) at (s ‖ g, tanh μ_θ(s, g)), ``(heads, B)``,
        with detached critic weights."""
        x = torch.cat((state, goal), dim=-1)
        mean, _ = self.nets.actor.distribution_params(x)
        q: Tensor = self.nets.critic(
            x, torch.tanh(mean), params=self.nets.critic.detached_params(), heads=heads
        )
        return q


class LagrangianPolicyValue(PolicyValue):
    """V_L(s, g) = min_j Q_r_j(s, a, g) − λ · agg_k Q_c_k(s, a, g) at the actor's mean action
    a = tanh μ_θ(s, g): the reward value of :class:`PolicyValue` minus the current λ times the
    cost critics' value (``agg`` = the learner's cost aggregation). With Q_r ≤ 0 and Q_c ≥ 0,
    |V_L| = |V| + λ·V_c, so the subgoal cost ψ = max(|V_L(s, s_g)|, |V_L(s_g, g)|) prices the
    expected cost on the way to a candidate and on from it. This repo's extension (the paper's
    subgoal policy reads V only); a :class:`subgoals.ValueFunction`, call it under no_grad."""

    def __init__(
        self,
        nets: SACNets,
        lagrange_lambda: Callable[[], Tensor],
        cost_aggregation: Aggregation = "min",
    ) -> None:
        if nets.cost_heads < 1:
            raise ValueError("LagrangianPolicyValue needs cost critics (nets.cost_heads >= 1)")
        super().__init__(nets)
        self.lagrange_lambda = lagrange_lambda
        self.cost_aggregation: Aggregation = cost_aggregation

    def __call__(self, state: Tensor, goal: Tensor) -> Tensor:
        q = self.critic_at_mean(state, goal)  # reward and cost heads in one pass
        n = self.nets.reward_heads
        value = q[:n].amin(dim=0)
        cost = aggregate(q[n:], self.cost_aggregation)
        return value - self.lagrange_lambda().detach() * cost


def subgoal_prior_log_prob(
    target_actor: SquashedGaussianActor, obs: Tensor, pre_tanh_action: Tensor, subgoals: Tensor
) -> Tensor:
    """log mean_k π_target(tanh u | s, s_g^k), shape (B,).

    ``obs`` (B, d), ``pre_tanh_action`` u (B, a), ``subgoals`` (K, B, d) used as goals of the
    target actor. Differentiable in u (the target actor's weights are constants)."""
    if subgoals.ndim != 3 or subgoals.shape[1:] != obs.shape:
        raise ValueError(
            f"subgoals must have shape (K, {obs.shape[0]}, {obs.shape[1]}), got {tuple(subgoals.shape)}"
        )
    K, B, d = subgoals.shape
    x = torch.cat((obs.unsqueeze(0).expand(K, B, d), subgoals), dim=-1).reshape(K * B, 2 * d)
    mean, log_std = target_actor.distribution_params(x)
    a_dim = mean.shape[-1]
    mean = mean.reshape(K, B, a_dim)
    log_std = log_std.reshape(K, B, a_dim)
    u = pre_tanh_action.unsqueeze(0).expand(K, B, a_dim)
    log_probs = squashed_log_prob(u, (u - mean) * torch.exp(-log_std), log_std)  # (K, B)
    return torch.logsumexp(log_probs, dim=0) - math.log(K)


@dataclass
class SPEISActorLoss:
    """The actor loss (scalar with graph) and detached diagnostics (scalars)."""

    actor: Tensor
    """E[α KL − min_j Q_r_j + λ agg_j Q_c_j] (λ Q_c only with safety)."""
    kl: Tensor
    """Mean KL estimate log π − log π_prior (detached)."""
    log_prob: Tensor
    """Mean log π_θ(a|s,g) of the fresh actions (detached)."""
    q_reward: Tensor
    """Mean min-head Q_r(s, a~π) (detached)."""
    q_cost: Tensor | None
    """Mean aggregated Q_c(s, a~π) (detached); None without cost critics."""


def compute_actor_loss(
    nets: SACNets,
    target_actor: SquashedGaussianActor,
    obs: Tensor,
    goal: Tensor,
    subgoals: Tensor,
    *,
    alpha: float | Tensor,
    lagrange_lambda: Tensor | None = None,
    cost_aggregation: Aggregation = "min",
    generator: torch.Generator | None = None,
    entropy_coef: Tensor | None = None,
) -> SPEISActorLoss:
    """Paper Eq. ``safe_policy_improvement`` on one batch (pure apart from ``generator``).

    ``subgoals`` (K, B, d) are draws from π^H(·|s,g), treated as data. The critic is seen through
    detached weights, so only the actor receives gradients. ``entropy_coef`` β (this repo's
    entropy floor, off when None) adds β·log π to the objective, a constant like λ."""
    if lagrange_lambda is not None and nets.cost_heads == 0:
        raise ValueError("lagrange_lambda needs cost critics (nets.cost_heads > 0)")
    x = torch.cat((obs, goal), dim=-1)
    mean, log_std = nets.actor.distribution_params(x)
    noise = torch.randn(mean.shape, generator=generator, dtype=mean.dtype, device=mean.device)
    u = mean + log_std.exp() * noise
    log_pi = squashed_log_prob(u, noise, log_std)
    prior = subgoal_prior_log_prob(target_actor, obs, u, subgoals)
    kl = log_pi - prior
    q_pi = nets.critic(x, torch.tanh(u), params=nets.critic.detached_params())
    R = nets.reward_heads
    q_reward = q_pi[:R].amin(dim=0)
    objective = torch.as_tensor(alpha, dtype=kl.dtype).detach() * kl - q_reward
    q_cost_mean: Tensor | None = None
    if nets.cost_heads:
        q_cost = aggregate(q_pi[R:], cost_aggregation)
        q_cost_mean = q_cost.detach().mean()
        if lagrange_lambda is not None:
            objective = objective + lagrange_lambda.detach() * q_cost
    if entropy_coef is not None:
        objective = objective + entropy_coef.detach() * log_pi
    return SPEISActorLoss(
        actor=objective.mean(),
        kl=kl.detach().mean(),
        log_prob=log_pi.detach().mean(),
        q_reward=q_reward.detach().mean(),
        q_cost=q_cost_mean,
    )


def compute_critic_losses(
    nets: SACNets,
    batch: TrainBatch,
    *,
    gamma: float,
    cost_aggregation: Aggregation = "min",
    generator: torch.Generator | None = None,
    policy_cost: bool = True,
) -> SACLosses:
    """Policy evaluation (Eq. ``policy_evaluation``): safe-sac's critic losses with no entropy
    bonus in the target. Use ``.critic`` (+ ``.cost_critic``) and ``.q_cost``; the ``.actor``
    entry is safe-sac's SAC actor loss and is not the SPEIS one (see :func:`compute_actor_loss`).

    ``.q_cost``, the cost critics at fresh actor samples, is what the per-step λ rule reads.
    ``policy_cost=False`` skips it and the SAC actor terms (``.q_cost`` and ``.actor`` None), the
    cheap path for updates without a λ step; ``generator`` advances the same either way."""
    return sac_compute_losses(
        nets,
        batch,
        gamma=gamma,
        alpha=torch.zeros((), device=batch.obs.device),  # no entropy bonus
        cost_aggregation=cost_aggregation,
        generator=generator,
        actor=policy_cost,
    )


@dataclass
class SPEISLosses:
    """All SPEIS losses of one batch, computed from one network state (for tests and analysis;
    :meth:`speis.SPEIS.update` steps them one after the other in Algorithm 1's order)."""

    critic: SACLosses
    subgoal: SubgoalLoss
    actor: SPEISActorLoss


def sample_subgoals(
    subgoal_policy: LaplaceSubgoalPolicy,
    obs: Tensor,
    goal: Tensor,
    k: int,
    generator: torch.Generator | None = None,
) -> Tensor:
    """K subgoals per row from π^H(·|s, g) as data (no gradient): (K, B, d)."""
    with torch.no_grad():
        return subgoal_policy.sample(obs, goal, k, generator)


def compute_losses(
    nets: SACNets,
    target_actor: SquashedGaussianActor,
    subgoal_policy: LaplaceSubgoalPolicy,
    batch: TrainBatch,
    *,
    gamma: float,
    alpha: float,
    prior_samples: int,
    subgoal_config: SubgoalConfig,
    lagrange_lambda: Tensor | None = None,
    cost_aggregation: Aggregation = "min",
    generator: torch.Generator | None = None,
) -> SPEISLosses:
    """Critic, subgoal (AWR) and actor losses of one batch from the current networks.

    The subgoal candidates are ``batch.state_samples`` (one per row, from the replay buffer)."""
    if batch.state_samples is None or batch.state_samples.shape != batch.obs.shape:
        got = None if batch.state_samples is None else tuple(batch.state_samples.shape)
        raise ValueError(
            f"batch.state_samples must hold one subgoal candidate per row, shape "
            f"{tuple(batch.obs.shape)}, got {got}"
        )
    critic = compute_critic_losses(
        nets, batch, gamma=gamma, cost_aggregation=cost_aggregation, generator=generator
    )
    subgoal = compute_subgoal_loss(
        subgoal_policy,
        PolicyValue(nets),
        batch.obs,
        batch.goal,
        batch.state_samples,
        subgoal_config,
        generator,
    )
    subgoals = sample_subgoals(subgoal_policy, batch.obs, batch.goal, prior_samples, generator)
    actor = compute_actor_loss(
        nets,
        target_actor,
        batch.obs,
        batch.goal,
        subgoals,
        alpha=alpha,
        lagrange_lambda=lagrange_lambda,
        cost_aggregation=cost_aggregation,
        generator=generator,
    )
    return SPEISLosses(critic=critic, subgoal=subgoal, actor=actor)

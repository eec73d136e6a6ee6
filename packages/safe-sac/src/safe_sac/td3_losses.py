"""TD3's networks and pure losses (Fujimoto et al. 2018), apart from the optimizer steps of
:class:`safe_sac.td3.TD3`:

* critic target (clipped double Q with target policy smoothing):
  y = r + γ (1 − terminated) min_j Q_j⁻(s', ã'), with
  ã' = clip(μ⁻(s') + clip(σ ε, −c, c), −1, 1), ε ~ N(0, I);
* critic loss: Σ_j mean (Q_j(s, a) − y)²;
* actor loss: −mean Q₁(s, μ(s)), through the critic's *detached* weights.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import torch
from torch import Tensor, nn

from safe_sac.learner import EnvDims, TrainBatch
from safe_sac.nets import MLP, EnsembleCritic, freeze, polyak_update


class DeterministicActor(nn.Module):
    """μ(x) = tanh(MLP(x)) with x = s ‖ g: actions in (−1, 1)^action_dim."""

    def __init__(
        self,
        in_dim: int,
        action_dim: int,
        hidden_sizes: Sequence[int],
        *,
        generator: torch.Generator,
    ) -> None:
        super().__init__()
        self.in_dim = int(in_dim)
        self.action_dim = int(action_dim)
        self.net = MLP(in_dim, hidden_sizes, action_dim, generator=generator)

    def forward(self, x: Tensor) -> Tensor:
        return torch.tanh(self.net(x))


@dataclass
class TD3Nets:
    """The actor, the critic ensemble and their frozen Polyak targets."""

    actor: DeterministicActor
    target_actor: DeterministicActor
    critic: EnsembleCritic
    target_critic: EnsembleCritic

    @classmethod
    def build(
        cls,
        dims: EnvDims,
        hidden_sizes: tuple[int, ...],
        *,
        critics: int,
        generator: torch.Generator,
    ) -> TD3Nets:
        actor = DeterministicActor(
            dims.input_dim, dims.action_dim, hidden_sizes, generator=generator
        )
        target_actor = DeterministicActor(
            dims.input_dim, dims.action_dim, hidden_sizes, generator=generator
        )
        target_actor.load_state_dict(actor.state_dict())
        critic = EnsembleCritic(
            dims.input_dim, dims.action_dim, critics, hidden_sizes, generator=generator
        )
        target_critic = EnsembleCritic(
            dims.input_dim, dims.action_dim, critics, hidden_sizes, generator=generator
        )
        target_critic.load_state_dict(critic.state_dict())
        freeze(target_actor)
        freeze(target_critic)
        return cls(actor, target_actor, critic, target_critic)

    def to(self, device: torch.device | str) -> TD3Nets:
        for module in (self.actor, self.target_actor, self.critic, self.target_critic):
            module.to(device)
        return self

    def update_targets(self, tau: float) -> None:
        """θ⁻ ← (1 − τ) θ⁻ + τ θ for the actor and the critics, in one fused call."""
        polyak_update(
            [*self.target_actor.parameters(), *self.target_critic.flat_params()],
            [*self.actor.parameters(), *self.critic.flat_params()],
            tau,
        )


@dataclass
class TD3Losses:
    """Named losses of one update (scalars with graphs) and detached diagnostics."""

    critic: Tensor
    """Σ_j mean (Q_j(s, a) − y)²."""
    actor: Tensor | None
    """−mean Q₁(s, μ(s)); None when the update has no actor step."""
    q_target: Tensor
    """Mean critic target y (detached)."""
    q_pi: Tensor | None = None
    """Mean Q₁(s, μ(s)) (detached); None without an actor step."""


def smoothed_target_action(
    nets: TD3Nets,
    next_x: Tensor,
    *,
    policy_noise: float,
    noise_clip: float,
    generator: torch.Generator | None,
) -> Tensor:
    """ã' = clip(μ⁻(s') + clip(σ ε, −c, c), −1, 1): target policy smoothing (no graph)."""
    with torch.no_grad():
        action: Tensor = nets.target_actor(next_x)
        eps = torch.randn(
            action.shape, generator=generator, dtype=action.dtype, device=action.device
        )
        noise = (policy_noise * eps).clamp(-noise_clip, noise_clip)
        return (action + noise).clamp(-1.0, 1.0)


def critic_loss(
    nets: TD3Nets,
    batch: TrainBatch,
    *,
    gamma: float,
    policy_noise: float,
    noise_clip: float,
    generator: torch.Generator | None,
) -> tuple[Tensor, Tensor]:
    """(critic loss, mean target y) of clipped double Q with target policy smoothing.

    ``batch.discount`` (γ^m of m-step returns), when set, replaces γ per sample."""
    x = torch.cat((batch.obs, batch.goal), dim=-1)
    next_x = torch.cat((batch.next_obs, batch.goal), dim=-1)
    next_action = smoothed_target_action(
        nets, next_x, policy_noise=policy_noise, noise_clip=noise_clip, generator=generator
    )
    with torch.no_grad():
        discount = gamma if batch.discount is None else batch.discount
        q_next = nets.target_critic(next_x, next_action).amin(dim=0)
        target = batch.reward + discount * (1.0 - batch.terminated) * q_next
    q = nets.critic(x, batch.action)
    return (q - target).square().mean(dim=1).sum(), target.mean()


def actor_loss(nets: TD3Nets, batch: TrainBatch) -> tuple[Tensor, Tensor]:
    """(−mean Q₁(s, μ(s)), the per-sample Q₁(s, μ(s)) with graph to the actor only)."""
    x = torch.cat((batch.obs, batch.goal), dim=-1)
    q_pi = nets.critic(x, nets.actor(x), params=nets.critic.detached_params(), heads=1)[0]
    return -q_pi.mean(), q_pi


def compute_losses(
    nets: TD3Nets,
    batch: TrainBatch,
    *,
    gamma: float,
    policy_noise: float = 0.2,
    noise_clip: float = 0.5,
    generator: torch.Generator | None = None,
    actor: bool = True,
) -> TD3Losses:
    """Both TD3 losses from the same network state (the learner steps the critic in between)."""
    critic, target = critic_loss(
        nets,
        batch,
        gamma=gamma,
        policy_noise=policy_noise,
        noise_clip=noise_clip,
        generator=generator,
    )
    if not actor:
        return TD3Losses(critic=critic, actor=None, q_target=target.detach())
    loss, q_pi = actor_loss(nets, batch)
    return TD3Losses(critic=critic, actor=loss, q_target=target.detach(), q_pi=q_pi.detach().mean())

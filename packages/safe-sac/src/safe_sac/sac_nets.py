"""The networks of one SAC-family learner (SAC, SAC-Lag, SPEIS) as one bundle."""

from __future__ import annotations

from dataclasses import dataclass

import torch

from safe_sac.features import GoalFrameSpec, goal_frame_features
from safe_sac.learner import EnvDims
from safe_sac.nets import EnsembleCritic, SquashedGaussianActor, freeze

__all__ = ["SACNets"]


@dataclass
class SACNets:
    """The networks of one (goal-conditioned) SAC / SAC-Lag learner.

    ``critic`` holds ``reward_heads`` reward critics followed by ``cost_heads`` cost critics in one
    stacked ensemble; ``target_critic`` is its frozen polyak copy."""

    actor: SquashedGaussianActor
    critic: EnsembleCritic
    target_critic: EnsembleCritic
    reward_heads: int
    cost_heads: int = 0

    @classmethod
    def build(
        cls,
        dims: EnvDims,
        hidden_sizes: tuple[int, ...],
        *,
        reward_heads: int,
        cost_heads: int,
        log_std_bounds: tuple[float, float],
        generator: torch.Generator,
        goal_frame: GoalFrameSpec | None = None,
        actor_extra_inputs: int = 0,
    ) -> SACNets:
        """The bundle; ``actor_extra_inputs`` widens the actor's input past x = s ‖ g (inputs
        only the actor sees, appended after g: SAC-NCMP's risk bound)."""
        features = goal_frame_features(goal_frame, dims.obs_dim, dims.goal_dim)
        actor = SquashedGaussianActor(
            dims.input_dim + int(actor_extra_inputs),
            dims.action_dim,
            hidden_sizes,
            log_std_bounds=log_std_bounds,
            features=features,
            generator=generator,
        )
        heads = reward_heads + cost_heads
        critic, target = (  # the online critic's weights are drawn first, then the target's
            EnsembleCritic(
                dims.input_dim,
                dims.action_dim,
                heads,
                hidden_sizes,
                features=features,
                generator=generator,
            )
            for _ in range(2)
        )
        target.load_state_dict(critic.state_dict())
        freeze(target)
        return cls(actor, critic, target, reward_heads, cost_heads)

    def to(self, device: torch.device | str) -> SACNets:
        self.actor.to(device)
        self.critic.to(device)
        self.target_critic.to(device)
        return self

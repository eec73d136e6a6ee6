"""The parts every SAC-family learner holds (SAC, SAC-Lag, SPEIS): the networks bundle, the
policy-noise stream, the entropy temperature α and the three optimizers, with acting, gradient
clipping, the target update and their checkpoint state.

A learner builds one :class:`ActorCritic` and writes only its own update around it; the
constraint (:class:`safe_sac.constraint.LagrangeConstraint`) and any other part (SPEIS' subgoal
policy) sit next to it in the learner.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import torch
from torch import Tensor, nn

from safe_sac.learner import BatchRequest, EnvDims
from safe_sac.learner_io import PolicyActing, load_parts, save_parts
from safe_sac.nets import polyak_update
from safe_sac.optim import Adam, AnyOptimizer
from safe_sac.sac_config import SACConfig
from safe_sac.sac_nets import SACNets
from safe_sac.steps import ClipSpec, gradient_step

__all__ = ["ActorCritic"]


class ActorCritic(PolicyActing):
    """The SAC-family parts of one learner, built from one seed.

    The seed fixes the weights (``nets``, drawn first) and then the policy-noise stream
    (``generator``, seeded from the weight stream), so one seed fixes both."""

    def __init__(
        self,
        dims: EnvDims,
        config: SACConfig,
        *,
        cost_heads: int,
        seed: int,
        actor_extra_inputs: int = 0,
    ) -> None:
        self.dims = dims
        self.config = config
        self.device = torch.device(config.device)
        init_gen = torch.Generator().manual_seed(int(seed))
        self.nets = SACNets.build(
            dims,
            tuple(int(h) for h in config.hidden_sizes),
            reward_heads=int(config.reward_critics),
            cost_heads=int(cost_heads),
            log_std_bounds=config.log_std_bounds,
            generator=init_gen,
            goal_frame=config.goal_frame,
            actor_extra_inputs=actor_extra_inputs,
        ).to(self.device)
        self.generator = torch.Generator(device=self.device)
        self.generator.manual_seed(int(torch.randint(0, 2**62, (), generator=init_gen)))
        self.log_alpha = nn.Parameter(
            torch.tensor(math.log(max(config.alpha, 1e-30)), device=self.device)
        )
        self.target_entropy = (
            float(-dims.action_dim)
            if config.target_entropy is None
            else float(config.target_entropy)
        )
        self.actor_optimizer = Adam(self.nets.actor.parameters(), lr=config.actor_lr, fused=True)
        self.critic_optimizer = Adam(self.nets.critic.parameters(), lr=config.critic_lr, fused=True)
        self.alpha_optimizer = Adam([self.log_alpha], lr=config.alpha_lr, fused=True)
        self._fixed_alpha = torch.tensor(float(config.alpha), device=self.device)

    @property
    def alpha(self) -> Tensor:
        """Current entropy coefficient α (a detached scalar tensor)."""
        return self.log_alpha.detach().exp() if self.config.learn_alpha else self._fixed_alpha

    def batch_request(self) -> BatchRequest:
        """The HER batch a SAC-family update of this config wants (size, n-step, γ)."""
        cfg = self.config
        return BatchRequest(batch_size=int(cfg.batch_size), n_step=cfg.n_step, gamma=cfg.gamma)

    def action(self, x: Tensor, deterministic: bool, noise: np.ndarray | None) -> Tensor:
        """tanh(μ(x) + σ(x) ε) (tanh μ(x) when ``deterministic``); ε from ``generator``, or the
        given standard normal ``noise`` (n, action_dim)."""
        eps = None if noise is None else torch.as_tensor(np.asarray(noise, np.float32))
        return self.nets.actor.sample(
            x, deterministic=deterministic, generator=self.generator, noise=eps
        )

    def actor_clip(self) -> ClipSpec:
        """The actor's gradient clipping (``actor_max_grad_norm``) for :mod:`safe_sac.steps`."""
        return ("actor", self.nets.actor, self.config.actor_max_grad_norm)

    def critic_clip(self) -> ClipSpec:
        """The critic ensemble's gradient clipping (``critic_max_grad_norm``)."""
        return ("critic", self.nets.critic, self.config.critic_max_grad_norm)

    def gradient_step(self, loss: Tensor) -> dict[str, float]:
        """One step of the critic, the actor and (``learn_alpha``) α optimizers on ``loss``, with
        the configured clipping (:func:`safe_sac.steps.gradient_step`); the clipped norms."""
        optimizers = [self.critic_optimizer, self.actor_optimizer]
        if self.config.learn_alpha:
            optimizers.append(self.alpha_optimizer)
        return gradient_step(loss, optimizers, (self.actor_clip(), self.critic_clip()))

    def update_target_critic(self) -> None:
        """θ⁻ ← (1 − τ) θ⁻ + τ θ for the target critics."""
        polyak_update(
            self.nets.target_critic.flat_params(), self.nets.critic.flat_params(), self.config.tau
        )

    # ------------------------------------------------------------------ persistence
    def modules(self) -> dict[str, nn.Module]:
        """The checkpointed networks by tensor-name prefix."""
        return {
            "actor": self.nets.actor,
            "critic": self.nets.critic,
            "target_critic": self.nets.target_critic,
        }

    def optimizers(self) -> dict[str, AnyOptimizer]:
        """The optimizers by checkpoint name (``optim.<name>.*``)."""
        return {
            "actor": self.actor_optimizer,
            "critic": self.critic_optimizer,
            "alpha": self.alpha_optimizer,
        }

    def state_dict(
        self, extra_optimizers: Mapping[str, AnyOptimizer] | None = None
    ) -> tuple[dict[str, Tensor], dict[str, Any]]:
        """(tensors, param groups): the networks, ``log_alpha``, ``rng.policy`` and the optimizers
        (with a learner's ``extra_optimizers`` after them)."""
        return save_parts(
            modules=self.modules(),
            scalars={"log_alpha": self.log_alpha},
            generator=self.generator,
            optimizers={**self.optimizers(), **(extra_optimizers or {})},
        )

    def load_state_dict(
        self,
        tensors: Mapping[str, Tensor],
        groups: Mapping[str, Any],
        extra_optimizers: Mapping[str, AnyOptimizer] | None = None,
    ) -> None:
        """Restore :meth:`state_dict` output in place."""
        load_parts(
            tensors,
            groups,
            modules=self.modules(),
            scalars={"log_alpha": self.log_alpha},
            generator=self.generator,
            optimizers={**self.optimizers(), **(extra_optimizers or {})},
        )

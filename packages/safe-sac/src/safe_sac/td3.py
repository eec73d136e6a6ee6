"""Goal-conditioned TD3 (Fujimoto et al. 2018, "Addressing Function Approximation Error in
Actor-Critic Methods") on the shared primitives; the engine of Lyapunov-TD3
(``planners.lyapunov.learner``), which adds a twin Lyapunov function to each update.

TD3 keeps a deterministic tanh actor μ(x), twin critics Q₁, Q₂ and Polyak targets of both:

* critic target (clipped double Q with target policy smoothing):
  y = r + γ (1 − terminated) min_j Q_j⁻(s', ã'), with
  ã' = clip(μ⁻(s') + clip(σ ε, −c, c), −1, 1), ε ~ N(0, I);
* critic loss: Σ_j mean (Q_j(s, a) − y)²;
* actor loss (every ``policy_delay`` updates): −mean Q₁(s, μ(s)), through the critic's
  *detached* weights; after it, the Polyak update of the actor and critic targets.

The losses are pure functions (:func:`critic_loss`, :func:`actor_loss`, both in
:func:`compute_losses`), apart from the optimizer steps in :meth:`TD3.update`. As in the authors'
code, the actor step uses the critic *after* its step in the same update.
"""

from __future__ import annotations

import math
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import torch
from torch import Tensor, nn

from safe_sac.base_config import ActorCriticConfig
from safe_sac.learner import BatchRequest, EnvDims, TrainBatch
from safe_sac.learner_io import (
    PolicyActing,
    check_learner_meta,
    checked_config,
    learner_meta,
    load_learner,
    load_parts,
    save_learner,
    save_parts,
)
from safe_sac.steps import gradient_step, scalar_metrics
from safe_sac.td3_losses import (
    DeterministicActor,
    TD3Losses,
    TD3Nets,
    actor_loss,
    compute_losses,
    critic_loss,
    smoothed_target_action,
)

__all__ = [
    "TD3",
    "DeterministicActor",
    "TD3Config",
    "TD3Losses",
    "TD3Nets",
    "actor_loss",
    "compute_losses",
    "critic_loss",
    "smoothed_target_action",
]


@dataclass(frozen=True)
class TD3Config(ActorCriticConfig):
    """Hyper-parameters of goal-conditioned TD3 (defaults: Fujimoto et al. 2018); the first six
    fields are :class:`~safe_sac.base_config.ActorCriticConfig`'s."""

    critics: int = 2
    """Number of critic heads; the target takes their minimum, the actor follows the first."""
    policy_noise: float = 0.2
    """σ of the Gaussian target policy smoothing noise (in [−1, 1] action units)."""
    noise_clip: float = 0.5
    """c: the smoothing noise is clipped to [−c, c]."""
    policy_delay: int = 2
    """One actor step (and target update) per this many critic steps."""
    exploration_noise: float = 0.1
    """σ of the Gaussian noise added to μ(x) when acting stochastically."""
    device: str = "cpu"
    """Torch device of the networks."""

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("batch_size", "critics", "policy_delay"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
        for name in ("policy_noise", "noise_clip", "exploration_noise"):
            value = getattr(self, name)
            if not (value >= 0.0 and math.isfinite(value)):
                raise ValueError(f"{name} must be finite and >= 0, got {value!r}")


class TD3(PolicyActing):
    """Goal-conditioned TD3 learner (implements :class:`safe_sac.learner.Learner`)."""

    algo: ClassVar[str] = "td3"
    config_class: ClassVar[type[TD3Config]] = TD3Config

    def __init__(self, dims: EnvDims, config: TD3Config | None = None, *, seed: int = 0) -> None:
        config = checked_config(type(self), config)
        self.dims = dims
        self.config = config
        self.seed = int(seed)
        self.device = torch.device(config.device)
        self.init_generator = torch.Generator().manual_seed(self.seed)
        """Weight-init stream; subclasses draw their own networks' weights from it after TD3's."""
        self.nets = TD3Nets.build(
            dims,
            tuple(int(h) for h in config.hidden_sizes),
            critics=int(config.critics),
            generator=self.init_generator,
        ).to(self.device)
        # Exploration and smoothing noise: its own stream, seeded from the init stream.
        self.generator = torch.Generator(device=self.device)
        self.generator.manual_seed(int(torch.randint(0, 2**62, (), generator=self.init_generator)))
        self.actor_optimizer = torch.optim.Adam(self.nets.actor.parameters(), lr=config.actor_lr)
        self.critic_optimizer = torch.optim.Adam(self.nets.critic.parameters(), lr=config.critic_lr)
        self.batch_request = BatchRequest(batch_size=int(config.batch_size))
        self.updates = 0

    # ------------------------------------------------------------------ acting
    def action(self, x: Tensor, deterministic: bool, noise: np.ndarray | None) -> Tensor:
        """μ(x), or clip(μ(x) + σ ε, −1, 1) with σ = ``exploration_noise`` and ε standard normal
        from the learner's generator or the given ``noise`` (n, action_dim)."""
        action: Tensor = self.nets.actor(x)
        if not deterministic:
            if noise is None:
                eps = torch.randn(
                    action.shape, generator=self.generator, dtype=action.dtype, device=self.device
                )
            else:
                eps = torch.as_tensor(np.asarray(noise, np.float32), device=self.device)
                if eps.shape != action.shape:
                    raise ValueError(
                        f"noise must have shape {tuple(action.shape)}, got {tuple(eps.shape)}"
                    )
            action = (action + self.config.exploration_noise * eps).clamp(-1.0, 1.0)
        return action

    # ------------------------------------------------------------------ learning
    def update(self, batch: TrainBatch) -> dict[str, float]:
        """One critic step, then (every ``policy_delay`` updates) one actor step and the target
        update; returns ``train/...`` metrics (the actor's only on updates that step it)."""
        cfg = self.config
        loss, target = critic_loss(
            self.nets,
            batch,
            gamma=cfg.gamma,
            policy_noise=cfg.policy_noise,
            noise_clip=cfg.noise_clip,
            generator=self.generator,
        )
        gradient_step(loss, [self.critic_optimizer])
        values = {"train/critic_loss": loss, "train/q_target": target}
        extra = self._after_critic_step(batch)
        self.updates += 1
        if self.updates % cfg.policy_delay == 0:
            total, actor_metrics = self._actor_losses(batch)
            gradient_step(total, [self.actor_optimizer])
            self._update_targets()
            values["train/actor_loss"] = total
            values.update(actor_metrics)
        metrics = scalar_metrics(values)
        metrics.update(extra)
        return metrics

    def _after_critic_step(self, batch: TrainBatch) -> dict[str, float]:
        """Hook between the critic step and the delayed actor step (Lyapunov-TD3's twin step)."""
        return {}

    def _actor_losses(self, batch: TrainBatch) -> tuple[Tensor, dict[str, Tensor]]:
        """The actor step's loss (TD3: −mean Q₁(s, μ(s))) and its ``train/...`` diagnostics."""
        loss, q_pi = actor_loss(self.nets, batch)
        return loss, {"train/q_pi": q_pi.detach().mean()}

    def _update_targets(self) -> None:
        self.nets.update_targets(self.config.tau)

    def on_env_steps(self, total_env_steps: int) -> None:
        """TD3 has no env-step schedule."""

    def on_epoch_end(self, mean_episode_cost: float | None) -> dict[str, float]:
        """TD3 has nothing to do per epoch."""
        return {}

    # ------------------------------------------------------------------ persistence
    def _modules(self) -> dict[str, nn.Module]:
        return {
            "actor": self.nets.actor,
            "target_actor": self.nets.target_actor,
            "critic": self.nets.critic,
            "target_critic": self.nets.target_critic,
        }

    def _optimizers(self) -> dict[str, torch.optim.Optimizer]:
        return {"actor": self.actor_optimizer, "critic": self.critic_optimizer}

    def state_dict(self) -> tuple[dict[str, Tensor], dict[str, Any]]:
        tensors, groups = save_parts(
            modules=self._modules(), optimizers=self._optimizers(), generator=self.generator
        )
        return tensors, learner_meta(self, groups)

    def load_state_dict(self, tensors: dict[str, Tensor], meta: dict[str, Any]) -> None:
        check_learner_meta(self, meta)
        load_parts(
            tensors,
            meta.get("param_groups", {}),
            modules=self._modules(),
            optimizers=self._optimizers(),
            generator=self.generator,
        )
        self.updates = int(meta.get("updates", 0))

    def save(self, path: str | Path) -> None:
        """Write ``path.safetensors`` + ``path.json`` (weights, optimizers, RNG, config)."""
        save_learner(self, path)

    @classmethod
    def load(cls, path: str | Path) -> typing.Self:
        """Rebuild a learner from :meth:`save` output (config and dims come from the JSON), with
        the same checks as :meth:`safe_sac.sac.SAC.load`."""
        return load_learner(cls, path)

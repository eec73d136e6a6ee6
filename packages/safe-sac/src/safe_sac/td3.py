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

import dataclasses
import math
import typing
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, TypeVar

import numpy as np
import torch
from torch import Tensor, nn

from safe_sac.checkpoint import (
    generator_state_tensor,
    load_module_tensors,
    load_optimizer_tensors,
    module_tensors,
    optimizer_tensors,
    save_checkpoint,
    set_generator_state,
)
from safe_sac.learner import BatchRequest, EnvDims, TrainBatch
from safe_sac.nets import MLP, EnsembleCritic, freeze, polyak_update
from safe_sac.sac import config_from_json, load_learner, policy_inputs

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

C = TypeVar("C", bound="TD3Config")


@dataclass(frozen=True)
class TD3Config:
    """Hyper-parameters of goal-conditioned TD3 (defaults: Fujimoto et al. 2018)."""

    hidden_sizes: tuple[int, ...] = (256, 256)
    """Hidden layer widths of the actor and of both critics (TD3 paper: 256 × 256)."""
    batch_size: int = 256
    """Transitions per update (TD3 paper: 256)."""
    gamma: float = 0.99
    """Discount γ."""
    tau: float = 0.005
    """Polyak coefficient τ of the actor and critic targets."""
    actor_lr: float = 3e-4
    """Adam learning rate of the actor."""
    critic_lr: float = 3e-4
    """Adam learning rate of the twin critics."""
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
        if not self.hidden_sizes or any(int(h) < 1 for h in self.hidden_sizes):
            raise ValueError(
                f"hidden_sizes must be non-empty positive integers, got {self.hidden_sizes!r}"
            )
        for name in ("batch_size", "critics", "policy_delay"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
        if not 0.0 < self.gamma <= 1.0:
            raise ValueError(f"gamma must be in (0, 1], got {self.gamma!r}")
        if not 0.0 <= self.tau <= 1.0:
            raise ValueError(f"tau must be in [0, 1], got {self.tau!r}")
        for name in ("actor_lr", "critic_lr"):
            value = getattr(self, name)
            if not (value > 0.0 and math.isfinite(value)):
                raise ValueError(f"{name} must be finite and > 0, got {value!r}")
        for name in ("policy_noise", "noise_clip", "exploration_noise"):
            value = getattr(self, name)
            if not (value >= 0.0 and math.isfinite(value)):
                raise ValueError(f"{name} must be finite and >= 0, got {value!r}")

    def to_json(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_json(cls: type[C], data: Mapping[str, Any]) -> C:
        """Rebuild a config from :meth:`to_json` output; unknown fields raise ``ValueError``."""
        return config_from_json(cls, data)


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


class TD3:
    """Goal-conditioned TD3 learner (implements :class:`safe_sac.learner.Learner`)."""

    algo: ClassVar[str] = "td3"
    config_class: ClassVar[type[TD3Config]] = TD3Config

    def __init__(self, dims: EnvDims, config: TD3Config | None = None, *, seed: int = 0) -> None:
        config = self.config_class() if config is None else config
        if not isinstance(config, self.config_class):
            raise ValueError(
                f"{type(self).__name__} needs a {self.config_class.__name__}, got {type(config).__name__}"
            )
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
    def _inputs(self, obs: Any, goal: Any) -> Tensor:
        return policy_inputs(self.dims, self.device, obs, goal)

    @torch.inference_mode()
    def act(
        self,
        obs: np.ndarray,
        goal: np.ndarray,
        deterministic: bool = False,
        noise: np.ndarray | None = None,
    ) -> np.ndarray:
        """μ(x), or clip(μ(x) + σ ε, −1, 1) with σ = ``exploration_noise`` and ε standard normal
        from the learner's generator or the given ``noise`` (n, action_dim)."""
        action = self.nets.actor(self._inputs(obs, goal))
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
        out: np.ndarray = action.cpu().numpy()
        return out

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
        self.critic_optimizer.zero_grad(set_to_none=True)
        loss.backward()  # type: ignore[no-untyped-call]
        self.critic_optimizer.step()
        names = ["train/critic_loss", "train/q_target"]
        values = [loss.detach(), target]
        extra = self._after_critic_step(batch)
        self.updates += 1
        if self.updates % cfg.policy_delay == 0:
            total, actor_metrics = self._actor_losses(batch)
            self.actor_optimizer.zero_grad(set_to_none=True)
            total.backward()  # type: ignore[no-untyped-call]
            self.actor_optimizer.step()
            self._update_targets()
            names.append("train/actor_loss")
            values.append(total.detach())
            for key, value in actor_metrics.items():
                names.append(key)
                values.append(value.detach())
        numbers = torch.stack(values).tolist()  # one conversion for all metrics
        metrics = dict(zip(names, numbers, strict=True))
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
        tensors: dict[str, Tensor] = {}
        for name, module in self._modules().items():
            tensors.update(module_tensors(module, f"{name}."))
        tensors["rng.policy"] = generator_state_tensor(self.generator)
        groups: dict[str, Any] = {}
        for name, opt in self._optimizers().items():
            t, g = optimizer_tensors(opt, f"optim.{name}.")
            tensors.update(t)
            groups[name] = g
        meta: dict[str, Any] = {
            "algo": self.algo,
            "config": self.config.to_json(),
            "dims": dataclasses.asdict(self.dims),
            "seed": self.seed,
            "updates": self.updates,
            "param_groups": groups,
        }
        return tensors, meta

    def load_state_dict(self, tensors: dict[str, Tensor], meta: dict[str, Any]) -> None:
        if meta.get("algo") != self.algo:
            raise ValueError(
                f"checkpoint is for algo {meta.get('algo')!r}, this learner is {self.algo!r}"
            )
        dims = meta.get("dims")
        if dims != dataclasses.asdict(self.dims):
            raise ValueError(
                f"checkpoint was made for env dims {dims}, this learner has {dataclasses.asdict(self.dims)}"
            )
        for name, module in self._modules().items():
            load_module_tensors(module, tensors, f"{name}.")
        if "rng.policy" not in tensors:
            raise ValueError("checkpoint has no 'rng.policy' entry")
        set_generator_state(self.generator, tensors["rng.policy"], "rng.policy")
        groups = meta.get("param_groups", {})
        for name, opt in self._optimizers().items():
            load_optimizer_tensors(opt, tensors, groups.get(name, []), f"optim.{name}.")
        self.updates = int(meta.get("updates", 0))

    def save(self, path: str | Path) -> None:
        """Write ``path.safetensors`` + ``path.json`` (weights, optimizers, RNG, config)."""
        tensors, meta = self.state_dict()
        save_checkpoint(path, tensors, meta, kind=f"learner/{self.algo}")

    @classmethod
    def load(cls, path: str | Path) -> typing.Self:
        """Rebuild a learner from :meth:`save` output (config and dims come from the JSON), with
        the same checks as :meth:`safe_sac.sac.SAC.load`."""
        return load_learner(cls, path)

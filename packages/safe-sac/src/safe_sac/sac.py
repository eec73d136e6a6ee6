"""Goal-conditioned SAC (Haarnoja et al. 2018) on the shared primitives; also the engine of
SAC-Lagrangian (:mod:`safe_sac.sac_lag`), which adds cost critics and the multiplier λ.

The losses are one pure function, :func:`compute_losses`, separate from the optimizer steps in
:meth:`SAC.update`. All losses of one update are computed from the same network state and
minimised with a single backward pass: the actor differentiates through *detached* critic weights
and the critic targets use detached next actions, so the gradients do not mix.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, Literal, TypeVar

import numpy as np
import torch
from safenav_core.config_json import config_from_json
from torch import Tensor, nn

from safe_sac.checkpoint import (
    LOAD_ERRORS,
    generator_state_tensor,
    load_checkpoint,
    load_module_tensors,
    load_optimizer_tensors,
    module_tensors,
    optimizer_tensors,
    save_checkpoint,
    set_generator_state,
)
from safe_sac.features import GoalFrameFeatures, GoalFrameSpec
from safe_sac.learner import BatchRequest, EnvDims, TrainBatch
from safe_sac.nets import EnsembleCritic, SquashedGaussianActor, freeze, polyak_update

Aggregation = Literal["min", "max", "mean"]
C = TypeVar("C", bound="SACConfig")
T = TypeVar("T")


@dataclass(frozen=True)
class SACConfig:
    """Hyper-parameters of goal-conditioned SAC (defaults: paper / authors' scripts where stated)."""

    hidden_sizes: tuple[int, ...] = (256, 256)
    """Hidden layer widths of the actor and of every critic head (authors: 256×256)."""
    batch_size: int = 256
    """Transitions per update."""
    gamma: float = 0.99
    """Discount γ (authors: 0.99)."""
    tau: float = 0.005
    """Polyak coefficient τ of the target critics (authors: 0.005)."""
    actor_lr: float = 3e-4
    """Adam learning rate of the actor."""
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
        if not self.hidden_sizes or any(int(h) < 1 for h in self.hidden_sizes):
            raise ValueError(
                f"hidden_sizes must be non-empty positive integers, got {self.hidden_sizes!r}"
            )
        if int(self.batch_size) < 1:
            raise ValueError(f"batch_size must be >= 1, got {self.batch_size!r}")
        if not 0.0 < self.gamma <= 1.0:
            raise ValueError(f"gamma must be in (0, 1], got {self.gamma!r}")
        if not 0.0 <= self.tau <= 1.0:
            raise ValueError(f"tau must be in [0, 1], got {self.tau!r}")
        for name in ("actor_lr", "critic_lr", "alpha_lr"):
            value = getattr(self, name)
            if not (value > 0.0 and math.isfinite(value)):
                raise ValueError(f"{name} must be finite and > 0, got {value!r}")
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

    def to_json(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_json(cls: type[C], data: Mapping[str, Any]) -> C:
        """Rebuild a config from :meth:`to_json` output; unknown fields raise ``ValueError``."""
        return config_from_json(cls, data)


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
    ) -> SACNets:
        features = None
        if goal_frame is not None:
            if dims.goal_dim != dims.obs_dim:
                raise ValueError(
                    "goal_frame features need goals with the state's layout "
                    f"(goal_dim == obs_dim), got goal_dim {dims.goal_dim} and obs_dim {dims.obs_dim}"
                )
            features = GoalFrameFeatures(goal_frame, dims.obs_dim)
        actor = SquashedGaussianActor(
            dims.input_dim,
            dims.action_dim,
            hidden_sizes,
            log_std_bounds=log_std_bounds,
            features=features,
            generator=generator,
        )
        critic = EnsembleCritic(
            dims.input_dim,
            dims.action_dim,
            reward_heads + cost_heads,
            hidden_sizes,
            features=features,
            generator=generator,
        )
        target = EnsembleCritic(
            dims.input_dim,
            dims.action_dim,
            reward_heads + cost_heads,
            hidden_sizes,
            features=features,
            generator=generator,
        )
        target.load_state_dict(critic.state_dict())
        freeze(target)
        return cls(actor, critic, target, reward_heads, cost_heads)

    def to(self, device: torch.device | str) -> SACNets:
        self.actor.to(device)
        self.critic.to(device)
        self.target_critic.to(device)
        return self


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
) -> SACLosses:
    """All SAC / SAC-Lag losses of one batch, from the current networks (pure: no optimizer steps).

    Targets (Eq. policy_evaluation, bootstrapping through truncation but not termination):
        y_r = r + γ (1 - term) (min_j Q_r^tgt_j(s', a') - α log π(a'|s', g)),  a' ~ π(·|s', g)
        y_c = max(0, c + γ (1 - term) agg_j Q_c^tgt_j(s', a'))
    Actor (Eq. for J(π_θ)): E[α log π(a|s,g) - min_j Q_r_j(s, a) + λ agg_j Q_c_j(s, a)], a ~ π.
    ``alpha`` and ``lagrange_lambda`` are used as constants; ``log_alpha`` (with grad) adds the
    temperature loss. ``generator`` drives the policy noise.

    ``actor=False`` computes the critic losses only (``actor``, ``alpha``, ``log_prob``,
    ``q_reward`` and ``q_cost`` left at None / zero): no actor sample on s and no Q(s, π(s)).
    It still draws the actor sample's noise, so ``generator`` advances exactly as with
    ``actor=True`` and a learner that skips the actor terms on some updates (SPEIS, which has its
    own actor loss) keeps the same noise stream.
    """
    R, K = nets.reward_heads, nets.cost_heads
    if K == 0 and lagrange_lambda is not None:
        raise ValueError("lagrange_lambda needs cost critics (nets.cost_heads > 0)")
    x = torch.cat((batch.obs, batch.goal), dim=-1)
    next_x = torch.cat((batch.next_obs, batch.goal), dim=-1)
    alpha = alpha.detach()
    with torch.no_grad():  # targets are constants: no graph, no backward through a' ~ π(s')
        next_action, next_log_pi = nets.actor(next_x, generator=generator)
        q_next = nets.target_critic(next_x, next_action)
        # γ, or γ^m per sample for m-step returns (goal-her's ``sample(n_step=)``)
        discount = gamma if batch.discount is None else batch.discount
        not_done = 1.0 - batch.terminated
        y_reward = batch.reward + discount * not_done * (
            q_next[:R].amin(dim=0) - alpha * next_log_pi
        )
        if K:
            y_cost = (
                batch.cost + discount * not_done * aggregate(q_next[R:], cost_aggregation)
            ).clamp_min(0.0)

    if actor:
        pi_action, log_pi = nets.actor(x, generator=generator)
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


def _as_np(a: Any, name: str, width: int) -> np.ndarray:
    arr = np.asarray(a, dtype=np.float32)
    if arr.ndim == 1:
        arr = arr[None]
    if arr.ndim != 2 or arr.shape[1] != width:
        raise ValueError(f"{name} must have shape (n, {width}), got {np.shape(a)}")
    return arr


def policy_inputs(dims: EnvDims, device: torch.device, obs: Any, goal: Any) -> Tensor:
    """The actor's input ``[obs, goal]`` ``(n, obs_dim + goal_dim)`` from one row or n rows of
    each; ``ValueError`` naming the wrong shape (shared by every learner's ``act``)."""
    o = _as_np(obs, "obs", dims.obs_dim)
    g = (
        _as_np(goal, "goal", dims.goal_dim)
        if dims.goal_dim
        else np.zeros((o.shape[0], 0), np.float32)
    )
    if g.shape[0] != o.shape[0]:
        raise ValueError(
            f"obs and goal must have the same leading size, got {o.shape[0]} and {g.shape[0]}"
        )
    return torch.as_tensor(np.concatenate((o, g), axis=1), device=device)


L = TypeVar("L")


def load_learner(cls: type[L], path: str | Path) -> L:
    """Rebuild a learner of class ``cls`` (with ``algo``, ``config_class`` and
    ``load_state_dict``) from ``save`` output, checking the checkpoint's dims, config, seed and
    state; every failure is a ``ValueError`` naming the JSON file (shared by every learner's
    ``load``)."""
    algo = cls.algo  # type: ignore[attr-defined]
    tensors, meta = load_checkpoint(path, kind=f"learner/{algo}")
    where = repr(str(Path(path).with_name(Path(path).name + ".json")))
    try:
        dims = EnvDims(**meta["dims"])
        config = cls.config_class.from_json(meta["config"])  # type: ignore[attr-defined]
    except LOAD_ERRORS as err:
        raise ValueError(f"checkpoint {where} has malformed dims/config: {err}") from err
    for name, value in (*dataclasses.asdict(dims).items(), ("seed", meta.get("seed", 0))):
        if type(value) is not int or not 0 <= value < 2**63:
            raise ValueError(
                f"checkpoint {where}: {name} must be an integer >= 0, got {value!r:.40}"
            )
    try:
        learner = cls(dims, config, seed=meta.get("seed", 0))  # type: ignore[call-arg]
    except (*LOAD_ERRORS, ValueError, RuntimeError, MemoryError) as err:  # e.g. huge nets
        raise ValueError(
            f"checkpoint {where}: cannot build the learner its config describes "
            f"({type(err).__name__}: {str(err)[:200]})"
        ) from err
    try:
        learner.load_state_dict(tensors, meta)  # type: ignore[attr-defined]
    except (*LOAD_ERRORS, ValueError) as err:
        raise ValueError(
            f"checkpoint {where}: malformed learner state ({type(err).__name__}: {err})"
        ) from err
    return learner


class SAC:
    """Goal-conditioned SAC learner (implements :class:`safe_sac.learner.Learner`)."""

    algo: ClassVar[str] = "sac"
    config_class: ClassVar[type[SACConfig]] = SACConfig
    cost_heads: ClassVar[int] = 0

    def __init__(self, dims: EnvDims, config: SACConfig | None = None, *, seed: int = 0) -> None:
        config = self.config_class() if config is None else config
        if not isinstance(config, self.config_class):
            raise ValueError(
                f"{type(self).__name__} needs a {self.config_class.__name__}, got {type(config).__name__}"
            )
        self.dims = dims
        self.config = config
        self.seed = int(seed)
        self.device = torch.device(config.device)
        init_gen = torch.Generator().manual_seed(self.seed)
        self.nets = SACNets.build(
            dims,
            tuple(int(h) for h in config.hidden_sizes),
            reward_heads=int(config.reward_critics),
            cost_heads=self._cost_heads(),
            log_std_bounds=config.log_std_bounds,
            generator=init_gen,
            goal_frame=config.goal_frame,
        ).to(self.device)
        # Policy noise: its own stream, seeded from the init stream (one seed fixes both).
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
        self.actor_optimizer = torch.optim.Adam(
            self.nets.actor.parameters(), lr=config.actor_lr, fused=True
        )
        self.critic_optimizer = torch.optim.Adam(
            self.nets.critic.parameters(), lr=config.critic_lr, fused=True
        )
        self.alpha_optimizer = torch.optim.Adam([self.log_alpha], lr=config.alpha_lr, fused=True)
        self._fixed_alpha = torch.tensor(float(config.alpha), device=self.device)
        self.batch_request = BatchRequest(
            batch_size=int(config.batch_size), n_step=config.n_step, gamma=config.gamma
        )
        self.updates = 0

    def _cost_heads(self) -> int:
        return 0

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
        """Actions (n, action_dim) in [-1, 1]; stochastic ones use the learner's own generator,
        or the given standard normal ``noise`` (n, action_dim) as the ε of tanh(μ + σ ε)."""
        eps = None if noise is None else torch.as_tensor(np.asarray(noise, np.float32))
        action = self.nets.actor.sample(
            self._inputs(obs, goal),
            deterministic=deterministic,
            generator=self.generator,
            noise=eps,
        )
        out: np.ndarray = action.cpu().numpy()
        return out

    # ------------------------------------------------------------------ learning
    @property
    def alpha(self) -> Tensor:
        """Current entropy coefficient α (a detached scalar tensor)."""
        return self.log_alpha.detach().exp() if self.config.learn_alpha else self._fixed_alpha

    def _lambda(self) -> Tensor | None:
        return None

    def _cost_aggregation(self) -> Aggregation:
        return "min"

    def compute_losses(self, batch: TrainBatch) -> SACLosses:
        """:func:`compute_losses` with this learner's networks, coefficients and noise stream."""
        return compute_losses(
            self.nets,
            batch,
            gamma=self.config.gamma,
            alpha=self.alpha,
            log_alpha=self.log_alpha if self.config.learn_alpha else None,
            target_entropy=self.target_entropy,
            lagrange_lambda=self._lambda(),
            cost_aggregation=self._cost_aggregation(),
            generator=self.generator,
        )

    def update(self, batch: TrainBatch) -> dict[str, float]:
        """One update of critics, actor (and α); returns ``train/...`` metrics."""
        losses = self.compute_losses(batch)
        self.actor_optimizer.zero_grad(set_to_none=True)
        self.critic_optimizer.zero_grad(set_to_none=True)
        if self.config.learn_alpha:
            self.alpha_optimizer.zero_grad(set_to_none=True)
        losses.total().backward()  # type: ignore[no-untyped-call]
        grad_norms = self.clip_gradients(actor=True, critic=True)
        self.critic_optimizer.step()
        self.actor_optimizer.step()
        if self.config.learn_alpha:
            self.alpha_optimizer.step()
        polyak_update(
            self.nets.target_critic.flat_params(), self.nets.critic.flat_params(), self.config.tau
        )
        self.updates += 1
        extra = self._after_update(losses)
        extra.update(grad_norms)
        names = [
            "train/critic_loss",
            "train/actor_loss",
            "train/entropy",
            "train/q_reward",
            "train/alpha",
        ]
        assert losses.actor is not None  # computed with actor=True
        values = [
            losses.critic.detach(),
            losses.actor.detach(),
            -losses.log_prob,
            losses.q_reward,
            self.alpha,
        ]
        if losses.alpha is not None:
            names.append("train/alpha_loss")
            values.append(losses.alpha.detach())
        if losses.cost_critic is not None and losses.q_cost is not None:
            names += ["train/cost_critic_loss", "train/q_cost"]
            values += [losses.cost_critic.detach(), losses.q_cost]
        numbers = torch.stack(values).tolist()  # one conversion for all metrics
        metrics = dict(zip(names, numbers, strict=True))
        metrics.update(extra)
        return metrics

    def _after_update(self, losses: SACLosses) -> dict[str, float]:
        return {}

    def clip_gradients(self, *, actor: bool = False, critic: bool = False) -> dict[str, float]:
        """Clip the actor's and/or the critic's gradients to ``actor_max_grad_norm`` /
        ``critic_max_grad_norm`` (those set); returns their norms before clipping as
        ``train/actor_grad_norm`` / ``train/critic_grad_norm`` (only for the clipped ones)."""
        out: dict[str, float] = {}
        for name, wanted, limit, module in (
            ("actor", actor, self.config.actor_max_grad_norm, self.nets.actor),
            ("critic", critic, self.config.critic_max_grad_norm, self.nets.critic),
        ):
            if wanted and limit is not None:
                norm = torch.nn.utils.clip_grad_norm_(module.parameters(), limit)
                out[f"train/{name}_grad_norm"] = float(norm)
        return out

    def on_env_steps(self, total_env_steps: int) -> None:
        """SAC has no env-step schedule."""

    def on_epoch_end(self, mean_episode_cost: float | None) -> dict[str, float]:
        """SAC has nothing to do per epoch."""
        return {}

    # ------------------------------------------------------------------ persistence
    def state_dict(self) -> tuple[dict[str, Tensor], dict[str, Any]]:
        tensors: dict[str, Tensor] = {}
        tensors.update(module_tensors(self.nets.actor, "actor."))
        tensors.update(module_tensors(self.nets.critic, "critic."))
        tensors.update(module_tensors(self.nets.target_critic, "target_critic."))
        tensors["log_alpha"] = self.log_alpha.detach().clone()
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

    def _optimizers(self) -> dict[str, torch.optim.Optimizer]:
        return {
            "actor": self.actor_optimizer,
            "critic": self.critic_optimizer,
            "alpha": self.alpha_optimizer,
        }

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
        load_module_tensors(self.nets.actor, tensors, "actor.")
        load_module_tensors(self.nets.critic, tensors, "critic.")
        load_module_tensors(self.nets.target_critic, tensors, "target_critic.")
        if "log_alpha" not in tensors or tuple(tensors["log_alpha"].shape) != ():
            raise ValueError("checkpoint has no scalar 'log_alpha' entry")
        with torch.no_grad():
            self.log_alpha.copy_(tensors["log_alpha"])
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
        """Rebuild a learner from :meth:`save` output (config and dims come from the JSON)."""
        return load_learner(cls, path)

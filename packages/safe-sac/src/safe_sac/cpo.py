"""Constrained Policy Optimization (Achiam et al. 2017), the on-policy learner of safe-sac.

Each epoch (:meth:`CPO.update` on a :class:`~safe_sac.rollout.Rollout`):

1. the reward and cost surrogates L_r = mean(ρ Â_r), L_c = mean(ρ Â_c), ρ = π_θ(a|x)/π_k(a|x),
   and their gradients g, b at θ_k;
2. v ≈ H⁻¹g and w ≈ H⁻¹b by conjugate gradient on Fisher-vector products (the Hessian of the mean
   KL(π_k ‖ π_θ) at θ_k, plus ``cg_damping``·I);
3. the step of one of the five cases for c = J_C(π_k) − d (:func:`~safe_sac.cpo_math.cpo_step`),
   with J_C the mean cost of the epoch's finished episodes (``constraint_units='episode'``, the
   default, OmniSafe's), or that divided by their mean length (``'per_step'``, the units of b,
   the gradient of a per-step mean; safety-starter-agents');
4. the backtracking line search (:func:`~safe_sac.cpo_math.line_search`) that accepts a fraction
   only with KL ≤ δ, the cost surrogate's increase ≤ max(−c, 0) and, in the feasible cases, no
   loss of reward surrogate;
5. ``critic_epochs`` passes of minibatch regression of V_r and V_c on their λ-returns;
6. the running input normaliser folds in the epoch's inputs.

The policy is a Gaussian with a state-dependent mean (an MLP of the normalised x = s ‖ g, with
``goal_frame`` the goal-frame features appended to x before the normaliser) and a
state-independent log σ; it acts unsquashed (the env clips its actions to [−1, 1]; :meth:`act`
returns them clipped). Randomness: weight init from ``seed``, action noise and minibatch order
from the learner's generator (in the checkpoint).
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np
import torch
from torch import Tensor, nn
from torch.nn.utils import parameters_to_vector, vector_to_parameters

from safe_sac.cpo_config import CPOConfig
from safe_sac.cpo_math import CPOCase, Trial, conjugate_gradient, cpo_step, line_search
from safe_sac.features import goal_frame_features
from safe_sac.learner import EnvDims
from safe_sac.learner_io import (
    LearnerFiles,
    PolicyActing,
    check_learner_meta,
    checked_config,
    learner_meta,
    load_parts,
    save_parts,
)
from safe_sac.nets import MLP
from safe_sac.optim import Adam
from safe_sac.rollout import Rollout, RolloutStore, RunningNormalizer
from safe_sac.steps import gradient_step

__all__ = ["CPO", "GaussianPolicy", "constraint_value", "gaussian_kl"]

_HALF_LOG_2PI = 0.5 * math.log(2.0 * math.pi)


class GaussianPolicy(nn.Module):
    """π(a | x) = N(μ(x), diag σ²) with μ an MLP and log σ a free parameter."""

    def __init__(
        self,
        in_dim: int,
        hidden_sizes: tuple[int, ...],
        action_dim: int,
        init_log_std: float,
        *,
        generator: torch.Generator,
        activation: str = "relu",
    ) -> None:
        super().__init__()
        self.mean = MLP(
            in_dim, hidden_sizes, action_dim, generator=generator, activation=activation
        )
        self.log_std = nn.Parameter(torch.full((action_dim,), float(init_log_std)))

    def forward(self, x: Tensor) -> tuple[Tensor, Tensor]:
        """(μ (n, a), log σ (a,))."""
        mu: Tensor = self.mean(x)
        return mu, self.log_std

    def log_prob(self, x: Tensor, action: Tensor) -> Tensor:
        mu, log_std = self(x)
        z = (action - mu) * torch.exp(-log_std)
        out: Tensor = (-0.5 * z * z - log_std - _HALF_LOG_2PI).sum(-1)
        return out


def gaussian_kl(mu_old: Tensor, log_std_old: Tensor, mu: Tensor, log_std: Tensor) -> Tensor:
    """Mean over rows of KL(N(μ_old, σ_old²) ‖ N(μ, σ²)), summed over action dims."""
    var_old, var = torch.exp(2 * log_std_old), torch.exp(2 * log_std)
    kl = log_std - log_std_old + (var_old + (mu_old - mu) ** 2) / (2 * var) - 0.5
    return kl.sum(-1).mean()


def constraint_value(
    episode_cost: float | None,
    cost_limit: float,
    units: str,
    episode_length: float | None,
    batch: Rollout,
) -> float:
    """c of the linearised constraint: J_C − d (0 − d before any episode ended), divided by the
    mean episode length for ``units='per_step'`` (see ``CPOConfig.constraint_units``). Before any
    episode ended the length is the rollout's mean segment length (its steps per piece)."""
    c = (0.0 if episode_cost is None else episode_cost) - cost_limit
    if units == "episode":
        return c
    length = episode_length if episode_length is not None else len(batch) / max(batch.segments, 1)
    return c / max(length, 1.0)


class CPO(LearnerFiles, PolicyActing):
    """The CPO learner: policy, reward and cost value critics, input normaliser."""

    algo: ClassVar[str] = "cpo"
    config_class: ClassVar[type[CPOConfig]] = CPOConfig

    def __init__(self, dims: EnvDims, config: CPOConfig | None = None, *, seed: int = 0) -> None:
        self.config = config = checked_config(type(self), config)
        self.dims, self.seed, self.device = dims, int(seed), torch.device(config.device)
        init = torch.Generator().manual_seed(self.seed)
        hidden = tuple(int(h) for h in config.hidden_sizes)
        self.features = goal_frame_features(config.goal_frame, dims.obs_dim, dims.goal_dim)
        d = dims.input_dim + (0 if self.features is None else self.features.extra_dim)
        act = config.activation
        self.policy = GaussianPolicy(
            d, hidden, dims.action_dim, config.init_log_std, generator=init, activation=act
        ).to(self.device)
        self.reward_critic = MLP(d, hidden, 1, generator=init, activation=act).to(self.device)
        self.cost_critic = MLP(d, hidden, 1, generator=init, activation=act).to(self.device)
        self.critic_optimizer = Adam(
            [*self.reward_critic.parameters(), *self.cost_critic.parameters()],
            lr=config.critic_lr,
        )
        self.generator = torch.Generator(device=self.device)
        self.generator.manual_seed(int(torch.randint(0, 2**62, (), generator=init)))
        self.normalizer = RunningNormalizer(d)
        self.updates = 0
        self.last_episode_cost: float | None = None
        self.last_episode_length: float | None = None
        """The mean length of the episodes of the last epoch in which any ended."""
        """J_C of the last epoch that finished an episode (used when an epoch finishes none)."""

    # ------------------------------------------------------------------ acting
    @property
    def cost_budget(self) -> float:
        """The episode cost budget d of CPO's trust-region cost constraint (``cost_limit``)."""
        return float(self.config.cost_limit)

    def _features(self, x: Tensor) -> Tensor:
        """x with the goal-frame features appended (x itself without ``goal_frame``)."""
        return x if self.features is None else self.features(x)

    def _normalised(self, features: Tensor) -> Tensor:
        out: Tensor = self.normalizer(features) if self.config.normalize_obs else features
        return out

    def _inputs(self, x: Tensor) -> Tensor:
        """The networks' input: the features of raw x, normalised (``normalize_obs``)."""
        return self._normalised(self._features(x))

    def action(self, x: Tensor, deterministic: bool, noise: np.ndarray | None) -> Tensor:
        """The mean, or a sample μ + σ ε (ε from the generator or ``noise``), clipped to [−1, 1]."""
        return self.sample(x, deterministic, noise).clamp(-1.0, 1.0)

    @torch.no_grad()
    def sample(self, x: Tensor, deterministic: bool = False, noise: Any = None) -> Tensor:
        """An unclipped action for raw inputs ``x`` (what the rollout stores and scores)."""
        mu, log_std = self.policy.forward(self._inputs(x))
        if deterministic:
            return mu
        if noise is None:
            eps = torch.randn(mu.shape, generator=self.generator, device=self.device)
        else:
            eps = torch.as_tensor(np.asarray(noise, np.float32), device=self.device)
        out: Tensor = mu + torch.exp(log_std) * eps
        return out

    def rollout_policy(self, state: np.ndarray, goal: np.ndarray, noise: Any) -> np.ndarray:
        """The collector's policy callable: unclipped samples for (states, goals)."""
        out: np.ndarray = self.sample(self.act_inputs(state, goal), False, noise).cpu().numpy()
        return out

    def log_prob(self, x: Tensor, action: Tensor) -> Tensor:
        """log π(a | x) for raw inputs (the rollout's behaviour log-probabilities)."""
        return self.policy.log_prob(self._inputs(x), action)

    def values(self, x: Tensor) -> tuple[Tensor, Tensor]:
        """(V_r(x), V_c(x)) for raw inputs."""
        z = self._inputs(x)
        return self.reward_critic(z).squeeze(-1), self.cost_critic(z).squeeze(-1)

    def finish_rollout(
        self,
        store: RolloutStore,
        mean_episode_cost: float | None,
        mean_episode_length: float | None = None,
    ) -> Rollout:
        """The epoch's rollout: behaviour log-probabilities, values and GAE (this config's γ, λ)."""
        cfg = self.config
        return store.finish(
            self.log_prob,
            self.values,
            gamma=cfg.gamma,
            lam=cfg.lam,
            cost_gamma=cfg.cost_gamma,
            cost_lam=cfg.cost_lam,
            mean_episode_cost=mean_episode_cost,
            device=self.device,
            mean_episode_length=mean_episode_length,
        )

    # ------------------------------------------------------------------ learning
    def _surrogates(self, z: Tensor, batch: Rollout) -> tuple[Tensor, Tensor]:
        ratio = torch.exp(self.policy.log_prob(z, batch.action) - batch.log_prob)
        return (ratio * batch.reward_advantage).mean(), (ratio * batch.cost_advantage).mean()

    def _flat_grad(self, value: Tensor, retain: bool = False, create: bool = False) -> Tensor:
        grads = torch.autograd.grad(
            value, list(self.policy.parameters()), retain_graph=retain, create_graph=create
        )
        return torch.cat([g.reshape(-1) for g in grads])

    def update(self, batch: Rollout) -> dict[str, float]:
        """One CPO epoch update (module docstring); returns ``train/...`` metrics."""
        cfg = self.config
        features = self._features(batch.obs)  # once: the update and the normaliser
        z = self._normalised(features)
        params = list(self.policy.parameters())
        theta_old = parameters_to_vector(params).detach()
        with torch.no_grad():
            mu_old, log_std_old = (t.detach() for t in self.policy(z))
        reward_sur, cost_sur = self._surrogates(z, batch)
        g = self._flat_grad(reward_sur, retain=True)
        b = self._flat_grad(cost_sur)

        def fisher_vector(v: Tensor) -> Tensor:
            mu, log_std = self.policy(z)
            kl = gaussian_kl(mu_old, log_std_old, mu, log_std)
            grad_kl = self._flat_grad(kl, retain=True, create=True)
            return self._flat_grad(torch.dot(grad_kl, v)) + cfg.cg_damping * v

        v = conjugate_gradient(fisher_vector, g, cfg.cg_iters)
        w = conjugate_gradient(fisher_vector, b, cfg.cg_iters)
        q = float(torch.dot(v, fisher_vector(v)))
        episode_cost = batch.mean_episode_cost
        if episode_cost is not None:
            self.last_episode_cost = float(episode_cost)
        if batch.mean_episode_length is not None:
            self.last_episode_length = float(batch.mean_episode_length)
        known = self.last_episode_cost
        c = constraint_value(
            known, cfg.cost_limit, cfg.constraint_units, self.last_episode_length, batch
        )
        step = cpo_step(g, b, v, w, q, c, cfg.target_kl)
        reward_before, cost_before = float(reward_sur.detach()), float(cost_sur.detach())

        def try_step(fraction: float) -> Trial:
            vector_to_parameters(theta_old + fraction * step.direction, params)
            with torch.no_grad():
                r_new, c_new = self._surrogates(z, batch)
                mu, log_std = self.policy(z)
                kl = gaussian_kl(mu_old, log_std_old, mu, log_std)
            vector_to_parameters(theta_old, params)
            return Trial(float(kl), float(r_new) - reward_before, float(c_new) - cost_before)

        search = line_search(
            try_step,
            feasible=step.case.feasible,
            cost_allowance=max(-c, 0.0),
            target_kl=cfg.target_kl,
            steps=cfg.line_search_steps,
            decay=cfg.line_search_decay,
        )
        with torch.no_grad():
            vector_to_parameters(theta_old + search.fraction * step.direction, params)
        critic_metrics = self._update_critics(batch, z)
        if cfg.normalize_obs:
            self.normalizer.update(features)
        self.updates += 1
        last = search.last
        return {
            "train/cpo_case": float(int(step.case)),
            "train/infeasible": float(step.case < CPOCase.CONSTRAINT_CUTS_REGION),
            "train/constraint_c": c,
            "train/epoch_cost_known": float(episode_cost is not None),
            "train/line_search_accepted_at": float(search.accepted_at),
            "train/step_fraction": search.fraction,
            "train/kl": float("nan") if last is None or search.accepted_at == 0 else last.kl,
            "train/lambda_star": step.lagrange_kl,
            "train/nu_star": step.lagrange_cost,
            "train/reward_surrogate": reward_before,
            "train/cost_surrogate": cost_before,
            "train/policy_std": float(torch.exp(self.policy.log_std.detach()).mean()),
            **critic_metrics,
        }

    def _update_critics(self, batch: Rollout, z: Tensor) -> dict[str, float]:
        """``critic_epochs`` shuffled passes of minibatch MSE regression on the λ-returns."""
        cfg = self.config
        n = len(batch)
        size = min(cfg.critic_batch_size, n)
        z = z.detach()
        total_r = total_c = 0.0
        steps = 0
        for _ in range(cfg.critic_epochs):
            order = torch.randperm(n, generator=self.generator, device=self.device)
            for start in range(0, n - size + 1, size):  # whole minibatches only
                idx = order[start : start + size]
                v_r = self.reward_critic(z[idx]).squeeze(-1)
                v_c = self.cost_critic(z[idx]).squeeze(-1)
                loss_r = ((v_r - batch.reward_return[idx]) ** 2).mean()
                loss_c = ((v_c - batch.cost_return[idx]) ** 2).mean()
                gradient_step(loss_r + loss_c, [self.critic_optimizer])
                total_r += float(loss_r.detach())
                total_c += float(loss_c.detach())
                steps += 1
        return {
            "train/reward_critic_loss": total_r / max(steps, 1),
            "train/cost_critic_loss": total_c / max(steps, 1),
        }

    def on_env_steps(self, total_env_steps: int) -> None:
        """CPO has no env-step schedule."""

    def on_epoch_end(self, mean_episode_cost: float | None) -> dict[str, float]:
        """Nothing: the epoch's cost comes with its rollout (:attr:`Rollout.mean_episode_cost`)."""
        return {}

    # ------------------------------------------------------------------ persistence
    def _parts(self) -> dict[str, Any]:
        """The modules, optimizer and generator of the checkpoint (save_parts' keywords)."""
        modules = {"policy": self.policy, "reward_critic": self.reward_critic}
        modules["cost_critic"] = self.cost_critic
        return {
            "modules": modules,
            "optimizers": {"critic": self.critic_optimizer},
            "generator": self.generator,
        }

    def state_dict(self) -> tuple[dict[str, Tensor], dict[str, Any]]:
        tensors, groups = save_parts(**self._parts())
        tensors.update(self.normalizer.tensors("normalizer."))
        meta = learner_meta(self, groups)
        meta["last_episode_cost"] = self.last_episode_cost
        meta["last_episode_length"] = self.last_episode_length
        return tensors, meta

    def load_state_dict(self, tensors: dict[str, Tensor], meta: dict[str, Any]) -> None:
        check_learner_meta(self, meta)
        load_parts(tensors, meta.get("param_groups", {}), **self._parts())
        self.normalizer.load(tensors, "normalizer.")
        cost = meta.get("last_episode_cost")
        if cost is not None and not (
            isinstance(cost, int | float) and not isinstance(cost, bool) and math.isfinite(cost)
        ):
            raise ValueError(f"last_episode_cost must be a finite number or null, got {cost!r}")
        self.last_episode_cost = None if cost is None else float(cost)
        length = meta.get("last_episode_length")  # absent in checkpoints of earlier releases
        if length is not None and not (
            isinstance(length, int | float)
            and not isinstance(length, bool)
            and math.isfinite(length)
            and length > 0
        ):
            raise ValueError(
                f"last_episode_length must be a finite number > 0 or null, got {length!r}"
            )
        self.last_episode_length = None if length is None else float(length)
        self.updates = int(meta.get("updates", 0))

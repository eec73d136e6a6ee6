"""S independent seeds of SAC or SAC-Lag trained by one set of stacked networks.

Small networks on a CPU are bound by per-op dispatch, not FLOPs: S seeds cost about as much as
one when every layer of every seed is one batched matmul. :class:`SeedBatch` takes S ordinary
single-seed learners (:class:`~safe_sac.sac.SAC` / :class:`~safe_sac.sac_lag.SACLag`, same
config and env dims), stacks their weights along a leading seed axis and turns each learner's
own parameters into views of its slice. So each learner still acts, evaluates and saves itself
as it does alone, and its checkpoint is an ordinary one; only the update is shared:
:meth:`SeedBatch.update` runs one forward and one backward for all seeds.

Nothing but the arithmetic is shared. Each seed keeps its own batch, its policy-noise generator
(the learner's, drawn in the single learner's order), its α, its :class:`LagrangeConstraint`
(λ and its schedule), its gradient-clipping norm and its Adam state (:class:`StackedAdam`, one
step count per seed). A seed whose update is not due (``batches[s] is None``) is left exactly as
it was: its noise is not drawn and its Adam step is masked out.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, ClassVar

import torch
from torch import Tensor, nn

from safe_sac.actor_critic import ActorCritic
from safe_sac.constraint import LagrangeConstraint
from safe_sac.learner import TrainBatch
from safe_sac.nets import squashed_log_prob
from safe_sac.optim import Adam, AnyOptimizer
from safe_sac.sac import SAC
from safe_sac.sac_config import Aggregation
from safe_sac.sac_lag import SACLag
from safe_sac.sac_ncmp import SACNCMP, risk_hinge
from safe_sac.sac_ncmp_config import SACNCMPConfig

__all__ = [
    "SACNCMPSeedBatch",
    "SeedBatch",
    "StackedAdam",
    "clip_per_seed",
    "seed_views",
    "stack_batches",
    "stack_lists",
]


def _aggregate(values: Tensor, how: Aggregation, dim: int) -> Tensor:
    if how == "min":
        return values.amin(dim=dim)
    if how == "max":
        return values.amax(dim=dim)
    if how == "mean":
        return values.mean(dim=dim)
    raise ValueError(f"cost_aggregation must be 'min', 'max' or 'mean', got {how!r}")


def _stack_params(params: Sequence[nn.Parameter], requires_grad: bool) -> nn.Parameter:
    return nn.Parameter(
        torch.stack([p.detach() for p in params]).contiguous(), requires_grad=requires_grad
    )


def stack_lists(lists: Sequence[nn.ParameterList], requires_grad: bool) -> list[nn.Parameter]:
    """Parameter i of every seed's list, stacked along a new leading seed axis, for each i."""
    return [_stack_params(group, requires_grad) for group in zip(*lists, strict=True)]


def seed_views(
    lists: Sequence[nn.ParameterList], stacked: Sequence[nn.Parameter], requires_grad: bool
) -> None:
    """Replace parameter i of every seed's list by a view of slice [s] of ``stacked[i]``."""
    for s, plist in enumerate(lists):
        for i, big in enumerate(stacked):
            plist[i] = nn.Parameter(big.detach()[s], requires_grad=requires_grad)


def clip_per_seed(params: Sequence[Tensor], seeds: int, limit: float | None) -> Tensor:
    """Each seed's gradient norm over stacked ``params`` (S,), and with a ``limit`` each seed's
    gradients clipped to it in place (:func:`torch.nn.utils.clip_grad_norm_`'s rule, per seed)."""
    grads = [p.grad for p in params if p.grad is not None]
    norms = torch.stack([g.reshape(seeds, -1).square().sum(dim=1) for g in grads]).sum(0).sqrt()
    if limit is not None:
        coef = (float(limit) / (norms + 1e-6)).clamp(max=1.0)
        for g in grads:
            g.mul_(coef.view((seeds,) + (1,) * (g.dim() - 1)))
    return norms


class StackedAdam:
    """Adam (torch's defaults: no weight decay, no amsgrad) on parameters with a leading seed axis.

    Adam is elementwise, so one stacked Adam is S Adams; only the step count, and with it the
    bias correction, is per seed. ``step(active)`` updates the seeds marked in ``active`` and
    leaves the others (their parameters, moments and step count) untouched."""

    def __init__(
        self,
        params: Sequence[Tensor],
        *,
        lr: float,
        betas: tuple[float, float] = (0.9, 0.999),
        eps: float = 1e-8,
    ) -> None:
        self.params = list(params)
        self.seeds = int(self.params[0].shape[0])
        self.lr, self.betas, self.eps = float(lr), (float(betas[0]), float(betas[1])), float(eps)
        self.exp_avg = [torch.zeros_like(p) for p in self.params]
        self.exp_avg_sq = [torch.zeros_like(p) for p in self.params]
        self.steps = torch.zeros(self.seeds, dtype=torch.float64, device=self.params[0].device)
        """Adam steps taken so far, per seed."""

    def zero_grad(self) -> None:
        for p in self.params:
            p.grad = None

    @torch.no_grad()
    def step(self, active: Tensor) -> None:
        """One Adam step of the seeds where ``active`` (S,) is true."""
        b1, b2 = self.betas
        mask = active.to(device=self.steps.device, dtype=torch.float64)
        self.steps += mask
        steps = self.steps.clamp_min(1.0)
        step_size = (self.lr / (1.0 - b1**steps)) * mask
        inv_bc2 = 1.0 / torch.sqrt(1.0 - b2**steps)
        columns = torch.stack(((1.0 - b1) * mask, (1.0 - b2) * mask, inv_bc2, -step_size))
        columns = columns.to(self.params[0].dtype)
        views: dict[int, list[Tensor]] = {}

        def per_seed(k: int) -> list[Tensor]:
            out = []
            for p in self.params:
                if p.dim() not in views:
                    shape = (self.seeds,) + (1,) * (p.dim() - 1)
                    views[p.dim()] = [columns[j].view(shape) for j in range(4)]
                out.append(views[p.dim()][k])
            return out

        grads = [p.grad if p.grad is not None else torch.zeros_like(p) for p in self.params]
        torch._foreach_lerp_(self.exp_avg, grads, per_seed(0))
        torch._foreach_lerp_(self.exp_avg_sq, torch._foreach_mul(grads, grads), per_seed(1))
        denom = torch._foreach_sqrt(self.exp_avg_sq)
        torch._foreach_mul_(denom, per_seed(2))
        torch._foreach_add_(denom, self.eps)
        delta = torch._foreach_div(self.exp_avg, denom)
        torch._foreach_mul_(delta, per_seed(3))
        torch._foreach_add_(self.params, delta)

    # ------------------------------------------------------------------ single-seed state
    def load_seed(self, s: int, optimizer: AnyOptimizer) -> None:
        """Copy seed ``s``'s state from a single-seed Adam over the slice-[s] parameters."""
        params = [p for g in optimizer.param_groups for p in g["params"]]
        shapes = [tuple(p.shape) for p in params]
        if shapes != [tuple(p.shape[1:]) for p in self.params]:
            raise ValueError(
                f"seed {s}'s optimizer holds parameters of shapes {shapes}, the stack "
                f"{[tuple(p.shape[1:]) for p in self.params]}"
            )
        with torch.no_grad():
            for i, p in enumerate(params):
                state = optimizer.state.get(p, {})
                if "exp_avg" in state:
                    self.exp_avg[i][s].copy_(state["exp_avg"])
                    self.exp_avg_sq[i][s].copy_(state["exp_avg_sq"])
                    self.steps[s] = float(state["step"])
                else:
                    self.exp_avg[i][s].zero_()
                    self.exp_avg_sq[i][s].zero_()
                    self.steps[s] = 0.0

    def store_seed(self, s: int, optimizer: AnyOptimizer) -> None:
        """Write seed ``s``'s state into a single-seed Adam (as if it had taken the steps)."""
        params = [p for g in optimizer.param_groups for p in g["params"]]
        optimizer.state.clear()
        if float(self.steps[s]) == 0.0:
            return
        for i, p in enumerate(params):
            optimizer.state[p] = {
                "step": torch.tensor(float(self.steps[s]), dtype=torch.float32, device=p.device),
                "exp_avg": self.exp_avg[i][s].clone(),
                "exp_avg_sq": self.exp_avg_sq[i][s].clone(),
            }


def stack_batches(batches: Sequence[TrainBatch | None], state_samples: bool = False) -> TrainBatch:
    """One :class:`TrainBatch` with a leading seed axis (S, B, ...); a None (a seed whose update
    is not due) is a batch of zeros of the same shapes. ``state_samples``: the batches carry
    them (SPEIS' subgoal candidates) and they are stacked too; else a batch with them is refused."""
    first = next(b for b in batches if b is not None)
    if (first.state_samples is not None) != state_samples:
        raise ValueError(
            "these seed-batched updates take state_samples"
            if state_samples
            else "seed-batched SAC updates take no state_samples"
        )

    def field(name: str) -> Tensor:
        ref: Tensor = getattr(first, name)
        return torch.stack(
            [ref.new_zeros(ref.shape) if b is None else getattr(b, name) for b in batches]
        )

    discount = None if first.discount is None else field("discount")
    return TrainBatch(
        obs=field("obs"),
        action=field("action"),
        reward=field("reward"),
        cost=field("cost"),
        next_obs=field("next_obs"),
        goal=field("goal"),
        terminated=field("terminated"),
        truncated=field("truncated"),
        discount=discount,
        state_samples=field("state_samples") if state_samples else None,
    )


class SeedBatch:
    """S single-seed SAC / SAC-Lag learners updated together (see the module docstring).

    Building it stacks the learners' current state (fresh or loaded from checkpoints) and makes
    their parameters, target weights and ``log_alpha`` views of the stack. From then on the
    learners act, evaluate and save as before but are updated only through :meth:`update`;
    call :meth:`sync_learners` before saving one (it writes the seed's Adam state into the
    learner's own optimizers; :class:`~safe_sac.seed_trainer.SeedBatchTrainer` does so before
    every checkpoint)."""

    learner_types: ClassVar[tuple[type, ...]] = (SAC, SACLag)
    """The learner classes this batch stacks (a subclass for another learner names its own)."""

    def __init__(self, learners: Sequence[Any]) -> None:
        learners = list(learners)
        if not learners:
            raise ValueError("SeedBatch needs at least one learner, got none")
        first = learners[0]
        for learner in learners:
            if type(learner) not in self.learner_types:
                names = " and ".join(t.__name__ for t in self.learner_types)
                raise ValueError(
                    f"{type(self).__name__} batches {names} learners, got {type(learner).__name__}"
                )
            if type(learner) is not type(first) or learner.config != first.config:
                raise ValueError("seed-batched learners must share one algorithm and one config")
            if learner.dims != first.dims:
                raise ValueError(f"seed-batched learners must share env dims, got {learner.dims}")
        self.learners = learners
        self.seeds = len(learners)
        self.config = first.config
        self.device = first.device
        self.reward_heads = first.nets.reward_heads
        self.cost_heads = first.nets.cost_heads
        self.action_dim = first.dims.action_dim
        actor0 = first.nets.actor
        critic0 = first.nets.critic
        self.actor_features = actor0.features
        self.critic_features = critic0.features
        self.log_std_bounds = actor0.log_std_bounds
        self.heads = critic0.heads
        self.hidden0 = critic0.hidden0

        actors = [lr.nets.actor.net for lr in learners]
        critics = [lr.nets.critic for lr in learners]
        targets = [lr.nets.target_critic for lr in learners]
        self.actor_w = stack_lists([m.weights for m in actors], True)
        self.actor_b = stack_lists([m.biases for m in actors], True)
        self.critic_w = stack_lists([m.weights for m in critics], True)
        self.critic_b = stack_lists([m.biases for m in critics], True)
        self.target_w = stack_lists([m.weights for m in targets], False)
        self.target_b = stack_lists([m.biases for m in targets], False)
        self.log_alpha = _stack_params([lr.core.log_alpha for lr in learners], True)
        self.fixed_alpha = torch.stack([lr.core._fixed_alpha for lr in learners])
        self.target_entropy = first.core.target_entropy

        cfg = self.config
        self.actor_opt = StackedAdam([*self.actor_w, *self.actor_b], lr=cfg.actor_lr)
        self.critic_opt = StackedAdam([*self.critic_w, *self.critic_b], lr=cfg.critic_lr)
        self.alpha_opt = StackedAdam([self.log_alpha], lr=cfg.alpha_lr)
        for s, learner in enumerate(learners):
            core = learner.core
            self.actor_opt.load_seed(s, core.actor_optimizer)
            self.critic_opt.load_seed(s, core.critic_optimizer)
            self.alpha_opt.load_seed(s, core.alpha_optimizer)
        # the learners' own tensors become views of their slices
        seed_views([m.weights for m in actors], self.actor_w, True)
        seed_views([m.biases for m in actors], self.actor_b, True)
        seed_views([m.weights for m in critics], self.critic_w, True)
        seed_views([m.biases for m in critics], self.critic_b, True)
        seed_views([m.weights for m in targets], self.target_w, False)
        seed_views([m.biases for m in targets], self.target_b, False)
        for s, learner in enumerate(learners):
            _rebind_core(learner.core, nn.Parameter(self.log_alpha.detach()[s]))
        self.sync_learners()  # the rebuilt optimizers hold the state the learners came with

    # ------------------------------------------------------------------ networks
    def _mlp(self, x: Tensor, weights: Sequence[Tensor], biases: Sequence[Tensor]) -> Tensor:
        n = len(weights)
        for i, (w, b) in enumerate(zip(weights, biases, strict=True)):
            x = torch.baddbmm(b.unsqueeze(1), x, w)
            if i < n - 1:
                x = torch.relu_(x)
        return x

    def _actor(self, x: Tensor, eps: Tensor) -> tuple[Tensor, Tensor]:
        """Batched :meth:`SquashedGaussianActor.forward` with the given standard normal ``eps``."""
        if self.actor_features is not None:
            x = self.actor_features(x)
        out = self._mlp(x, self.actor_w, self.actor_b)
        A = self.action_dim
        mean, log_std = out[..., :A], out[..., A:].clamp(*self.log_std_bounds)
        u = mean + log_std.exp() * eps
        return torch.tanh(u), squashed_log_prob(u, eps, log_std)

    def _per_head(self, w: Tensor) -> Tensor:
        """A first-layer weight (S, n, heads·hidden) as (S, heads, n, hidden) (a view)."""
        S, n = w.shape[0], w.shape[1]
        return w.view(S, n, self.heads, self.hidden0).transpose(1, 2)

    def _projection(self, x: Tensor, weights: Sequence[Tensor], biases: Sequence[Tensor]) -> Tensor:
        """The first layer's state-goal part with its bias, per head: (S, heads, B, hidden)."""
        if self.critic_features is not None:
            x = self.critic_features(x)
        S = x.shape[0]
        bias = biases[0].view(S, self.heads, 1, self.hidden0)
        return torch.matmul(x.unsqueeze(1), self._per_head(weights[0])).add_(bias)

    def _critic(
        self,
        projection: Tensor,
        action: Tensor,
        weights: Sequence[Tensor],
        biases: Sequence[Tensor],
    ) -> Tensor:
        """Batched :meth:`EnsembleCritic.forward` from a precomputed projection, (S, heads, B).

        Heads are laid out (S, heads, B, hidden) from the first layer on, so every later layer
        is one ``baddbmm`` over S·heads matrices with no transposed copy of the activations."""
        S, B = action.shape[0], action.shape[1]
        H, width = self.heads, self.hidden0
        h = torch.relu_(projection + torch.matmul(action.unsqueeze(1), self._per_head(weights[1])))
        h = h.view(S * H, B, width)
        rest = list(zip(weights[2:], biases[1:], strict=True))
        for i, (w, b) in enumerate(rest):
            h = torch.baddbmm(
                b.reshape(S * H, 1, b.shape[-1]), h, w.reshape(S * H, w.shape[-2], w.shape[-1])
            )
            if i < len(rest) - 1:
                h = torch.relu_(h)
        return h.view(S, H, B)

    # ------------------------------------------------------------------ the update
    def _alpha(self) -> Tensor:
        return self.log_alpha.detach().exp() if self.config.learn_alpha else self.fixed_alpha

    def _noise(self, active: Sequence[bool], batch: int) -> tuple[Tensor, Tensor]:
        """Each active seed's two draws of ε (B, action_dim), in :func:`compute_losses`' order
        (a' on s' first, then a on s), from the seed's own generator; zeros for the others."""
        shape = (batch, self.action_dim)
        first, second = [], []
        for learner, on in zip(self.learners, active, strict=True):
            if on:
                g = learner.core.generator
                first.append(torch.randn(shape, generator=g, device=self.device))
                second.append(torch.randn(shape, generator=g, device=self.device))
            else:
                zeros = torch.zeros(shape, device=self.device)
                first.append(zeros)
                second.append(zeros)
        return torch.stack(first), torch.stack(second)

    def critic_targets(
        self, batch: TrainBatch, eps_next: Tensor, alpha: Tensor
    ) -> tuple[Tensor, Tensor | None]:
        """Every seed's critic targets y_r and y_c (S, B; y_c None without cost heads) at
        a' ~ π(s') drawn with ``eps_next``, entropy bonus ``alpha`` (S,), without gradient."""
        cfg = self.config
        R = self.reward_heads
        next_x = torch.cat((batch.next_obs, batch.goal), dim=-1)
        with torch.no_grad():
            next_action, next_log_pi = self._actor(self._actor_input(next_x), eps_next)
            q_next = self._critic(
                self._projection(next_x, self.target_w, self.target_b),
                next_action,
                self.target_w,
                self.target_b,
            )
            discount = cfg.gamma if batch.discount is None else batch.discount
            bootstrap = discount * (1.0 - batch.terminated)
            entropy = alpha[:, None] * next_log_pi
            y_reward = batch.reward + bootstrap * (q_next[:, :R].amin(dim=1) - entropy)
            if not self.cost_heads:
                return y_reward, None
            q_next_cost = _aggregate(q_next[:, R:], self._cost_aggregation(), dim=1)
            return y_reward, self._cost_target(batch.cost, bootstrap, q_next_cost, entropy)

    def losses(self, batch: TrainBatch, active: Sequence[bool]) -> dict[str, Tensor]:
        """Every seed's SAC / SAC-Lag losses (:func:`safe_sac.sac_losses.compute_losses`, per
        seed: each entry (S,)); ``total`` sums them over the seeds (one backward for all)."""
        R, K = self.reward_heads, self.cost_heads
        eps_next, eps_pi = self._noise(active, batch.obs.shape[1])
        alpha = self._alpha()
        x = torch.cat((batch.obs, batch.goal), dim=-1)
        y_reward, y_cost = self.critic_targets(batch, eps_next, alpha)
        pi_action, log_pi = self._actor(self._actor_input(x), eps_pi)
        projection = self._projection(x, self.critic_w, self.critic_b)
        q = self._critic(projection, batch.action, self.critic_w, self.critic_b)
        out: dict[str, Tensor] = {}
        out["critic"] = 0.5 * (q[:, :R] - y_reward[:, None]).square().mean(dim=2).sum(dim=1)
        total = out["critic"]
        detached_w = [w.detach() for w in self.critic_w]
        detached_b = [b.detach() for b in self.critic_b]
        q_pi = self._critic(projection.detach(), pi_action, detached_w, detached_b)
        q_reward_pi = q_pi[:, :R].amin(dim=1)
        objective = alpha[:, None] * log_pi - q_reward_pi
        if K:
            assert y_cost is not None
            out["cost_critic"] = 0.5 * (q[:, R:] - y_cost[:, None]).square().mean(dim=2).sum(1)
            total = total + out["cost_critic"]
            q_cost_pi = _aggregate(q_pi[:, R:], self._cost_aggregation(), dim=1)
            out["q_cost"] = q_cost_pi.detach().mean(dim=1)
            objective = objective + self._cost_objective(q_cost_pi)
        out["actor"] = objective.mean(dim=1)
        total = total + out["actor"]
        if self.config.learn_alpha:
            out["alpha"] = -(
                self.log_alpha[:, None] * (log_pi.detach() + self.target_entropy)
            ).mean(dim=1)
            total = total + out["alpha"]
        out["log_prob"] = log_pi.detach().mean(dim=1)
        out["q_reward"] = q_reward_pi.detach().mean(dim=1)
        out["total"] = total.sum()
        return out

    # the hooks a learner with other cost terms overrides (SACNCMPSeedBatch)
    def _actor_input(self, x: Tensor) -> Tensor:
        """The actor's input from s ‖ g, (S, B, ·): s ‖ g itself."""
        return x

    def _cost_target(
        self, cost: Tensor, bootstrap: Tensor, q_next_cost: Tensor, next_entropy: Tensor
    ) -> Tensor:
        """y_c (S, B): max(0, c + γ(1 − term) agg Q_c^tgt(s', a'))."""
        return (cost + bootstrap * q_next_cost).clamp_min(0.0)

    def _cost_objective(self, q_cost_pi: Tensor) -> Tensor:
        """The actor objective's cost term per sample (S, B): λ agg Q_c(s, π(s))."""
        lam = torch.stack([c.value for c in self._constraints()]).to(self.device)
        return lam[:, None] * q_cost_pi

    def _constraints(self) -> list[LagrangeConstraint]:
        out = [lr.constraint for lr in self.learners]
        if any(c is None for c in out):
            raise ValueError("cost critics without a constraint: not a SAC-Lag seed batch")
        return [c for c in out if c is not None]

    def _cost_aggregation(self) -> Aggregation:
        agg: Aggregation = getattr(self.config, "cost_aggregation", "min")
        return agg

    def _clip(self, params: Sequence[Tensor], limit: float | None) -> Tensor | None:
        """Per-seed :func:`torch.nn.utils.clip_grad_norm_`: the (S,) norms before clipping
        (None, and no clipping, without a limit)."""
        return None if limit is None else clip_per_seed(params, self.seeds, limit)

    def update(self, batches: Sequence[TrainBatch | None]) -> list[dict[str, float] | None]:
        """One update of every seed whose batch is given (None: that seed is left as it was);
        each updated seed's ``train/...`` metrics, as its single learner's ``update`` returns."""
        if len(batches) != self.seeds:
            raise ValueError(
                f"batches must hold one entry per seed ({self.seeds}), got {len(batches)}"
            )
        active = [b is not None for b in batches]
        if not any(active):
            return [None] * self.seeds
        mask = torch.tensor(active, device=self.device)
        stacked = stack_batches(batches)
        losses = self.losses(stacked, active)
        for opt in (self.critic_opt, self.actor_opt, self.alpha_opt):
            opt.zero_grad()
        losses["total"].backward()  # type: ignore[no-untyped-call]
        cfg = self.config
        actor_norm = self._clip([*self.actor_w, *self.actor_b], cfg.actor_max_grad_norm)
        critic_norm = self._clip([*self.critic_w, *self.critic_b], cfg.critic_max_grad_norm)
        self.critic_opt.step(mask)
        self.actor_opt.step(mask)
        if cfg.learn_alpha:
            self.alpha_opt.step(mask)
        weight = cfg.tau * mask.to(self.target_w[0].dtype)
        with torch.no_grad():
            targets: list[Tensor] = [*self.target_w, *self.target_b]
            sources: list[Tensor] = [*self.critic_w, *self.critic_b]
            weights = [weight.view((self.seeds,) + (1,) * (t.dim() - 1)) for t in targets]
            torch._foreach_lerp_(targets, [s.detach() for s in sources], weights)
        return self._metrics(losses, active, actor_norm, critic_norm)

    def _metrics(
        self,
        losses: dict[str, Tensor],
        active: Sequence[bool],
        actor_norm: Tensor | None,
        critic_norm: Tensor | None,
    ) -> list[dict[str, float] | None]:
        alpha = self._alpha()
        names = {
            "train/critic_loss": losses["critic"],
            "train/actor_loss": losses["actor"],
            "train/entropy": -losses["log_prob"],
            "train/q_reward": losses["q_reward"],
            "train/alpha": alpha,
        }
        if "alpha" in losses:
            names["train/alpha_loss"] = losses["alpha"]
        names.update(self._cost_metrics(losses))
        if actor_norm is not None:
            names["train/actor_grad_norm"] = actor_norm
        if critic_norm is not None:
            names["train/critic_grad_norm"] = critic_norm
        table = torch.stack([v.detach().float().cpu() for v in names.values()], dim=1).tolist()
        q_cost = losses.get("q_cost")
        out: list[dict[str, float] | None] = []
        for s, (learner, on) in enumerate(zip(self.learners, active, strict=True)):
            if not on:
                out.append(None)
                continue
            learner.updates += 1
            metrics = dict(zip(names, table[s], strict=True))
            if learner.constraint is not None:
                assert q_cost is not None
                learner.constraint.on_update(q_cost[s].detach())
                metrics.update(learner.constraint.metrics())
            out.append(metrics)
        return out

    def _cost_metrics(self, losses: dict[str, Tensor]) -> dict[str, Tensor]:
        """The cost critics' ``train/...`` metrics per seed (S,) each (none without them)."""
        if "cost_critic" not in losses:
            return {}
        return {"train/cost_critic_loss": losses["cost_critic"], "train/q_cost": losses["q_cost"]}

    # ------------------------------------------------------------------ checkpoints
    def sync_learners(self) -> None:
        """Write every seed's Adam state into its learner's own optimizers (weights, targets and
        ``log_alpha`` are views already), so that ``learner.save`` / ``state_dict`` is current."""
        for s, learner in enumerate(self.learners):
            core = learner.core
            self.actor_opt.store_seed(s, core.actor_optimizer)
            self.critic_opt.store_seed(s, core.critic_optimizer)
            self.alpha_opt.store_seed(s, core.alpha_optimizer)


def _rebind_core(core: ActorCritic, log_alpha: nn.Parameter) -> None:
    """Point an :class:`ActorCritic`'s ``log_alpha`` at a new (view) parameter and rebuild its
    three optimizers over its current parameters (empty state; :meth:`SeedBatch.sync_learners`
    fills it)."""
    cfg = core.config
    core.log_alpha = log_alpha
    core.actor_optimizer = Adam(core.nets.actor.parameters(), lr=cfg.actor_lr, fused=True)
    core.critic_optimizer = Adam(core.nets.critic.parameters(), lr=cfg.critic_lr, fused=True)
    core.alpha_optimizer = Adam([core.log_alpha], lr=cfg.alpha_lr, fused=True)


class SACNCMPSeedBatch(SeedBatch):
    """S single-seed :class:`~safe_sac.sac_ncmp.SACNCMP` learners updated together: SAC with
    risk critics in place of cost critics, the actor conditioned on Δ and the hinge
    κ relu(R − Δ) in place of λ Q_c (:meth:`SACNCMP.compute_losses`, per seed).

    ``risk_target_polyak = False`` (the reward heads' targets alone) is refused."""

    learner_types: ClassVar[tuple[type, ...]] = (SACNCMP,)

    def __init__(self, learners: Sequence[Any]) -> None:
        learners = list(learners)
        for learner in learners:
            if isinstance(learner, SACNCMP) and not learner.config.risk_target_polyak:
                raise ValueError(
                    "seed-batched SAC-NCMP supports risk_target_polyak = True only, got False "
                    "(train these seeds one by one with --seed)"
                )
        super().__init__(learners)
        cfg: SACNCMPConfig = self.config
        self.ncmp: SACNCMPConfig = cfg
        self._hinge_active = torch.zeros(self.seeds)

    def _cost_aggregation(self) -> Aggregation:
        return self.ncmp.risk_aggregation

    def _actor_input(self, x: Tensor) -> Tensor:
        if not self.ncmp.condition_on_bound:
            return x
        bound = torch.full((*x.shape[:-1], 1), float(self.ncmp.risk_bound), device=x.device)
        return torch.cat((x, bound), dim=-1)

    def _cost_target(
        self, cost: Tensor, bootstrap: Tensor, q_next_cost: Tensor, next_entropy: Tensor
    ) -> Tensor:
        how = self.ncmp.risk_target
        if how == "clamped":
            return (cost + bootstrap * q_next_cost).clamp_min(0.0)
        if how == "chance":
            return cost + (1.0 - cost) * bootstrap * q_next_cost
        return cost + bootstrap * (q_next_cost - next_entropy)  # "additive_entropy"

    def _cost_objective(self, q_cost_pi: Tensor) -> Tensor:
        cfg = self.ncmp
        probability = cfg.risk_target == "chance"
        hinge = risk_hinge(q_cost_pi, cfg.risk_bound, cfg.risk_coeff, probability=probability)
        self._hinge_active = (hinge > 0.0).float().mean(dim=1).detach()
        return hinge

    def losses(self, batch: TrainBatch, active: Sequence[bool]) -> dict[str, Tensor]:
        out = super().losses(batch, active)
        out["step_risk"] = batch.cost.mean(dim=1)
        out["hinge_active"] = self._hinge_active
        return out

    def _cost_metrics(self, losses: dict[str, Tensor]) -> dict[str, Tensor]:
        """:meth:`SACNCMP.update`'s risk metrics (its learners hold no constraint)."""
        return {
            "train/risk_critic_loss": losses["cost_critic"],
            "train/risk": losses["q_cost"],
            "train/step_risk": losses["step_risk"],
            "train/hinge_active": losses["hinge_active"],
        }

"""S independent seeds of SPEIS (or SPEIS-noSAFETY) updated by one set of stacked networks.

The SPEIS sibling of :class:`safe_sac.seed_batch.SeedBatch`, which it extends: the actor, the
critic ensemble and its target are stacked there; here also the target actor of the prior and
the subgoal policy π^H with its own Adam. Each learner's parameters become views of its slice,
so a learner still acts, evaluates and saves itself as alone, and its checkpoint is an ordinary
SPEIS one. :meth:`SPEISSeedBatch.update` is :meth:`speis.SPEIS.update` for all seeds at once, in
Algorithm 1's order and with each seed's noise drawn from its own generator in the single
learner's order:

1. policy evaluation: one critic step for all seeds (targets without an entropy bonus);
2. each seed's λ step (``per_step`` rule, when due) on its mean Q_c(s, π(s));
3. one AWR step of every π^H whose update is due, with V(s, g) from the updated critics;
4. one actor step on α KL − Q_r + λ Q_c, the prior from K subgoals of the updated π^H;

then the polyak updates of the target critics and the target actors, masked per seed.

Supported: the configurations of the presets, i.e. one Laplace component
(``subgoal.components = 1``), the mean baseline (``subgoal.baseline = "mean"``) and no entropy
floor (``entropy_target = None``); anything else is refused when the batch is built.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, ClassVar

import torch
from torch import Tensor, nn

from safe_sac import aggregate, squashed_log_prob
from safe_sac.learner import TrainBatch
from safe_sac.optim import Adam
from safe_sac.seed_batch import (
    SeedBatch,
    StackedAdam,
    clip_per_seed,
    seed_views,
    stack_batches,
    stack_lists,
)
from speis.learner import SPEIS
from subgoals.loss import METRIC_PREFIX
from subgoals.policy import laplace_log_prob

__all__ = ["SPEISSeedBatch"]


def _linears(module: nn.Module) -> list[nn.Linear]:
    return [m for m in module.modules() if isinstance(m, nn.Linear)]


class SPEISSeedBatch(SeedBatch):
    """S single-seed :class:`speis.SPEIS` learners updated together (see the module docstring).

    Built from the learners' current state (fresh or loaded); call :meth:`sync_learners` before
    saving one (:class:`~safe_sac.seed_trainer.SeedBatchTrainer` does so before every
    checkpoint)."""

    learner_types: ClassVar[tuple[type, ...]] = (SPEIS,)

    def __init__(self, learners: Sequence[Any]) -> None:
        learners = list(learners)
        for learner in learners:
            if not isinstance(learner, SPEIS):
                continue  # SeedBatch names the foreign learner
            cfg = learner.config
            unsupported = {
                "subgoal.components": (cfg.subgoal.components, 1),
                "subgoal.baseline": (cfg.subgoal.baseline, "mean"),
                "entropy_target": (cfg.entropy_target, None),
            }
            for name, (value, supported) in unsupported.items():
                if value != supported:
                    raise ValueError(
                        f"seed-batched SPEIS supports {name} = {supported!r} only, got {value!r} "
                        "(train these seeds one by one with --seed)"
                    )
        super().__init__(learners)
        first: SPEIS = learners[0]
        cfg = first.config
        self.prior_samples = int(cfg.prior_samples)
        self.target_actor_tau = float(cfg.target_actor_tau)
        self.alpha_values = torch.tensor([lr._alpha_value for lr in learners], device=self.device)
        self.subgoal_config = cfg.subgoal
        self.subgoal_interval = int(cfg.subgoal_update_interval)
        self.lagrangian_value = cfg.subgoal_value == "lagrangian"
        self.state_dim = first.dims.obs_dim

        # the target actors of the prior: stacked, no gradient
        targets = [lr.target_actor.net for lr in learners]
        self.prior_w = stack_lists([m.weights for m in targets], False)
        self.prior_b = stack_lists([m.biases for m in targets], False)
        seed_views([m.weights for m in targets], self.prior_w, False)
        seed_views([m.biases for m in targets], self.prior_b, False)

        # π^H: every nn.Linear's weight (out, in) and bias, stacked in parameters() order
        policies = [lr.subgoal_trainer.policy for lr in learners]
        layers = [_linears(p) for p in policies]
        self.sub_w = [
            nn.Parameter(torch.stack([ls[i].weight.detach() for ls in layers]).contiguous())
            for i in range(len(layers[0]))
        ]
        self.sub_b = [
            nn.Parameter(torch.stack([ls[i].bias.detach() for ls in layers]).contiguous())
            for i in range(len(layers[0]))
        ]
        sub = cfg.subgoal
        self.sub_params: list[Tensor] = [
            t for pair in zip(self.sub_w, self.sub_b, strict=True) for t in pair
        ]
        self.subgoal_opt = StackedAdam(
            self.sub_params, lr=sub.learning_rate, betas=sub.adam_betas, eps=sub.adam_eps
        )
        for s, learner in enumerate(learners):
            self.subgoal_opt.load_seed(s, learner.subgoal_trainer.optimizer)
        for s, (learner, linears) in enumerate(zip(learners, layers, strict=True)):
            for i, linear in enumerate(linears):
                linear.weight = nn.Parameter(self.sub_w[i].detach()[s])
                linear.bias = nn.Parameter(self.sub_b[i].detach()[s])
            trainer = learner.subgoal_trainer
            trainer.optimizer = Adam(
                trainer.policy.parameters(),
                lr=sub.learning_rate,
                betas=sub.adam_betas,
                eps=sub.adam_eps,
            )
        self.sync_learners()

    # ------------------------------------------------------------------ networks
    def _actor_params(
        self, x: Tensor, weights: Sequence[Tensor], biases: Sequence[Tensor]
    ) -> tuple[Tensor, Tensor]:
        """Batched :meth:`SquashedGaussianActor.distribution_params`: mean, clamped log-std."""
        if self.actor_features is not None:
            x = self.actor_features(x)
        out = self._mlp(x, weights, biases)
        A = self.action_dim
        return out[..., :A], out[..., A:].clamp(*self.log_std_bounds)

    def _subgoal(self, state: Tensor, goal: Tensor) -> tuple[Tensor, Tensor]:
        """Batched π^H: the Laplace mean and clamped log-scale, each (S, B, d)."""
        x = torch.cat((state, goal), dim=-1)
        n = len(self.sub_w)
        for i, (w, b) in enumerate(zip(self.sub_w, self.sub_b, strict=True)):
            x = torch.baddbmm(b.unsqueeze(1), x, w.transpose(1, 2))
            if i < n - 1:
                x = torch.relu(x)
        mean, log_scale = x.chunk(2, dim=-1)
        sub = self.subgoal_config
        return mean, log_scale.clamp(sub.log_scale_min, sub.log_scale_max)

    def _q(self, x: Tensor, action: Tensor, detached: bool) -> Tensor:
        w: list[Tensor] = list(self.critic_w)
        b: list[Tensor] = list(self.critic_b)
        if detached:
            w, b = [t.detach() for t in w], [t.detach() for t in b]
        return self._critic(self._projection(x, w, b), action, w, b)

    def _values(self, state: Tensor, goal: Tensor, lam: Tensor | None) -> Tensor:
        """V(s, g) (S, N) at the actor's mean action (:class:`speis.losses.PolicyValue`, or
        with ``lam`` the Lagrangian one), under no_grad."""
        x = torch.cat((state, goal), dim=-1)
        mean, _ = self._actor_params(x, self.actor_w, self.actor_b)
        q = self._q(x, torch.tanh(mean), detached=True)
        value = q[:, : self.reward_heads].amin(dim=1)
        if lam is not None:
            cost = aggregate(q[:, self.reward_heads :].transpose(0, 1), self._cost_aggregation())
            value = value - lam[:, None] * cost
        return value

    # ------------------------------------------------------------------ the update
    def _speis_noise(self, active: Sequence[bool], batch: int) -> list[Tensor]:
        """Each active seed's four draws in :meth:`SPEIS.update`'s order (a' on s', the critic
        step's a on s, the K Laplace uniforms, the actor's a on s), stacked; zeros elsewhere."""
        A, K, d = self.action_dim, self.prior_samples, self.state_dim
        eps = torch.finfo(torch.float32).eps
        draws: list[list[Tensor]] = [[], [], [], []]
        for learner, on in zip(self.learners, active, strict=True):
            shapes = ((batch, A), (batch, A), (K, batch, d), (batch, A))
            if not on:
                for out, shape in zip(draws, shapes, strict=True):
                    out.append(torch.zeros(shape, device=self.device))
                continue
            g = learner.core.generator
            draws[0].append(torch.randn(shapes[0], generator=g, device=self.device))
            draws[1].append(torch.randn(shapes[1], generator=g, device=self.device))
            uniform = torch.empty(shapes[2], device=g.device).uniform_(eps - 1.0, 1.0, generator=g)
            draws[2].append(uniform.to(self.device))
            draws[3].append(torch.randn(shapes[3], generator=g, device=self.device))
        return [torch.stack(d) for d in draws]

    def _lambdas(self) -> Tensor | None:
        if self.cost_heads == 0:
            return None
        return torch.stack([c.value for c in self._constraints()]).to(self.device)

    def update(self, batches: Sequence[TrainBatch | None]) -> list[dict[str, float] | None]:
        """One SPEIS update of every seed whose batch is given (None: that seed is left as it
        was); each updated seed's metrics, as its single learner's ``update`` returns them."""
        if len(batches) != self.seeds:
            raise ValueError(
                f"batches must hold one entry per seed ({self.seeds}), got {len(batches)}"
            )
        for s, b in enumerate(batches):
            if b is not None and (b.state_samples is None or b.state_samples.shape != b.obs.shape):
                got = None if b.state_samples is None else tuple(b.state_samples.shape)
                raise ValueError(
                    f"seed {s}: SPEIS needs batch.state_samples of shape {tuple(b.obs.shape)}, "
                    f"got {got}"
                )
        active = [b is not None for b in batches]
        if not any(active):
            return [None] * self.seeds
        S, cfg = self.seeds, self.config
        R = self.reward_heads
        mask = torch.tensor(active, device=self.device)
        batch = stack_batches(batches, state_samples=True)
        B = batch.obs.shape[1]
        eps_next, eps_pi, uniform, eps_actor = self._speis_noise(active, B)
        x = torch.cat((batch.obs, batch.goal), dim=-1)
        constraints = self._constraints() if self.cost_heads else []

        # 1. policy evaluation (no entropy bonus in the targets)
        y_reward, y_cost = self.critic_targets(batch, eps_next, torch.zeros(S, device=self.device))
        projection = self._projection(x, self.critic_w, self.critic_b)
        q = self._critic(projection, batch.action, self.critic_w, self.critic_b)
        critic_loss = 0.5 * (q[:, :R] - y_reward[:, None]).square().mean(dim=2).sum(dim=1)
        critic_total = critic_loss
        cost_loss = None
        if y_cost is not None:
            cost_loss = 0.5 * (q[:, R:] - y_cost[:, None]).square().mean(dim=2).sum(dim=1)
            critic_total = critic_total + cost_loss
        q_cost_step: Tensor | None = None
        if any(c.step_due for c in constraints):  # only the per-step λ rule reads it
            with torch.no_grad():
                pi_action, _ = self._actor(x, eps_pi)
                q_pi = self._critic(
                    projection.detach(),
                    pi_action,
                    [w.detach() for w in self.critic_w],
                    [b.detach() for b in self.critic_b],
                )
                cost_pi = aggregate(q_pi[:, R:].transpose(0, 1), self._cost_aggregation())
                q_cost_step = cost_pi.mean(dim=1)
        self.critic_opt.zero_grad()
        critic_total.sum().backward()  # type: ignore[no-untyped-call]
        critic_norm = self._clip([*self.critic_w, *self.critic_b], cfg.critic_max_grad_norm)
        self.critic_opt.step(mask)

        # 2. multiplier optimisation
        for s, c in enumerate(constraints):
            if active[s]:
                c.on_update(None if q_cost_step is None else q_cost_step[s])
        lam = self._lambdas()

        # 3. subgoal policy improvement, where due
        due = [
            on and lr.updates % self.subgoal_interval == 0
            for lr, on in zip(self.learners, active, strict=True)
        ]
        subgoal_stats = self._subgoal_step(batch, due, lam) if any(due) else None

        # 4. safe policy improvement with subgoals of the updated π^H
        with torch.no_grad():
            loc, log_scale = self._subgoal(batch.obs, batch.goal)
            scale = log_scale.exp()
            subgoals = loc.unsqueeze(1) - scale.unsqueeze(1) * uniform.sign() * torch.log1p(
                -uniform.abs()
            )  # (S, K, B, d)
        mean, log_std = self._actor_params(x, self.actor_w, self.actor_b)
        u = mean + log_std.exp() * eps_actor
        log_pi = squashed_log_prob(u, eps_actor, log_std)  # (S, B)
        K, d = self.prior_samples, self.state_dim
        prior_x = torch.cat((batch.obs.unsqueeze(1).expand(S, K, B, d), subgoals), dim=-1).reshape(
            S, K * B, 2 * d
        )
        prior_mean, prior_log_std = self._actor_params(prior_x, self.prior_w, self.prior_b)
        A = self.action_dim
        prior_mean = prior_mean.reshape(S, K, B, A)
        prior_log_std = prior_log_std.reshape(S, K, B, A)
        uk = u.unsqueeze(1).expand(S, K, B, A)
        prior_lp = squashed_log_prob(
            uk, (uk - prior_mean) * torch.exp(-prior_log_std), prior_log_std
        )
        prior = torch.logsumexp(prior_lp, dim=1) - math.log(K)
        kl = log_pi - prior
        q_pi = self._q(x, torch.tanh(u), detached=True)
        q_reward = q_pi[:, :R].amin(dim=1)
        objective = self.alpha_values[:, None] * kl - q_reward
        q_cost_mean: Tensor | None = None
        if self.cost_heads:
            q_cost = aggregate(q_pi[:, R:].transpose(0, 1), self._cost_aggregation())
            q_cost_mean = q_cost.detach().mean(dim=1)
            assert lam is not None
            objective = objective + lam[:, None] * q_cost
        actor_loss = objective.mean(dim=1)
        self.actor_opt.zero_grad()
        actor_loss.sum().backward()  # type: ignore[no-untyped-call]
        actor_norm = self._clip([*self.actor_w, *self.actor_b], cfg.actor_max_grad_norm)
        self.actor_opt.step(mask)

        # the target critics and the target actors
        with torch.no_grad():
            weight = mask.to(self.target_w[0].dtype)
            pairs: list[tuple[list[Tensor], list[Tensor], float]] = [
                ([*self.target_w, *self.target_b], [*self.critic_w, *self.critic_b], cfg.tau),
                (
                    [*self.prior_w, *self.prior_b],
                    [*self.actor_w, *self.actor_b],
                    self.target_actor_tau,
                ),
            ]
            for targets, sources, tau in pairs:
                weights = [(tau * weight).view((S,) + (1,) * (t.dim() - 1)) for t in targets]
                torch._foreach_lerp_(targets, [t.detach() for t in sources], weights)

        names: dict[str, Tensor] = {
            "train/critic_loss": critic_loss.detach(),
            "train/actor_loss": actor_loss.detach(),
            "train/kl": kl.detach().mean(dim=1),
            "train/entropy": -log_pi.detach().mean(dim=1),
            "train/q_reward": q_reward.detach().mean(dim=1),
            "train/alpha": self.alpha_values,
        }
        if cost_loss is not None and q_cost_mean is not None and lam is not None:
            names["train/cost_critic_loss"] = cost_loss.detach()
            names["train/q_cost"] = q_cost_mean
            names["train/lambda"] = lam
        if critic_norm is not None:
            names["train/critic_grad_norm"] = critic_norm
        if actor_norm is not None:
            names["train/actor_grad_norm"] = actor_norm
        table = torch.stack([v.float().cpu() for v in names.values()], dim=1).tolist()
        out: list[dict[str, float] | None] = []
        for s, (learner, on) in enumerate(zip(self.learners, active, strict=True)):
            if not on:
                out.append(None)
                continue
            metrics: dict[str, float] = {}
            if subgoal_stats is not None and due[s]:
                trainer = learner.subgoal_trainer
                trainer.num_updates += 1
                metrics.update(subgoal_stats[s])
                metrics[METRIC_PREFIX + "num_updates"] = float(trainer.num_updates)
            metrics.update(zip(names, table[s], strict=True))
            learner.updates += 1
            out.append(metrics)
        return out

    def _subgoal_step(
        self, batch: TrainBatch, due: Sequence[bool], lam: Tensor | None
    ) -> list[dict[str, float]]:
        """One AWR step of each due seed's π^H (:func:`subgoals.compute_subgoal_loss` with the
        mean baseline); each seed's ``subgoal/...`` metrics (empty for the others)."""
        sub = self.subgoal_config
        S, B, d = batch.obs.shape
        candidates = batch.state_samples
        assert candidates is not None
        mean, log_scale = self._subgoal(batch.obs, batch.goal)
        with torch.no_grad():
            subgoals = torch.stack((candidates, mean.detach()), dim=1)  # (S, 2, B, d)
            states = batch.obs.unsqueeze(1).expand(S, 2, B, d)
            goals = batch.goal.unsqueeze(1).expand(S, 2, B, d)
            query_state = torch.cat((states, subgoals), dim=1).reshape(S, 4 * B, d)
            query_goal = torch.cat((subgoals, goals), dim=1).reshape(S, 4 * B, d)
            values = self._values(query_state, query_goal, lam if self.lagrangian_value else None)
            clipped = values.clamp(sub.v_clip_min, sub.v_clip_max)
            clipped_fraction = (clipped != values).float().mean(dim=1)
            cost = clipped.abs().reshape(S, 2, 2, B).amax(dim=1)  # (S, 2, B)
            candidate_cost, baseline_cost = cost[:, 0], cost[:, 1]
            advantage = baseline_cost - candidate_cost
            weights = torch.softmax(advantage / sub.temperature, dim=1)
        log_prob = laplace_log_prob(candidates, mean, log_scale)  # (S, B)
        loss = -(weights * log_prob).sum(dim=1)
        if sub.loss_reduction == "mean":
            loss = loss / B
        self.subgoal_opt.zero_grad()
        loss.sum().backward()  # type: ignore[no-untyped-call]
        norms = clip_per_seed(self.sub_params, S, sub.max_grad_norm)
        finite = torch.isfinite(values).all(dim=1) & torch.isfinite(loss) & torch.isfinite(norms)
        for s, on in enumerate(due):
            if on and not bool(finite[s]):
                self.subgoal_opt.zero_grad()
                raise ValueError(
                    f"seed {s}: non-finite subgoal value, loss or gradient (loss="
                    f"{float(loss[s])}, grad_norm={float(norms[s])}); no step taken"
                )
        self.subgoal_opt.step(torch.tensor(due, device=self.device))
        stats = {
            "loss": loss.detach(),
            "weight_max": weights.amax(dim=1),
            "weight_effective_sample_size": 1.0 / weights.square().sum(dim=1),
            "advantage_mean": advantage.mean(dim=1),
            "advantage_std": advantage.std(dim=1, correction=0),
            "advantage_positive_fraction": (advantage > 0).float().mean(dim=1),
            "candidate_cost_mean": candidate_cost.mean(dim=1),
            "policy_cost_mean": baseline_cost.mean(dim=1),
            "log_prob_mean": log_prob.detach().mean(dim=1),
            "log_scale_mean": log_scale.detach().reshape(S, -1).mean(dim=1),
            "value_clipped_fraction": clipped_fraction,
            "grad_norm": norms,
        }
        rows = torch.stack([v.float().cpu() for v in stats.values()], dim=1).tolist()
        return [
            {METRIC_PREFIX + k: v for k, v in zip(stats, rows[s], strict=True)} if due[s] else {}
            for s in range(S)
        ]

    # ------------------------------------------------------------------ checkpoints
    def sync_learners(self) -> None:
        """:meth:`SeedBatch.sync_learners` plus each seed's π^H Adam state."""
        super().sync_learners()
        if hasattr(self, "subgoal_opt"):  # not yet during SeedBatch.__init__
            for s, learner in enumerate(self.learners):
                self.subgoal_opt.store_seed(s, learner.subgoal_trainer.optimizer)

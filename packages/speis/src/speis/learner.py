"""The SPEIS learner: safe-sac's SAC-family networks (:class:`~safe_sac.ActorCritic`), the
constraint λ (:class:`~safe_sac.LagrangeConstraint`), a RIS-style subgoal policy, and the actor's
KL to the subgoal prior in place of the entropy term (paper §"Safe Policy with Subgoals").

``SPEISConfig(safety=False)`` is SPEIS-noSAFETY (= RIS): no cost critics and no constraint;
everything else is the same code path.
"""

from __future__ import annotations

import copy
import math
import typing
from pathlib import Path
from typing import Any, ClassVar

import torch
from torch import Tensor

from safe_sac import (
    ActorCritic,
    LagrangeConstraint,
    SACNets,
    SquashedGaussianActor,
    freeze,
    gradient_step,
    polyak_update,
    scalar_metrics,
)
from safe_sac.checkpoint import load_module_tensors, module_tensors
from safe_sac.constraint import ConstraintHooks
from safe_sac.learner import BatchRequest, EnvDims, TrainBatch
from safe_sac.learner_io import (
    check_learner_meta,
    checked_config,
    learner_meta,
    load_learner,
    save_learner,
)
from safe_sac.optim import Adam, AnyOptimizer
from speis.config import SPEISConfig
from speis.losses import (
    LagrangianPolicyValue,
    PolicyValue,
    compute_actor_loss,
    compute_critic_losses,
    sample_subgoals,
)
from subgoals import SubgoalTrainer


class SPEIS(ConstraintHooks):
    """SPEIS learner (implements :class:`safe_sac.Learner`): an :class:`~safe_sac.ActorCritic`,
    a :class:`~safe_sac.LagrangeConstraint` (None without safety), the subgoal policy's trainer
    and a polyak-averaged target actor for the prior.

    One :meth:`update` follows Algorithm 1 (lines 7–10) in order, each step seeing the result of
    the previous one:

    1. policy evaluation: Q_r, Q_c on safe-sac's targets (no entropy bonus);
    2. multiplier optimisation: with the ``per_step`` rule, when due, one λ step on the batch's
       mean Q_c(s, π(s)) from step 1 (``per_epoch``: in :meth:`on_epoch_end`);
    3. subgoal policy improvement: one AWR step of π^H with V(s, g) from the updated reward
       critics, candidates = ``batch.state_samples``;
    4. safe policy improvement: one actor step on α KL − Q_r + λ Q_c with subgoals from the
       updated π^H and the prior of the target actor;

    then polyak updates of the target critics and of the target actor.

    Inference (:meth:`act`) is one forward pass of the actor: no subgoals at test time.
    """

    algo: ClassVar[str] = "speis"
    config_class: ClassVar[type[SPEISConfig]] = SPEISConfig

    @classmethod
    def seed_batch(cls, learners: typing.Sequence[SPEIS]) -> Any:
        """The :class:`~speis.seed_batch.SPEISSeedBatch` that updates these learners together
        (the hook :class:`~safe_sac.seed_trainer.SeedBatchTrainer` looks for)."""
        from speis.seed_batch import SPEISSeedBatch

        return SPEISSeedBatch(learners)

    def __init__(self, dims: EnvDims, config: SPEISConfig | None = None, *, seed: int = 0) -> None:
        if dims.goal_dim != dims.obs_dim:
            raise ValueError(
                "SPEIS needs goals in the state's layout (subgoals are states): goal_dim must "
                f"equal obs_dim, got goal_dim={dims.goal_dim}, obs_dim={dims.obs_dim}"
            )
        cfg = checked_config(type(self), config)
        self.dims = dims
        self.config = cfg
        self.seed = int(seed)
        cost_heads = int(cfg.cost_critics) if cfg.safety else 0
        self.core = ActorCritic(dims, cfg, cost_heads=cost_heads, seed=self.seed)
        self.nets: SACNets = self.core.nets
        """The actor, the critic ensemble and its target (the core's)."""
        self.generator: torch.Generator = self.core.generator
        """The noise stream of acting, the losses' samples and the subgoal draws (the core's)."""
        self.device: torch.device = self.core.device
        self.act = self.core.act
        """Actions (n, action_dim) in [-1, 1]: one actor forward pass, no subgoals."""
        self.constraint = LagrangeConstraint.from_config(cfg) if cfg.safety else None
        self.updates = 0
        self.target_actor: SquashedGaussianActor = freeze(copy.deepcopy(self.nets.actor))  # type: ignore[assignment]
        sub_seed = int(torch.randint(0, 2**62, (), generator=self.generator))
        self.subgoal_trainer = SubgoalTrainer.create(
            dims.obs_dim, cfg.subgoal, seed=sub_seed, device=self.device, optimizer_class=Adam
        )
        self.value_function: PolicyValue
        if cfg.subgoal_value == "lagrangian":
            constraint = self.constraint
            assert constraint is not None  # SPEISConfig: 'lagrangian' needs safety
            self.value_function = LagrangianPolicyValue(
                self.nets, lambda: constraint.value.to(self.device), cfg.cost_aggregation
            )
        else:
            self.value_function = PolicyValue(self.nets)
        self.batch_request = BatchRequest(
            batch_size=int(cfg.batch_size),
            state_samples=int(cfg.batch_size),
            n_step=cfg.n_step,
            gamma=cfg.gamma,
        )
        self._alpha_value = float(cfg.alpha)
        # Entropy floor (this repo's extension; off by default): log β and its optimizer exist
        # only when configured, so default checkpoints keep their layout.
        self.log_entropy_coef: torch.nn.Parameter | None = None
        self.entropy_optimizer: AnyOptimizer | None = None
        if cfg.entropy_target is not None:
            self.log_entropy_coef = torch.nn.Parameter(
                torch.tensor(math.log(cfg.entropy_coef_init), device=self.device)
            )
            self.entropy_optimizer = Adam([self.log_entropy_coef], lr=cfg.entropy_lr)

    @property
    def entropy_coef(self) -> Tensor | None:
        """β of the entropy floor (a detached scalar), None when ``entropy_target`` is None."""
        return None if self.log_entropy_coef is None else self.log_entropy_coef.detach().exp()

    @property
    def subgoal_policy(self) -> torch.nn.Module:
        """π^H(s_g | s, g) (a :class:`subgoals.LaplaceSubgoalPolicy`)."""
        return self.subgoal_trainer.policy

    # ------------------------------------------------------------------ the constraint
    def lagrange_lambda(self) -> Tensor | None:
        """λ on the learner's device for the actor loss; None without safety."""
        return None if self.constraint is None else self.constraint.value.to(self.device)

    # ------------------------------------------------------------------ learning
    def update(self, batch: TrainBatch) -> dict[str, float]:
        """One SPEIS update in Algorithm 1's order; returns ``train/...`` and ``subgoal/...``."""
        cfg = self.config
        if batch.state_samples is None or batch.state_samples.shape != batch.obs.shape:
            got = None if batch.state_samples is None else tuple(batch.state_samples.shape)
            raise ValueError(
                "SPEIS.update needs batch.state_samples (subgoal candidates, BatchRequest."
                f"state_samples = batch size) of shape {tuple(batch.obs.shape)}, got {got}"
            )
        core, constraint = self.core, self.constraint
        # 1. policy evaluation
        critic = compute_critic_losses(
            core.nets,
            batch,
            gamma=cfg.gamma,
            cost_aggregation=cfg.cost_aggregation,
            generator=core.generator,
            # only the λ step reads q_cost
            policy_cost=constraint is not None and constraint.step_due,
        )
        critic_total = critic.critic
        if critic.cost_critic is not None:
            critic_total = critic_total + critic.cost_critic
        grad_norms = gradient_step(critic_total, [core.critic_optimizer], [core.critic_clip()])
        # 2. multiplier optimisation (per_step rule, when due)
        if constraint is not None:
            constraint.on_update(critic.q_cost)
        # 3. subgoal policy improvement (V from the updated reward critics), every N-th update
        metrics: dict[str, float] = {}
        if self.updates % cfg.subgoal_update_interval == 0:
            metrics = self.subgoal_trainer.update(
                self.value_function, batch.obs, batch.goal, batch.state_samples
            )
        # 4. safe policy improvement with subgoals
        subgoals = sample_subgoals(
            self.subgoal_trainer.policy, batch.obs, batch.goal, cfg.prior_samples, core.generator
        )
        actor = compute_actor_loss(
            core.nets,
            self.target_actor,
            batch.obs,
            batch.goal,
            subgoals,
            alpha=self._alpha_value,
            lagrange_lambda=self.lagrange_lambda(),
            cost_aggregation=cfg.cost_aggregation,
            generator=core.generator,
            entropy_coef=self.entropy_coef,
        )
        grad_norms.update(gradient_step(actor.actor, [core.actor_optimizer], [core.actor_clip()]))
        if self.log_entropy_coef is not None and self.entropy_optimizer is not None:
            # SAC's temperature rule: β grows while the entropy −E[log π] is under the target.
            target = float(cfg.entropy_target)
            coef_loss = -self.log_entropy_coef * (actor.log_prob + target)
            gradient_step(coef_loss, [self.entropy_optimizer])
        core.update_target_critic()
        polyak_update(
            list(self.target_actor.parameters()),
            list(core.nets.actor.parameters()),
            cfg.target_actor_tau,
        )
        self.updates += 1

        values: dict[str, Tensor] = {
            "train/critic_loss": critic.critic,
            "train/actor_loss": actor.actor,
            "train/kl": actor.kl,
            "train/entropy": -actor.log_prob,
            "train/q_reward": actor.q_reward,
            "train/alpha": torch.tensor(self._alpha_value),
        }
        if constraint is not None and critic.cost_critic is not None and actor.q_cost is not None:
            values["train/cost_critic_loss"] = critic.cost_critic
            values["train/q_cost"] = actor.q_cost
            values["train/lambda"] = constraint.value
        if self.entropy_coef is not None:
            values["train/entropy_coef"] = self.entropy_coef
        metrics.update(scalar_metrics(values))
        metrics.update(grad_norms)
        return metrics

    # ------------------------------------------------------------------ persistence
    def _optimizers(self) -> dict[str, AnyOptimizer]:
        """The optimizers besides the :class:`~safe_sac.ActorCritic`'s (the entropy floor's)."""
        return {} if self.entropy_optimizer is None else {"entropy": self.entropy_optimizer}

    def state_dict(self) -> tuple[dict[str, Tensor], dict[str, Any]]:
        tensors, groups = self.core.state_dict(self._optimizers())
        meta = learner_meta(self, groups)
        if self.constraint is not None:  # without safety the checkpoint has no λ state at all
            lt, lm = self.constraint.state_dict()
            tensors.update(lt)
            meta.update(lm)
        tensors.update(module_tensors(self.target_actor, "target_actor."))
        if self.log_entropy_coef is not None:
            tensors["entropy.log_coef"] = self.log_entropy_coef.detach().clone()
        for key, value in self.subgoal_trainer.state_dict().items():
            tensors[f"subgoal.{key}"] = value
        meta["subgoal_trainer"] = {"num_updates": self.subgoal_trainer.num_updates}
        return tensors, meta

    def load_state_dict(self, tensors: dict[str, Tensor], meta: dict[str, Any]) -> None:
        saved_safety = meta.get("config", {}).get("safety")
        if saved_safety is not None and bool(saved_safety) != self.config.safety:
            raise ValueError(
                f"checkpoint has safety={saved_safety}, this learner has safety={self.config.safety}"
            )
        check_learner_meta(self, meta)
        self.core.load_state_dict(tensors, meta.get("param_groups", {}), self._optimizers())
        self.updates = int(meta.get("updates", 0))
        if self.constraint is not None:
            self.constraint.load_state_dict(tensors, meta)
        load_module_tensors(self.target_actor, tensors, "target_actor.")
        if self.log_entropy_coef is not None:
            coef = tensors.get("entropy.log_coef")
            if coef is None or tuple(coef.shape) != ():
                raise ValueError("checkpoint has no scalar 'entropy.log_coef' (entropy_target set)")
            with torch.no_grad():
                self.log_entropy_coef.copy_(coef)
        sub = {k[len("subgoal.") :]: v for k, v in tensors.items() if k.startswith("subgoal.")}
        if not sub:
            raise ValueError("checkpoint has no 'subgoal.*' tensors (not a SPEIS checkpoint?)")
        self.subgoal_trainer.load_state_dict(sub)
        info = meta.get("subgoal_trainer")
        if not isinstance(info, dict) or "num_updates" not in info:
            raise ValueError("checkpoint has no 'subgoal_trainer' metadata")
        self.subgoal_trainer.num_updates = int(info["num_updates"])

    def save(self, path: str | Path) -> None:
        """Write ``path.safetensors`` + ``path.json`` (weights, optimizers, RNG, λ, subgoal
        policy, config)."""
        save_learner(self, path)

    @classmethod
    def load(cls, path: str | Path) -> typing.Self:
        """Rebuild a learner from :meth:`save` output (config and dims come from the JSON)."""
        return load_learner(cls, path)

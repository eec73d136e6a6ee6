"""The SPEIS learner: safe-sac's SAC-Lagrangian critics and λ, a RIS-style subgoal policy, and the
actor's KL to the subgoal prior in place of the entropy term (paper §"Safe Policy with Subgoals").

``SPEISConfig(safety=False)`` is SPEIS-noSAFETY (= RIS): no cost critics, no λ; everything else
is the same code path.
"""

from __future__ import annotations

import copy
import math
from typing import Any, ClassVar

import torch
from torch import Tensor

from safe_sac import (
    SAC,
    Aggregation,
    SACConfig,
    SACLag,
    SquashedGaussianActor,
    freeze,
    polyak_update,
)
from safe_sac.checkpoint import load_module_tensors, module_tensors
from safe_sac.learner import BatchRequest, EnvDims, TrainBatch
from speis.config import SPEISConfig
from speis.losses import (
    LagrangianPolicyValue,
    PolicyValue,
    compute_actor_loss,
    compute_critic_losses,
    sample_subgoals,
)
from subgoals import SubgoalTrainer


class SPEIS(SACLag):
    """SPEIS learner (implements :class:`safe_sac.Learner`).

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
    config_class: ClassVar[type[SACConfig]] = SPEISConfig
    config: SPEISConfig

    def __init__(self, dims: EnvDims, config: SPEISConfig | None = None, *, seed: int = 0) -> None:
        if dims.goal_dim != dims.obs_dim:
            raise ValueError(
                "SPEIS needs goals in the state's layout (subgoals are states): goal_dim must "
                f"equal obs_dim, got goal_dim={dims.goal_dim}, obs_dim={dims.obs_dim}"
            )
        super().__init__(dims, config, seed=seed)
        cfg = self.config
        self.target_actor: SquashedGaussianActor = freeze(copy.deepcopy(self.nets.actor))  # type: ignore[assignment]
        sub_seed = int(torch.randint(0, 2**62, (), generator=self.generator))
        self.subgoal_trainer = SubgoalTrainer.create(
            dims.obs_dim, cfg.subgoal, seed=sub_seed, device=self.device
        )
        self.value_function: PolicyValue
        if cfg.subgoal_value == "lagrangian":
            self.value_function = LagrangianPolicyValue(
                self.nets, lambda: self.lagrange.value.to(self.device), cfg.cost_aggregation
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
        self.entropy_optimizer: torch.optim.Optimizer | None = None
        if cfg.entropy_target is not None:
            self.log_entropy_coef = torch.nn.Parameter(
                torch.tensor(math.log(cfg.entropy_coef_init), device=self.device)
            )
            self.entropy_optimizer = torch.optim.Adam([self.log_entropy_coef], lr=cfg.entropy_lr)

    @property
    def entropy_coef(self) -> Tensor | None:
        """β of the entropy floor (a detached scalar), None when ``entropy_target`` is None."""
        return None if self.log_entropy_coef is None else self.log_entropy_coef.detach().exp()

    @property
    def subgoal_policy(self) -> torch.nn.Module:
        """π^H(s_g | s, g) (a :class:`subgoals.LaplaceSubgoalPolicy`)."""
        return self.subgoal_trainer.policy

    # ------------------------------------------------------------------ safety switch
    def _cost_heads(self) -> int:
        return int(self.config.cost_critics) if self.config.safety else 0

    def _lambda(self) -> Tensor | None:
        return self.lagrange.value.to(self.device) if self.config.safety else None

    def _cost_aggregation(self) -> Aggregation:
        return self.config.cost_aggregation

    def on_env_steps(self, total_env_steps: int) -> None:
        if self.config.safety:
            super().on_env_steps(total_env_steps)

    def on_epoch_end(self, mean_episode_cost: float | None) -> dict[str, float]:
        if not self.config.safety:
            return {}
        return super().on_epoch_end(mean_episode_cost)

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
        # 1. policy evaluation
        critic = compute_critic_losses(
            self.nets,
            batch,
            gamma=cfg.gamma,
            cost_aggregation=cfg.cost_aggregation,
            generator=self.generator,
            policy_cost=cfg.safety and self._lambda_pending,  # only the λ step reads q_cost
        )
        critic_total = critic.critic
        if critic.cost_critic is not None:
            critic_total = critic_total + critic.cost_critic
        self.critic_optimizer.zero_grad(set_to_none=True)
        critic_total.backward()  # type: ignore[no-untyped-call]
        grad_norms = self.clip_gradients(critic=True)
        self.critic_optimizer.step()
        # 2. multiplier optimisation (per_step rule, when due)
        if cfg.safety and self._lambda_pending and critic.q_cost is not None:
            self._lambda_pending = False
            self.lagrange.update(critic.q_cost.cpu())
            self.lambda_updates += 1
        # 3. subgoal policy improvement (V from the updated reward critics)
        metrics = self.subgoal_trainer.update(
            self.value_function, batch.obs, batch.goal, batch.state_samples
        )
        # 4. safe policy improvement with subgoals
        subgoals = sample_subgoals(
            self.subgoal_trainer.policy, batch.obs, batch.goal, cfg.prior_samples, self.generator
        )
        actor = compute_actor_loss(
            self.nets,
            self.target_actor,
            batch.obs,
            batch.goal,
            subgoals,
            alpha=self._alpha_value,
            lagrange_lambda=self._lambda(),
            cost_aggregation=cfg.cost_aggregation,
            generator=self.generator,
            entropy_coef=self.entropy_coef,
        )
        self.actor_optimizer.zero_grad(set_to_none=True)
        actor.actor.backward()  # type: ignore[no-untyped-call]
        grad_norms.update(self.clip_gradients(actor=True))
        self.actor_optimizer.step()
        if self.log_entropy_coef is not None and self.entropy_optimizer is not None:
            # SAC's temperature rule: β grows while the entropy −E[log π] is under the target.
            target = float(cfg.entropy_target)  # type: ignore[arg-type]
            coef_loss = -self.log_entropy_coef * (actor.log_prob + target)
            self.entropy_optimizer.zero_grad(set_to_none=True)
            coef_loss.backward()  # type: ignore[no-untyped-call]
            self.entropy_optimizer.step()
        polyak_update(
            self.nets.target_critic.flat_params(), self.nets.critic.flat_params(), cfg.tau
        )
        polyak_update(
            list(self.target_actor.parameters()),
            list(self.nets.actor.parameters()),
            cfg.target_actor_tau,
        )
        self.updates += 1

        names = [
            "train/critic_loss",
            "train/actor_loss",
            "train/kl",
            "train/entropy",
            "train/q_reward",
            "train/alpha",
        ]
        values: list[Tensor] = [
            critic.critic.detach(),
            actor.actor.detach(),
            actor.kl,
            -actor.log_prob,
            actor.q_reward,
            torch.tensor(self._alpha_value),
        ]
        if critic.cost_critic is not None and actor.q_cost is not None:
            names += ["train/cost_critic_loss", "train/q_cost", "train/lambda"]
            values += [critic.cost_critic.detach(), actor.q_cost, self.lagrange.value]
        if self.entropy_coef is not None:
            names.append("train/entropy_coef")
            values.append(self.entropy_coef)
        numbers = torch.stack([v.reshape(()).float().cpu() for v in values]).tolist()
        metrics.update(zip(names, numbers, strict=True))
        metrics.update(grad_norms)
        return metrics

    # ------------------------------------------------------------------ persistence
    def _optimizers(self) -> dict[str, torch.optim.Optimizer]:
        out = super()._optimizers()
        if self.entropy_optimizer is not None:
            out["entropy"] = self.entropy_optimizer
        return out

    def state_dict(self) -> tuple[dict[str, Tensor], dict[str, Any]]:
        if self.config.safety:
            tensors, meta = super().state_dict()
        else:  # no λ: the checkpoint holds no multiplier state at all
            tensors, meta = SAC.state_dict(self)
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
        if self.config.safety:
            super().load_state_dict(tensors, meta)
        else:
            SAC.load_state_dict(self, tensors, meta)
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

"""SAC-NCMP: risk-conditioned SAC with a risk critic and a hinge on the risk bound (Huang, Feng,
Jasour, Rosman and Williams, "Risk Conditioned Neural Motion Planning", IROS 2021; the SPEIS
paper's POLAMP baseline, Tab. resultsForPolampEnvironment).

**The learner, as the authors' source defines it** (``github:cyrushx/rlkit``,
``rlkit/torch/sac/risk_conditioned_sac.py``; reading notes in ``docs/sac_ncmp.md``):

* policy π(a | s, g, Δ), conditioned on the risk bound Δ (``condition_on_bound``); the reward
  critics Q_1, Q_2 and the risk critics R_1, R_2 see (s ‖ g, a) only;
* reward critics: SAC's, y_Q = r + γ (1 − term)(min_j Q̄_j(s', a') − α log π(a'|s', g, Δ));
* risk critics on the per-step risk ρ_t (``risk_target``; the source's loss is
  ``"additive_entropy"``, y_R = ρ + γ (1 − term)(min_j R̄_j(s', a') − α log π(a'|s')));
* actor: E[α log π(a|s) − min_j Q_j(s, a) + κ relu(A + min_j R_j(s, a) − Δ)], a ~ π, κ = 10
  (``risk_coeff``): a hinge, active only when the predicted risk exceeds what is left of the
  bound. There is no Lagrange multiplier, so this learner holds no constraint (``None``).

**Where this learner departs from the source, each an option** (defaults = the preset):

* ``risk_target="chance"``: y_R = ρ + (1 − ρ) γ (1 − term) min_j R̄_j(s', a'), the discounted
  probability of a violation from s on (the source's replay buffer writes the undiscounted form
  of this recursion, er_t = ρ_t + (1 − ρ_t) er_{t+1}, into its risk labels). R and Δ are then
  probabilities, the hinge uses min(R, 1), and Δ = 1 leaves exactly SAC's actor loss.
* ``risk_target_polyak=True``: the source never polyak-updates the risk targets (its
  ``update_target_networks`` moves only Q's); False keeps that.
* **Allocated risk A = 0.** The source also feeds π the risk already spent in the episode and
  puts it in the hinge; a learner here acts statelessly (``act(obs, goal)``) and the replay
  buffer keeps no per-episode sums, so A is not tracked: the hinge bounds the risk from every
  state by Δ (looser than the source's Δ − A).

**ρ_t, where the SPEIS paper and the source differ** (``risk_signal``). The SPEIS paper draws N
action noises ε_k ~ N(0, 1) at each step and counts the noisy actions that violate the safety
constraint, N_v / N, a state being unsafe when N_v / N > Δ = 0.3: ``"fraction"`` (preset, ρ =
N_v / N) or ``"unsafe"`` (ρ = 1[N_v / N > Δ]). The source's envs report their own risk:
``"env_cost"`` (ρ = the env's cost). The check runs in the env package
(``safenav_envs.polamp.risk.ActionNoiseRisk``, one batched step and sense of n_envs × N
look-aheads per env step, POLAMP only); its ρ reaches this learner as the stored cost c of each
transition, so ``batch.cost`` is ρ here.
"""

from __future__ import annotations

import typing
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import torch
from torch import Tensor

from safe_sac import learner_io
from safe_sac.actor_critic import ActorCritic
from safe_sac.constraint import ConstraintHooks
from safe_sac.learner import EnvDims, TrainBatch
from safe_sac.learner_io import PolicyActing, policy_inputs
from safe_sac.nets import polyak_update
from safe_sac.sac_losses import SACLosses, compute_losses
from safe_sac.sac_ncmp_config import SACNCMPConfig
from safe_sac.steps import scalar_metrics

__all__ = ["SACNCMP", "SACNCMPConfig", "risk_hinge"]


def risk_hinge(risk: Tensor, bound: float, coeff: float, *, probability: bool) -> Tensor:
    """κ relu(R − Δ) per sample (the allocated risk A = 0); R clipped to 1 when it is a
    probability (``probability``), so that Δ = 1 gives exactly 0 and no gradient."""
    if probability:
        risk = risk.clamp_max(1.0)
    return coeff * torch.relu(risk - bound)


class SACNCMP(ConstraintHooks, PolicyActing):
    """SAC-NCMP learner (implements :class:`safe_sac.learner.Learner`; see the module docstring).

    An :class:`ActorCritic` whose cost heads are the risk critics R_j and whose actor also sees
    Δ; the losses are :func:`safe_sac.sac_losses.compute_losses` with the hinge as the cost
    penalty."""

    algo: ClassVar[str] = "sac_ncmp"
    config_class: ClassVar[type[SACNCMPConfig]] = SACNCMPConfig
    constraint: None = None

    @classmethod
    def seed_batch(cls, learners: typing.Sequence[SACNCMP]) -> Any:
        """The :class:`~safe_sac.seed_batch.SACNCMPSeedBatch` that updates these learners
        together (the hook :class:`~safe_sac.seed_trainer.SeedBatchTrainer` looks for)."""
        from safe_sac.seed_batch import SACNCMPSeedBatch

        return SACNCMPSeedBatch(learners)

    def __init__(
        self, dims: EnvDims, config: SACNCMPConfig | None = None, *, seed: int = 0
    ) -> None:
        config = learner_io.checked_config(type(self), config)
        self.dims = dims
        self.config = config
        self.seed = int(seed)
        extra = 1 if config.condition_on_bound else 0
        self.core = ActorCritic(
            dims,
            config,
            cost_heads=int(config.risk_critics),
            seed=self.seed,
            actor_extra_inputs=extra,
        )
        self.nets = self.core.nets
        """The actor, the critic ensemble (reward heads, then risk heads) and its target."""
        self.generator: torch.Generator = self.core.generator
        self.device: torch.device = self.core.device
        self.batch_request = self.core.batch_request()
        self.updates = 0
        self.hinge_active = torch.zeros(())
        """The fraction of the last batch whose hinge was active (``train/hinge_active``)."""

    @property
    def alpha(self) -> Tensor:
        """Current entropy coefficient α (a detached scalar tensor)."""
        return self.core.alpha

    # ------------------------------------------------------------------ acting
    def condition(self, n: int) -> Tensor | None:
        """The actor's extra input (n, 1) = Δ, or None without ``condition_on_bound``."""
        if not self.config.condition_on_bound:
            return None
        return torch.full((n, 1), float(self.config.risk_bound), device=self.device)

    def act_inputs(self, obs: Any, goal: Any) -> Tensor:
        """The actor's input s ‖ g ‖ Δ (s ‖ g without ``condition_on_bound``)."""
        x = policy_inputs(self.dims, self.device, obs, goal)
        cond = self.condition(x.shape[0])
        return x if cond is None else torch.cat((x, cond), dim=-1)

    def action(self, x: Tensor, deterministic: bool, noise: np.ndarray | None) -> Tensor:
        """tanh(μ(x) + σ(x) ε) of the actor input ``x`` (:meth:`ActorCritic.action`)."""
        return self.core.action(x, deterministic, noise)

    # ------------------------------------------------------------------ learning
    def compute_losses(self, batch: TrainBatch) -> SACLosses:
        """The losses of one batch (module docstring): SAC's, the risk critics' and the hinge."""
        core, cfg = self.core, self.config

        def penalty(risk: Tensor) -> Tensor:
            probability = cfg.risk_target == "chance"
            hinge = risk_hinge(risk, cfg.risk_bound, cfg.risk_coeff, probability=probability)
            self.hinge_active = (hinge > 0.0).float().mean().detach()
            return hinge

        return compute_losses(
            core.nets,
            batch,
            gamma=cfg.gamma,
            alpha=core.alpha,
            log_alpha=core.log_alpha if cfg.learn_alpha else None,
            target_entropy=core.target_entropy,
            cost_aggregation=cfg.risk_aggregation,
            generator=core.generator,
            actor_condition=self.condition(len(batch)),
            cost_penalty=penalty,
            cost_target=cfg.risk_target,
        )

    def update_targets(self) -> None:
        """Polyak the target critics: all heads, or (``risk_target_polyak=False``, the source)
        the reward heads only."""
        nets = self.nets
        if self.config.risk_target_polyak:
            self.core.update_target_critic()
            return
        heads = nets.reward_heads
        polyak_update(
            nets.target_critic.head_params(heads), nets.critic.head_params(heads), self.config.tau
        )

    def update(self, batch: TrainBatch) -> dict[str, float]:
        """One update of the critics (reward and risk), the actor (and α); returns ``train/...``."""
        losses = self.compute_losses(batch)
        grad_norms = self.core.gradient_step(losses.total())
        self.update_targets()
        self.updates += 1
        assert losses.cost_critic is not None and losses.q_cost is not None
        risk = {
            "train/risk_critic_loss": losses.cost_critic,
            "train/risk": losses.q_cost,  # mean min_j R_j(s, π(s))
            "train/step_risk": batch.cost.mean(),  # mean ρ of the batch
            "train/hinge_active": self.hinge_active,
        }
        return scalar_metrics(losses.sac_metrics(self.core.alpha) | risk) | grad_norms

    # ------------------------------------------------------------------ persistence
    def state_dict(self) -> tuple[dict[str, Tensor], dict[str, Any]]:
        tensors, groups = self.core.state_dict()
        return tensors, learner_io.learner_meta(self, groups)

    def load_state_dict(self, tensors: dict[str, Tensor], meta: dict[str, Any]) -> None:
        learner_io.check_learner_meta(self, meta)
        self.core.load_state_dict(tensors, meta.get("param_groups", {}))
        self.updates = int(meta.get("updates", 0))

    def save(self, path: str | Path) -> None:
        """Write ``path.safetensors`` + ``path.json`` (weights, optimizers, RNG, config)."""
        learner_io.save_learner(self, path)

    @classmethod
    def load(cls, path: str | Path) -> typing.Self:
        """Rebuild a learner from :meth:`save` output (config and dims come from the JSON)."""
        return learner_io.load_learner(cls, path)

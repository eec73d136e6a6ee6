"""Lyapunov-TD3: TD3 (``safe_sac.td3``) co-learning the twin Lyapunov function V, Q_V
(docs/lyapunov_rrt.md, "How they are co-learned"; the authors' ``LyapunovTD3.train``,
``mfnlc/learn/lyapunov_td3.py`` lines 141–227). Needs the ``planners[lyapunov]`` extra.

Each update, on the batch seen through the :class:`~planners.lyapunov.views.RelativeView`:

1. TD3's critic step;
2. Q₁(s, μ(s)) of the updated critic, without gradient: the Lie-derivative weights;
3. one Adam step on L1–L4 (:func:`~planners.lyapunov.networks.lyapunov_loss`) over V and Q_V;
4. every ``policy_delay`` updates: the actor step on L5
   (:func:`~planners.lyapunov.networks.lyapunov_actor_loss`, the Polyak-target twin's Q_V),
   then the Polyak update of the critics, the actor and the twin.

The controller and V both see only the relative state, so the learner implements
``safe_sac.learner.Learner`` for the env's (observation, goal) pairs and the shared
``OffPolicyTrainer`` (with HER on the absolute states) trains it unchanged.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import torch
from torch import Tensor, nn

from planners.lyapunov.networks import lyapunov_actor_loss
from planners.lyapunov.twin_learner import (
    LyapunovTwinMixin,
    LyapunovTwinSettings,
    relative_tensor,
    view_columns,
)
from safe_sac.learner import EnvDims, TrainBatch
from safe_sac.td3 import TD3, TD3Config

__all__ = ["LyapunovTD3", "LyapunovTD3Config", "relative_tensor", "view_columns"]


@dataclass(frozen=True)
class LyapunovTD3Config(TD3Config, LyapunovTwinSettings):
    """TD3's settings plus the twin's (defaults: the authors' POLAMP fork where stated)."""

    q_sigma: float | None = None
    """L5 adds κ Q_V only while −mean Q < q_sigma; None: always (the fork: 0)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        self.check_twin_settings()


class LyapunovTD3(LyapunovTwinMixin, TD3):
    """TD3 on the relative view, co-learning :class:`TwinLyapunov` (a ``Learner``).

    Args:
        dims: the env's dims (goal_dim == obs_dim: goals in the state's layout).
        config: with its ``view``.
        sink: (K, view.dim) relative sink states, e.g. ``view.sink(env goals)``.
        seed: fixes every weight and the noise stream.
    """

    algo: ClassVar[str] = "lyapunov_td3"
    config_class: ClassVar[type[TD3Config]] = LyapunovTD3Config
    lyapunov_config: LyapunovTD3Config

    def __init__(
        self,
        dims: EnvDims,
        config: LyapunovTD3Config,
        *,
        sink: Tensor | np.ndarray,
        seed: int = 0,
    ) -> None:
        super().__init__(self._view_dims(dims, config), config, seed=seed)
        self._init_twin(sink, self.init_generator)

    def act_inputs(self, obs: Any, goal: Any) -> Tensor:
        """TD3's input for (obs, goal), both (n, obs_dim): their relative state, no goal columns
        (so ``act`` is TD3's action on the relative state)."""
        rel = self._relative_rows(obs, goal)
        return super().act_inputs(rel, np.zeros((rel.shape[0], 0), np.float32))

    # ------------------------------------------------------------------ learning
    def update(self, batch: TrainBatch) -> dict[str, float]:
        return super().update(self.relative_batch(batch))

    def _after_critic_step(self, batch: TrainBatch) -> dict[str, float]:
        with torch.no_grad():  # step 2: Q₁(s, μ(s)) of the updated critic
            q = self.nets.critic(batch.obs, self.nets.actor(batch.obs), heads=1)[0]
        return self._twin_step(batch, q)

    def _actor_losses(self, batch: TrainBatch) -> tuple[Tensor, dict[str, Tensor]]:
        x = batch.obs  # relative state, no goal columns
        action = self.nets.actor(x)
        q_pi = self.nets.critic(x, action, params=self.nets.critic.detached_params(), heads=1)[0]
        q_v = self.target_twin.q(x, action)  # frozen target twin: gradient to μ only
        cfg = self.lyapunov_config
        terms = lyapunov_actor_loss(q_pi, q_v, cfg.actor_coefficient, cfg.q_sigma)
        return terms["total"], {
            "train/q_pi": q_pi.detach().mean(),
            "train/actor_q_loss": terms["q"].detach(),
            "train/actor_lyapunov": terms["lyapunov"].detach(),
            "train/actor_lyapunov_on": terms["lyapunov_on"],
        }

    def _update_targets(self) -> None:
        super()._update_targets()
        self._update_target_twin(self.config.tau)

    # ------------------------------------------------------------------ persistence
    def _modules(self) -> dict[str, nn.Module]:
        return {**super()._modules(), "twin": self.twin, "target_twin": self.target_twin}

    def _optimizers(self) -> dict[str, torch.optim.Optimizer]:
        return {**super()._optimizers(), "twin": self.twin_optimizer}

    def state_dict(self) -> tuple[dict[str, Tensor], dict[str, Any]]:
        tensors, meta = super().state_dict()
        meta["env_dims"] = dataclasses.asdict(self.env_dims)
        return tensors, meta

    def load_state_dict(self, tensors: dict[str, Tensor], meta: dict[str, Any]) -> None:
        self._check_env_dims(meta)
        super().load_state_dict(tensors, meta)

"""Lyapunov-SAC: the project's goal-conditioned SAC (``safe_sac.sac``) as Lyapunov-RRT's
controller, co-learning the twin Lyapunov function V, Q_V. Needs the ``planners[lyapunov]``
extra.

The authors co-learn V with TD3 (``planners.lyapunov.learner.LyapunovTD3`` is that); plain TD3
did not learn the obstacle-free tasks here in the budgets tried
(``docs/journal/2026-12-18-lyapunov-controller.md``, ``docs/journal/2026-12-25-lyapunov-rrt.md``),
so this subclass puts the same twin on SAC. Each update, on the batch seen through the
:class:`~planners.lyapunov.views.RelativeView` (after HER relabelled the absolute states):

1. SAC's own update (critics, actor, α; ``SAC.update``, unchanged);
2. with no gradient, min_j Q_j(s, tanh μ(s)) of the updated critic: the Lie-derivative weights;
3. one Adam step on L1–L4 (:func:`~planners.lyapunov.networks.lyapunov_loss`) over V and Q_V;
4. one more actor step on κ · mean Q_V⁻(s, a), a ~ π(·|s) reparameterised, through the Polyak
   target twin Q_V⁻ (L5's Lyapunov term; its −Q part is SAC's actor loss of step 1, and it
   acts on every update: no q_sigma gate), then the Polyak update of the twin.

Step 4 is a second gradient step of the actor, not one step on the summed loss as in the
authors' TD3: SAC's single step on critic + actor + α is ``safe_sac``'s and is left as it is.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import torch
from torch import Tensor

from planners.lyapunov.twin_learner import LyapunovTwinMixin, LyapunovTwinSettings
from safe_sac.learner import EnvDims, TrainBatch
from safe_sac.learner_io import check_learner_meta, learner_meta, load_parts, save_parts
from safe_sac.sac import SAC
from safe_sac.sac_config import SACConfig

__all__ = ["LyapunovSAC", "LyapunovSACConfig"]


@dataclass(frozen=True)
class LyapunovSACConfig(SACConfig, LyapunovTwinSettings):
    """SAC's settings plus the twin's."""

    def __post_init__(self) -> None:
        super().__post_init__()
        self.check_twin_settings()


class LyapunovSAC(LyapunovTwinMixin, SAC):
    """SAC on the relative view, co-learning :class:`TwinLyapunov` (a ``Learner``).

    Args:
        dims: the env's dims (goal_dim == obs_dim: goals in the state's layout).
        config: with its ``view``.
        sink: (K, view.dim) relative sink states, e.g. ``view.sink(env goals)``.
        seed: fixes every weight and the noise stream.
    """

    algo: ClassVar[str] = "lyapunov_sac"
    config_class: ClassVar[type[SACConfig]] = LyapunovSACConfig

    def __init__(
        self,
        dims: EnvDims,
        config: LyapunovSACConfig,
        *,
        sink: Tensor | np.ndarray,
        seed: int = 0,
    ) -> None:
        super().__init__(self._view_dims(dims, config), config, seed=seed)
        self._init_twin(sink, torch.Generator().manual_seed(int(seed) + 1))
        self.act = self._act_relative  # SAC's act is its core's, on (obs, goal) rows

    def _act_relative(
        self,
        obs: Any,
        goal: Any,
        deterministic: bool = False,
        noise: np.ndarray | None = None,
    ) -> np.ndarray:
        """Actions (n, action_dim) in [-1, 1] for env (obs, goal) rows (n, obs_dim)."""
        rel = self._relative_rows(obs, goal)
        out: np.ndarray = self.core.act(
            rel, np.zeros((rel.shape[0], 0), np.float32), deterministic, noise
        )
        return out

    # ------------------------------------------------------------------ learning
    def update(self, batch: TrainBatch) -> dict[str, float]:
        rel = self.relative_batch(batch)
        metrics = super().update(rel)
        nets = self.nets
        with torch.no_grad():  # step 2: min-head Q(s, tanh μ(s)) of the updated critic
            mode = nets.actor.sample(rel.obs, deterministic=True)
            q = nets.critic(rel.obs, mode).min(dim=0).values
        metrics.update(self._twin_step(rel, q))
        kappa = self.lyapunov_config.actor_coefficient
        lyapunov_term = torch.zeros(())
        if kappa > 0:  # step 4: the actor's Lyapunov term through the frozen target twin
            action = nets.actor.sample(rel.obs, generator=self.generator)
            lyapunov_term = self.target_twin.q(rel.obs, action).mean()
            self.core.actor_optimizer.zero_grad(set_to_none=True)
            (kappa * lyapunov_term).backward()  # type: ignore[no-untyped-call]
            self.core.actor_optimizer.step()
        self._update_target_twin(self.config.tau)
        metrics["train/actor_lyapunov"] = float(lyapunov_term.detach())
        return metrics

    # ------------------------------------------------------------------ persistence
    def _parts(self) -> dict[str, Any]:
        core = self.core
        return {
            "modules": {**core.modules(), "twin": self.twin, "target_twin": self.target_twin},
            "scalars": {"log_alpha": core.log_alpha},
            "generator": core.generator,
            "optimizers": {**core.optimizers(), "twin": self.twin_optimizer},
        }

    def state_dict(self) -> tuple[dict[str, Tensor], dict[str, Any]]:
        tensors, groups = save_parts(**self._parts())
        meta = learner_meta(self, groups)
        meta["env_dims"] = dataclasses.asdict(self.env_dims)
        return tensors, meta

    def load_state_dict(self, tensors: dict[str, Tensor], meta: dict[str, Any]) -> None:
        check_learner_meta(self, meta)
        self._check_env_dims(meta)
        load_parts(tensors, meta.get("param_groups", {}), **self._parts())
        self.updates = int(meta.get("updates", 0))

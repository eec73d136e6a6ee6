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

import copy
import dataclasses
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import torch
from torch import Tensor

from planners.lyapunov.learner import relative_tensor, view_columns
from planners.lyapunov.networks import (
    LyapunovBatch,
    LyapunovLossConfig,
    TwinLyapunov,
    lyapunov_loss,
)
from planners.lyapunov.views import RelativeView
from safe_sac.checkpoint import load_checkpoint
from safe_sac.learner import EnvDims, TrainBatch
from safe_sac.learner_io import check_learner_meta, learner_meta, load_parts, save_parts
from safe_sac.nets import freeze, polyak_update
from safe_sac.sac import SAC
from safe_sac.sac_config import SACConfig

__all__ = ["LyapunovSAC", "LyapunovSACConfig"]


@dataclass(frozen=True)
class LyapunovSACConfig(SACConfig):
    """SAC's settings plus the twin's."""

    view: RelativeView | None = None
    """The controller's and V's input, made from (observation, goal); required."""
    lyapunov_hidden_sizes: tuple[int, ...] = (64, 64)
    """Hidden widths of V and of Q_V (the authors' POLAMP fork: 64 × 64)."""
    lyapunov_lr: float = 3e-4
    """Adam learning rate of the twin (one optimizer over V and Q_V)."""
    lyapunov: LyapunovLossConfig = dataclasses.field(default_factory=LyapunovLossConfig)
    """ub, ε and the position width of L1–L4 (``position_dims`` must be the view's)."""
    actor_coefficient: float = 1.0
    """κ of the actor's Lyapunov term (the authors' Safety-Gym ``lqf_loss_cnst`` 1)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if not isinstance(self.view, RelativeView):
            raise ValueError("LyapunovSACConfig.view must be a RelativeView")
        if self.lyapunov.position_dims != len(self.view.position):
            raise ValueError(
                f"lyapunov.position_dims ({self.lyapunov.position_dims}) must equal the view's "
                f"position width ({len(self.view.position)})"
            )
        if not self.lyapunov_hidden_sizes or any(int(h) < 1 for h in self.lyapunov_hidden_sizes):
            raise ValueError(
                f"lyapunov_hidden_sizes must be positive, got {self.lyapunov_hidden_sizes!r}"
            )
        if not self.lyapunov_lr > 0.0:
            raise ValueError(f"lyapunov_lr must be > 0, got {self.lyapunov_lr!r}")
        if not self.actor_coefficient >= 0.0:
            raise ValueError(f"actor_coefficient must be >= 0, got {self.actor_coefficient!r}")


class LyapunovSAC(SAC):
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
        if not isinstance(config, LyapunovSACConfig) or config.view is None:
            raise ValueError("LyapunovSAC needs a LyapunovSACConfig with a view")
        view = config.view
        if dims.goal_dim != dims.obs_dim or dims.obs_dim < view.width:
            raise ValueError(
                f"the view needs goals in the state's layout of width >= {view.width}, got {dims}"
            )
        self.env_dims = dims
        self.view = view
        super().__init__(EnvDims(view.dim, 0, dims.action_dim), config, seed=seed)
        self.lyapunov_config = config
        sink_t = torch.as_tensor(np.asarray(sink, np.float32))
        if sink_t.ndim != 2 or sink_t.shape[1] != view.dim or sink_t.shape[0] < 1:
            raise ValueError(
                f"sink must have shape (K >= 1, {view.dim}), got {tuple(sink_t.shape)}"
            )
        generator = torch.Generator().manual_seed(int(seed) + 1)
        self.twin = TwinLyapunov.mlp(
            view.dim,
            dims.action_dim,
            tuple(int(h) for h in config.lyapunov_hidden_sizes),
            sink_t,
            generator,
        ).to(self.device)
        self.target_twin: TwinLyapunov = copy.deepcopy(self.twin)
        freeze(self.target_twin)
        self.twin_optimizer = torch.optim.Adam(self.twin.parameters(), lr=config.lyapunov_lr)
        self._columns = view_columns(view, self.device)
        self.act = self._act_relative  # SAC's act is its core's, on (obs, goal) rows

    # ------------------------------------------------------------------ the relative view
    def relative(self, obs: Tensor, goal: Tensor) -> Tensor:
        return relative_tensor(self.view, self._columns, obs, goal)

    def relative_batch(self, batch: TrainBatch) -> TrainBatch:
        """The batch as the controller sees it: relative obs and next obs, no goal columns."""
        return dataclasses.replace(
            batch,
            obs=self.relative(batch.obs, batch.goal),
            next_obs=self.relative(batch.next_obs, batch.goal),
            goal=batch.goal[:, :0],
        )

    def _act_relative(
        self,
        obs: Any,
        goal: Any,
        deterministic: bool = False,
        noise: np.ndarray | None = None,
    ) -> np.ndarray:
        """Actions (n, action_dim) in [-1, 1] for env (obs, goal) rows (n, obs_dim)."""
        o = np.asarray(obs, np.float32).reshape(-1, self.env_dims.obs_dim)
        g = np.asarray(goal, np.float32).reshape(-1, self.env_dims.goal_dim)
        rel = self.view.apply(o, g)
        out: np.ndarray = self.core.act(
            rel, np.zeros((rel.shape[0], 0), np.float32), deterministic, noise
        )
        return out

    @torch.no_grad()
    def value(self, obs: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """V of the relative states of (obs, goal): (n,), what the ROA table and monitor use."""
        o = np.asarray(obs, np.float32).reshape(-1, self.env_dims.obs_dim)
        g = np.asarray(goal, np.float32).reshape(-1, self.env_dims.goal_dim)
        rel = torch.as_tensor(self.view.apply(o, g), device=self.device)
        out: np.ndarray = self.twin.v(rel).cpu().numpy()
        return out

    # ------------------------------------------------------------------ learning
    def update(self, batch: TrainBatch) -> dict[str, float]:
        rel = self.relative_batch(batch)
        metrics = super().update(rel)
        nets = self.nets
        with torch.no_grad():  # step 2: min-head Q(s, tanh μ(s)) of the updated critic
            mode = nets.actor.sample(rel.obs, deterministic=True)
            q = nets.critic(rel.obs, mode).min(dim=0).values
        terms = lyapunov_loss(
            self.twin,
            LyapunovBatch(obs=rel.obs, action=rel.action, next_obs=rel.next_obs, q_value=q),
            self.lyapunov_config.lyapunov,
        )
        self.twin_optimizer.zero_grad(set_to_none=True)
        terms["total"].backward()  # type: ignore[no-untyped-call]
        self.twin_optimizer.step()
        kappa = self.lyapunov_config.actor_coefficient
        lyapunov_term = torch.zeros(())
        if kappa > 0:  # step 4: the actor's Lyapunov term through the frozen target twin
            action = nets.actor.sample(rel.obs, generator=self.generator)
            lyapunov_term = self.target_twin.q(rel.obs, action).mean()
            self.core.actor_optimizer.zero_grad(set_to_none=True)
            (kappa * lyapunov_term).backward()  # type: ignore[no-untyped-call]
            self.core.actor_optimizer.step()
        polyak_update(
            list(self.target_twin.parameters()), list(self.twin.parameters()), self.config.tau
        )
        names = ["train/lyapunov_loss" if k == "total" else f"train/lyapunov_{k}" for k in terms]
        numbers = torch.stack([t.detach() for t in terms.values()]).tolist()
        metrics.update(dict(zip(names, numbers, strict=True)))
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
        if meta.get("env_dims") != dataclasses.asdict(self.env_dims):
            raise ValueError(
                f"checkpoint was made for env dims {meta.get('env_dims')}, this learner has "
                f"{dataclasses.asdict(self.env_dims)}"
            )
        load_parts(tensors, meta.get("param_groups", {}), **self._parts())
        self.updates = int(meta.get("updates", 0))

    @classmethod
    def load(cls, path: str | Path) -> typing.Self:
        """Rebuild from :meth:`save` output (dims, config and sink states from the files)."""
        tensors, meta = load_checkpoint(path, kind=f"learner/{cls.algo}")
        try:
            dims = EnvDims(**meta["env_dims"])
            config = LyapunovSACConfig.from_json(meta["config"])
            sink = tensors["twin.sink"]
        except (KeyError, TypeError) as err:
            raise ValueError(f"checkpoint {str(path)!r} has malformed dims/config: {err}") from err
        learner = cls(dims, config, sink=sink, seed=int(meta.get("seed", 0)))
        learner.load_state_dict(tensors, meta)
        return learner

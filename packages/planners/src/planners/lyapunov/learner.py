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

import copy
import dataclasses
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import torch
from torch import Tensor, nn

from planners.lyapunov.networks import (
    LyapunovBatch,
    LyapunovLossConfig,
    TwinLyapunov,
    lyapunov_actor_loss,
    lyapunov_loss,
)
from planners.lyapunov.views import RelativeView
from safe_sac.checkpoint import load_checkpoint
from safe_sac.learner import EnvDims, TrainBatch
from safe_sac.nets import freeze, polyak_update
from safe_sac.td3 import TD3, TD3Config

__all__ = ["LyapunovTD3", "LyapunovTD3Config", "relative_tensor", "view_columns"]


def view_columns(view: RelativeView, device: torch.device) -> dict[str, Tensor]:
    """The view's column indices as long tensors (for :func:`relative_tensor`)."""
    return {
        name: torch.tensor(getattr(view, name), dtype=torch.long, device=device)
        for name in ("position", "angles", "keep", "heading")
    }


def relative_tensor(
    view: RelativeView, columns: dict[str, Tensor], obs: Tensor, goal: Tensor
) -> Tensor:
    """:meth:`RelativeView.apply` on (B, d) tensors (the same columns and wrapping)."""
    c = columns
    period = view.angle_period
    turn = torch.remainder(goal[:, c["angles"]] - obs[:, c["angles"]] + 0.5 * period, period) - (
        0.5 * period
    )
    delta = goal[:, c["position"]] - obs[:, c["position"]]
    if view.heading:
        cos, sin = obs[:, view.heading[0]], obs[:, view.heading[1]]
        dx, dy = delta[:, 0], delta[:, 1]
        delta = torch.stack((cos * dx + sin * dy, cos * dy - sin * dx), dim=-1)
    return torch.cat((delta, turn, obs[:, c["keep"]]), dim=-1)


@dataclass(frozen=True)
class LyapunovTD3Config(TD3Config):
    """TD3's settings plus the twin's (defaults: the authors' POLAMP fork where stated)."""

    view: RelativeView | None = None
    """The controller's and V's input, made from (observation, goal); required."""
    lyapunov_hidden_sizes: tuple[int, ...] = (64, 64)
    """Hidden widths of V and of Q_V (the fork: 64 × 64)."""
    lyapunov_lr: float = 3e-4
    """Adam learning rate of the twin (one optimizer over V and Q_V)."""
    lyapunov: LyapunovLossConfig = dataclasses.field(default_factory=LyapunovLossConfig)
    """ub, ε and the position width of L1–L4 (``position_dims`` must be the view's)."""
    actor_coefficient: float = 1.0
    """κ of L5, ``lqf_loss_cnst`` (Safety-Gym 1; the POLAMP fork 0.2)."""
    q_sigma: float | None = None
    """L5 adds κ Q_V only while −mean Q < q_sigma; None: always (the fork: 0)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if not isinstance(self.view, RelativeView):
            raise ValueError("LyapunovTD3Config.view must be a RelativeView")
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


class LyapunovTD3(TD3):
    """TD3 on the relative view, co-learning :class:`TwinLyapunov` (a ``Learner``).

    Args:
        dims: the env's dims (goal_dim == obs_dim: goals in the state's layout).
        config: with its ``view``.
        sink: (K, view.dim) relative sink states, e.g. ``view.sink(env goals)``.
        seed: fixes every weight and the noise stream.
    """

    algo: ClassVar[str] = "lyapunov_td3"
    config_class: ClassVar[type[TD3Config]] = LyapunovTD3Config

    def __init__(
        self,
        dims: EnvDims,
        config: LyapunovTD3Config,
        *,
        sink: Tensor | np.ndarray,
        seed: int = 0,
    ) -> None:
        if not isinstance(config, LyapunovTD3Config) or config.view is None:
            raise ValueError("LyapunovTD3 needs a LyapunovTD3Config with a view")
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
        self.twin = TwinLyapunov.mlp(
            view.dim,
            dims.action_dim,
            tuple(int(h) for h in config.lyapunov_hidden_sizes),
            sink_t,
            self.init_generator,
        ).to(self.device)
        self.target_twin: TwinLyapunov = copy.deepcopy(self.twin)
        freeze(self.target_twin)
        self.twin_optimizer = torch.optim.Adam(self.twin.parameters(), lr=config.lyapunov_lr)
        self._columns = view_columns(view, self.device)

    # ------------------------------------------------------------------ the relative view
    def relative(self, obs: Tensor, goal: Tensor) -> Tensor:
        """:meth:`RelativeView.apply` on tensors (the same columns and wrapping)."""
        return relative_tensor(self.view, self._columns, obs, goal)

    def relative_batch(self, batch: TrainBatch) -> TrainBatch:
        """The batch as the controller sees it: relative obs and next obs, no goal columns."""
        empty = batch.goal[:, :0]
        return dataclasses.replace(
            batch,
            obs=self.relative(batch.obs, batch.goal),
            next_obs=self.relative(batch.next_obs, batch.goal),
            goal=empty,
        )

    def act_inputs(self, obs: Any, goal: Any) -> Tensor:
        """TD3's input for (obs, goal), both (n, obs_dim): their relative state, no goal columns
        (so ``act`` is TD3's action on the relative state)."""
        o = np.asarray(obs, np.float32).reshape(-1, self.env_dims.obs_dim)
        g = np.asarray(goal, np.float32).reshape(-1, self.env_dims.goal_dim)
        rel = self.view.apply(o, g)
        return super().act_inputs(rel, np.zeros((rel.shape[0], 0), np.float32))

    @torch.no_grad()
    def value(self, obs: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """V of the relative states of (obs, goal): (n,) — what the ROA table and monitor use."""
        o = np.asarray(obs, np.float32).reshape(-1, self.env_dims.obs_dim)
        g = np.asarray(goal, np.float32).reshape(-1, self.env_dims.goal_dim)
        rel = torch.as_tensor(self.view.apply(o, g), device=self.device)
        out: np.ndarray = self.twin.v(rel).cpu().numpy()
        return out

    # ------------------------------------------------------------------ learning
    def update(self, batch: TrainBatch) -> dict[str, float]:
        return super().update(self.relative_batch(batch))

    def _after_critic_step(self, batch: TrainBatch) -> dict[str, float]:
        with torch.no_grad():  # step 2: Q₁(s, μ(s)) of the updated critic
            q = self.nets.critic(batch.obs, self.nets.actor(batch.obs), heads=1)[0]
        terms = lyapunov_loss(
            self.twin,
            LyapunovBatch(obs=batch.obs, action=batch.action, next_obs=batch.next_obs, q_value=q),
            self.lyapunov_config.lyapunov,
        )
        self.twin_optimizer.zero_grad(set_to_none=True)
        terms["total"].backward()  # type: ignore[no-untyped-call]
        self.twin_optimizer.step()
        names = ["train/lyapunov_loss" if k == "total" else f"train/lyapunov_{k}" for k in terms]
        numbers = torch.stack([t.detach() for t in terms.values()]).tolist()
        return dict(zip(names, numbers, strict=True))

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
        polyak_update(
            list(self.target_twin.parameters()), list(self.twin.parameters()), self.config.tau
        )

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
        if meta.get("env_dims") != dataclasses.asdict(self.env_dims):
            raise ValueError(
                f"checkpoint was made for env dims {meta.get('env_dims')}, this learner has "
                f"{dataclasses.asdict(self.env_dims)}"
            )
        super().load_state_dict(tensors, meta)

    @classmethod
    def load(cls, path: str | Path) -> typing.Self:
        """Rebuild from :meth:`save` output (dims, config and sink states from the files)."""
        tensors, meta = load_checkpoint(path, kind=f"learner/{cls.algo}")
        try:
            dims = EnvDims(**meta["env_dims"])
            config = LyapunovTD3Config.from_json(meta["config"])
            sink = tensors["twin.sink"]
        except (KeyError, TypeError) as err:
            raise ValueError(f"checkpoint {str(path)!r} has malformed dims/config: {err}") from err
        learner = cls(dims, config, sink=sink, seed=int(meta.get("seed", 0)))
        learner.load_state_dict(tensors, meta)
        return learner

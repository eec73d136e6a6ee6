"""What every Lyapunov-RRT controller learner shares, whatever its RL learner: the twin's
settings (:class:`LyapunovTwinSettings`) and the relative view, the twin V, Q_V, its L1–L4 step
and its persistence (:class:`LyapunovTwinMixin`). Needs the ``planners[lyapunov]`` extra.

``LyapunovTD3`` (``planners.lyapunov.learner``, the authors' method) and ``LyapunovSAC``
(``planners.lyapunov.sac_learner``) are each their learner plus this mixin; they differ only
in where the Lie-derivative weights Q(s, μ(s)) come from and in how the actor's Lyapunov term
L5 enters the actor step.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import torch
from torch import Tensor

from planners.lyapunov.networks import (
    LyapunovBatch,
    LyapunovLossConfig,
    TwinLyapunov,
    lyapunov_loss,
)
from planners.lyapunov.views import RelativeView
from safe_sac.checkpoint import load_checkpoint
from safe_sac.learner import EnvDims, TrainBatch
from safe_sac.nets import freeze, polyak_update

__all__ = ["LyapunovTwinMixin", "LyapunovTwinSettings", "relative_tensor", "view_columns"]


def view_columns(view: RelativeView, device: torch.device) -> dict[str, Tensor]:
    """The view's column indices as long tensors, and its position scale as a float tensor
    (for :func:`relative_tensor`: made once, not on every batch)."""
    columns = {
        name: torch.tensor(getattr(view, name), dtype=torch.long, device=device)
        for name in ("position", "angles", "keep", "heading")
    }
    if view.position_scale:
        columns["position_scale"] = torch.tensor(view.position_scale, device=device)
    return columns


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
    if view.position_scale:
        delta = delta * c["position_scale"].to(delta.dtype)
    if view.heading or view.heading_angle is not None:
        if view.heading:
            cos, sin = obs[:, view.heading[0]], obs[:, view.heading[1]]
        else:
            theta = obs[:, view.heading_angle] * (2.0 * math.pi / period)
            cos, sin = torch.cos(theta), torch.sin(theta)
        dx, dy = delta[:, 0], delta[:, 1]
        delta = torch.stack((cos * dx + sin * dy, cos * dy - sin * dx), dim=-1)
    return torch.cat((delta, turn, obs[:, c["keep"]]), dim=-1)


@dataclass(frozen=True)
class LyapunovTwinSettings:
    """The twin's settings, a base of each controller learner's config (with its RL config)."""

    view: RelativeView | None = None
    """The controller's and V's input, made from (observation, goal); required."""
    lyapunov_hidden_sizes: tuple[int, ...] = (64, 64)
    """Hidden widths of V and of Q_V (the authors' POLAMP fork: 64 × 64)."""
    lyapunov_lr: float = 3e-4
    """Adam learning rate of the twin (one optimizer over V and Q_V)."""
    lyapunov: LyapunovLossConfig = dataclasses.field(default_factory=LyapunovLossConfig)
    """ub, ε and the position width of L1–L4 (``position_dims`` must be the view's)."""
    actor_coefficient: float = 1.0
    """κ of the actor's Lyapunov term L5, ``lqf_loss_cnst`` (Safety-Gym 1; the POLAMP fork
    0.2)."""

    def check_twin_settings(self) -> None:
        """Raise ``ValueError`` naming the field for a setting out of its range (each config's
        ``__post_init__`` calls it after its RL config's checks)."""
        if not isinstance(self.view, RelativeView):
            raise ValueError(f"{type(self).__name__}.view must be a RelativeView")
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


class LyapunovTwinMixin:
    """The relative view and the twin V, Q_V of a controller learner (put before the RL
    learner in the bases). Its ``__init__`` calls :meth:`_view_dims` before the RL learner's
    and :meth:`_init_twin` after it."""

    algo: ClassVar[str]
    config_class: ClassVar[type[Any]]
    device: torch.device
    env_dims: EnvDims
    view: RelativeView
    lyapunov_config: LyapunovTwinSettings
    twin: TwinLyapunov
    target_twin: TwinLyapunov
    twin_optimizer: torch.optim.Optimizer

    def _view_dims(self, dims: EnvDims, config: LyapunovTwinSettings) -> EnvDims:
        """Check (dims, config), keep them, and return the RL learner's dims (the view's
        width, no goal columns)."""
        if not isinstance(config, self.config_class) or config.view is None:
            raise ValueError(
                f"{type(self).__name__} needs a {self.config_class.__name__} with a view"
            )
        view = config.view
        if dims.goal_dim != dims.obs_dim or dims.obs_dim < view.width:
            raise ValueError(
                f"the view needs goals in the state's layout of width >= {view.width}, got {dims}"
            )
        self.env_dims = dims
        self.view = view
        self.lyapunov_config = config
        return EnvDims(view.dim, 0, dims.action_dim)

    def _init_twin(self, sink: Tensor | np.ndarray, generator: torch.Generator) -> None:
        """The twin, its frozen Polyak target and its optimizer; ``sink``: (K, view.dim)."""
        view, config = self.view, self.lyapunov_config
        sink_t = torch.as_tensor(np.asarray(sink, np.float32))
        if sink_t.ndim != 2 or sink_t.shape[1] != view.dim or sink_t.shape[0] < 1:
            raise ValueError(
                f"sink must have shape (K >= 1, {view.dim}), got {tuple(sink_t.shape)}"
            )
        self.twin = TwinLyapunov.mlp(
            view.dim,
            self.env_dims.action_dim,
            tuple(int(h) for h in config.lyapunov_hidden_sizes),
            sink_t,
            generator,
        ).to(self.device)
        self.target_twin = copy.deepcopy(self.twin)
        freeze(self.target_twin)
        self.twin_optimizer = torch.optim.Adam(self.twin.parameters(), lr=config.lyapunov_lr)
        self._columns = view_columns(view, self.device)

    # ------------------------------------------------------------------ the relative view
    def relative(self, obs: Tensor, goal: Tensor) -> Tensor:
        """:meth:`RelativeView.apply` on tensors (the same columns and wrapping)."""
        return relative_tensor(self.view, self._columns, obs, goal)

    def relative_batch(self, batch: TrainBatch) -> TrainBatch:
        """The batch as the controller sees it: relative obs and next obs, no goal columns."""
        return dataclasses.replace(
            batch,
            obs=self.relative(batch.obs, batch.goal),
            next_obs=self.relative(batch.next_obs, batch.goal),
            goal=batch.goal[:, :0],
        )

    def _relative_rows(self, obs: Any, goal: Any) -> np.ndarray:
        o = np.asarray(obs, np.float32).reshape(-1, self.env_dims.obs_dim)
        g = np.asarray(goal, np.float32).reshape(-1, self.env_dims.goal_dim)
        return self.view.apply(o, g)

    @torch.no_grad()
    def value(self, obs: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """V of the relative states of (obs, goal): (n,), what the ROA table and monitor use."""
        rel = torch.as_tensor(self._relative_rows(obs, goal), device=self.device)
        out: np.ndarray = self.twin.v(rel).cpu().numpy()
        return out

    # ------------------------------------------------------------------ learning
    def _twin_step(self, batch: TrainBatch, q_value: Tensor) -> dict[str, float]:
        """One Adam step on L1–L4 over the relative ``batch``, Lie-derivative weights
        ``q_value`` (B,); returns the terms as ``train/lyapunov_*`` metrics."""
        terms = lyapunov_loss(
            self.twin,
            LyapunovBatch(
                obs=batch.obs, action=batch.action, next_obs=batch.next_obs, q_value=q_value
            ),
            self.lyapunov_config.lyapunov,
        )
        self.twin_optimizer.zero_grad(set_to_none=True)
        terms["total"].backward()  # type: ignore[no-untyped-call]
        self.twin_optimizer.step()
        names = ["train/lyapunov_loss" if k == "total" else f"train/lyapunov_{k}" for k in terms]
        numbers = torch.stack([t.detach() for t in terms.values()]).tolist()
        return dict(zip(names, numbers, strict=True))

    def _update_target_twin(self, tau: float) -> None:
        polyak_update(list(self.target_twin.parameters()), list(self.twin.parameters()), tau)

    # ------------------------------------------------------------------ persistence
    def _check_env_dims(self, meta: dict[str, Any]) -> None:
        if meta.get("env_dims") != dataclasses.asdict(self.env_dims):
            raise ValueError(
                f"checkpoint was made for env dims {meta.get('env_dims')}, this learner has "
                f"{dataclasses.asdict(self.env_dims)}"
            )

    @classmethod
    def load(cls, path: str | Path) -> typing.Self:
        """Rebuild from ``save`` output (dims, config and sink states from the files)."""
        tensors, meta = load_checkpoint(path, kind=f"learner/{cls.algo}")
        try:
            dims = EnvDims(**meta["env_dims"])
            config = cls.config_class.from_json(meta["config"])
            sink = tensors["twin.sink"]
        except (KeyError, TypeError) as err:
            raise ValueError(f"checkpoint {str(path)!r} has malformed dims/config: {err}") from err
        learner = cls(dims, config, sink=sink, seed=int(meta.get("seed", 0)))  # type: ignore[call-arg]
        learner.load_state_dict(tensors, meta)  # type: ignore[attr-defined]
        return learner

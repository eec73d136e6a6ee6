"""The twin control Lyapunov function of Lyapunov-RRT and its loss (needs torch: the
``planners[lyapunov]`` extra).

V(s) and Q_V(s, a) are co-learned with the controller in an obstacle-free env, on the state s
*relative to the subgoal* (its first ``position_dims`` entries: subgoal position − robot
position), after the authors' ``TwinControlLyapunovFunction.loss`` (``mfnlc/learn/tclf.py``)
and ``LyapunovTD3.train`` (``mfnlc/learn/lyapunov_td3.py``). For a batch of transitions
(s, a, s') with the critic's Q(s, π(s)) (docs/lyapunov_rrt.md, equations L1–L5):

* ``q_fit`` (L1): mean (Q_V(s, a) − sg[V(s')])²: Q_V predicts V of the next state;
* ``lie_derivative`` (L2): mean w · |V(s) − V(s') − min(‖s_pos‖₁, ε)|: V decreases along each
  transition by the (clipped) L1 distance to the subgoal, weighted by the min–max normalised
  critic value w = (Q − min Q) / (max Q − min Q) (w = 1 when all Q are equal);
* ``sink`` (L3): mean |V(s*)| over the sink states s* (the subgoal reached): V(s*) = 0;
* ``bound`` (L4): the two-sided hinge mean(relu(−x) + relu(x − ub)) of V(s), V(s') and
  Q_V(s, a): all in [0, ub];
* ``total``: their sum, minimised by one optimizer over V and Q_V.

The controller's actor adds (L5) ``coefficient`` · mean Q_V_target(s, π(s)) to TD3's −Q(s, π(s))
once −Q falls below ``q_sigma`` (:func:`lyapunov_actor_loss`).

The authors' L2 takes ‖s0[:2]‖₁, the first two *rows* of the batch (``tclf.py`` line 79), so its
target is the same clipped norm of two whole states for every transition (almost always ε, since
the full state includes gravity 9.8 on the Goal robots); here it is each state's own position
columns, ``obs[:, :position_dims]``.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import torch
from torch import Tensor, nn

__all__ = [
    "LyapunovBatch",
    "LyapunovLossConfig",
    "TwinLyapunov",
    "lyapunov_actor_loss",
    "lyapunov_loss",
    "mlp",
]


@dataclass(frozen=True)
class LyapunovLossConfig:
    """Constants of the Lyapunov loss (defaults: the authors' Safety-Gym settings)."""

    upper_bound: float = 5.0
    """ub of the two-sided bound term (authors: ``tclf_ub`` 5; 15 in their POLAMP fork)."""
    lie_upper: float = 0.2
    """ε: the largest decrease of V asked of one transition (authors: ``lie_derivative_upper``)."""
    position_dims: int = 2
    """The first this many state entries are the position relative to the subgoal."""

    def __post_init__(self) -> None:
        for name in ("upper_bound", "lie_upper"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"LyapunovLossConfig.{name} must be finite and > 0, got {value!r}")
        if isinstance(self.position_dims, bool) or self.position_dims < 1:
            raise ValueError(
                f"LyapunovLossConfig.position_dims must be >= 1, got {self.position_dims!r}"
            )


@dataclass(frozen=True)
class LyapunovBatch:
    """Transitions for the Lyapunov loss, float32 tensors on the networks' device."""

    obs: Tensor
    """(B, d) s, relative to the subgoal."""
    action: Tensor
    """(B, m) a."""
    next_obs: Tensor
    """(B, d) s', relative to the same subgoal."""
    q_value: Tensor
    """(B,) the critic's Q(s, π(s)), the weights of the Lie-derivative term (not differentiated)."""


def mlp(
    in_dim: int, hidden_sizes: Sequence[int], out_dim: int, generator: torch.Generator
) -> nn.Sequential:
    """ReLU MLP (the authors' ``build_nn``), initialised from ``generator`` (nn.Linear's
    U(−1/√fan_in, 1/√fan_in)), so one seed fixes the weights without torch's global RNG."""
    sizes = [int(in_dim), *(int(h) for h in hidden_sizes), int(out_dim)]
    if any(s < 1 for s in sizes):
        raise ValueError(f"layer sizes must be >= 1, got {sizes}")
    layers: list[nn.Module] = []
    for i, (fan_in, fan_out) in enumerate(itertools.pairwise(sizes)):
        if i:
            layers.append(nn.ReLU())
        linear = nn.Linear(fan_in, fan_out)
        bound = 1.0 / math.sqrt(fan_in)
        with torch.no_grad():
            linear.weight.uniform_(-bound, bound, generator=generator)
            linear.bias.uniform_(-bound, bound, generator=generator)
        layers.append(linear)
    return nn.Sequential(*layers)


class TwinLyapunov(nn.Module):
    """V(s) and Q_V(s, a), with the sink states where V must vanish.

    Args:
        value: maps (B, d) states to (B, 1).
        q_value: maps (B, d + m) state–action rows to (B, 1).
        sink: (K, d) or (d,) states at the subgoal (relative position 0; the robot at rest).
    """

    sink: Tensor

    def __init__(self, value: nn.Module, q_value: nn.Module, sink: Tensor) -> None:
        super().__init__()
        self.value = value
        self.q_value = q_value
        self.register_buffer(
            "sink", torch.as_tensor(sink, dtype=torch.float32).reshape(-1, sink.shape[-1])
        )

    @classmethod
    def mlp(
        cls,
        state_dim: int,
        action_dim: int,
        hidden_sizes: Sequence[int],
        sink: Tensor,
        generator: torch.Generator,
    ) -> TwinLyapunov:
        """Both as ReLU MLPs (the authors' POLAMP fork: 64 × 64)."""
        return cls(
            mlp(state_dim, hidden_sizes, 1, generator),
            mlp(state_dim + action_dim, hidden_sizes, 1, generator),
            sink,
        )

    def v(self, obs: Tensor) -> Tensor:
        """V(s): (B,)."""
        out: Tensor = self.value(obs).squeeze(-1)
        return out

    def q(self, obs: Tensor, action: Tensor) -> Tensor:
        """Q_V(s, a): (B,)."""
        out: Tensor = self.q_value(torch.cat([obs, action], dim=-1)).squeeze(-1)
        return out


def _bound(x: Tensor, upper: float) -> Tensor:
    return (torch.relu(-x) + torch.relu(x - upper)).mean()


def lyapunov_loss(
    nets: TwinLyapunov, batch: LyapunovBatch, config: LyapunovLossConfig | None = None
) -> dict[str, Tensor]:
    """The named terms L1–L4 and their sum ``total`` (see the module docstring); pure: no
    optimizer step, no state kept."""
    cfg = config or LyapunovLossConfig()
    v0, v1 = nets.v(batch.obs), nets.v(batch.next_obs)
    qv = nets.q(batch.obs, batch.action)
    q_fit = ((qv - v1.detach()) ** 2).mean()

    target = batch.obs[:, : cfg.position_dims].abs().sum(dim=-1).clamp(0.0, cfg.lie_upper)
    q = batch.q_value.detach().reshape(-1)
    low, span = q.min(), q.max() - q.min()
    weight = torch.where(span > 0, (q - low) / span.clamp_min(torch.finfo(q.dtype).tiny), 1.0)
    lie = (weight * (v0 - v1 - target).abs()).mean()

    sink = nets.v(nets.sink).abs().mean()
    bound = _bound(v0, cfg.upper_bound) + _bound(v1, cfg.upper_bound) + _bound(qv, cfg.upper_bound)
    return {
        "total": q_fit + lie + sink + bound,
        "q_fit": q_fit,
        "lie_derivative": lie,
        "sink": sink,
        "bound": bound,
    }


def lyapunov_actor_loss(
    q_of_pi: Tensor, q_v_of_pi: Tensor, coefficient: float, q_sigma: float | None
) -> dict[str, Tensor]:
    """The controller's actor loss (L5): ``q`` = −mean Q(s, π(s)) plus, once ``q`` < ``q_sigma``
    (always when None), ``coefficient`` · ``lyapunov`` with ``lyapunov`` = mean Q_V(s, π(s)) of
    the *target* twin (the authors: ``lqf_loss_cnst`` 1, ``q_sigma`` None; POLAMP fork 0.2, 0)."""
    q_loss = -q_of_pi.mean()
    lyapunov = q_v_of_pi.mean()
    use = q_sigma is None or bool(q_loss.detach() < q_sigma)
    total = q_loss + coefficient * lyapunov if use else q_loss
    return {
        "total": total,
        "q": q_loss,
        "lyapunov": lyapunov,
        "lyapunov_on": torch.tensor(float(use)),
    }

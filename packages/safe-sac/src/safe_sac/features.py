"""Goal-frame input features: where the goal is, seen from the agent.

Goal-conditioned policies see the state s and the goal g in world coordinates (the goal has the
state's layout, so hindsight relabelling and subgoals stay plain state vectors). A small network
then has to rotate the world-frame offset g_xy − s_xy into the agent's frame itself, which is
slow to learn for robots with a heading (unicycle point, car, the POLAMP bicycle). These features
compute it in front of the networks, from x = s ‖ g, so they are consistent for relabelled goals,
for predicted subgoals and at test time:

* (dx, dy): the goal's xy offset rotated into the agent's frame (x forward, y left), times
  ``offset_scale``, and its length;
* with a heading given as an angle: (cos θ, sin θ) of the agent (removes the ±π wrap of the angle);
* with ``relative_heading``: (cos, sin) of θ_g − θ (goal poses with a heading, e.g. POLAMP).

The spec only names indices of the state vector, so an env describes it without knowing any
learner (safenav-envs exposes it; ``apps/`` wires it). No parameters: checkpoints are unchanged
apart from the first layers' widths.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from safenav_core.config_json import JsonConfig
from torch import Tensor, nn

__all__ = ["GoalFrameFeatures", "GoalFrameSpec"]


@dataclass(frozen=True)
class GoalFrameSpec(JsonConfig):
    """Where the agent's position and heading live in the state vector (and so in the goal)."""

    xy: tuple[int, int]
    """Indices of x and y in the state vector."""
    heading: tuple[int, ...] = ()
    """() no heading (offset stays in the world frame); (i,) an angle at index i (radians after
    ``heading_scale``); (i, j): cos θ at i and sin θ at j."""
    heading_scale: float = 1.0
    """Multiplies an angle entry to give radians (e.g. π for an angle stored as θ/π)."""
    offset_scale: float = 1.0
    """Multiplies the rotated offset (to bring it to O(1) when positions are not normalized)."""
    relative_heading: bool = False
    """Also (cos, sin) of θ_g − θ; needs a heading."""
    axis_ratio: tuple[float, float] = (1.0, 1.0)
    """Multiplies the x and y differences before the rotation, for states whose x and y are
    normalized by different lengths (a rectangular world): the rotation needs the same unit on
    both axes. (1, 1) (the default) leaves them as they are."""

    def __post_init__(self) -> None:
        if len(self.xy) != 2 or any(int(i) < 0 for i in self.xy):
            raise ValueError(f"xy must be two indices >= 0, got {self.xy!r}")
        if len(self.heading) not in (0, 1, 2) or any(int(i) < 0 for i in self.heading):
            raise ValueError(
                f"heading must be (), (angle,) or (cos, sin) indices, got {self.heading!r}"
            )
        for name in ("heading_scale", "offset_scale"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be finite and > 0, got {value!r}")
        if len(self.axis_ratio) != 2 or not all(
            math.isfinite(r) and r > 0.0 for r in self.axis_ratio
        ):
            raise ValueError(f"axis_ratio must be two finite values > 0, got {self.axis_ratio!r}")
        if self.relative_heading and not self.heading:
            raise ValueError("relative_heading needs a heading (heading=() given)")

    @property
    def extra_dim(self) -> int:
        """Number of features appended to x."""
        return 3 + 2 * (len(self.heading) == 1) + 2 * self.relative_heading

    def check(self, state_dim: int) -> None:
        """Raise ``ValueError`` if an index does not fit a state vector of ``state_dim``."""
        for name, idx in (("xy", self.xy), ("heading", self.heading)):
            bad = [i for i in idx if int(i) >= state_dim]
            if bad:
                raise ValueError(
                    f"goal-frame {name} index {bad[0]} is outside the state vector of {state_dim}"
                )


def _norm(a: Tensor, b: Tensor) -> Tensor:
    return torch.sqrt(a * a + b * b + 1e-12)  # the epsilon keeps the gradient finite at 0


class GoalFrameFeatures(nn.Module):
    """x = s ‖ g  ↦  x ‖ features(s, g) (see the module docstring); batched over leading axes."""

    def __init__(self, spec: GoalFrameSpec, state_dim: int) -> None:
        super().__init__()
        spec.check(state_dim)
        self.spec = spec
        self.state_dim = int(state_dim)
        self.extra_dim = spec.extra_dim

    def _cos_sin(self, v: Tensor) -> tuple[Tensor, Tensor]:
        h = self.spec.heading
        if len(h) == 1:
            angle = v[..., h[0]] * self.spec.heading_scale
            return torch.cos(angle), torch.sin(angle)
        c, s = v[..., h[0]], v[..., h[1]]
        norm = torch.sqrt(c * c + s * s).clamp_min(1e-6)  # goal vectors may hold any heading
        return c / norm, s / norm

    def forward(self, x: Tensor) -> Tensor:
        n = self.state_dim
        s, g = x[..., :n], x[..., n : 2 * n]
        i, j = self.spec.xy
        dx, dy = g[..., i] - s[..., i], g[..., j] - s[..., j]
        rx, ry = self.spec.axis_ratio
        if (rx, ry) != (1.0, 1.0):
            dx, dy = dx * rx, dy * ry
        k = self.spec.offset_scale
        if not self.spec.heading:
            return torch.cat([x, torch.stack([dx * k, dy * k, _norm(dx, dy) * k], dim=-1)], dim=-1)
        c, sn = self._cos_sin(s)
        fx, fy = c * dx + sn * dy, -sn * dx + c * dy
        feats = [fx * k, fy * k, _norm(fx, fy) * k]
        if len(self.spec.heading) == 1:
            feats += [c, sn]
        if self.spec.relative_heading:
            gc, gs = self._cos_sin(g)
            feats += [gc * c + gs * sn, gs * c - gc * sn]  # cos, sin of θ_g − θ
        return torch.cat([x, torch.stack(feats, dim=-1)], dim=-1)

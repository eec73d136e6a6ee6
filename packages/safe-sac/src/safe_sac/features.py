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

import torch
from torch import Tensor, nn

from safe_sac.goal_frame import GoalFrameSpec

__all__ = ["GoalFrameFeatures", "GoalFrameSpec", "goal_frame_features"]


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


def goal_frame_features(
    spec: GoalFrameSpec | None, obs_dim: int, goal_dim: int
) -> GoalFrameFeatures | None:
    """The features of ``spec`` for a learner's inputs x = s ‖ g (None without a spec);
    ``ValueError`` unless the goal has the state's layout (goal_dim == obs_dim)."""
    if spec is None:
        return None
    if goal_dim != obs_dim:
        raise ValueError(
            "goal_frame features need goals with the state's layout "
            f"(goal_dim == obs_dim), got goal_dim {goal_dim} and obs_dim {obs_dim}"
        )
    return GoalFrameFeatures(spec, obs_dim)

"""Where a goal-conditioned agent's position and heading live in the state vector: the spec that
an env describes (torch-free, so that configs and the CLI load without torch) and
:class:`safe_sac.features.GoalFrameFeatures` computes its features from."""

from __future__ import annotations

import math
from dataclasses import dataclass

from safenav_core.config_json import JsonConfig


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

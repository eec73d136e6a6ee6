"""The hyper-parameters every actor-critic learner's config starts with (SAC's, TD3's and the
configs built on them), with their checks."""

from __future__ import annotations

import math
from dataclasses import dataclass

from safenav_core.config_json import JsonConfig

__all__ = ["ActorCriticConfig"]


@dataclass(frozen=True)
class ActorCriticConfig(JsonConfig):
    """Network widths, batch size, discount, target rate and the two Adam learning rates; a
    subclass adds its own fields after these (and may change a default)."""

    hidden_sizes: tuple[int, ...] = (256, 256)
    """Hidden layer widths of the actor and of every critic head (SAC authors, TD3 paper:
    256×256)."""
    batch_size: int = 256
    """Transitions per update (TD3 paper: 256)."""
    gamma: float = 0.99
    """Discount γ (authors: 0.99)."""
    tau: float = 0.005
    """Polyak coefficient τ of the target networks (authors: 0.005)."""
    actor_lr: float = 3e-4
    """Adam learning rate of the actor."""
    critic_lr: float = 3e-4
    """Adam learning rate of the critic heads."""

    def __post_init__(self) -> None:
        if not self.hidden_sizes or any(int(h) < 1 for h in self.hidden_sizes):
            raise ValueError(
                f"hidden_sizes must be non-empty positive integers, got {self.hidden_sizes!r}"
            )
        if not 0.0 < self.gamma <= 1.0:
            raise ValueError(f"gamma must be in (0, 1], got {self.gamma!r}")
        if not 0.0 <= self.tau <= 1.0:
            raise ValueError(f"tau must be in [0, 1], got {self.tau!r}")
        for name in ("actor_lr", "critic_lr"):
            value = getattr(self, name)
            if not (value > 0.0 and math.isfinite(value)):
                raise ValueError(f"{name} must be finite and > 0, got {value!r}")

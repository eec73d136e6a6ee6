"""The config of :class:`safe_sac.cpo.CPO` (defaults: OmniSafe's CPO where stated)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from safenav_core.config_json import JsonConfig

from safe_sac.goal_frame import GoalFrameSpec

__all__ = ["CPOConfig"]


@dataclass(frozen=True)
class CPOConfig(JsonConfig):
    """Hyper-parameters of Constrained Policy Optimization (Achiam et al. 2017)."""

    hidden_sizes: tuple[int, ...] = (64, 64)
    """Hidden layer widths of the policy mean and of both value critics (OmniSafe: 64×64)."""
    activation: Literal["relu", "tanh"] = "relu"
    """Nonlinearity between the hidden layers of the policy mean and the critics (OmniSafe's
    CPO: tanh)."""
    cost_limit: float = 25.0
    """Episode cost limit d: the constraint is J_C(π) = E[Σ_t c_t] ≤ d (OmniSafe and Safety-Gym's
    benchmarks: 25)."""
    constraint_units: Literal["episode", "per_step"] = "episode"
    """The units of the constraint value c in the linearised constraint c + bᵀ(θ − θ_k) ≤ 0.
    'episode' (the default, OmniSafe 0.5's): c = J_C − d in episode-cost units against b, the
    gradient of the per-step cost surrogate E_t[ratio_t A_C,t]; then c²/(bᵀH⁻¹b) ≫ 2δ for any
    |c| above ≈ 0.05, so nearly every epoch is a pure cost step or a pure reward step.
    'per_step' (OpenAI's safety-starter-agents, the reference CPO of Safety-Gym) divides c by the
    epoch's mean episode length, the surrogate's units: all five cases occur, but on PointGoal
    (one seed, 1M steps) it held the limit no better (docs/journal/2026-12-25-cpo-units.md)."""
    target_kl: float = 0.01
    """KL trust region δ of each policy step."""
    cg_iters: int = 15
    """Conjugate-gradient iterations for H⁻¹g and H⁻¹b."""
    cg_damping: float = 0.1
    """Damping added to the Fisher-vector product (H + damping · I)."""
    line_search_steps: int = 20
    """Backtracking line-search trials."""
    line_search_decay: float = 0.8
    """Each trial's step is this fraction of the previous one."""
    gamma: float = 0.99
    """Discount of the reward advantages and value targets."""
    lam: float = 0.95
    """GAE λ of the reward advantages."""
    cost_gamma: float = 0.99
    """Discount of the cost advantages and value targets."""
    cost_lam: float = 0.95
    """GAE λ of the cost advantages."""
    critic_lr: float = 1e-3
    """Adam learning rate of the two value critics."""
    critic_epochs: int = 10
    """Passes over the epoch's data of the critic regression (OmniSafe's update_iters)."""
    critic_batch_size: int = 128
    """Minibatch of the critic regression."""
    init_log_std: float = -0.5
    """Initial log σ of the state-independent Gaussian policy."""
    normalize_obs: bool = True
    """Normalise the policy and critic inputs with running statistics (updated after each
    epoch's update, saved in the checkpoint)."""
    goal_frame: GoalFrameSpec | None = None
    """Append goal-frame features (the goal seen from the agent, :mod:`safe_sac.features`) to
    x = s ‖ g before the normaliser, so that the policy and both critics see them; None (the
    default): the plain x = s ‖ g, in the world frame."""
    device: str = "cpu"
    """Torch device of the networks."""

    def __post_init__(self) -> None:
        if not self.hidden_sizes or any(int(h) < 1 for h in self.hidden_sizes):
            raise ValueError(
                f"hidden_sizes must be non-empty positive integers, got {self.hidden_sizes!r}"
            )
        if self.activation not in ("relu", "tanh"):
            raise ValueError(f"activation must be 'relu' or 'tanh', got {self.activation!r}")
        if self.constraint_units not in ("per_step", "episode"):
            raise ValueError(
                f"constraint_units must be 'per_step' or 'episode', got {self.constraint_units!r}"
            )
        for name in ("cost_limit",):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be finite and >= 0, got {value!r}")
        for name in ("target_kl", "cg_damping", "critic_lr"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be finite and > 0, got {value!r}")
        for name in ("cg_iters", "line_search_steps", "critic_epochs", "critic_batch_size"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
        if not 0.0 < self.line_search_decay < 1.0:
            raise ValueError(f"line_search_decay must be in (0, 1), got {self.line_search_decay!r}")
        for name in ("gamma", "lam", "cost_gamma", "cost_lam"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {value!r}")
        if self.goal_frame is not None and not isinstance(self.goal_frame, GoalFrameSpec):
            raise ValueError(
                f"goal_frame must be a GoalFrameSpec or None, got {type(self.goal_frame).__name__}"
            )
        if not (math.isfinite(self.init_log_std) and -10.0 <= self.init_log_std <= 2.0):
            raise ValueError(f"init_log_std must be in [-10, 2], got {self.init_log_std!r}")

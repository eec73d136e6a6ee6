"""The config of SAC-NCMP (:mod:`safe_sac.sac_ncmp`): SAC's fields, the risk critics and the
hinge of the actor loss, and the settings of the env-side N-sample check that produces the
per-step risk ρ (``safenav_envs.polamp.risk``; the app builds it from these fields).

Where the SPEIS paper and the authors' source (``github:cyrushx/rlkit``,
``rlkit/torch/sac/risk_conditioned_sac.py``) differ, both are options; the defaults are the
SAC-NCMP preset, named per field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from safe_sac.sac_config import Aggregation, SACConfig

__all__ = ["RiskSignal", "RiskTarget", "SACNCMPConfig", "Violation"]

RiskSignal = Literal["fraction", "unsafe", "env_cost"]
"""The per-step risk ρ_t the risk critics learn from (see :attr:`SACNCMPConfig.risk_signal`)."""
RiskTarget = Literal["chance", "clamped", "additive_entropy"]
"""The risk critics' target (see :attr:`SACNCMPConfig.risk_target`)."""
Violation = Literal["cost", "collision"]
"""What a look-ahead state of the check violates (see :attr:`SACNCMPConfig.check_violation`)."""


def _number(name: str, value: object, low: float, high: float = math.inf) -> None:
    if (
        isinstance(value, bool)
        or not isinstance(value, int | float)
        or not math.isfinite(value)
        or not low <= value <= high
    ):
        raise ValueError(f"{name} must be a finite number in [{low}, {high}], got {value!r}")


@dataclass(frozen=True)
class SACNCMPConfig(SACConfig):
    """SAC hyper-parameters plus the risk critics, the risk bound Δ and the check's settings."""

    risk_bound: float = 0.3
    """Δ, the bound on the risk (paper: 0.3). The actor pays κ·relu(min R(s, π(s)) − Δ)."""
    risk_coeff: float = 10.0
    """κ, the hinge's weight (source: 10; its train script also uses 20). Not a multiplier:
    it is fixed."""
    risk_critics: int = 2
    """Number of risk critic heads R_j(s, a) (source: 2)."""
    risk_aggregation: Aggregation = "min"
    """How risk heads are combined in targets and the hinge: 'min' (source), 'max', 'mean'."""
    risk_target: RiskTarget = "chance"
    """'chance' (preset): y = ρ + (1 − ρ) γ (1 − term) R̄(s', a'), a discounted probability of a
    violation from s on, so R and Δ live in [0, 1] and Δ = 1 leaves the actor loss SAC's;
    'clamped': y = max(0, ρ + γ (1 − term) R̄(s', a')), the source's additive risk-to-go;
    'additive_entropy': the source verbatim, y = ρ + γ (1 − term)(R̄(s', a') − α log π(a'|s'))
    (the reward target's entropy term copied into the risk target)."""
    risk_target_polyak: bool = True
    """Polyak-update the risk critics' targets like the reward critics' (preset). False: the
    source's behaviour, whose target risk critics keep their initial weights (it updates only
    the Q targets)."""
    condition_on_bound: bool = True
    """Feed Δ to the policy, π(a | s, g, Δ), as the source does (its critics see (s, a) only).
    The source also feeds the risk already allocated in the episode; this learner does not
    track it (it is taken as 0, see the module docstring of safe_sac.sac_ncmp)."""
    risk_signal: RiskSignal = "fraction"
    """ρ_t: 'fraction' (preset), N_v / N of the N-sample action-noise check (SPEIS paper);
    'unsafe': 1[N_v / N > unsafe_above], the paper's unsafe state; 'env_cost': the env's own
    cost, no check (the source's envs report their own risk)."""
    check_samples: int = 32
    """N, noisy actions per env and step of the check (paper: not given)."""
    check_noise_scale: float = 1.0
    """σ of the check's action noise ε ~ N(0, σ²), in the policy's [−1, 1] action units
    (paper: N(0, 1)); noisy actions are clipped to [−1, 1]."""
    check_violation: Violation = "cost"
    """A look-ahead state violates when its clearance is ≤ the env's safety radius ('cost', the
    safety constraint of the env's cost) or when it collides ('collision')."""
    unsafe_above: float = 0.3
    """The threshold of the 'unsafe' signal (paper: Δ = 0.3)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        _number("risk_bound", self.risk_bound, 0.0)
        _number("risk_coeff", self.risk_coeff, 0.0)
        _number("check_noise_scale", self.check_noise_scale, 0.0)
        _number("unsafe_above", self.unsafe_above, 0.0, 1.0)
        if self.risk_target == "chance" and self.risk_bound > 1.0:
            raise ValueError(
                f"risk_bound must be in [0, 1] with risk_target 'chance' (a probability), "
                f"got {self.risk_bound!r}"
            )
        for name, value, valid in (
            ("risk_aggregation", self.risk_aggregation, ("min", "max", "mean")),
            ("risk_target", self.risk_target, ("chance", "clamped", "additive_entropy")),
            ("risk_signal", self.risk_signal, ("fraction", "unsafe", "env_cost")),
            ("check_violation", self.check_violation, ("cost", "collision")),
        ):
            if value not in valid:
                raise ValueError(f"{name} must be one of {valid}, got {value!r}")
        for name in ("risk_critics", "check_samples"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")

"""Configuration of the SPEIS learner and its per-family presets.

:class:`SPEISConfig` extends safe-sac's :class:`~safe_sac.SACLagConfig` (critics, λ, limits) with
the subgoal prior of the actor and the subgoal policy's own :class:`~subgoals.SubgoalConfig`.
``safety=False`` is SPEIS-noSAFETY, i.e. RIS (Chane-Sane et al. 2021): the same learner with no
cost critics and no multiplier.

Presets (:data:`PRESETS`) come in two sources per env family, each value labelled in
:attr:`Preset.sources`:

* ``paper``: the values the SPEIS paper states (α = 0.5, d = 3.0, λ0 = 0.5); values the paper does
  not state (temperature, K, learning rates) fall back to the authors' public code and say so.
* ``authors-code``: the values of the authors' public training scripts (α 0.05 Safety-Gym /
  1.76 POLAMP, AWR temperature 0.05 / 0.29, K = 20 / 10 prior samples, lr actor 1e-4,
  critic 1e-3, subgoal 1e-4, τ 0.005, γ 0.99; POLAMP also d = 5 and λ0 = softplus(1) ≈ 1.31).

Three parts of the λ rule follow the paper's equations in *both* sources, where the authors'
code differs (found by reading that code; kept deliberately, so that ``per_step`` is
Eq. ``multiplier_optimization`` as printed):

* **the horizon T** of the per-step limit d(1−γ^T)/((1−γ)T) is the env's episode limit
  (``limit_horizon``, set from the env by the apps: 600 on the Goal tasks, 300 on POLAMP); the
  authors hard-code T = 300 (250 on POLAMP), so with d = 3 on the Goal tasks their per-step
  limit is 0.95 where this one is 0.50 (``safe_sac.per_step_cost_limit(3, 0.99, T)``). Set
  ``limit_horizon`` to 300 / 250 for theirs.
* **λ0**: Safety-Gym presets start λ at the paper's 0.5; the authors' Safety-Gym script starts
  its raw multiplier at 0.5 and applies softplus, λ0 ≈ 0.97 (``lambda_init=0.974`` for theirs;
  the POLAMP ``authors-code`` preset already applies their softplus).
* **where Q_c is measured**: at fresh actions a ~ π(·|s), as Eq. ``multiplier_optimization``
  writes it; the authors' code measures Q_c at the replay buffer's actions.

With the paper's rule λ hardly moves at this project's budgets (0.500 → 0.507 in 60k steps of
the embedded default, ``docs/RESULTS.md``); the per-epoch rules (``per_epoch``, ``pid``) act on
the measured episode cost instead.

Network widths and the batch size are *compute scale*, not algorithm: every preset keeps this
repo's CPU scale (``SACConfig`` defaults unless overridden); the authors used 256×256 and batch
2048 (4096 car) on GPUs (see ``Preset.sources``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

from safenav_core.config_json import config_from_json

from safe_sac import SACLagConfig
from subgoals import SubgoalConfig

Family = Literal["safety-gym", "polamp"]
SubgoalValue = Literal["reward", "lagrangian"]
Source = Literal["paper", "authors-code"]

PRIOR_SAMPLES_SAFETY_GYM = 20
"""K, subgoal samples per state for the prior (authors' Safety-Gym scripts)."""
PRIOR_SAMPLES_POLAMP = 10
"""K for POLAMP (authors' POLAMP scripts)."""
ALPHA_PAPER = 0.5
"""α of the KL term as the paper states it."""
ALPHA_CODE_SAFETY_GYM = 0.05
"""α of the authors' Safety-Gym scripts (their ablation grid: 0.05 / 0.1 / 1.0)."""
ALPHA_CODE_POLAMP = 1.76
"""α of the authors' POLAMP scripts."""
COST_LIMIT_CODE_POLAMP = 5.0
"""Episode cost limit d of the authors' POLAMP script (``ris_train_polamp_env.py --cost_limit``;
their Safety-Gym scripts and the paper use 3.0)."""
LAMBDA_INIT_CODE_POLAMP = math.log1p(math.e)
"""λ0 of the authors' POLAMP script: their raw multiplier starts at 1.0 (``--lambda_initialization``)
and enters the actor as softplus(1.0) ≈ 1.313."""


@dataclass(frozen=True)
class SPEISConfig(SACLagConfig):
    """SAC-Lag hyper-parameters (``alpha`` is the KL coefficient α here, not an entropy weight)
    plus the subgoal prior and the subgoal policy.

    Paper Eq. ``safe_policy_improvement``: the actor maximises
    E[Q_r − λ Q_c − α KL(π(·|s,g) ‖ π_prior(·|s,g))]; the entropy term of SAC is replaced by the KL.
    """

    alpha: float = 0.2
    """α, the weight of the KL to the subgoal prior in the actor loss (not an entropy weight:
    SPEIS has no entropy term unless ``entropy_target`` is set; paper 0.5, authors 0.05
    Safety-Gym and 1.76 POLAMP: see the presets)."""
    safety: bool = True
    """True: SPEIS (cost critics + λ). False: SPEIS-noSAFETY (= RIS): no cost critics, no λ."""
    prior_samples: int = PRIOR_SAMPLES_SAFETY_GYM
    """K: subgoals s_g^k ~ π^H(·|s,g) per state; prior(a) = log mean_k π_target(a | s, s_g^k)
    (authors: 20 Safety-Gym, 10 POLAMP)."""
    prior_tau: float | None = None
    """Polyak coefficient of the target actor that evaluates the prior; None = ``tau``
    (authors and RIS: the critics' τ)."""
    subgoal: SubgoalConfig = field(default_factory=SubgoalConfig)
    """The subgoal policy π^H and its AWR update (temperature, V clip, lr, widths)."""
    subgoal_update_interval: int = 1
    """π^H takes its AWR step on every N-th update only (1: every update, Algorithm 1 and the
    authors' code). The step is about a quarter of an update's cost
    (``benchmarks/bench_update_cost.py``); the prior still samples the current π^H every update."""
    subgoal_value: SubgoalValue = "reward"
    """The value the subgoal policy's cost ψ reads. 'reward' (paper, authors): V(s, g) from the
    reward critics only, so subgoals ignore hazards. 'lagrangian' (this repo's extension):
    V(s, g) − λ·V_c(s, g) with the cost critics' ``cost_aggregation`` at the actor's mean action,
    so candidates whose way there or onwards costs more are penalised by the current λ.
    'lagrangian' needs ``safety=True``."""
    entropy_target: float | None = None
    """None (paper, authors): no entropy term, the KL to the prior replaces it. A float (this
    repo's extension): an entropy floor next to the KL. The actor also minimises β·log π, and
    β = exp(log β) follows SAC's temperature rule towards this target entropy (β grows while the
    batch's entropy −E[log π] is below it, shrinks towards 0 above it). SAC's usual target is
    −action_dim."""
    entropy_coef_init: float = 0.05
    """β at the start (only with ``entropy_target``)."""
    entropy_lr: float = 3e-4
    """Adam learning rate of log β (only with ``entropy_target``)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.learn_alpha:
            raise ValueError(
                "learn_alpha must be False for SPEIS: alpha weighs the KL to the subgoal prior, "
                "it is not an entropy temperature"
            )
        if (
            isinstance(self.prior_samples, bool)
            or not isinstance(self.prior_samples, int)
            or self.prior_samples < 1
        ):
            raise ValueError(f"prior_samples must be an int >= 1, got {self.prior_samples!r}")
        if (
            isinstance(self.subgoal_update_interval, bool)
            or not isinstance(self.subgoal_update_interval, int)
            or self.subgoal_update_interval < 1
        ):
            raise ValueError(
                f"subgoal_update_interval must be an int >= 1, got {self.subgoal_update_interval!r}"
            )
        if self.prior_tau is not None and not (
            math.isfinite(self.prior_tau) and 0.0 <= self.prior_tau <= 1.0
        ):
            raise ValueError(f"prior_tau must be None or in [0, 1], got {self.prior_tau!r}")
        if self.subgoal_value not in ("reward", "lagrangian"):
            raise ValueError(
                f"subgoal_value must be 'reward' or 'lagrangian', got {self.subgoal_value!r}"
            )
        if self.subgoal_value == "lagrangian" and not self.safety:
            raise ValueError(
                "subgoal_value='lagrangian' needs safety=True (SPEIS-noSAFETY has no cost critics)"
            )
        if self.entropy_target is not None and not math.isfinite(self.entropy_target):
            raise ValueError(
                f"entropy_target must be None or a finite float, got {self.entropy_target!r}"
            )
        for name in ("entropy_coef_init", "entropy_lr"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite float > 0, got {value!r}")
        if not isinstance(self.subgoal, SubgoalConfig):
            raise ValueError(f"subgoal must be a SubgoalConfig, got {type(self.subgoal).__name__}")

    @property
    def target_actor_tau(self) -> float:
        """τ of the target actor's polyak update."""
        return float(self.tau if self.prior_tau is None else self.prior_tau)

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> SPEISConfig:
        """Rebuild from :meth:`to_json` (``subgoal`` is a nested object); unknown fields raise
        ``ValueError``."""
        sub = data.get("subgoal") if isinstance(data, Mapping) else None
        if sub is not None and not isinstance(sub, Mapping):
            raise ValueError(f"subgoal must be a JSON object, got {sub!r}")
        return config_from_json(cls, data)


@dataclass(frozen=True)
class Preset:
    """A named SPEIS configuration for one env family, with the source of every value."""

    name: str
    family: Family
    source: Source
    config: SPEISConfig
    sources: dict[str, str]
    """field → where its value comes from ("paper", "authors' code", "this repo")."""


_CODE_COMMON: dict[str, Any] = {
    "actor_lr": 1e-4,  # authors' scripts
    "critic_lr": 1e-3,
    "tau": 0.005,
    "gamma": 0.99,
    "cost_limit": 3.0,
    "lambda_init": 0.5,
    "lambda_lr": 5e-4,
    "lambda_rule": "per_step",
    "lambda_interval_steps": 1000,
    "cost_aggregation": "min",
}


def _preset(family: Family, source: Source, **overrides: Any) -> Preset:
    sg = family == "safety-gym"
    subgoal = SubgoalConfig.speis_safety_gym() if sg else SubgoalConfig.speis_polamp()
    alpha_code = ALPHA_CODE_SAFETY_GYM if sg else ALPHA_CODE_POLAMP
    k = PRIOR_SAMPLES_SAFETY_GYM if sg else PRIOR_SAMPLES_POLAMP
    values: dict[str, Any] = dict(_CODE_COMMON)
    values.update(
        alpha=ALPHA_PAPER if source == "paper" else alpha_code,
        prior_samples=k,
        subgoal=subgoal,
    )
    if not sg and source == "authors-code":
        values.update(cost_limit=COST_LIMIT_CODE_POLAMP, lambda_init=LAMBDA_INIT_CODE_POLAMP)
    code = "authors' code"
    sources = {name: code for name in values}
    if source == "paper":
        for name in ("alpha", "cost_limit", "lambda_init"):
            sources[name] = "paper"
        sources["prior_samples"] = f"{code} (not stated in the paper)"
        sources["subgoal"] = f"{code} (temperature not stated in the paper)"
    sources["hidden_sizes"] = "this repo's CPU scale (authors: 256x256)"
    sources["batch_size"] = "this repo's CPU scale (authors: 2048, car 4096)"
    values.update(overrides)
    for name in overrides:
        sources[name] = "this repo"
    return Preset(
        name=f"{family}/{source}",
        family=family,
        source=source,
        config=SPEISConfig(**values),
        sources=sources,
    )


PRESETS: dict[str, Preset] = {
    p.name: p
    for p in (
        _preset("safety-gym", "paper"),
        _preset("safety-gym", "authors-code"),
        _preset("polamp", "paper"),
        _preset("polamp", "authors-code"),
    )
}
"""Every preset by name: ``"<family>/<source>"``."""


FAMILIES: tuple[Family, ...] = ("safety-gym", "polamp")
"""The env families that have presets (an env declares its family)."""
DEFAULT_SOURCE: Source = "authors-code"
"""The preset source used when none is named (see docs/RESULTS.md ## speis)."""


def preset_for(family: str, source: str = DEFAULT_SOURCE) -> Preset:
    """The preset of an env family (``"polamp"`` or ``"safety-gym"``, as the env declares it)
    from ``source`` (``"authors-code"`` or ``"paper"``); ``ValueError`` naming the valid ones."""
    if family not in FAMILIES:
        raise ValueError(f"unknown env family {family!r}; valid: {', '.join(FAMILIES)}")
    if source not in ("paper", "authors-code"):
        raise ValueError(f"unknown preset source {source!r}; valid: paper, authors-code")
    return PRESETS[f"{family}/{source}"]


def get_preset(name: str) -> Preset:
    """The preset called ``name``; ``ValueError`` listing the valid names otherwise."""
    if name not in PRESETS:
        raise ValueError(f"unknown SPEIS preset {name!r}; valid: {sorted(PRESETS)}")
    return PRESETS[name]

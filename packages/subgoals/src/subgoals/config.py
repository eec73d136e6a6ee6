"""Configuration of the subgoal policy and its advantage-weighted update.

Every number that the SPEIS authors or RIS chose differently is a field here, and the presets
(:meth:`SubgoalConfig.speis_safety_gym`, :meth:`SubgoalConfig.speis_polamp`,
:meth:`SubgoalConfig.ris`) say which source each value comes from.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

from safenav_core.config_json import config_from_json, config_to_json

TEMPERATURE_SPEIS_SAFETY_GYM = 0.05
"""AWR temperature of the SPEIS authors' Safety-Gym scripts (their ``Lambda=0.05``)."""
TEMPERATURE_SPEIS_POLAMP = 0.29
"""AWR temperature of the SPEIS authors' POLAMP scripts."""
TEMPERATURE_RIS = 0.1
"""AWR temperature of RIS (Chane-Sane et al. 2021, ``Lambda=0.1`` in ``elliotchanesane31/RIS``)."""

V_CLIP_MIN_SPEIS = -150.0
"""Lower clip of V in the SPEIS authors' code (``clip_v_function=-150``)."""
V_CLIP_MIN_RIS = -100.0
"""Lower clip of V in RIS (``clamp(min=-100.0, max=0.0)``)."""

Baseline = Literal["mean", "samples"]
Reduction = Literal["sum", "mean"]


@dataclass(frozen=True)
class SubgoalConfig:
    """Hyper-parameters of the Laplace subgoal policy π^H(s_g | s, g) and of its update.

    The defaults are those of the SPEIS authors' Safety-Gym runs; use the presets to make a
    different source explicit. All fields are validated on construction (``ValueError`` naming
    the field and the bad value).
    """

    hidden_sizes: tuple[int, ...] = (256, 256)
    """Widths of the hidden ReLU layers of the MLP on state‖goal (authors and RIS: 256×256)."""

    learning_rate: float = 1e-4
    """Adam learning rate of the subgoal policy (authors and RIS: ``h_lr=1e-4``)."""

    adam_betas: tuple[float, float] = (0.9, 0.999)
    """Adam (β1, β2); torch's defaults, which the authors and RIS use."""

    adam_eps: float = 1e-8
    """Adam ε; torch's default."""

    temperature: float = TEMPERATURE_SPEIS_SAFETY_GYM
    """AWR temperature λ in w = softmax(A / λ) over the batch. In units of ψ (steps): smaller λ
    puts all weight on the few best candidates. Sources: 0.05 SPEIS Safety-Gym, 0.29 SPEIS POLAMP,
    0.1 RIS."""

    v_clip_min: float = V_CLIP_MIN_SPEIS
    """V(s, g) is clipped to [v_clip_min, v_clip_max] before ψ is formed (SPEIS −150, RIS −100).
    With reward −1 per step this bounds ψ by the number of steps it stands for."""

    v_clip_max: float = 0.0
    """Upper clip of V; 0 in SPEIS and RIS (V is minus a discounted step count). Must be ≤ 0."""

    log_scale_min: float = -20.0
    """Lower clamp of the Laplace log-scale (RIS and authors: −20)."""

    log_scale_max: float = 2.0
    """Upper clamp of the Laplace log-scale (RIS and authors: 2)."""

    baseline: Baseline = "mean"
    """Baseline of the advantage A = E_{s'_g∼π^H}[ψ(s'_g)] − ψ(s_g) (paper Eq. subgoal policy
    improvement). ``"mean"``: ψ at the policy's mean, as RIS and the authors' code do;
    ``"samples"``: the average of ψ over ``baseline_samples`` draws from π^H (the expectation
    of the paper's equation, estimated by Monte Carlo)."""

    baseline_samples: int = 10
    """Number of draws from π^H for ``baseline="samples"``; ignored for ``"mean"``."""

    loss_reduction: Reduction = "sum"
    """``"sum"``: loss = −Σ_i w_i log π^H(c_i | s_i, g_i), a weighted log-likelihood whose value
    does not depend on the batch size. ``"mean"``: the same divided by the batch size, exactly as
    RIS and the authors' code write it. Under Adam the two give the same steps up to the role of
    ε; they differ for SGD and for ``max_grad_norm``."""

    max_grad_norm: float | None = None
    """Clip the subgoal policy's gradient to this global norm; ``None`` (RIS, authors): no clip."""

    components: int = 1
    """Number of Laplace components of π^H. 1 (RIS, authors): one Laplace. More (this repo's
    extension): a mixture with learned weights, so that where the good subgoals lie on two
    sides of an obstacle the policy can put a component on each side instead of its one mean
    between them (the advantage-weighted likelihood of a single Laplace is maximised by a
    weighted median of the candidates)."""

    def __post_init__(self) -> None:
        for name in ("hidden_sizes", "adam_betas"):
            if not isinstance(getattr(self, name), list | tuple):
                raise ValueError(f"{name} must be a tuple, got {getattr(self, name)!r}")
        hidden = tuple(self.hidden_sizes)
        if len(hidden) == 0 or any(
            isinstance(h, bool) or not isinstance(h, int) or h <= 0 for h in hidden
        ):
            raise ValueError(
                "hidden_sizes must be a non-empty tuple of positive ints, "
                f"got {self.hidden_sizes!r}"
            )
        object.__setattr__(self, "hidden_sizes", hidden)
        betas = tuple(self.adam_betas)
        if len(betas) != 2 or not all(_is_real(b) and 0.0 <= b < 1.0 for b in betas):
            raise ValueError(f"adam_betas must be two numbers in [0, 1), got {self.adam_betas!r}")
        object.__setattr__(self, "adam_betas", (float(betas[0]), float(betas[1])))
        for name in ("learning_rate", "adam_eps", "temperature"):
            value = getattr(self, name)
            if not (_is_real(value) and math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        for name in ("v_clip_min", "v_clip_max", "log_scale_min", "log_scale_max"):
            value = getattr(self, name)
            if not (_is_real(value) and math.isfinite(value)):
                raise ValueError(f"{name} must be a finite number, got {value!r}")
        if self.v_clip_max > 0.0:
            raise ValueError(
                f"v_clip_max must be <= 0 (V is minus a step count; ψ uses |V|), "
                f"got {self.v_clip_max!r}"
            )
        if not self.v_clip_min < self.v_clip_max:
            raise ValueError(
                f"v_clip_min must be < v_clip_max, got v_clip_min={self.v_clip_min!r}, "
                f"v_clip_max={self.v_clip_max!r}"
            )
        if not self.log_scale_min < self.log_scale_max:
            raise ValueError(
                f"log_scale_min must be < log_scale_max, got log_scale_min="
                f"{self.log_scale_min!r}, log_scale_max={self.log_scale_max!r}"
            )
        if self.baseline not in ("mean", "samples"):
            raise ValueError(f"baseline must be 'mean' or 'samples', got {self.baseline!r}")
        if (
            isinstance(self.baseline_samples, bool)
            or not isinstance(self.baseline_samples, int)
            or self.baseline_samples < 1
        ):
            raise ValueError(f"baseline_samples must be an int >= 1, got {self.baseline_samples!r}")
        if (
            isinstance(self.components, bool)
            or not isinstance(self.components, int)
            or self.components < 1
        ):
            raise ValueError(f"components must be an int >= 1, got {self.components!r}")
        if self.loss_reduction not in ("sum", "mean"):
            raise ValueError(f"loss_reduction must be 'sum' or 'mean', got {self.loss_reduction!r}")
        if self.max_grad_norm is not None and not (
            _is_real(self.max_grad_norm)
            and math.isfinite(self.max_grad_norm)
            and self.max_grad_norm > 0.0
        ):
            raise ValueError(
                f"max_grad_norm must be None or a finite number > 0, got {self.max_grad_norm!r}"
            )

    # ------------------------------------------------------------------ presets
    @classmethod
    def speis_safety_gym(cls, **overrides: Any) -> SubgoalConfig:
        """The SPEIS authors' Safety-Gym setting: temperature 0.05, V clip [−150, 0], lr 1e-4."""
        return cls(
            **{"temperature": TEMPERATURE_SPEIS_SAFETY_GYM, "v_clip_min": V_CLIP_MIN_SPEIS}
            | overrides
        )

    @classmethod
    def speis_polamp(cls, **overrides: Any) -> SubgoalConfig:
        """The SPEIS authors' POLAMP setting: temperature 0.29, V clip [−150, 0], lr 1e-4."""
        return cls(
            **{"temperature": TEMPERATURE_SPEIS_POLAMP, "v_clip_min": V_CLIP_MIN_SPEIS} | overrides
        )

    @classmethod
    def ris(cls, **overrides: Any) -> SubgoalConfig:
        """RIS (Chane-Sane et al. 2021): temperature 0.1, V clip [−100, 0], lr 1e-4."""
        return cls(**{"temperature": TEMPERATURE_RIS, "v_clip_min": V_CLIP_MIN_RIS} | overrides)

    # ------------------------------------------------------------------ JSON
    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict (:func:`safenav_core.config_json.config_to_json`)."""
        return config_to_json(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> SubgoalConfig:
        """Inverse of :meth:`to_dict` (:func:`safenav_core.config_json.config_from_json`);
        unknown keys are an error, missing keys take defaults."""
        return config_from_json(cls, data)


def _is_real(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)

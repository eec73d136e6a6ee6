"""SAC-Lagrangian: SAC plus cost critics Q_c and a learned multiplier λ (paper, "Safe Policy").

Actor loss E[α log π − Q_r + λ Q_c]; cost critics trained on y_c = max(0, c + γ agg Q_c^tgt);
λ = softplus(λ_raw) is held and updated by a :class:`~safe_sac.constraint.LagrangeConstraint`
under one of the two rules of :attr:`SACLagConfig.lambda_rule` (see :mod:`safe_sac.sac_config`).
"""

from __future__ import annotations

from typing import ClassVar

from safe_sac.constraint import LagrangeConstraint
from safe_sac.sac import SAC
from safe_sac.sac_config import LambdaRule, SACConfig, SACLagConfig

__all__ = ["LambdaRule", "SACLag", "SACLagConfig"]


class SACLag(SAC):
    """SAC-Lagrangian learner (implements :class:`safe_sac.learner.Learner`): :class:`SAC`
    with cost critics and a :class:`LagrangeConstraint` built from its :class:`SACLagConfig`."""

    algo: ClassVar[str] = "sac_lag"
    config_class: ClassVar[type[SACConfig]] = SACLagConfig
    constrained: ClassVar[bool] = True
    config: SACLagConfig
    constraint: LagrangeConstraint

"""safe-sac: SAC, SAC-Lagrangian, SAC-NCMP, TD3 and the one shared goal-conditioned off-policy trainer.

Shared primitives (reused by SPEIS and later baselines): :class:`SquashedGaussianActor`,
:class:`EnsembleCritic` (stacked weights), :func:`polyak_update`, the SAC-family parts
:class:`ActorCritic`, the constraint :class:`LagrangeConstraint` (λ and its update rule), the
update steps of :mod:`safe_sac.steps` and the checkpoint helpers of :mod:`safe_sac.learner_io`.
The trainer/learner seam is the :class:`Learner` protocol.
"""

from typing import TYPE_CHECKING

from safenav_core.config_json import config_from_json

if TYPE_CHECKING:
    from safe_sac.actor_critic import ActorCritic
    from safe_sac.budget import per_step_cost_limit
    from safe_sac.constraint import LagrangeConstraint
    from safe_sac.evaluation import EvalResult
    from safe_sac.features import GoalFrameFeatures
    from safe_sac.goal_frame import GoalFrameSpec
    from safe_sac.lagrange import Lagrange, PIDLagrange
    from safe_sac.learner import BatchRequest, EnvDims, Learner, TrainBatch
    from safe_sac.nets import (
        MLP,
        EnsembleCritic,
        SquashedGaussianActor,
        freeze,
        polyak_update,
        squashed_log_prob,
    )
    from safe_sac.sac import SAC
    from safe_sac.sac_config import Aggregation, SACConfig, SACLagConfig
    from safe_sac.sac_lag import SACLag
    from safe_sac.sac_losses import SACLosses, aggregate, compute_losses
    from safe_sac.sac_ncmp import SACNCMP
    from safe_sac.sac_ncmp_config import SACNCMPConfig
    from safe_sac.sac_nets import SACNets
    from safe_sac.steps import gradient_step, scalar_metrics
    from safe_sac.td3 import TD3, TD3Config
    from safe_sac.trainer import OffPolicyTrainer
    from safe_sac.trainer_config import (
        TrainerConfig,
        TrainingInterrupted,
        TrainResult,
        claim_run_dir,
    )
else:
    from safenav_core.lazy import lazy_exports

    __getattr__, __dir__ = lazy_exports(__name__, __file__)

__all__ = [
    "MLP",
    "SAC",
    "SACNCMP",
    "TD3",
    "ActorCritic",
    "Aggregation",
    "BatchRequest",
    "EnsembleCritic",
    "EnvDims",
    "EvalResult",
    "GoalFrameFeatures",
    "GoalFrameSpec",
    "Lagrange",
    "LagrangeConstraint",
    "Learner",
    "OffPolicyTrainer",
    "PIDLagrange",
    "SACConfig",
    "SACLag",
    "SACLagConfig",
    "SACLosses",
    "SACNCMPConfig",
    "SACNets",
    "SquashedGaussianActor",
    "TD3Config",
    "TrainBatch",
    "TrainResult",
    "TrainerConfig",
    "TrainingInterrupted",
    "aggregate",
    "claim_run_dir",
    "compute_losses",
    "config_from_json",
    "freeze",
    "gradient_step",
    "per_step_cost_limit",
    "polyak_update",
    "scalar_metrics",
    "squashed_log_prob",
]
__version__ = "0.1.0"

"""safe-sac: SAC, SAC-Lagrangian and the one shared goal-conditioned off-policy trainer.

Shared primitives (reused by SPEIS and later baselines): :class:`SquashedGaussianActor`,
:class:`EnsembleCritic` (stacked weights), :func:`polyak_update`, :class:`Lagrange`.
The trainer/learner seam is the :class:`Learner` protocol.
"""

from safe_sac.evaluation import EvalResult
from safe_sac.features import GoalFrameFeatures, GoalFrameSpec
from safe_sac.lagrange import Lagrange, per_step_cost_limit
from safe_sac.learner import BatchRequest, EnvDims, Learner, TrainBatch
from safe_sac.nets import (
    MLP,
    EnsembleCritic,
    SquashedGaussianActor,
    freeze,
    polyak_update,
    squashed_log_prob,
)
from safe_sac.sac import (
    SAC,
    Aggregation,
    SACConfig,
    SACLosses,
    SACNets,
    aggregate,
    compute_losses,
    config_from_json,
)
from safe_sac.sac_lag import SACLag, SACLagConfig
from safe_sac.td3 import TD3, TD3Config
from safe_sac.trainer import (
    OffPolicyTrainer,
    TrainerConfig,
    TrainingInterrupted,
    TrainResult,
    claim_run_dir,
)

__all__ = [
    "MLP",
    "SAC",
    "TD3",
    "Aggregation",
    "BatchRequest",
    "EnsembleCritic",
    "EnvDims",
    "EvalResult",
    "GoalFrameFeatures",
    "GoalFrameSpec",
    "Lagrange",
    "Learner",
    "OffPolicyTrainer",
    "SACConfig",
    "SACLag",
    "SACLagConfig",
    "SACLosses",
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
    "per_step_cost_limit",
    "polyak_update",
    "squashed_log_prob",
]
__version__ = "0.1.0"

"""SPEIS: Safe Policy Exploration Improvement via Subgoals.

The learner (:class:`SPEIS`) reuses safe-sac's SAC-Lagrangian critics, multiplier and trainer
seam, and the ``subgoals`` package's Laplace subgoal policy; its actor replaces SAC's entropy term
by α·KL(π(·|s,g) ‖ π_prior(·|s,g)) with a subgoal prior from a polyak-averaged target actor.
``SPEISConfig(safety=False)`` is SPEIS-noSAFETY (= RIS).
"""

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from speis.config import (
        ALPHA_CODE_POLAMP,
        ALPHA_CODE_SAFETY_GYM,
        ALPHA_PAPER,
        FAMILIES,
        PRESETS,
        PRIOR_SAMPLES_POLAMP,
        PRIOR_SAMPLES_SAFETY_GYM,
        Preset,
        SPEISConfig,
        get_preset,
        preset_for,
    )
    from speis.learner import SPEIS
    from speis.losses import (
        LagrangianPolicyValue,
        PolicyValue,
        SPEISActorLoss,
        SPEISLosses,
        compute_actor_loss,
        compute_critic_losses,
        compute_losses,
        sample_subgoals,
        subgoal_prior_log_prob,
    )
else:
    from safenav_core.lazy import lazy_exports

    __getattr__, __dir__ = lazy_exports(__name__, __file__)

__all__ = [
    "ALPHA_CODE_POLAMP",
    "ALPHA_CODE_SAFETY_GYM",
    "ALPHA_PAPER",
    "FAMILIES",
    "PRESETS",
    "PRIOR_SAMPLES_POLAMP",
    "PRIOR_SAMPLES_SAFETY_GYM",
    "SPEIS",
    "LagrangianPolicyValue",
    "PolicyValue",
    "Preset",
    "SPEISActorLoss",
    "SPEISConfig",
    "SPEISLosses",
    "compute_actor_loss",
    "compute_critic_losses",
    "compute_losses",
    "get_preset",
    "preset_for",
    "sample_subgoals",
    "subgoal_prior_log_prob",
]
__version__ = "0.1.0"

"""RIS-style Laplace subgoal policy π^H(s_g | s, g), trained by advantage-weighted regression on
any goal-conditioned value function (SPEIS §Hierarchical Policy; Chane-Sane et al. 2021)."""

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from subgoals.config import (
        TEMPERATURE_RIS,
        TEMPERATURE_SPEIS_POLAMP,
        TEMPERATURE_SPEIS_SAFETY_GYM,
        V_CLIP_MIN_RIS,
        V_CLIP_MIN_SPEIS,
        SubgoalConfig,
    )
    from subgoals.loss import (
        SubgoalLoss,
        ValueFunction,
        compute_subgoal_loss,
        evaluate_values,
        subgoal_cost,
    )
    from subgoals.policy import LaplaceSubgoalPolicy, draw_laplace
    from subgoals.trainer import SubgoalTrainer
else:
    from safenav_core.lazy import lazy_exports

    __getattr__, __dir__ = lazy_exports(__name__, __file__)

__all__ = [
    "TEMPERATURE_RIS",
    "TEMPERATURE_SPEIS_POLAMP",
    "TEMPERATURE_SPEIS_SAFETY_GYM",
    "V_CLIP_MIN_RIS",
    "V_CLIP_MIN_SPEIS",
    "LaplaceSubgoalPolicy",
    "SubgoalConfig",
    "SubgoalLoss",
    "SubgoalTrainer",
    "ValueFunction",
    "compute_subgoal_loss",
    "draw_laplace",
    "evaluate_values",
    "subgoal_cost",
]

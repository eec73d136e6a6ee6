"""SafeNav environments: safety-constrained, goal-conditioned navigation (Gymnasium API, no torch).

Importing the package registers every env id (``SafeNav/PolampLevel1-v0``,
``SafeNav/PolampLevel2-v0`` and the MuJoCo Goal tasks); without the import, use the
module-qualified id ``gymnasium.make("safenav_envs:SafeNav/PolampLevel1-v0")``.
"""

from __future__ import annotations

from safenav_envs.core import (
    COLLISION_REWARD,
    STEP_REWARD,
    SUCCESS_REWARD,
    SafetyGymnasiumStepWrapper,
    info_field,
    sparse_reward,
)
from safenav_envs.registration import register_envs, registered_ids

__all__ = [
    "COLLISION_REWARD",
    "STEP_REWARD",
    "SUCCESS_REWARD",
    "SafetyGymnasiumStepWrapper",
    "info_field",
    "register_envs",
    "registered_ids",
    "sparse_reward",
]

__version__ = "0.1.0"

register_envs()

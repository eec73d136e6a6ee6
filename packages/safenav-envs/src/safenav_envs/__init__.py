"""SafeNav environments: safety-constrained, goal-conditioned navigation (Gymnasium API, no torch).

Importing the package registers every env id (:func:`registered_ids`: ``SafeNav/PolampLevel1-v0``,
``SafeNav/PolampLevel2-v0`` with their research variants as ``variant=``, and the MuJoCo Goal
tasks); without the import, use the module-qualified id
``gymnasium.make("safenav_envs:SafeNav/PolampLevel1-v0")``. :mod:`safenav_envs.families` says
what an app needs to know about an env (family, episode limit, goal-frame layout, episode
picture, scripted demonstrations) and builds the native vector env.
"""

from __future__ import annotations

from safenav_envs.core import (
    COLLISION_REWARD,
    STEP_REWARD,
    SUCCESS_REWARD,
    GoalFrameLayout,
    SafetyGymnasiumStepWrapper,
    info_field,
    sparse_reward,
)
from safenav_envs.families import (
    Family,
    env_family,
    env_variants,
    episode_limit,
    goal_frame_layout,
    make_vector_env,
    plot_trajectory,
    scripted_demonstrations,
)
from safenav_envs.registration import (
    FAMILIES,
    deprecated_ids,
    register_envs,
    registered_ids,
)

__all__ = [
    "COLLISION_REWARD",
    "FAMILIES",
    "STEP_REWARD",
    "SUCCESS_REWARD",
    "Family",
    "GoalFrameLayout",
    "SafetyGymnasiumStepWrapper",
    "deprecated_ids",
    "env_family",
    "env_variants",
    "episode_limit",
    "goal_frame_layout",
    "info_field",
    "make_vector_env",
    "plot_trajectory",
    "register_envs",
    "registered_ids",
    "scripted_demonstrations",
    "sparse_reward",
]

__version__ = "0.1.0"

register_envs()

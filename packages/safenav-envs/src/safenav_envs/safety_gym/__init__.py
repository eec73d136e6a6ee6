"""Safety-gym-style MuJoCo Goal tasks (level 1) for the point, car, doggo and sweep robots.

``gymnasium.make("SafeNav/PointGoal-v0")`` (also ``CarGoal``, ``DoggoGoal``, ``SweepGoal``) gives a
goal-conditioned env (``Dict`` observation, the goal in the state's layout) with Gymnasium's 5-tuple;
``gymnasium.make_vec(id, num_envs)`` gives the batched env built on ``mujoco.batch.Batch``.
"""

from __future__ import annotations

import ctypes.util
import os
import sys

# MuJoCo picks its OpenGL backend when it is first imported. On a Linux machine without a display,
# default to EGL (Mesa's software EGL works without a GPU) so that render_mode="rgb_array" works
# headless, but only where libEGL exists (so that `import mujoco` cannot fail because of it). An
# explicit MUJOCO_GL always wins, and this has no effect once mujoco is imported.
if (
    sys.platform.startswith("linux")
    and not os.environ.get("DISPLAY")
    and "mujoco" not in sys.modules
    and "MUJOCO_GL" not in os.environ
    and ctypes.util.find_library("EGL") is not None
):
    os.environ["MUJOCO_GL"] = "egl"

from safenav_envs.safety_gym.env import DEFAULT_MAX_EPISODE_STEPS, SafetyGoalEnv
from safenav_envs.safety_gym.robots import (
    ROBOTS,
    CarConfig,
    DoggoConfig,
    PointConfig,
    RobotConfig,
    SweepConfig,
)
from safenav_envs.safety_gym.scene import GoalScene, StateLayout, goal_in_robot_frame
from safenav_envs.safety_gym.task import GoalTask, GoalTaskConfig

__all__ = [
    "DEFAULT_MAX_EPISODE_STEPS",
    "ROBOTS",
    "CarConfig",
    "DoggoConfig",
    "GoalScene",
    "GoalTask",
    "GoalTaskConfig",
    "PointConfig",
    "RobotConfig",
    "SafetyGoalEnv",
    "StateLayout",
    "SweepConfig",
    "goal_in_robot_frame",
]

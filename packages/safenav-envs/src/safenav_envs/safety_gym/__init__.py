"""Safety-gym-style MuJoCo Goal tasks (level 1) for the point, car, doggo and sweep robots.

``gymnasium.make("SafeNav/PointGoal-v0")`` (also ``CarGoal``, ``DoggoGoal``, ``SweepGoal``) gives a
goal-conditioned env (``Dict`` observation, the goal in the state's layout) with Gymnasium's 5-tuple;
``gymnasium.make_vec(id, num_envs)`` gives the batched env built on ``mujoco.batch.Batch``.
"""

from __future__ import annotations

from safenav_envs.safety_gym.env import DEFAULT_MAX_EPISODE_STEPS, SafetyGoalEnv
from safenav_envs.safety_gym.robots import ROBOTS, CarConfig, DoggoConfig, PointConfig, RobotConfig, SweepConfig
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
    "StateLayout",
    "SafetyGoalEnv",
    "SweepConfig",
    "goal_in_robot_frame",
]

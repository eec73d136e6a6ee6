"""goal-her: a cost-aware hindsight experience replay buffer (numpy only).

>>> import numpy as np
>>> from goal_her import HerReplayBuffer
>>> buf = HerReplayBuffer(capacity=1000, obs_dim=3, action_dim=1, compute_reward=..., ...)  # doctest: +SKIP
"""

from goal_her.buffer import (
    Batch,
    ComputeReward,
    ComputeTerminated,
    HerReplayBuffer,
    RelabelFractions,
)

__all__ = ["Batch", "ComputeReward", "ComputeTerminated", "HerReplayBuffer", "RelabelFractions"]
__version__ = "0.1.0"

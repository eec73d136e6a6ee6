"""goal-her: a cost-aware hindsight experience replay buffer (numpy only).

See :class:`HerReplayBuffer` and the package README for a runnable example.
"""

from goal_her.buffer import (
    Batch,
    ComputeReward,
    ComputeTerminated,
    Episode,
    HerReplayBuffer,
    RelabelFractions,
)

__all__ = [
    "Batch",
    "ComputeReward",
    "ComputeTerminated",
    "Episode",
    "HerReplayBuffer",
    "RelabelFractions",
]
__version__ = "0.1.0"

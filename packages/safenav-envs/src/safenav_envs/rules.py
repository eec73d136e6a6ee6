"""The step rules of every SafeNav env, written once for the single and the vector envs.

Each function takes either one step's values (Python ``bool`` / ``float``: the single envs) or
``(N,)`` arrays (the vector envs) and returns the same kind; both give the same numbers. The
families differ only in how they measure a step (the POLAMP lidar, the MuJoCo hazards); what the
measurement means is decided here:

* success: the goal is reached and the step does not collide;
* reward: :func:`~safenav_envs.core.sparse_reward` (−1 per step, 0 on success, −100 on a collision);
* terminated: success, or a collision where collisions end the episode (all envs except POLAMP's
  ``"authors-rewind"`` variant);
* cost: 1.0 when the clearance is ≤ the safety radius, else 0.0;
* info: ``cost`` (and ``cost_<source>``), ``collision``, ``is_success``, ``clearance``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from safenav_envs.core import COLLISION_REWARD, STEP_REWARD, SUCCESS_REWARD, sparse_reward

__all__ = [
    "step_info",
    "step_reward",
    "step_success",
    "step_terminated",
    "vector_info",
]

Flag = TypeVar("Flag", bool, NDArray[np.bool_])

# sparse_reward's three values as Python floats (float32-rounded, as it returns them)
_ONE_STEP_REWARDS = tuple(
    float(np.float32(r)) for r in (STEP_REWARD, SUCCESS_REWARD, COLLISION_REWARD)
)


def step_success(reached: Flag, collision: Flag) -> Flag:
    """Success of a step: the goal is ``reached`` and the step does not collide."""
    return reached & (collision ^ True)


def step_terminated(success: Flag, collision: Flag, collision_ends_episode: bool = True) -> Flag:
    """Whether a step ends the episode: success, or a collision when ``collision_ends_episode``."""
    return success | collision if collision_ends_episode else success


def step_reward(success: Any, collision: Any) -> Any:
    """The step's sparse reward: a Python float for one step's ``bool`` flags, else
    :func:`~safenav_envs.core.sparse_reward` (float32 array) of the arrays; the same values."""
    if isinstance(success, bool) and isinstance(collision, bool):
        rewards = _ONE_STEP_REWARDS
        return rewards[2] if collision else rewards[1] if success else rewards[0]
    return sparse_reward(success, collision)


def step_info(
    clearance: Any,
    collision: Any,
    success: Any,
    safety_radius: float,
    cost_sources: Sequence[str] = (),
) -> dict[str, Any]:
    """The step's ``info``: ``cost`` = 1.0 where ``clearance`` ≤ ``safety_radius`` else 0.0, the
    same under ``cost_<source>`` for each of ``cost_sources``, then ``collision``, ``is_success``
    and ``clearance``. One step's Python values give Python values; ``(N,)`` arrays give float64
    (cost, clearance) and bool arrays."""
    if isinstance(clearance, np.ndarray):
        cost: Any = (clearance <= safety_radius).astype(np.float64)
        clear: Any = clearance.astype(np.float64)
        costs = {f"cost_{s}": cost.copy() for s in cost_sources}
    else:
        clear = float(clearance)
        cost = 1.0 if clear <= safety_radius else 0.0
        costs = {f"cost_{s}": cost for s in cost_sources}
    return {
        "cost": cost,
        **costs,
        "collision": collision,
        "is_success": success,
        "clearance": clear,
    }


def vector_info(info: dict[str, NDArray[Any]], mask: NDArray[np.bool_]) -> dict[str, NDArray[Any]]:
    """A vector env's ``info``: every field of :func:`step_info` zeroed (False) where ``mask`` is
    False and followed by gymnasium's ``_<key>`` mask."""
    out: dict[str, NDArray[Any]] = {}
    for key, value in info.items():
        out[key] = value & mask if value.dtype == bool else np.where(mask, value, 0.0)
        out[f"_{key}"] = mask.copy()
    return out
